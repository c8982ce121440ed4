"""The workspace's environment, read in the background when asked early, is read once and is the same."""
import subprocess

import pytest

from multiamc_bringup import workspace


def fake_install(tmp_path, body="export MULTIAMC_TEST_VAR=from-setup"):
    install = tmp_path / "install"
    install.mkdir()
    (install / "setup.bash").write_text(f'echo sourced >> "{tmp_path / "count"}"\n{body}\n')
    return install


def test_read_early_it_is_sourced_once_and_gives_the_environment(tmp_path):
    install = fake_install(tmp_path)
    workspace.start_reading(install)
    workspace.start_reading(install)  # a second early call starts nothing more
    env = workspace.environment(install)
    assert env["MULTIAMC_TEST_VAR"] == "from-setup"
    assert (tmp_path / "count").read_text().splitlines() == ["sourced"]
    assert workspace.environment(install)["MULTIAMC_TEST_VAR"] == "from-setup"  # later calls source it again
    assert (tmp_path / "count").read_text().splitlines() == ["sourced", "sourced"]


def test_a_missing_setup_file_is_named_and_a_failing_one_raises(tmp_path):
    with pytest.raises(FileNotFoundError, match="setup.bash not found: build the workspace first"):
        workspace.environment(tmp_path / "nowhere")
    install = fake_install(tmp_path, body="exit 3")
    workspace.start_reading(install)
    with pytest.raises(subprocess.CalledProcessError):
        workspace.environment(install)
