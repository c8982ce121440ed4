"""One graph per namespace and ROS_DOMAIN_ID on a host: a lock file that the running graph holds.

Two graphs with the same namespace on one domain would take each other's
samples (their nodes have the same names, so nothing on the wire tells them
apart). The orchestrator takes an exclusive ``flock`` on a file named after
the domain and the namespace before it creates anything of the run; the
operating system releases it when the process ends, however it ends. The file
says who holds it, so the second graph is refused naming the first. A run that
ends normally removes the file while it still holds the lock; a graph that had
opened it just before takes the lock on a file no longer there, sees that, and
opens the path anew (so files do not pile up, one per namespace ever used).
"""
from __future__ import annotations

import fcntl
import json
import os
import tempfile
import time
from pathlib import Path


class GraphInUse(RuntimeError):
    """Another graph runs in this namespace and ROS_DOMAIN_ID."""


def claim_path(domain_id: int, namespace: str) -> Path:
    """The lock file of ``namespace`` on ``domain_id`` (in the temporary folder, shared by every user)."""
    return Path(tempfile.gettempdir()) / f"multiamc-graph-domain{domain_id}{namespace.replace('/', '+')}.lock"


class GraphClaim:
    """Holds the namespace on the domain while the run lasts (:meth:`release`, or the process's end)."""

    def __init__(self, domain_id: int, namespace: str, out: Path):
        self.path = claim_path(domain_id, namespace)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder(fd)
                os.close(fd)
                raise GraphInUse(f"namespace {namespace} on ROS_DOMAIN_ID {domain_id} is in use by another graph "
                                 f"({holder}); stop it, or choose another --namespace or --domain-id") from None
            if _same_file(fd, self.path):
                break
            os.close(fd)  # its holder removed it between our open and our lock: open the path anew
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps({"pid": os.getpid(), "out": str(Path(out).absolute()),
                                 "since": time.strftime("%Y-%m-%d %H:%M:%S")}).encode())
        self._fd = fd

    def release(self) -> None:
        """Remove the file and let another graph have the namespace. Idempotent."""
        fd, self._fd = self._fd, None
        if fd is not None:
            try:
                if _same_file(fd, self.path):
                    os.unlink(self.path)
            except OSError:  # another user's file in a sticky /tmp: the lock still goes with the fd
                pass
            os.close(fd)


def _same_file(fd: int, path: Path) -> bool:
    """Whether ``path`` still names the file open as ``fd``."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return False
    here = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (here.st_dev, here.st_ino)


def _holder(fd: int) -> str:
    """Who holds the lock, from what it wrote in the file."""
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode())
        return f"pid {info['pid']}, writing {info['out']}, since {info['since']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "its process did not say which"
