"""The bag's message types, in a rosbags type store of their own.

The graph's topics carry three ROS 2 types (``multiamc_graph.topics``): std_msgs/msg/Float64,
std_msgs/msg/Float64MultiArray and rosgraph_msgs/msg/Clock. A store of only these and what they contain is built
from their ``.msg`` definitions in about 10 ms, where rosbags' whole Jazzy store (every type since Dashing) takes
about 0.2 s to import, once in every process that writes or decodes a sample. The definitions are ROS 2 Jazzy's,
unchanged since Dashing; a test checks that this store's definitions and RIHS01 hashes equal the Jazzy store's.
"""
from __future__ import annotations

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from multiamc_graph.topics import CLOCK, FLOAT64, FLOAT64_ARRAY

#: ``.msg`` text of each type the bag holds, and of the types inside them (dependencies first).
DEFINITIONS = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
    CLOCK: "builtin_interfaces/Time clock\n",
    FLOAT64: "float64 data\n",
    "std_msgs/msg/MultiArrayDimension": "string label\nuint32 size\nuint32 stride\n",
    "std_msgs/msg/MultiArrayLayout": "MultiArrayDimension[] dim\nuint32 data_offset\n",
    FLOAT64_ARRAY: "MultiArrayLayout layout\nfloat64[] data\n",
}


def _store():
    store = get_typestore(Stores.EMPTY)
    for name, text in DEFINITIONS.items():
        store.register(get_types_from_msg(text, name))
    return store


#: Serialises, deserialises and describes (msgdef, RIHS01 hash) the bag's types.
TYPESTORE = _store()
