"""ROS 2 names, DDS topic names, environment settings and back-end choice."""

import pytest
from cyclonedds.qos import Policy

from multiamc_transport import FLOAT64, create_node, dds_topic_name, normalize_namespace, resolve_topic
from multiamc_transport import select_backend, validate_node_name
from multiamc_transport.dds_backend import qos_for
from multiamc_transport.dds_config import LOCALHOST_CONFIG, dds_config, domain_id_from_env


@pytest.mark.parametrize(
    "topic,ns,full",
    [
        ("y", "/exp1", "/exp1/y"),
        ("y", "exp1", "/exp1/y"),
        ("y", "", "/y"),
        ("y", "/", "/y"),
        ("/clock", "/exp1", "/clock"),
        ("a/b_2", "/n1/n2", "/n1/n2/a/b_2"),
        ("~/diag", "/exp1", "/exp1/node/diag"),
        ("~", "", "/node"),
    ],
)
def test_resolve_topic(topic, ns, full):
    assert resolve_topic(topic, ns, "node") == full


def test_dds_topic_names():
    assert dds_topic_name("/exp1/y") == "rt/exp1/y"
    assert dds_topic_name("/clock") == "rt/clock"
    with pytest.raises(ValueError):
        dds_topic_name("y")


@pytest.mark.parametrize("topic", ["", "y/", "a//b", "2y", "a/3b", "y-z", "a b", "{node}/y", "/", "x" * 250, "~x", "é"])
def test_bad_topic_names(topic):
    with pytest.raises(ValueError, match="topic name") as err:
        resolve_topic(topic, "/ns", "node")
    assert repr(topic) in str(err.value)


@pytest.mark.parametrize("ns", ["/a/", "a//b", "/1a", "/a-b", "a.b"])
def test_bad_namespaces(ns):
    with pytest.raises(ValueError, match="namespace") as err:
        normalize_namespace(ns)
    assert repr(ns) in str(err.value)


@pytest.mark.parametrize("name", ["", "1node", "no-de", "a/b", "nöde"])
def test_bad_node_names(name):
    with pytest.raises(ValueError, match="node name"):
        validate_node_name(name)


def test_namespace_normalisation():
    assert normalize_namespace("") == "/"
    assert normalize_namespace("exp1") == "/exp1"
    assert normalize_namespace("/exp1/sub") == "/exp1/sub"


@pytest.mark.parametrize("raw,value", [(None, 0), ("", 0), ("0", 0), (" 42 ", 42), ("232", 232)])
def test_domain_id(raw, value):
    env = {} if raw is None else {"ROS_DOMAIN_ID": raw}
    assert domain_id_from_env(env) == value


@pytest.mark.parametrize("raw", ["abc", "-1", "233", "1.5", "0x10"])
def test_bad_domain_id(raw):
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
        domain_id_from_env({"ROS_DOMAIN_ID": raw})


def test_bad_domain_id_at_node_creation(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "nope")
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
        create_node("n", backend="dds")


def test_localhost_config_choice():
    assert dds_config({}) == LOCALHOST_CONFIG
    assert dds_config({"MULTIAMC_DDS_LOCALHOST_ONLY": "1"}) == LOCALHOST_CONFIG
    assert dds_config({"MULTIAMC_DDS_LOCALHOST_ONLY": "0"}) is None
    assert dds_config({"CYCLONEDDS_URI": "file:///x.xml"}) is None
    for part in ('NetworkInterface name="lo"', "<AllowMulticast>false", "<ParticipantIndex>auto",
                 "<MaxAutoParticipantIndex>32", 'Peer address="127.0.0.1"'):
        assert part in LOCALHOST_CONFIG
    with pytest.raises(ValueError, match="MULTIAMC_DDS_LOCALHOST_ONLY"):
        dds_config({"MULTIAMC_DDS_LOCALHOST_ONLY": "maybe"})


def test_ros_default_qos():
    qos = qos_for(1000)
    assert qos[Policy.History] == Policy.History.KeepLast(1000)
    assert qos[Policy.Durability] == Policy.Durability.Volatile
    assert isinstance(qos[Policy.Reliability], Policy.Reliability.Reliable)
    assert Policy.DataRepresentation not in [type(p) for p in qos]


def test_backend_choice(monkeypatch):
    monkeypatch.delenv("MULTIAMC_TRANSPORT", raising=False)
    assert select_backend("dds") == "dds"
    assert select_backend("auto") in ("dds", "rclpy")
    monkeypatch.setenv("MULTIAMC_TRANSPORT", "dds")
    assert select_backend() == "dds"
    monkeypatch.setenv("MULTIAMC_TRANSPORT", "zenoh")
    with pytest.raises(ValueError, match="MULTIAMC_TRANSPORT"):
        select_backend()
    with pytest.raises(ValueError, match="backend"):
        select_backend("ros1")


def test_dds_node_entities_and_errors(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "231")
    with create_node("probe", "/exp1", backend="dds") as node:
        pub = node.create_publisher(FLOAT64, "y")
        assert pub.topic == "/exp1/y"
        assert pub._writer.topic.get_name() == "rt/exp1/y"
        assert pub._writer.topic.get_type_name() == "std_msgs::msg::dds_::Float64_"
        got = []
        sub = node.create_subscription(FLOAT64, "/exp1/y", got.append)
        deadline_calls = 0
        while pub.matched_count() < 1 and deadline_calls < 100:
            node.spin_once(0.01)
            deadline_calls += 1
        assert pub.matched_count() == 1 and sub.matched_count() == 1
        pub.publish(2.5)
        n = 0
        for _ in range(100):
            n += node.spin_once(0.05)
            if n:
                break
        assert got == [2.5]
        assert node.spin_once(0.0) == 0
        with pytest.raises(ValueError, match="'bad topic'"):
            node.create_publisher(FLOAT64, "bad topic")
        with pytest.raises(ValueError, match="depth"):
            node.create_subscription(FLOAT64, "z", got.append, depth=0)
        with pytest.raises(TypeError):
            node.create_publisher("FLOAT64", "z")
    node.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        node.spin_once(0.0)
    with pytest.raises(ValueError, match="namespace"):
        create_node("n", "/a//b", backend="dds")
    with pytest.raises(ValueError, match="node name"):
        create_node("9n", backend="dds")
