"""Remove the shared-memory files that killed Fast DDS processes left behind.

Fast DDS's shared-memory transport (which ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
always turns on) keeps a segment and a lock file per participant, and a port file per
listening port, in /dev/shm. A process killed with SIGKILL never removes them. They pile
up, and a node started next to a pile of them (a supervisor restarted after a kill) was
seen not to match its peers. Fast DDS ships the cure, ``fastdds shm clean``: it removes a
file only if its lock is not held, i.e. its owner is dead, so running nodes are safe.
This module finds that tool beside the rclpy in use and runs it.

Not quite safe: a participant being created has made its files but not yet locked
them for a moment, and the tool removes them then; the participant keeps listening on a
file that no writer opens any more (it stays matched and receives nothing). So the tool
runs only under :class:`GraphsLock` held exclusively: every running graph of this
machine holds it shared, and a graph that starts beside another one leaves the stale
files alone.
"""
from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

CLEAN_TIMEOUT_S = 10.0
SHARED_WAIT_S = CLEAN_TIMEOUT_S + 5.0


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


def start_stale_files_clean(env: dict[str, str]) -> Callable[[], str]:
    """Start ``fastdds shm clean``; returns the function that waits for it and says what it printed, or why it
    did not run (neither raises)."""
    tool = fastdds_tool(env.get("PATH"))
    if tool is None:
        return lambda: "fastdds shm clean: the fastdds tool was not found; stale shared-memory files are left"
    try:  # in a session of its own: a Ctrl-C to the terminal's process group does not cut it (the run waits for it)
        proc = subprocess.Popen([sys.executable, str(tool), "shm", "clean"], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, start_new_session=True)
    except OSError as exc:
        failed = f"fastdds shm clean: did not run ({exc})"
        return lambda: failed

    def finish() -> str:
        try:
            out, _ = proc.communicate(timeout=CLEAN_TIMEOUT_S)
        except subprocess.TimeoutExpired as exc:
            proc.kill()
            proc.communicate()
            return f"fastdds shm clean: did not run ({exc})"
        text = " ".join(out.split())
        return text if proc.returncode == 0 else f"fastdds shm clean: exit status {proc.returncode}: {text}"
    return finish


def graphs_lock_path() -> Path:
    """The machine-wide lock file: in /dev/shm beside the files it guards (else the temporary folder)."""
    shm = Path("/dev/shm")
    return (shm if shm.is_dir() else Path(tempfile.gettempdir())) / "multiamc-graphs.lock"


NOT_ALONE = "fastdds shm clean: not run, another graph runs on this machine; stale shared-memory files are left"


class GraphsLock:
    """Held shared by a running graph's orchestrator from before its first participant to its end; held
    exclusively only while ``fastdds shm clean`` runs, so the tool never runs beside another graph's start.

    :meth:`start_clean` cleans if no other graph runs (else says so and leaves the files), then holds the
    lock shared; call it again to clean later in the run (a restarted node). :meth:`hold` only holds it shared.
    :meth:`release`, or the process's end, lets go.
    """

    def __init__(self, path: Path | None = None):
        self.path = path or graphs_lock_path()
        self._fd: int | None = None

    def start_clean(self, env: dict[str, str]) -> Callable[[], str]:
        """Start ``fastdds shm clean`` if this is the only graph of the machine, and return the function that
        waits for it, then holds the lock shared and says what was done. Between the two this process may work
        on, but create no participant (neither raises)."""
        problem = self._open()
        if problem:
            return lambda: f"fastdds shm clean: not run, {problem}; stale shared-memory files are left"
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            report = lambda: NOT_ALONE  # noqa: E731
        else:
            report = start_stale_files_clean(env)

        def finish() -> str:
            done = report()
            problem = self._hold_shared()
            return f"{done}; {problem}" if problem else done
        return finish

    def hold(self) -> str:
        """Hold the lock shared, so that nobody cleans meanwhile; '' or what went wrong (never raises)."""
        return self._open() or self._hold_shared()

    def _open(self) -> str:
        """Open the lock file once; '' or why it cannot be."""
        if self._fd is None:
            try:
                self._fd = _open_lock(self.path)
            except OSError as exc:
                return f"the lock {self.path} cannot be opened ({exc.strerror})"
        return ""

    def _hold_shared(self) -> str:
        """Take the lock shared (waiting while another graph cleans, at most SHARED_WAIT_S); '' or what went wrong."""
        deadline = time.monotonic() + SHARED_WAIT_S
        while True:
            try:
                fcntl.flock(self._fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
                return ""
            except BlockingIOError:
                if time.monotonic() > deadline:
                    return f"the lock {self.path} stayed held exclusively for {SHARED_WAIT_S:g} s: going on without it"
                time.sleep(0.05)

    def release(self) -> None:
        """Let go of the lock. Idempotent."""
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)


def _open_lock(path: Path) -> int:
    """The lock file's descriptor, created for every user; read-only where another user created it."""
    try:
        return os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except PermissionError:
        return os.open(path, os.O_RDONLY)
