"""rclpy back end (ROS 2 Jazzy): a thin wrapper over rclpy.

Untested here: rclpy cannot be installed on the development machine, so this
module is kept as small and literal as possible. rclpy is imported lazily, when
the first node is created.
"""

from typing import Callable, Optional

from .api import DEFAULT_DEPTH, Node, Publisher, Subscription, check_depth, check_kind
from .kinds import FLOAT64, FLOAT64_ARRAY, Kind, as_float, as_float_list, as_tuple, join_ns, split_ns
from .names import normalize_namespace, resolve_topic, validate_node_name

__all__ = ["RclpyNode"]

_owned_nodes = 0  # nodes alive in the rclpy context this module initialised
_owns_context = False


def _msg_class(kind: Kind):
    if kind is FLOAT64:
        from std_msgs.msg import Float64

        return Float64
    if kind is FLOAT64_ARRAY:
        from std_msgs.msg import Float64MultiArray

        return Float64MultiArray
    from rosgraph_msgs.msg import Clock

    return Clock


def _encode(kind: Kind, value):
    cls = _msg_class(kind)
    if kind is FLOAT64:
        return cls(data=as_float(value))
    if kind is FLOAT64_ARRAY:
        return cls(data=as_float_list(value))  # default (empty) layout
    from builtin_interfaces.msg import Time

    sec, nanosec = split_ns(value)
    return cls(clock=Time(sec=sec, nanosec=nanosec))


def _decode(kind: Kind, msg):
    if kind is FLOAT64:
        return float(msg.data)
    if kind is FLOAT64_ARRAY:
        return as_tuple(msg.data)
    return join_ns(msg.clock.sec, msg.clock.nanosec)


def _qos(depth: int):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


class RclpyPublisher(Publisher):
    """rclpy publisher of plain values."""

    def __init__(self, node, kind: Kind, topic: str, depth: int):
        self.kind = kind
        self._pub = node.create_publisher(_msg_class(kind), topic, _qos(depth))
        self.topic = self._pub.topic_name

    def publish(self, value) -> None:
        """Publish one plain value."""
        self._pub.publish(_encode(self.kind, value))

    def matched_count(self) -> int:
        """Matched subscriptions (``get_subscription_count``)."""
        return self._pub.get_subscription_count()


class RclpySubscription(Subscription):
    """rclpy subscription delivering plain values."""

    def __init__(self, owner: "RclpyNode", kind: Kind, topic: str, callback: Callable, depth: int):
        self.kind = kind

        def on_msg(msg):
            owner._delivered += 1
            callback(_decode(kind, msg))

        self._sub = owner._node.create_subscription(_msg_class(kind), topic, on_msg, _qos(depth))
        self.topic = self._sub.topic_name

    def matched_count(self) -> int:
        """Matched publishers (``get_publisher_count``)."""
        return self._sub.get_publisher_count()


class RclpyNode(Node):
    """Node on the rclpy back end, with its own single-threaded executor."""

    backend = "rclpy"

    def __init__(self, name: str, namespace: str = ""):
        global _owned_nodes, _owns_context
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.name = validate_node_name(name)
        self.namespace = normalize_namespace(namespace)
        if not rclpy.ok():
            rclpy.init()
            _owns_context = True
        if _owns_context:
            _owned_nodes += 1
        self._counted = _owns_context
        self._node = rclpy.create_node(self.name, namespace=self.namespace)
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self._node)
        self._delivered = 0
        self._closed = False

    def create_publisher(self, kind: Kind, topic: str, depth: int = DEFAULT_DEPTH) -> RclpyPublisher:
        """Create a publisher; see :meth:`Node.create_publisher`."""
        full = resolve_topic(topic, self.namespace, self.name)  # same errors as the DDS back end
        return RclpyPublisher(self._node, check_kind(kind), full, check_depth(depth))

    def create_subscription(
        self, kind: Kind, topic: str, callback: Callable[[object], None], depth: int = DEFAULT_DEPTH
    ) -> RclpySubscription:
        """Create a subscription; see :meth:`Node.create_subscription`."""
        full = resolve_topic(topic, self.namespace, self.name)
        return RclpySubscription(self, check_kind(kind), full, callback, check_depth(depth))

    def spin_once(self, timeout_s: Optional[float] = 0.0) -> int:
        """Wait up to ``timeout_s`` for one callback, then run all ready ones."""
        start = self._delivered
        before = start
        if timeout_s is not None:
            timeout_s = max(0.0, float(timeout_s))  # rclpy would read a negative one as "forever"
        self._executor.spin_once(timeout_sec=timeout_s)
        while self._delivered != before:  # more may be ready: poll until idle
            before = self._delivered
            self._executor.spin_once(timeout_sec=0.0)
        return self._delivered - start

    def close(self) -> None:
        """Destroy the node (and shut rclpy down if this module started it)."""
        global _owned_nodes, _owns_context
        if self._closed:
            return
        self._closed = True
        import rclpy

        self._executor.remove_node(self._node)
        self._executor.shutdown()
        self._node.destroy_node()
        if self._counted:
            _owned_nodes -= 1
            if _owned_nodes == 0:
                _owns_context = False
                rclpy.try_shutdown()
