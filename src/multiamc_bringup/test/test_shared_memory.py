"""Stale Fast DDS shared-memory files: the dead owner's are removed, a live owner's are kept, and the tool runs
only while no other graph of the machine runs."""
import fcntl
import os
import secrets
import threading
import time
from pathlib import Path

import pytest

import multiamc_bringup.shared_memory as shared_memory
from multiamc_bringup.shared_memory import GraphsLock, fastdds_tool, start_stale_files_clean

SHM = Path("/dev/shm")


def fake_segment(locked: bool):
    """A segment file and its lock file as Fast DDS names them; the lock held (a live owner) or not."""
    name = SHM / f"fastrtps_{secrets.token_hex(8)}"
    name.write_bytes(b"\0" * 64)
    lock = name.with_name(name.name + "_el")
    lock.write_bytes(b"")
    handle = None
    if locked:
        handle = open(lock, "ab")
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return name, lock, handle


@pytest.mark.alone  # the real tool cleans the machine's /dev/shm: no graph may be starting beside it
@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm on this system")
def test_files_of_a_dead_owner_go_and_a_live_owners_stay():
    assert fastdds_tool(os.environ.get("PATH")) is not None, "the rclpy wheels ship tools/fastdds/fastdds.py"
    dead_segment, dead_lock, _ = fake_segment(locked=False)
    live_segment, live_lock, handle = fake_segment(locked=True)
    try:
        report = start_stale_files_clean(dict(os.environ))()
        assert "zombie segments cleaned" in report, report
        assert not dead_segment.exists() and not dead_lock.exists()
        assert live_segment.exists() and live_lock.exists()
    finally:
        handle.close()
        for path in (dead_segment, dead_lock, live_segment, live_lock):
            path.unlink(missing_ok=True)


def test_without_the_tool_it_says_so_and_does_not_raise(monkeypatch):
    monkeypatch.setattr(shared_memory, "fastdds_tool", lambda path: None)
    assert "not found" in start_stale_files_clean({"PATH": ""})()


@pytest.fixture
def tool_calls(monkeypatch):
    """The tool replaced by a recorder of its calls (these tests are about the lock, not the tool)."""
    calls = []
    monkeypatch.setattr(shared_memory, "start_stale_files_clean", lambda env: calls.append(env) or (lambda: "cleaned"))
    return calls


def other_holder(path: Path, how: int) -> int:
    """Another process's hold of the lock (a descriptor of its own; flock locks belong to the descriptor)."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    fcntl.flock(fd, how | fcntl.LOCK_NB)
    return fd


def can_take(path: Path, how: int) -> bool:
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, how | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False
    finally:
        os.close(fd)


def test_alone_on_the_machine_it_cleans_then_holds_the_lock_shared(tmp_path, tool_calls):
    lock = GraphsLock(tmp_path / "graphs.lock")
    assert lock.start_clean({"A": "1"})() == "cleaned" and tool_calls == [{"A": "1"}]
    assert can_take(lock.path, fcntl.LOCK_SH) and not can_take(lock.path, fcntl.LOCK_EX)  # another graph may start
    assert lock.start_clean({})() == "cleaned" and len(tool_calls) == 2  # again (a restart), from the shared hold
    assert not can_take(lock.path, fcntl.LOCK_EX)
    lock.release()
    lock.release()
    assert can_take(lock.path, fcntl.LOCK_EX)


def test_beside_another_running_graph_it_leaves_the_files_alone(tmp_path, tool_calls):
    path = tmp_path / "graphs.lock"
    running = other_holder(path, fcntl.LOCK_SH)
    lock = GraphsLock(path)
    report = lock.start_clean({})()
    assert tool_calls == [] and "another graph runs on this machine" in report and "left" in report, report
    os.close(running)  # the other graph ends: this one still holds the lock
    assert not can_take(path, fcntl.LOCK_EX)
    lock.release()


def test_a_graph_that_starts_while_another_cleans_waits_for_the_end_of_the_clean(tmp_path, tool_calls):
    path = tmp_path / "graphs.lock"
    cleaning = other_holder(path, fcntl.LOCK_EX)
    threading.Timer(0.5, os.close, (cleaning,)).start()
    started = time.monotonic()
    report = GraphsLock(path).start_clean({})()
    assert time.monotonic() - started >= 0.45, "it created its participants while the other graph cleaned"
    assert tool_calls == [] and "another graph runs" in report and "going on without it" not in report


def test_a_lock_held_exclusively_too_long_is_given_up_with_a_message(tmp_path, tool_calls, monkeypatch):
    monkeypatch.setattr(shared_memory, "SHARED_WAIT_S", 0.2)
    path = tmp_path / "graphs.lock"
    stuck = other_holder(path, fcntl.LOCK_EX)
    try:
        assert "stayed held exclusively" in GraphsLock(path).hold()
    finally:
        os.close(stuck)


def test_a_lock_that_cannot_be_opened_leaves_the_files_and_says_why(tmp_path, tool_calls):
    report = GraphsLock(tmp_path / "no such folder" / "graphs.lock").start_clean({})()
    assert tool_calls == [] and "cannot be opened" in report and "left" in report, report


def test_the_clean_runs_while_the_graph_goes_on_and_holds_the_lock_exclusively_until_it_is_waited_for(
        tmp_path, monkeypatch):
    """GraphsLock.start_clean returns while the tool still runs (the graph forks and imports meanwhile), in a
    session of its own; until its other half has waited for the tool no other graph may start (the lock stays
    exclusive)."""
    go = tmp_path / "go"
    tool = tmp_path / "fastdds.py"  # a stand-in for the tool that ends only once the test lets it
    tool.write_text("import pathlib, sys, time\n"
                    f"while not pathlib.Path({str(go)!r}).exists():\n    time.sleep(0.01)\n"
                    "import os\n"
                    "print('cleaned', sys.argv[1:], 'own session' if os.getsid(0) == os.getpid() else '')\n")
    monkeypatch.setattr(shared_memory, "fastdds_tool", lambda path: tool)
    lock = GraphsLock(tmp_path / "graphs.lock")
    finish = lock.start_clean(dict(os.environ))  # returns although the tool waits for the test
    assert not can_take(lock.path, fcntl.LOCK_SH)
    go.touch()
    assert finish() == "cleaned ['shm', 'clean'] own session"  # a Ctrl-C to the terminal's group does not cut it
    assert can_take(lock.path, fcntl.LOCK_SH) and not can_take(lock.path, fcntl.LOCK_EX)
    lock.release()
