"""Our DDS types serialise exactly like ROS 2 Jazzy (rosbags' typestore)."""

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from multiamc_transport import messages as m
from multiamc_transport.dds_backend import DDS_TYPES, _decode, _encode
from multiamc_transport.kinds import CLOCK, FLOAT64, FLOAT64_ARRAY

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types

FLOATS = [0.0, -0.0, 1.5, -2.25, math.pi, -1e308, 5e-324, math.inf, -math.inf, math.nan]
ARRAYS = [[], [1.0], [-1.0, math.nan, math.inf], list(np.linspace(-1e6, 1e6, 10007))]
DIMS = [[], [("rows", 3, 6)], [("rows", 2, 6), ("cols", 3, 3)], [("", 0, 0), ("ünïcode", 2**32 - 1, 7)]]
TIMES = [(0, 0), (1, 999_999_999), (-5, 3), (2**31 - 1, 2**32 - 1), (-(2**31), 0)]


def rosbags_bytes(msg, typename):
    return bytes(TS.serialize_cdr(msg, typename))


def same_floats(a, b):
    return len(a) == len(b) and all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b))


@pytest.mark.parametrize("x", FLOATS)
def test_float64(x):
    ours = m.Float64_(data=x).serialize()
    theirs = rosbags_bytes(T["std_msgs/msg/Float64"](data=x), "std_msgs/msg/Float64")
    assert ours == theirs
    assert ours[:4] == b"\x00\x01\x00\x00"
    back = m.Float64_.deserialize(theirs).data
    assert back == x or (math.isnan(back) and math.isnan(x))
    assert math.copysign(1.0, back) == math.copysign(1.0, x)


def _ros_layout(dims, offset):
    D, L = T["std_msgs/msg/MultiArrayDimension"], T["std_msgs/msg/MultiArrayLayout"]
    return L(dim=[D(label=a, size=b, stride=c) for a, b, c in dims], data_offset=offset)


def _our_layout(dims, offset):
    return m.MultiArrayLayout_(dim=[m.MultiArrayDimension_(a, b, c) for a, b, c in dims], data_offset=offset)


@pytest.mark.parametrize("data", ARRAYS, ids=lambda d: f"n{len(d)}")
@pytest.mark.parametrize("dims", DIMS, ids=lambda d: f"dims{len(d)}")
def test_float64_multi_array(data, dims):
    offset = 7 if dims else 0
    ours = m.Float64MultiArray_(layout=_our_layout(dims, offset), data=data).serialize()
    ros = T["std_msgs/msg/Float64MultiArray"](layout=_ros_layout(dims, offset), data=np.array(data, dtype=np.float64))
    theirs = rosbags_bytes(ros, "std_msgs/msg/Float64MultiArray")
    assert ours == theirs
    back = m.Float64MultiArray_.deserialize(theirs)
    assert same_floats(back.data, data)
    assert [(d.label, d.size, d.stride) for d in back.layout.dim] == dims
    assert back.layout.data_offset == offset
    # rosbags reads ours back too
    again = TS.deserialize_cdr(ours, "std_msgs/msg/Float64MultiArray")
    assert same_floats(list(again.data), data)


@pytest.mark.parametrize("dims", DIMS, ids=lambda d: f"dims{len(d)}")
def test_layout_and_dimension_alone(dims):
    ours = _our_layout(dims, 3).serialize()
    assert ours == rosbags_bytes(_ros_layout(dims, 3), "std_msgs/msg/MultiArrayLayout")
    for a, b, c in dims:
        dim = T["std_msgs/msg/MultiArrayDimension"](label=a, size=b, stride=c)
        assert m.MultiArrayDimension_(a, b, c).serialize() == rosbags_bytes(dim, "std_msgs/msg/MultiArrayDimension")


@pytest.mark.parametrize("sec,nanosec", TIMES)
def test_time_and_clock(sec, nanosec):
    rtime = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
    assert m.Time_(sec, nanosec).serialize() == rosbags_bytes(rtime, "builtin_interfaces/msg/Time")
    ours = m.Clock_(clock=m.Time_(sec, nanosec)).serialize()
    theirs = rosbags_bytes(T["rosgraph_msgs/msg/Clock"](clock=rtime), "rosgraph_msgs/msg/Clock")
    assert ours == theirs
    back = m.Clock_.deserialize(theirs)
    assert (back.clock.sec, back.clock.nanosec) == (sec, nanosec)


def test_dds_type_names_are_ros2s():
    assert m.Float64_.__idl_typename__ == "std_msgs::msg::dds_::Float64_"
    assert m.Float64MultiArray_.__idl_typename__ == "std_msgs::msg::dds_::Float64MultiArray_"
    assert m.MultiArrayLayout_.__idl_typename__ == "std_msgs::msg::dds_::MultiArrayLayout_"
    assert m.MultiArrayDimension_.__idl_typename__ == "std_msgs::msg::dds_::MultiArrayDimension_"
    assert m.Time_.__idl_typename__ == "builtin_interfaces::msg::dds_::Time_"
    assert m.Clock_.__idl_typename__ == "rosgraph_msgs::msg::dds_::Clock_"
    for cls, ros_name in m.ROS_TYPE_NAMES.items():
        pkg, _, name = ros_name.split("/")
        assert cls.__idl_typename__ == f"{pkg}::msg::dds_::{name}_"
    for kind, cls in DDS_TYPES.items():
        assert m.ROS_TYPE_NAMES[cls] == kind.ros_type


def test_plain_value_conversion():
    assert _decode(FLOAT64, _encode(FLOAT64, -3)) == -3.0
    sample = _encode(FLOAT64_ARRAY, np.array([1.0, -2.0, 3.5]))
    assert sample.layout == m.MultiArrayLayout_() and sample.data == [1.0, -2.0, 3.5]
    assert _decode(FLOAT64_ARRAY, sample) == (1.0, -2.0, 3.5)
    assert _decode(FLOAT64_ARRAY, _encode(FLOAT64_ARRAY, (1, 2))) == (1.0, 2.0)
    with pytest.raises(ValueError, match="1-D"):
        _encode(FLOAT64_ARRAY, np.zeros((2, 2)))
    clock = _encode(CLOCK, 12_345_678_901)
    assert (clock.clock.sec, clock.clock.nanosec) == (12, 345_678_901)
    assert _decode(CLOCK, clock) == 12_345_678_901
    assert _decode(CLOCK, _encode(CLOCK, np.int64(7))) == 7
    with pytest.raises(TypeError):
        _encode(CLOCK, 1.5)
    with pytest.raises(ValueError, match="int32"):
        _encode(CLOCK, 2**31 * 10**9)
    with pytest.raises((TypeError, ValueError)):
        _encode(FLOAT64, "abc")
