"""ros_discovery_info: what ``ros2 node list`` reads (rmw_dds_common, Jazzy)."""

import time

import numpy as np
import pytest
from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from rosbags.typesys import Stores, get_typestore

from multiamc_transport import FLOAT64, FLOAT64_ARRAY, create_node
from multiamc_transport import messages as m
from multiamc_transport.dds_backend import DISCOVERY_TOPIC, discovery_qos

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types


def test_participant_entities_info_bytes():
    gids = [bytes(range(i, i + 16)) for i in (0, 16, 32)]
    ours = m.ParticipantEntitiesInfo_(
        gid=m.Gid_(list(gids[0])),
        node_entities_info_seq=[
            m.NodeEntitiesInfo_("/exp1", "plant", [m.Gid_(list(gids[1]))], [m.Gid_(list(gids[2])), m.Gid_(list(gids[0]))]),
            m.NodeEntitiesInfo_("/", "x", [], []),
        ],
    ).serialize()
    G, N, P = (T[f"rmw_dds_common/msg/{n}"] for n in ("Gid", "NodeEntitiesInfo", "ParticipantEntitiesInfo"))

    def g(b):
        return G(data=np.frombuffer(b, dtype=np.uint8))

    theirs = P(
        gid=g(gids[0]),
        node_entities_info_seq=[
            N(node_namespace="/exp1", node_name="plant", reader_gid_seq=[g(gids[1])], writer_gid_seq=[g(gids[2]), g(gids[0])]),
            N(node_namespace="/", node_name="x", reader_gid_seq=[], writer_gid_seq=[]),
        ],
    )
    assert ours == bytes(TS.serialize_cdr(theirs, "rmw_dds_common/msg/ParticipantEntitiesInfo"))
    assert m.ParticipantEntitiesInfo_.__idl_typename__ == "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"


def test_node_announces_itself(monkeypatch, domain_id):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id + 3))
    with create_node("plant", f"/t{domain_id}_graph", backend="dds") as node:
        pub = node.create_publisher(FLOAT64, "y")
        sub = node.create_subscription(FLOAT64_ARRAY, "u", lambda v: None)
        # a late joiner still gets the latest announcement (transient local)
        dp = DomainParticipant(domain_id + 3)
        reader = DataReader(dp, Topic(dp, DISCOVERY_TOPIC, m.ParticipantEntitiesInfo_), qos=discovery_qos())
        infos = []
        deadline = time.monotonic() + 10.0
        while not infos and time.monotonic() < deadline:
            infos = [s for s in reader.take(10) if s.sample_info.valid_data]
            if not infos:
                node.spin_once(0.05)
        if not infos:
            pytest.fail("no ros_discovery_info sample")
        info = infos[-1]
        assert bytes(info.gid.data) == node._participant.get_guid().bytes
        [entry] = info.node_entities_info_seq
        assert (entry.node_namespace, entry.node_name) == (f"/t{domain_id}_graph", "plant")
        assert [bytes(x.data) for x in entry.writer_gid_seq] == [pub._writer.get_guid().bytes]
        assert [bytes(x.data) for x in entry.reader_gid_seq] == [sub._reader.get_guid().bytes]
        del reader, dp
