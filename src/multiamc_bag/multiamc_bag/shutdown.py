"""Close a recorder on SIGTERM/SIGINT, so a stopped run still leaves a complete, readable bag."""
from __future__ import annotations

import os
import signal


def install_close_on_signal(recorder, signals=(signal.SIGTERM, signal.SIGINT)) -> None:
    """On each of ``signals``, close ``recorder`` and then do what the signal did before.

    The previous handler is chained: a Python handler is called (SIGINT's
    default raises KeyboardInterrupt), an ignored signal is left ignored (a
    process started in the background inherits SIGINT ignored), and SIG_DFL (or a
    handler not installed from Python) is restored and the signal re-raised,
    so the process ends as it would have. A signal arriving inside
    ``recorder.write`` closes the bag right after that write. Call from the
    main thread (Python's signal rule).
    """
    for signum in signals:
        previous = signal.getsignal(signum)
        if previous is signal.SIG_IGN:
            continue  # an ignored signal stays ignored: the process goes on, so must the bag

        def handler(num, frame, previous=previous):
            recorder.close_soon(lambda: _chain(previous, num, frame))

        signal.signal(signum, handler)


def _chain(previous, signum, frame) -> None:
    if callable(previous):
        previous(signum, frame)
        return
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)
