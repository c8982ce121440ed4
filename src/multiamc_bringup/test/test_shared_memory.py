"""Stale Fast DDS shared-memory files: the dead owner's are removed, a live owner's are kept."""
import fcntl
import os
import secrets
from pathlib import Path

import pytest

from multiamc_bringup.shared_memory import clean_stale_files, fastdds_tool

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


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm on this system")
def test_files_of_a_dead_owner_go_and_a_live_owners_stay():
    assert fastdds_tool(os.environ.get("PATH")) is not None, "the rclpy wheels ship tools/fastdds/fastdds.py"
    dead_segment, dead_lock, _ = fake_segment(locked=False)
    live_segment, live_lock, handle = fake_segment(locked=True)
    try:
        report = clean_stale_files(dict(os.environ))
        assert "zombie segments cleaned" in report, report
        assert not dead_segment.exists() and not dead_lock.exists()
        assert live_segment.exists() and live_lock.exists()
    finally:
        handle.close()
        for path in (dead_segment, dead_lock, live_segment, live_lock):
            path.unlink(missing_ok=True)


def test_without_the_tool_it_says_so_and_does_not_raise(monkeypatch):
    import multiamc_bringup.shared_memory as shared_memory
    monkeypatch.setattr(shared_memory, "fastdds_tool", lambda path: None)
    assert "not found" in clean_stale_files({"PATH": ""})
