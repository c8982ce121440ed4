"""Ctrl-C and SIGTERM for command-line programs: one line, the shell's exit status, never a traceback.

Standard library only, and importing it imports nothing heavy (``multiamc_bag``'s
``__init__`` is lazy), so a program calls it on its first lines, before numpy,
scipy, matplotlib or rosbags are imported::

    if __name__ == "__main__":              # first statement of the script
        from multiamc_bag.signals import exit_on_signals
        exit_on_signals("analyze_bag.py")

    import numpy as np                      # slow imports only after it

(Guarded by ``__name__`` so that importing the script as a module, as
run_graph.py imports simulate.py, installs nothing.)
"""
from __future__ import annotations

import atexit
import os
import signal
import sys
import threading

#: Exit status per signal, as a shell reports a process killed by it (128 + the number).
EXIT_STATUS = {signal.SIGINT: 128 + signal.SIGINT, signal.SIGTERM: 128 + signal.SIGTERM}  # 130, 143


class Interrupted(SystemExit):
    """Raised in the main thread by the handler of ``exit_on_signals``; ``code`` is 130 or 143.

    A ``SystemExit``, so ``finally`` blocks and ``with`` exits run (files are
    closed, partial outputs can be removed in ``except BaseException``), it is
    not caught by ``except Exception``, and the interpreter exits with ``code``
    and prints nothing.
    """

    def __init__(self, signum: int):
        super().__init__(EXIT_STATUS.get(signum, 128 + signum))
        self.signum = signum


def _hard_exit(status: int) -> None:
    """Exit now, without unwinding (what is printed so far is flushed)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    os._exit(status)


def _dropped_there(frame) -> bool:
    """Whether an exception raised in ``frame`` would be printed and dropped by Python instead of propagating:
    importlib's module-lock weakref callback (a Ctrl-C during an import was seen to land there)."""
    code = None if frame is None else frame.f_code
    return code is not None and code.co_name == "cb" and code.co_filename.startswith("<frozen importlib")


def _deliver_again(signum: int) -> None:
    """Send ``signum`` to this process again in a moment, once the main thread has left where it was."""
    timer = threading.Timer(0.005, os.kill, args=(os.getpid(), signum))
    timer.daemon = True
    timer.start()


def exit_on_signals(prog: str | None = None, signals=(signal.SIGINT, signal.SIGTERM), *,
                    grace_s: float | None = 5.0, keep_ignored: bool = True, quiet_pipe: bool = True) -> None:
    """Make each of ``signals`` end the program cleanly.

    On the first signal: print ``PROG: interrupted by SIGINT; exiting`` (one
    line, stderr) and raise :class:`Interrupted` (exit status 130 for SIGINT,
    143 for SIGTERM) wherever the main thread is, so cleanup code still runs.
    If the program is still alive ``grace_s`` seconds later (its cleanup hangs,
    or a library swallowed the exception: C code that clears errors can, and
    numpy's and scipy's imports were seen to), it exits with that status at
    once (``os._exit``); and if it ends normally after a signal, its exit
    status is still the signal's. A second signal exits at once too.

    A signal that is ignored when this is called (SIGINT of a job started in
    the background by a non-interactive shell) stays ignored, as the shell
    meant, unless ``keep_ignored=False``.

    With ``quiet_pipe`` (default) SIGPIPE gets its default action back (Python
    ignores it and raises BrokenPipeError instead): output piped into ``head``
    ends the program silently, as for any Unix tool, not with a traceback.

    Call it from the main thread (Python's rule for signal handlers). For an
    rclpy program call it before ``rclpy.init`` and keep rclpy from replacing
    it (``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)``), or call
    it again after ``rclpy.init``.

    Parameters
    ----------
    prog : str, optional
        Name in the message; default: the basename of ``sys.argv[0]``.
    signals : iterable of int
        Default SIGINT and SIGTERM.
    grace_s : float or None
        Seconds the cleanup after the first signal may take (default 5);
        None: no limit.
    keep_ignored : bool
        Leave a signal that is ignored now ignored (default), or handle it too.
    quiet_pipe : bool
        Restore SIGPIPE's default action (default True).
    """
    name = prog or os.path.basename(sys.argv[0] or "python")
    state = {"signum": None}

    def handler(signum, frame):
        if state["signum"] is not None:  # a second signal: do not wait for the cleanup
            _hard_exit(EXIT_STATUS.get(state["signum"], 128 + state["signum"]))
        if _dropped_there(frame):
            _deliver_again(signum)
            return
        state["signum"] = signum
        status = EXIT_STATUS.get(signum, 128 + signum)
        try:
            print(f"{name}: interrupted by {signal.Signals(signum).name}; exiting", file=sys.stderr, flush=True)
        except (OSError, ValueError):  # stderr closed or a broken pipe: the exit status still tells
            pass
        if grace_s is not None:
            timer = threading.Timer(grace_s, _hard_exit, args=(status,))
            timer.daemon = True
            timer.start()
        raise Interrupted(signum)

    def status_at_exit():
        if state["signum"] is not None:  # whatever the program returned after the signal
            _hard_exit(EXIT_STATUS.get(state["signum"], 128 + state["signum"]))

    atexit.register(status_at_exit)
    if quiet_pipe and hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    for signum in signals:
        if keep_ignored and signal.getsignal(signum) is signal.SIG_IGN:
            continue
        signal.signal(signum, handler)


class Interrupts:
    """SIGINT/SIGTERM for a program that records a bag: stop wherever it is, never half-close the bag.

    The first signal raises :class:`Interrupted` in the main thread, so the
    ``finally`` blocks that stop processes and close the bag run; inside a
    :meth:`protected` section (a bag write, closing the bag, writing a summary)
    it waits until the section ends. Later signals never raise: they only set
    :attr:`hurry`, to skip what is optional (figures). Unlike
    :func:`exit_on_signals` there is no hard exit: the bag is always closed.
    A SIGINT inherited ignored is handled too (``kill -INT`` must work). Install
    from the main thread.
    """

    def __init__(self, prog: str):
        self.prog = prog
        self.signum: int | None = None
        self.hurry = False
        self._depth = 0
        self._pending = False

    def install(self) -> "Interrupts":
        """Handle SIGINT and SIGTERM; SIGPIPE gets its default action back (output piped into ``head`` ends
        the program silently, as for any Unix tool, instead of a BrokenPipeError traceback)."""
        for signum in (signal.SIGINT, signal.SIGTERM):  # also a SIGINT inherited ignored: `kill -INT` must work
            signal.signal(signum, self._handle)
        if hasattr(signal, "SIGPIPE"):
            signal.signal(signal.SIGPIPE, signal.SIG_DFL)
        return self

    @property
    def interrupted(self) -> bool:
        return self.signum is not None

    def _handle(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        if self.signum is None and not self._depth and _dropped_there(frame):
            _deliver_again(signum)
            return
        if self.signum is not None:
            self.hurry = True
            self._say(f"{name} again: skipping what is optional (figures); the cleanup goes on")
            return
        self.signum = signum
        self._say(f"interrupted by {name}; stopping cleanly")
        if self._depth:
            self._pending = True
            return
        raise Interrupted(signum)

    def _say(self, text: str) -> None:
        try:
            print(f"{self.prog}: {text}", file=sys.stderr, flush=True)
        except (OSError, ValueError):
            pass

    def protected(self) -> "Interrupts":
        """A section a signal must not cut (``with interrupts.protected():``): the interruption is raised when it
        ends. Sections nest. The recorder enters one per sample, so this is the object itself with
        ``__enter__``/``__exit__``, not a generator (a third of the cost)."""
        return self

    def __enter__(self) -> None:
        self._depth += 1

    def __exit__(self, *exc_info) -> None:
        self._depth -= 1
        if not self._depth and self._pending:
            self._pending = False
            raise Interrupted(self.signum)
