"""The environment of a sourced colcon workspace (what ``ros2 run`` needs), read in the background if asked early.

Standard library only: a command starts :func:`start_reading` on its first lines, and sourcing the workspace's
``setup.bash`` (about 0.1 s: colcon's scripts run Python) goes on while it imports numpy and rclpy.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

_reading: dict[Path, subprocess.Popen] = {}


def _command(setup: Path) -> list[str]:
    return ["bash", "-c", f'source "{setup}" && env -0']


def start_reading(install) -> None:
    """Begin sourcing ``install/setup.bash`` in a child process; :func:`environment` collects it (nothing
    happens here if the file is missing: that call says so)."""
    setup = Path(install).resolve() / "setup.bash"
    if setup.exists() and setup not in _reading:
        _reading[setup] = subprocess.Popen(_command(setup), stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def environment(install) -> dict[str, str]:
    """The environment after ``source install/setup.bash``; FileNotFoundError naming the file if it is missing,
    CalledProcessError if sourcing it fails."""
    setup = Path(install).resolve() / "setup.bash"
    if not setup.exists():
        raise FileNotFoundError(f"{setup} not found: build the workspace first (./scripts/build)")
    proc = _reading.pop(setup, None) or subprocess.Popen(_command(setup), stdout=subprocess.PIPE,
                                                         stderr=subprocess.PIPE)
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, proc.args, out, err)
    return dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)
