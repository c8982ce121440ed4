"""What spins a node: rclpy's EventsExecutor (the default) or its SingleThreadedExecutor, and the subscription
callback that works under both."""
from __future__ import annotations

import inspect
import signal
import threading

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
            return _keeping_signal_handlers(lambda: EventsExecutor(context=context))
    return SingleThreadedExecutor(context=context)


def _keeping_signal_handlers(make):
    if threading.current_thread() is not threading.main_thread():  # only the main thread handles signals
        return make()
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    made = make()
    for signum, handler in handlers.items():
        if handler is not None:  # None: set outside Python; nothing to put back
            signal.signal(signum, handler)
    return made
