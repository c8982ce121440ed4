"""rosbag2 (MCAP, Jazzy) recording of multiamc runs: write, read back, check, recover, plot.

The names below are imported on first use (PEP 562), so ``import multiamc_bag.signals``
costs nothing heavy: a command-line program can install its signal handlers before
numpy and rosbags are loaded. ``recover`` is bound eagerly (``recover.py`` imports its
heavy modules inside its functions) because it is also the name of a submodule.
"""
from importlib import import_module

from .recover import recover

_LAZY = {
    "BagError": ".storage", "BagRecorder": ".writer", "RecordedRun": ".reader", "check_complete": ".reader",
    "read_bag": ".reader", "run_metrics": ".reader",
}

__all__ = ["BagError", "BagRecorder", "RecordedRun", "check_complete", "read_bag",
           "recover", "run_metrics"]


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
