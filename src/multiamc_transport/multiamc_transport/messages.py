"""Cyclone DDS data types that mirror the ROS 2 Jazzy messages we use.

Each class carries the DDS type name that ``rmw_cyclonedds_cpp`` registers for
the ROS type (``pkg/msg/Name`` -> ``pkg::msg::dds_::Name_``), and the fields
have the exact names, order and IDL types of the ``.msg`` definitions, so the
XCDR1 bytes equal those of a ROS 2 node.
"""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, bounded_str, float64, int32, sequence, uint8, uint32

__all__ = [
    "Float64_",
    "MultiArrayDimension_",
    "MultiArrayLayout_",
    "Float64MultiArray_",
    "Time_",
    "Clock_",
    "Gid_",
    "NodeEntitiesInfo_",
    "ParticipantEntitiesInfo_",
    "ROS_TYPE_NAMES",
]


@dataclass
class Float64_(IdlStruct, typename="std_msgs::msg::dds_::Float64_"):
    """``std_msgs/msg/Float64``."""

    data: float64 = 0.0


@dataclass
class MultiArrayDimension_(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    """``std_msgs/msg/MultiArrayDimension``."""

    label: str = ""
    size: uint32 = 0
    stride: uint32 = 0


@dataclass
class MultiArrayLayout_(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    """``std_msgs/msg/MultiArrayLayout``."""

    dim: sequence[MultiArrayDimension_] = field(default_factory=list)
    data_offset: uint32 = 0


@dataclass
class Float64MultiArray_(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    """``std_msgs/msg/Float64MultiArray``."""

    layout: MultiArrayLayout_ = field(default_factory=MultiArrayLayout_)
    data: sequence[float64] = field(default_factory=list)


@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    """``builtin_interfaces/msg/Time``."""

    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Clock_(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    """``rosgraph_msgs/msg/Clock``."""

    clock: Time_ = field(default_factory=Time_)


@dataclass
class Gid_(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    """``rmw_dds_common/msg/Gid`` (Jazzy: 16 bytes, the DDS GUID)."""

    data: array[uint8, 16] = field(default_factory=lambda: [0] * 16)


@dataclass
class NodeEntitiesInfo_(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    """``rmw_dds_common/msg/NodeEntitiesInfo``."""

    node_namespace: bounded_str[256] = ""
    node_name: bounded_str[256] = ""
    reader_gid_seq: sequence[Gid_] = field(default_factory=list)
    writer_gid_seq: sequence[Gid_] = field(default_factory=list)


@dataclass
class ParticipantEntitiesInfo_(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    """``rmw_dds_common/msg/ParticipantEntitiesInfo`` (topic ``ros_discovery_info``)."""

    gid: Gid_ = field(default_factory=Gid_)
    node_entities_info_seq: sequence[NodeEntitiesInfo_] = field(default_factory=list)


#: ROS 2 type name of each DDS type.
ROS_TYPE_NAMES = {
    Float64_: "std_msgs/msg/Float64",
    MultiArrayDimension_: "std_msgs/msg/MultiArrayDimension",
    MultiArrayLayout_: "std_msgs/msg/MultiArrayLayout",
    Float64MultiArray_: "std_msgs/msg/Float64MultiArray",
    Time_: "builtin_interfaces/msg/Time",
    Clock_: "rosgraph_msgs/msg/Clock",
    Gid_: "rmw_dds_common/msg/Gid",
    NodeEntitiesInfo_: "rmw_dds_common/msg/NodeEntitiesInfo",
    ParticipantEntitiesInfo_: "rmw_dds_common/msg/ParticipantEntitiesInfo",
}
