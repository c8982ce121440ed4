"""Input guards: non-finite or wrong-length values never reach an estimator, filter or controller state."""
from __future__ import annotations

import math
from collections import Counter
from typing import Callable


class InputGuard:
    """Rejects non-finite or wrong-length inputs before they reach any state.

    Each rejection is counted per topic; the first of a burst (consecutive
    rejections on one topic) is logged with the topic and step, and the end of
    a burst says how many were rejected. The node then goes on with its last
    good value.

    Parameters
    ----------
    log : callable
        Takes one line of text (e.g. a node logger's ``warning``).
    """

    def __init__(self, log: Callable[[str], None]):
        self.rejected: Counter = Counter()
        self._burst: dict[str, int] = {}
        self._log = log

    def accept(self, topic: str, step: int, value, length: int | None = None,
               instead: str = "using the last good value") -> bool:
        """True if ``value`` (a float, or a sequence of ``length`` floats) is usable; ``instead``: what the node
        does with a rejected one (for the log line)."""
        values = [value] if length is None else list(value)
        reason = None
        if length is not None and len(values) != length:
            reason = f"{len(values)} values, expected {length}"
        elif not all(isinstance(v, float) and math.isfinite(v) for v in values):
            reason = "non-finite value"
        if reason is None:
            count = self._burst.pop(topic, 0)
            if count:
                self._log(f"{topic}: good again at step {step} after {count} rejected")
            return True
        self.rejected[topic] += 1
        if topic not in self._burst:
            self._log(f"rejected {topic} at step {step}: {reason}; {instead}")
        self._burst[topic] = self._burst.get(topic, 0) + 1
        return False
