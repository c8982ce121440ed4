"""No node outlives the orchestrator: SIGKILL of run_graph.py leaves no node process after 3 s (issue 10)."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from domains import ROOT, next_domain_id

EXECUTABLES = ("plant_node", "supervisor_node", "controller_node")


def node_pids(marker: str) -> dict[int, str]:
    """Live (not zombie) processes running one of the node executables with ``marker`` on their command line."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = next(line for line in (entry / "status").read_text().splitlines() if line.startswith("State:"))
        except (OSError, StopIteration):
            continue
        if marker in cmdline and any(exe in cmdline for exe in EXECUTABLES) and "Z" not in state.split()[1]:
            found[int(entry.name)] = next(exe for exe in EXECUTABLES if exe in cmdline)
    return found


def _wait(condition, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


@pytest.mark.alone
@pytest.mark.parametrize("mode, when", [("realtime", "loop"), ("lockstep", "loop"), ("realtime", "start-up")])
def test_sigkill_of_the_orchestrator_leaves_no_node_running(workspace, tmp_path, mode, when):
    out = tmp_path / "run"
    marker = str(out)
    proc = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--mode", mode,
                             "--duration", "300" if mode == "lockstep" else "30", "--no-figures",
                             "--out", str(out), "--namespace", f"/orphans_{os.getpid()}",
                             "--domain-id", str(next_domain_id())],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        assert _wait(lambda: len(node_pids(marker)) == 3, 60), node_pids(marker)
        if when == "loop":
            plant_log = out / "logs" / "plant.log"
            assert _wait(lambda: plant_log.exists() and "running" in plant_log.read_text(), 60)
            time.sleep(1.0)
            assert proc.poll() is None, "the run ended before it was killed"
        before = node_pids(marker)
        assert sorted(before.values()) == sorted(EXECUTABLES)
        proc.kill()
        proc.wait(10)
        killed = time.monotonic()
        gone = _wait(lambda: not node_pids(marker), 3.0)
        left = node_pids(marker)
        if not gone:  # say how late they were, to tell slow exits from orphans
            late = _wait(lambda: not node_pids(marker), 10.0)
            assert gone, (f"still running 3 s after the orchestrator died: {left}; "
                          + (f"gone after {time.monotonic() - killed:.1f} s" if late else "still there after 13 s"))
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in node_pids(marker):  # never leave one behind, even when the test fails
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_a_node_started_by_hand_is_not_tied_to_its_parent(workspace, tmp_path):
    """Without MULTIAMC_PARENT_PID (``ros2 run``), the parent's death does not end the node."""
    from domains import INSTALL
    from multiamc_bringup.graph import workspace_environment
    env = workspace_environment(INSTALL)
    env.pop("MULTIAMC_PARENT_PID", None)
    env["ROS_DOMAIN_ID"] = str(next_domain_id())
    marker = str(tmp_path / "byhand_report.json")
    exe = INSTALL / "multiamc_supervisor" / "lib" / "multiamc_supervisor" / "supervisor_node"
    # a shell starts the node in the background and exits at once: the node's parent is gone
    cmd = (f"'{exe}' --ros-args --params-file '{ROOT / 'config' / 'two_cart.yaml'}' -r __ns:=/byhand "
           f"-p match_timeout:=30.0 -p report_path:={marker} >/dev/null 2>&1 &")
    subprocess.run(["bash", "-c", cmd], env=env, check=True, timeout=10)
    try:
        assert _wait(lambda: len(node_pids(marker)) == 1, 30)
        time.sleep(2.0)
        assert len(node_pids(marker)) == 1
    finally:
        for pid in node_pids(marker):
            os.kill(pid, signal.SIGTERM)
    assert _wait(lambda: not node_pids(marker), 10)
