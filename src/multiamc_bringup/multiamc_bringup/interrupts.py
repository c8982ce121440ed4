"""SIGINT and SIGTERM in the orchestrator: stop the run wherever it is, but never half-close the bag.

Standard library only, so a command line installs it on its first lines,
before numpy, rclpy or rosbags are imported.

The first signal raises :class:`~multiamc_bag.signals.Interrupted` (a
SystemExit carrying 130 or 143) in the main thread, so the ``finally``
blocks that stop the nodes and close the bag run. Inside a
:meth:`Interrupts.protected` section (a bag write, closing the bag, writing
the summary) the exception waits until the section ends. Later signals never
raise: they only set :attr:`Interrupts.hurry`, which skips what is optional
(the figures); the bag is closed all the same.
"""
from __future__ import annotations

import signal
import sys
from contextlib import contextmanager

from multiamc_bag.signals import Interrupted


class Interrupts:
    """The orchestrator's signal handling (see the module docstring). Install from the main thread."""

    def __init__(self, prog: str):
        self.prog = prog
        self.signum: int | None = None
        self.hurry = False
        self._depth = 0
        self._pending = False

    def install(self) -> "Interrupts":
        for signum in (signal.SIGINT, signal.SIGTERM):  # also a SIGINT inherited ignored: `kill -INT` must work
            signal.signal(signum, self._handle)
        return self

    @property
    def interrupted(self) -> bool:
        return self.signum is not None

    def _handle(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        if self.signum is not None:
            self.hurry = True
            self._say(f"{name} again: skipping the figures; the nodes are stopped and the bag closed all the same")
            return
        self.signum = signum
        self._say(f"interrupted by {name}: stopping the nodes and closing the bag")
        if self._depth:
            self._pending = True
            return
        raise Interrupted(signum)

    def _say(self, text: str) -> None:
        try:
            print(f"{self.prog}: {text}", file=sys.stderr, flush=True)
        except (OSError, ValueError):
            pass

    @contextmanager
    def protected(self):
        """A section a signal must not cut: the interruption is raised when it ends."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
            if not self._depth and self._pending:
                self._pending = False
                raise Interrupted(self.signum)
