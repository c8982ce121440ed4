"""multiamc_transport: publish/subscribe for the multiamc nodes.

``create_node`` returns a node on rclpy (ROS 2 Jazzy) when rclpy is importable,
otherwise on Cyclone DDS speaking ROS 2's wire conventions (topic ``rt/...``,
ROS type names, XCDR1, ROS default QoS, ROS_DOMAIN_ID).
"""

from .api import DEFAULT_DEPTH, Node, Publisher, Subscription, now_ns
from .kinds import CLOCK, FLOAT64, FLOAT64_ARRAY, Kind
from .names import dds_topic_name, normalize_namespace, resolve_topic, validate_node_name
from .node import create_node, select_backend

__all__ = [
    "CLOCK",
    "DEFAULT_DEPTH",
    "FLOAT64",
    "FLOAT64_ARRAY",
    "Kind",
    "Node",
    "Publisher",
    "Subscription",
    "create_node",
    "dds_topic_name",
    "normalize_namespace",
    "now_ns",
    "resolve_topic",
    "select_backend",
    "validate_node_name",
]
