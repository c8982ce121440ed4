"""A script started with a python3 that lacks the project's packages (``./scripts/x.py``, the shebang's python3)
runs again with the project's virtualenv, or says how to make one: no ImportError's traceback."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BASE_PYTHON = getattr(sys, "_base_executable", None)


def bare_env() -> dict:
    """The environment without anything that would put the project's packages on the base python's path."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}


@pytest.fixture
def base_python():
    assert BASE_PYTHON and sys.prefix != sys.base_prefix, "the tests run in the project's virtualenv"
    found = subprocess.run([BASE_PYTHON, "-c", "import importlib.util as u; print(u.find_spec('multiamc_core'))"],
                           capture_output=True, text=True, env=bare_env())
    assert found.stdout.strip() == "None", "the base python must not see the project's packages for this test"
    return BASE_PYTHON


@pytest.mark.parametrize("script", ["simulate.py", "run_graph.py", "analyze_bag.py", "bench.py", "ring_bench.py"])
def test_a_script_started_with_another_python_runs_with_the_virtualenvs(base_python, script):
    done = subprocess.run([base_python, str(ROOT / "scripts" / script), "--help"], capture_output=True, text=True,
                          env=bare_env(), timeout=120)
    assert done.returncode == 0 and "usage:" in done.stdout, done.stderr
    assert "Traceback" not in done.stderr


def test_without_a_virtualenv_it_says_how_to_make_one(base_python, tmp_path):
    (tmp_path / "scripts").mkdir()
    shutil.copy(ROOT / "scripts" / "_venv.py", tmp_path / "scripts")
    tool = tmp_path / "scripts" / "tool.py"
    tool.write_text("import _venv\n_venv.use_project_python()\nprint('ran')\n")
    done = subprocess.run([base_python, str(tool)], capture_output=True, text=True, env=bare_env(), timeout=60)
    assert done.returncode == 2 and done.stdout == "", done
    assert "./scripts/bootstrap" in done.stderr and "tool.py" in done.stderr and "Traceback" not in done.stderr


def test_the_projects_sources_on_pythonpath_alone_do_not_keep_another_python(base_python):
    """PYTHONPATH with src/* gives the base python multiamc_core but none of the libraries (mcap, ...): the script
    still runs again with the virtualenv's python, instead of an ImportError's traceback later."""
    env = {**bare_env(), "PYTHONPATH": os.pathsep.join(str(p) for p in sorted((ROOT / "src").iterdir()) if p.is_dir())}
    done = subprocess.run([base_python, str(ROOT / "scripts" / "analyze_bag.py"), "/nonexistent"], capture_output=True,
                          text=True, env=env, timeout=120)  # it reads bags: mcap
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == 1 and "error: /nonexistent: no such file or directory" in done.stderr
