"""(b) The bag is a standard rosbag2/MCAP: rosbags and mcap read the same messages; Jazzy metadata."""
import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

TYPES = {"/clock": "rosgraph_msgs/msg/Clock",
         **{f"/multiamc/{t}": "std_msgs/msg/Float64MultiArray" for t in ("beta", "diagnostics", "y_history", "theta_sigma")},
         **{f"/multiamc/{t}": "std_msgs/msg/Float64" for t in ("y", "u", "y_ref")}}


def values(msg):
    if hasattr(msg, "clock"):
        return (msg.clock.sec, msg.clock.nanosec)
    return tuple(np.atleast_1d(np.asarray(msg.data, dtype=float)).tolist())


def test_rosbags_and_mcap_read_the_same_messages(bags):
    bag = bags["multi-amc"]
    with AnyReader([bag]) as reader:
        a = [(c.topic, t, values(reader.deserialize(raw, c.msgtype))) for c, t, raw in reader.messages()]
    with open(next(bag.glob("*.mcap")), "rb") as f:
        mcap = make_reader(f, decoder_factories=[DecoderFactory()])
        b = []
        for schema, channel, message, decoded in mcap.iter_decoded_messages(log_time_order=True):
            assert message.publish_time == message.log_time
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert "offered_qos_profiles" in channel.metadata
            b.append((channel.topic, message.log_time, values(decoded)))
    assert len(a) == 7 * 1000 + 1
    assert sorted(a) == sorted(b)
    y = [(t, v) for topic, t, v in a if topic == "/multiamc/y"]
    assert [t for t, _ in y] == [k * 100_000_000 for k in range(1000)]
    embedded = next(m for m in make_reader(open(next(bag.glob("*.mcap")), "rb")).iter_metadata() if m.name == "rosbag2")
    assert yaml.safe_load(embedded.metadata["serialized_metadata"])["ros_distro"] == "jazzy"


@pytest.mark.parametrize("scheme", ["multi-amc", "appc"])
def test_metadata_is_jazzy_version_9(bags, scheme):
    text = (bags[scheme] / "metadata.yaml").read_text()
    assert "&id" not in text and "*id" not in text  # no YAML aliases: every topic's QoS written out
    info = yaml.safe_load(text)["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    assert info["relative_file_paths"] == [f"{scheme}.mcap"]
    assert info["starting_time"]["nanoseconds_since_epoch"] == 0
    assert info["duration"]["nanoseconds"] == 999 * 100_000_000
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    expected = {k: v for k, v in TYPES.items() if not (scheme == "appc" and k.endswith("/beta"))}
    assert {k: t["topic_metadata"]["type"] for k, t in topics.items()} == expected
    for name, t in topics.items():
        meta = t["topic_metadata"]
        assert t["message_count"] == (1 if name.endswith("y_history") else 1000)
        assert meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"].startswith("RIHS01_")
        (qos,) = meta["offered_qos_profiles"]
        assert (qos["reliability"], qos["durability"], qos["history"], qos["depth"]) == ("reliable", "volatile", "keep_last", 10)
    assert info["message_count"] == sum(t["message_count"] for t in topics.values())
    assert info["files"][0]["message_count"] == info["message_count"]


def _shape(value):
    """The structure of a YAML document: mapping keys and value types, recursively (lists by their first item)."""
    if isinstance(value, dict):
        return {k: _shape(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_shape(value[0])] if value else []
    return type(value).__name__


def test_metadata_has_the_layout_rosbags_writes_and_rosbags_reads_it_back(tmp_path, bags):
    """Same content through rosbags' own Writer: the same metadata.yaml layout and values (but the distro)."""
    from rosbags.interfaces import QosHistory, QosReliability
    from rosbags.rosbag2 import Reader, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin

    ours = bags["appc"]
    with Reader(ours) as reader:
        connections = list(reader.connections)
        messages = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
        assert reader.ros_distro == "jazzy"
    mine = yaml.safe_load((ours / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    custom = mine["custom_data"]
    assert {c.topic for c in connections} == {k for k in TYPES if not k.endswith("/beta")}
    assert len(messages) == 6 * 1000 + 1
    reference = tmp_path / "appc"
    writer = Writer(reference, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    for key, value in custom.items():
        writer.set_custom_data(key, value)
    with writer:
        by_topic = {c.topic: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, rihs01=c.digest,
                                                   offered_qos_profiles=c.ext.offered_qos_profiles)
                    for c in connections}
        for topic, t, raw in messages:
            writer.write(by_topic[topic], t, raw)
    theirs = yaml.safe_load((reference / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert _shape(mine) == _shape(theirs)
    assert theirs.pop("ros_distro") == "rosbags" and mine.pop("ros_distro") == "jazzy"
    assert mine == theirs
    for c in connections:  # rosbags' reader parsed the QoS we wrote
        (qos,) = c.ext.offered_qos_profiles
        assert (qos.history, qos.depth, qos.reliability) == (QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE)
    with open(next(ours.glob("*.mcap")), "rb") as f:
        channels = make_reader(f).get_summary().channels.values()
    hashes = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
              for t in mine["topics_with_message_count"]}
    assert {c.topic: c.metadata["topic_type_hash"] for c in channels} == hashes
