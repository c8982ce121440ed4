"""Backend-neutral interface of nodes, publishers and subscriptions."""

import abc
import time
from typing import Callable, Optional

from .kinds import Kind

__all__ = ["DEFAULT_DEPTH", "Publisher", "Subscription", "Node", "now_ns"]

#: Default history depth, as ROS 2's default QoS profile.
DEFAULT_DEPTH = 10


def now_ns() -> int:
    """Monotonic wall-clock time in nanoseconds (``time.monotonic_ns``)."""
    return time.monotonic_ns()


class Publisher(abc.ABC):
    """Publishes plain values of one kind on one topic."""

    kind: Kind
    topic: str  #: fully qualified ROS 2 topic name

    @abc.abstractmethod
    def publish(self, value) -> None:
        """Publish one value (see :mod:`multiamc_transport.kinds`)."""

    @abc.abstractmethod
    def matched_count(self) -> int:
        """Number of subscriptions currently matched with this publisher."""


class Subscription(abc.ABC):
    """Delivers plain values of one kind from one topic to a callback."""

    kind: Kind
    topic: str  #: fully qualified ROS 2 topic name

    @abc.abstractmethod
    def matched_count(self) -> int:
        """Number of publishers currently matched with this subscription."""


class Node(abc.ABC):
    """A ROS 2 node: a name, a namespace, publishers and subscriptions.

    Callbacks run only inside :meth:`spin_once`, in the calling thread.
    Use as a context manager or call :meth:`close`.
    """

    name: str
    namespace: str  #: absolute namespace, ``"/"`` for none
    backend: str  #: ``"dds"`` or ``"rclpy"``

    @abc.abstractmethod
    def create_publisher(self, kind: Kind, topic: str, depth: int = DEFAULT_DEPTH) -> Publisher:
        """Create a reliable, volatile, keep-last(``depth``) publisher."""

    @abc.abstractmethod
    def create_subscription(
        self, kind: Kind, topic: str, callback: Callable[[object], None], depth: int = DEFAULT_DEPTH
    ) -> Subscription:
        """Create a reliable, volatile, keep-last(``depth``) subscription."""

    @abc.abstractmethod
    def spin_once(self, timeout_s: Optional[float] = 0.0) -> int:
        """Wait up to ``timeout_s`` for data, then deliver all available samples.

        Parameters
        ----------
        timeout_s : float or None
            Longest wait in seconds; ``0`` polls, ``None`` waits until data come.

        Returns
        -------
        int
            Number of samples delivered to callbacks.
        """

    @abc.abstractmethod
    def close(self) -> None:
        """Destroy all entities of the node; idempotent."""

    def now_ns(self) -> int:
        """Monotonic wall-clock time in nanoseconds."""
        return now_ns()

    def __enter__(self) -> "Node":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def check_depth(depth: int) -> int:
    """Validate a history depth (an int >= 1)."""
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise ValueError(f"depth must be an int >= 1, got {depth!r}")
    return depth


def check_kind(kind) -> Kind:
    """Validate a message kind."""
    if not isinstance(kind, Kind):
        raise TypeError(f"kind must be a multiamc_transport.Kind, got {kind!r}")
    return kind
