"""Message kinds and their conversion between plain Python values and messages.

Nodes only ever see plain values:

- ``FLOAT64``: a ``float`` (``std_msgs/msg/Float64``);
- ``FLOAT64_ARRAY``: a sequence of floats or a 1-D numpy array when publishing
  (sent with an empty layout, as most ROS code does), a ``tuple`` of floats when
  received (``std_msgs/msg/Float64MultiArray``, layout ignored);
- ``CLOCK``: an ``int`` of nanoseconds of sim time (``rosgraph_msgs/msg/Clock``).
"""

import enum
import operator
from typing import Sequence, Tuple

__all__ = [
    "Kind",
    "FLOAT64",
    "FLOAT64_ARRAY",
    "CLOCK",
    "as_float",
    "as_float_list",
    "split_ns",
    "join_ns",
    "as_tuple",
]

_NS_PER_S = 1_000_000_000
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


class Kind(enum.Enum):
    """Message kind; the value is the ROS 2 type name."""

    FLOAT64 = "std_msgs/msg/Float64"
    FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
    CLOCK = "rosgraph_msgs/msg/Clock"

    @property
    def ros_type(self) -> str:
        """ROS 2 type name, e.g. ``"std_msgs/msg/Float64"``."""
        return self.value


FLOAT64 = Kind.FLOAT64
FLOAT64_ARRAY = Kind.FLOAT64_ARRAY
CLOCK = Kind.CLOCK


def as_float(value) -> float:
    """Value of a ``FLOAT64`` message (TypeError if not a real number)."""
    return float(value)


def as_float_list(value) -> list:
    """Data of a ``FLOAT64_ARRAY`` message as a list of floats.

    Raises
    ------
    ValueError
        If ``value`` is a numpy array that is not 1-D.
    """
    ndim = getattr(value, "ndim", None)
    if ndim is not None:
        if ndim != 1:
            raise ValueError(f"FLOAT64_ARRAY needs a 1-D array, got ndim={ndim}")
        return [float(x) for x in value.tolist()]
    return [float(x) for x in value]


def split_ns(ns) -> Tuple[int, int]:
    """Split integer nanoseconds into ``(sec, nanosec)`` of builtin_interfaces/Time.

    Raises
    ------
    TypeError
        If ``ns`` is not an integer.
    ValueError
        If ``sec`` does not fit in int32.
    """
    ns = operator.index(ns)
    sec, nanosec = divmod(ns, _NS_PER_S)
    if not _INT32_MIN <= sec <= _INT32_MAX:
        raise ValueError(f"time {ns} ns does not fit builtin_interfaces/Time (int32 seconds)")
    return sec, nanosec


def join_ns(sec: int, nanosec: int) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time ``(sec, nanosec)``."""
    return int(sec) * _NS_PER_S + int(nanosec)


def as_tuple(data: Sequence[float]) -> Tuple[float, ...]:
    """Received ``FLOAT64_ARRAY`` data as a tuple of floats."""
    return tuple(data)
