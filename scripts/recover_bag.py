#!/usr/bin/env python3
"""Rebuild a readable bag from one whose recorder was killed: recover_bag.py BAG [--out DIR].

The same program as ``ros2 run multiamc_bag recover_bag BAG`` (multiamc_bag.recover),
runnable from the repository with the project's environment and nothing sourced:

    .venv/bin/python scripts/recover_bag.py runs/x/bag      # writes runs/x/bag.recovered

Every intact chunk is kept, byte for byte; a damaged chunk in the middle is skipped
(a warning names the steps and topics lost) and the truncated tail dropped; the
scenario comes from the old metadata.yaml or scenario.json. Exit 0 recovered, 1
not recoverable (one line says why), 2 bad usage (no such BAG, an --out that
exists or cannot be written), 130/143 on Ctrl-C/SIGTERM.
"""
if __name__ == "__main__":  # first of all: Ctrl-C/SIGTERM at any moment exit 130/143, one line, no traceback
    import _venv
    _venv.use_project_python()  # ./scripts/x.py started with a python3 without the project's packages
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("recover_bag.py")

from multiamc_bag.recover import main  # noqa: E402

if __name__ == "__main__":
    raise SystemExit(main(prog="recover_bag.py"))
