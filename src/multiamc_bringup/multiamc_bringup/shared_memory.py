"""Remove the shared-memory files that killed Fast DDS processes left behind.

Fast DDS's shared-memory transport (which ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
always turns on) keeps a segment and a lock file per participant, and a port file per
listening port, in /dev/shm. A process killed with SIGKILL never removes them. They pile
up, and a node started next to a pile of them (a supervisor restarted after a kill) was
seen not to match its peers. Fast DDS ships the cure, ``fastdds shm clean``: it removes a
file only if its lock is not held, i.e. its owner is dead, so running nodes are safe.
This module finds that tool beside the rclpy in use and runs it.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

CLEAN_TIMEOUT_S = 10.0


def fastdds_tool(path: str | None = None) -> Path | None:
    """``tools/fastdds/fastdds.py`` of this Python's prefix (the venv's wheels) or of the ``fastdds``
    on ``path`` (a system ROS 2: /opt/ros/jazzy/bin/fastdds); None if neither exists."""
    candidates = [Path(sys.prefix) / "bin" / "fastdds"]
    found = shutil.which("fastdds", path=path)
    if found:
        candidates.append(Path(found))
    for wrapper in candidates:
        tool = wrapper.resolve().parent.parent / "tools" / "fastdds" / "fastdds.py"
        if tool.is_file():
            return tool
    return None


def clean_stale_files(env: dict[str, str]) -> str:
    """Run ``fastdds shm clean``; returns what it printed, or why it did not run (never raises)."""
    tool = fastdds_tool(env.get("PATH"))
    if tool is None:
        return "fastdds shm clean: the fastdds tool was not found; stale shared-memory files are left"
    try:
        done = subprocess.run([sys.executable, str(tool), "shm", "clean"], env=env, capture_output=True, text=True,
                              timeout=CLEAN_TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"fastdds shm clean: did not run ({exc})"
    text = " ".join((done.stdout + done.stderr).split())
    return text if done.returncode == 0 else f"fastdds shm clean: exit status {done.returncode}: {text}"
