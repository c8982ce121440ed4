"""A node forked by the launcher is what a fresh start of its command would be; where it cannot be, the command
itself runs."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

DRIVER = Path(__file__).with_name("launcher_driver.py")
PROBE = textwrap.dedent('''
    """Prints what a node would see of its start, then exits 7."""
    import json, os, signal, sys


    def main():
        import yaml
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, set())
        print(json.dumps({
            "argv": sys.argv, "path_head": sys.path[:2], "mark": os.environ.get("PROBE_MARK"),
            "parent": os.getppid() == int(os.environ["PROBE_PARENT"]),
            "sigint": signal.getsignal(signal.SIGINT) is signal.default_int_handler,
            "sigterm": signal.getsignal(signal.SIGTERM) == signal.SIG_DFL,
            "sigpipe": signal.getsignal(signal.SIGPIPE) == signal.SIG_IGN,
            "blocked": sorted(int(s) for s in blocked), "stdout_write_through": sys.stdout.write_through,
            "yaml": os.path.realpath(yaml.__file__), "rclpy": "rclpy" in sys.modules,
            "fds": sorted(int(fd) for fd in os.listdir("/proc/self/fd"))[:3],
            "forked": getattr(json, "forked_marker", False),
            "cmdline": open("/proc/self/cmdline", "rb").read().replace(b"\\0", b" ").decode().split()}))
        print("err line", file=sys.stderr)
        return 7


    if __name__ == "__main__":
        raise SystemExit(main())
    ''')


def _drive(folder: Path, mode: str, pythonpath=()):
    """(the driver's printed lines, the probe's JSON line or None, the whole log)."""
    folder.mkdir(parents=True)
    probe_dir = folder / "probe"
    probe_dir.mkdir()
    (probe_dir / "launcher_probe.py").write_text(PROBE)
    log = folder / "probe.log"
    env = dict(os.environ, PROBE_LOG=str(log), PROBE_MARK="m1", PYTHONPATH=str(probe_dir),
               PROBE_CHILD_PATH=os.pathsep.join(map(str, pythonpath)))
    done = subprocess.run([sys.executable, str(DRIVER), mode, "launcher_probe", "a", "--b"], env=env, cwd=folder,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    text = log.read_text() if log.exists() else ""
    probe = next((json.loads(line) for line in text.splitlines() if line.startswith("{")), None)
    return [json.loads(line) for line in done.stdout.splitlines()], probe, text


def test_a_forked_node_sees_what_a_fresh_start_of_its_command_sees(tmp_path):
    (forked,), probe, text = _drive(tmp_path / "fork", "fork")
    (fresh,), fresh_probe, fresh_text = _drive(tmp_path / "exec", "exec")
    assert forked == {"code": 7, "kind": "ForkedProcess"} and fresh == {"code": 7, "kind": "Popen"}
    assert probe["forked"] is True and fresh_probe["forked"] is False  # forked, and not replaced by the command
    for key in ("mark", "parent", "sigint", "sigterm", "sigpipe", "blocked", "stdout_write_through", "yaml",
                "rclpy", "fds"):
        assert probe[key] == fresh_probe[key], (key, probe[key], fresh_probe[key])
    assert probe["argv"][1:] == fresh_probe["argv"][1:] == ["a", "--b"]
    assert probe["cmdline"] == fresh_probe["cmdline"] == [sys.executable, "-m", "launcher_probe", "a", "--b"]
    assert Path(probe["argv"][0]).name == Path(fresh_probe["argv"][0]).name == "launcher_probe.py"
    assert probe["path_head"] == [str(tmp_path / "fork"), str(tmp_path / "fork" / "probe")]
    assert fresh_probe["path_head"] == [str(tmp_path / "exec"), str(tmp_path / "exec" / "probe")]
    assert probe["blocked"] == [2, 15]  # SIGINT and SIGTERM: the node unblocks them once its handlers are in
    assert "err line" in text and "err line" in fresh_text


def test_a_module_the_node_would_import_from_elsewhere_makes_the_child_run_the_command(tmp_path):
    shadow = tmp_path / "shadow"
    shadow.mkdir()
    (shadow / "yaml.py").write_text("")  # the driver's yaml is the venv's; a fresh start would import this one
    (result,), probe, _ = _drive(tmp_path / "run", "fork", pythonpath=[shadow])
    assert result == {"code": 7, "kind": "ForkedProcess"}
    assert probe["forked"] is False and probe["yaml"] == str(shadow / "yaml.py")


def test_a_forked_node_stopped_before_its_release_exits_0_having_started_nothing(tmp_path):
    (result,), probe, text = _drive(tmp_path / "run", "abandon")
    assert result == {"code": 0, "kind": "ForkedProcess"}
    assert probe is None and "stopped before it started" in text


def test_releasing_a_forked_node_that_died_meanwhile_does_not_end_the_orchestrator(tmp_path):
    (result,), probe, _ = _drive(tmp_path / "run", "dies-first")  # the driver restores SIGPIPE's default action
    assert result == {"code": -9, "kind": "ForkedProcess"} and probe is None


def test_it_forks_only_a_plain_single_threaded_process_without_rclpy():
    done = subprocess.run([sys.executable, str(DRIVER), "conditions", "launcher_probe"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == {"plain": True, "other interpreter": False, "other PYTHONOPTIMIZE": False,
                                       "a thread runs": False, "after the thread": True, "rclpy imported": False}
