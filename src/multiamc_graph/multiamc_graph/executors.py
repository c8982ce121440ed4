"""What spins a node: rclpy's EventsExecutor (the default) or its SingleThreadedExecutor, and the subscription
callback that works under both."""
from __future__ import annotations

import inspect
import signal
import sys
import threading
from contextlib import contextmanager

from rclpy.executors import SingleThreadedExecutor

#: The process parameter ``executor``'s values.
EXECUTORS = ("events", "single")


class MessageAndInfo:
    """A subscription callback ``(msg, info)``: the info carries the sample's sequence number (step placement).

    rclpy passes the info when the callback's signature names two parameters; its SingleThreadedExecutor then
    calls ``callback(msg, info)``, its EventsExecutor (rclpy 7.1.6) ``callback((msg, info))``. Both work here.
    """

    __signature__ = inspect.Signature([inspect.Parameter(name, inspect.Parameter.POSITIONAL_ONLY)
                                       for name in ("msg", "info")])

    def __init__(self, callback):
        self._callback = callback

    def __call__(self, *args):
        msg, info = args if len(args) == 2 else args[0]
        self._callback(msg, info)


def make_executor(kind: str, context=None, warn=None):
    """An executor of ``kind`` (one of EXECUTORS) for ``context`` (None: rclpy's default). ``events`` where this
    rclpy has no EventsExecutor gives the SingleThreadedExecutor, said through ``warn(message)``.

    The EventsExecutor sets up SIGINT and SIGTERM handling of its own (asio), which would shut rclpy down on a
    signal: the handlers installed before the call are put back, so the caller's stay in charge.
    """
    if kind == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            if warn is not None:
                warn("this rclpy has no EventsExecutor: spinning with the SingleThreadedExecutor")
        else:
            with _stderr_with_a_file_descriptor() as usable:
                if usable:
                    return _keeping_signal_handlers(lambda: EventsExecutor(context=context))
            if warn is not None:
                warn("no standard error with a file descriptor, which rclpy's EventsExecutor needs (faulthandler): "
                     "spinning with the SingleThreadedExecutor")
    return SingleThreadedExecutor(context=context)


@contextmanager
def _stderr_with_a_file_descriptor():
    """rclpy's EventsExecutor calls ``faulthandler.enable()``, which needs ``sys.stderr.fileno()``; where
    sys.stderr was replaced by an object without one (pytest's capture, a notebook), the process's own
    standard error stands in while it is made. Yields False if there is none."""
    def has_fd(stream) -> bool:
        try:
            return stream is not None and stream.fileno() >= 0
        except (AttributeError, OSError, ValueError):
            return False
    if has_fd(sys.stderr):
        yield True
        return
    if not has_fd(sys.__stderr__):
        yield False
        return
    replaced, sys.stderr = sys.stderr, sys.__stderr__
    try:
        yield True
    finally:
        sys.stderr = replaced


def _keeping_signal_handlers(make):
    if threading.current_thread() is not threading.main_thread():  # only the main thread handles signals
        return make()
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    made = make()
    for signum, handler in handlers.items():
        if handler is not None:  # None: set outside Python; nothing to put back
            signal.signal(signum, handler)
    return made
