"""Ctrl-C and SIGTERM for command-line programs: one line, the shell's exit status, never a traceback.

Standard library only, and importing it imports nothing heavy (``multiamc_bag``'s
``__init__`` is lazy), so a script calls it on its first lines, before numpy,
scipy, matplotlib or rosbags are imported::

    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("analyze_bag")          # first statement after the stdlib imports

    import numpy as np                      # slow imports only after it
"""
from __future__ import annotations

import os
import signal
import sys

#: Exit status per signal, as a shell reports a process killed by it (128 + the number).
EXIT_STATUS = {signal.SIGINT: 128 + signal.SIGINT, signal.SIGTERM: 128 + signal.SIGTERM}  # 130, 143


class Interrupted(SystemExit):
    """Raised in the main thread by the handler of ``exit_on_signals``; ``code`` is 130 or 143.

    A ``SystemExit``, so ``finally`` blocks and ``with`` exits run (files are
    closed, partial outputs can be removed with ``except BaseException``), it
    is not caught by ``except Exception``, and the interpreter exits with
    ``code`` and prints nothing.
    """

    def __init__(self, signum: int):
        super().__init__(EXIT_STATUS.get(signum, 128 + signum))
        self.signum = signum


def exit_on_signals(prog: str | None = None, signals=(signal.SIGINT, signal.SIGTERM)) -> None:
    """Make each of ``signals`` end the program cleanly.

    On the first signal: print ``PROG: interrupted by SIGINT; exiting`` (one
    line, stderr) and raise :class:`Interrupted` (exit status 130 for SIGINT,
    143 for SIGTERM) wherever the main thread is, so cleanup code still runs.
    On a second signal while that cleanup runs: exit at once with the same
    status (``os._exit``), so a stuck cleanup never needs SIGKILL.

    A signal that is ignored when this is called (SIGINT of a job started in
    the background by a non-interactive shell) stays ignored.

    Call it from the main thread (Python's rule for signal handlers). For an
    rclpy program call it before ``rclpy.init``, and keep rclpy from replacing
    it with ``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)``, or
    call it again after ``rclpy.init``.

    Parameters
    ----------
    prog : str, optional
        Name in the message; default: the basename of ``sys.argv[0]``.
    signals : iterable of int
        Default SIGINT and SIGTERM.
    """
    name = prog or os.path.basename(sys.argv[0] or "python")
    state = {"signum": None}

    def handler(signum, frame):
        if state["signum"] is not None:  # second signal: cleanup is taking too long
            os._exit(EXIT_STATUS.get(state["signum"], 128 + state["signum"]))
        state["signum"] = signum
        try:
            print(f"{name}: interrupted by {signal.Signals(signum).name}; exiting", file=sys.stderr, flush=True)
        except (OSError, ValueError):  # stderr closed or a broken pipe: the exit status still tells
            pass
        raise Interrupted(signum)

    for signum in signals:
        if signal.getsignal(signum) is signal.SIG_IGN:
            continue
        signal.signal(signum, handler)
