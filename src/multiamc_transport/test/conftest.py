"""Test set-up: import the package from the source tree, helpers for peers."""

import os
import subprocess
import sys

import pytest

PKG_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if PKG_ROOT not in sys.path:
    sys.path.insert(0, PKG_ROOT)

PEER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "peer_process.py")


def peer_env(domain_id: int) -> dict:
    """Environment of a peer process: this package first on PYTHONPATH, DDS back end."""
    env = dict(os.environ)
    env["PYTHONPATH"] = PKG_ROOT + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["MULTIAMC_TRANSPORT"] = "dds"
    return env


class Peers:
    """Started peer processes; all are killed at teardown if still running."""

    def __init__(self):
        self.procs = []

    def start(self, domain_id: int, *args: str) -> subprocess.Popen:
        proc = subprocess.Popen(
            [sys.executable, PEER, *map(str, args)],
            env=peer_env(domain_id),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.procs.append(proc)
        return proc

    def finish(self, proc: subprocess.Popen, timeout: float = 15.0):
        """Wait for ``proc`` (bounded); return ``(returncode, stdout, stderr)``."""
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate(timeout=5)
            pytest.fail(f"peer {proc.args[2:]} did not finish in {timeout} s:\n{out}\n{err}")
        return proc.returncode, out, err

    def kill_all(self):
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=5)


@pytest.fixture
def peers():
    p = Peers()
    yield p
    p.kill_all()


@pytest.fixture
def domain_id():
    """A domain id unlikely to clash with concurrent test runs on this host."""
    return 100 + os.getpid() % 100
