"""The scripts run with the project's virtualenv (not a script itself; standard library only).

``./scripts/simulate.py`` starts the first ``python3`` on PATH, which does not have the
project's packages. :func:`use_project_python` then runs the script again, with the same
arguments, with ``.venv/bin/python``; if there is no virtualenv yet, it says how to make
one and exits 2, instead of an ImportError's traceback.
"""
from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / ".venv"


#: What the scripts import: all of them there means this interpreter is set up (a venv, or a system ROS 2 with the
#: packages installed); the project's own on PYTHONPATH alone does not.
NEEDED = ("multiamc_core", "numpy", "scipy", "yaml", "mcap", "rosbags", "matplotlib")


def use_project_python() -> None:
    """Return if this interpreter has the project's packages; else exec the script with the virtualenv's."""
    if all(importlib.util.find_spec(name) is not None for name in NEEDED):
        return
    python = VENV / "bin" / "python"
    if python.exists() and Path(sys.prefix).resolve() != VENV.resolve():
        os.execv(python, [str(python), *sys.argv])
    script = Path(sys.argv[0]).name
    print(f"error: {script} needs the project's virtualenv, which is not set up in {VENV}: run ./scripts/bootstrap "
          f"and, for the scripts that start the node graph, ./scripts/build (./scripts/demo and ./scripts/test do "
          f"both), then ./scripts/{script} again", file=sys.stderr)
    raise SystemExit(2)
