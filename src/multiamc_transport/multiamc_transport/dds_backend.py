"""Cyclone DDS back end: ROS 2 wire conventions without ROS 2.

One DomainParticipant per node; topics ``rt/<fully qualified name>`` with the
``rmw_cyclonedds`` type names; QoS reliable, volatile, keep-last(depth), no
DataRepresentation policy (XCDR1 bytes, as ROS 2). :meth:`DdsNode.spin_once`
blocks in a WaitSet over one ReadCondition per subscription. Each node also
publishes itself on ``ros_discovery_info`` (as rmw_cyclonedds does), so that
``ros2 node list`` can see it.
"""

import collections
import heapq
import threading
from typing import Callable, Dict, List, Optional

from cyclonedds.core import DDSException, GuardCondition, InstanceState, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from . import messages as m
from .api import DEFAULT_DEPTH, Node, Publisher, Subscription, check_depth, check_kind
from .dds_config import dds_config, domain_id_from_env
from .kinds import CLOCK, FLOAT64, FLOAT64_ARRAY, Kind, as_float, as_float_list, as_tuple, join_ns, split_ns
from .names import dds_topic_name, normalize_namespace, resolve_topic, validate_node_name

__all__ = ["DdsNode", "DdsPublisher", "DdsSubscription", "DDS_TYPES", "DISCOVERY_TOPIC", "qos_for", "discovery_qos"]

#: DDS data type of each kind.
DDS_TYPES = {FLOAT64: m.Float64_, FLOAT64_ARRAY: m.Float64MultiArray_, CLOCK: m.Clock_}

_INFINITE_NS = duration(infinite=True)
#: ROS 2 graph topic (not ``rt/``-prefixed) from which ``ros2 node list`` learns nodes.
DISCOVERY_TOPIC = "ros_discovery_info"
_TAKE_BATCH = 256


def qos_for(depth: int) -> Qos:
    """ROS 2 default QoS with history depth ``depth``."""
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
    )


def discovery_qos() -> Qos:
    """QoS of ``ros_discovery_info``: reliable, transient local, keep-last 1."""
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(1),
    )


def _gid(entity) -> m.Gid_:
    """ROS 2 gid of a DDS entity: its 16-byte GUID (rmw_cyclonedds' convert_guid_to_gid)."""
    return m.Gid_(data=list(entity.get_guid().bytes))


def _encode(kind: Kind, value):
    """Plain value -> DDS sample."""
    if kind is FLOAT64:
        return m.Float64_(data=as_float(value))
    if kind is FLOAT64_ARRAY:
        return m.Float64MultiArray_(layout=m.MultiArrayLayout_(), data=as_float_list(value))
    sec, nanosec = split_ns(value)
    return m.Clock_(clock=m.Time_(sec=sec, nanosec=nanosec))


def _decode(kind: Kind, sample):
    """DDS sample -> plain value."""
    if kind is FLOAT64:
        return sample.data
    if kind is FLOAT64_ARRAY:
        return as_tuple(sample.data)
    return join_ns(sample.clock.sec, sample.clock.nanosec)


# Process-wide Domain objects carrying the loopback configuration, shared by
# the nodes of one domain id and deleted with the last of them.
_domains_lock = threading.Lock()
_domains: Dict[int, list] = {}  # domain id -> [Domain or None, refcount]


def _acquire_domain(domain_id: int) -> None:
    with _domains_lock:
        entry = _domains.get(domain_id)
        if entry is None:
            config = dds_config()
            domain = None
            if config is not None:
                try:
                    domain = Domain(domain_id, config)
                except DDSException as exc:
                    # The domain exists already in this process (created
                    # without us): its participants keep its configuration.
                    if "PRECONDITION" not in str(exc).upper():
                        raise RuntimeError(f"cannot create DDS domain {domain_id}: {exc}") from exc
            entry = _domains[domain_id] = [domain, 0]
        entry[1] += 1


def _release_domain(domain_id: int) -> None:
    with _domains_lock:
        entry = _domains.get(domain_id)
        if entry is None:
            return
        entry[1] -= 1
        if entry[1] <= 0:
            del _domains[domain_id]
            if entry[0] is not None:
                entry[0].__del__()


class DdsPublisher(Publisher):
    """DataWriter of one kind on ``rt/<topic>``."""

    def __init__(self, node: "DdsNode", kind: Kind, topic: str, depth: int):
        self.kind = kind
        self.topic = topic
        self._writer = DataWriter(node._participant, node._topic(kind, topic), qos=qos_for(depth))

    def publish(self, value) -> None:
        """Publish one plain value."""
        self._writer.write(_encode(self.kind, value))

    def matched_count(self) -> int:
        """Matched subscriptions (publication_matched current_count)."""
        return int(self._writer.get_publication_matched_status().current_count)


class DdsSubscription(Subscription):
    """DataReader of one kind on ``rt/<topic>``, with its ReadCondition."""

    def __init__(self, node: "DdsNode", kind: Kind, topic: str, callback: Callable, depth: int):
        self.kind = kind
        self.topic = topic
        self.callback = callback
        self._reader = DataReader(node._participant, node._topic(kind, topic), qos=qos_for(depth))
        self._condition = ReadCondition(self._reader, SampleState.Any | ViewState.Any | InstanceState.Any)

    def matched_count(self) -> int:
        """Matched publishers (subscription_matched current_count)."""
        return int(self._reader.get_subscription_matched_status().current_count)

    def _take_all(self) -> list:
        """All queued samples as ``(source_timestamp, value)``, oldest first."""
        out = []
        while True:
            batch = self._reader.take(_TAKE_BATCH, condition=self._condition)
            for sample in batch:
                info = sample.sample_info
                if info.valid_data:
                    out.append((info.source_timestamp, _decode(self.kind, sample)))
            if len(batch) < _TAKE_BATCH:
                return out


class DdsNode(Node):
    """Node on the Cyclone DDS back end (one DomainParticipant).

    Parameters
    ----------
    name : str
        Node name.
    namespace : str
        Namespace; relative topics are resolved in it.
    domain_id : int, optional
        DDS domain id; default ``ROS_DOMAIN_ID`` (0 when unset).
    """

    backend = "dds"

    def __init__(self, name: str, namespace: str = "", domain_id: Optional[int] = None):
        self.name = validate_node_name(name)
        self.namespace = normalize_namespace(namespace)
        self.domain_id = domain_id_from_env() if domain_id is None else int(domain_id)
        self._closed = True
        self._waitset = self._idle_guard = self._discovery = None
        self._topics: Dict[str, Topic] = {}
        self._publishers: List[DdsPublisher] = []
        self._subscriptions: List[DdsSubscription] = []
        self._pending = collections.deque()  # (subscription, value) not yet delivered
        _acquire_domain(self.domain_id)
        try:
            self._participant = DomainParticipant(self.domain_id)
        except BaseException:
            _release_domain(self.domain_id)
            raise
        self._closed = False
        try:
            self._waitset = WaitSet(self._participant)
            # Cyclone returns at once from an empty WaitSet; a never-set guard
            # makes spin_once wait out its timeout even without subscriptions.
            self._idle_guard = GuardCondition(self._participant)
            self._waitset.attach(self._idle_guard)
            topic = Topic(self._participant, DISCOVERY_TOPIC, m.ParticipantEntitiesInfo_)
            self._discovery = DataWriter(self._participant, topic, qos=discovery_qos())
            self._announce()
        except BaseException:
            self.close()
            raise

    def _announce(self) -> None:
        """Publish this node and its endpoints on ``ros_discovery_info`` (for ``ros2 node list``)."""
        info = m.NodeEntitiesInfo_(
            node_namespace=self.namespace,
            node_name=self.name,
            reader_gid_seq=[_gid(s._reader) for s in self._subscriptions],
            writer_gid_seq=[_gid(p._writer) for p in self._publishers],
        )
        self._discovery.write(m.ParticipantEntitiesInfo_(gid=_gid(self._participant), node_entities_info_seq=[info]))

    def resolve(self, topic: str) -> str:
        """Fully qualified ROS 2 name of ``topic`` in this node's namespace."""
        return resolve_topic(topic, self.namespace, self.name)

    def _topic(self, kind: Kind, full: str) -> Topic:
        topic = self._topics.get(full)
        if topic is None:
            topic = self._topics[full] = Topic(self._participant, dds_topic_name(full), DDS_TYPES[kind])
        elif topic.data_type is not DDS_TYPES[kind]:
            raise ValueError(f"topic {full!r} is already used with another type in node {self.name!r}")
        return topic

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"node {self.name!r} is closed")

    def create_publisher(self, kind: Kind, topic: str, depth: int = DEFAULT_DEPTH) -> DdsPublisher:
        """Create a publisher; see :meth:`Node.create_publisher`."""
        self._check_open()
        pub = DdsPublisher(self, check_kind(kind), self.resolve(topic), check_depth(depth))
        self._publishers.append(pub)
        self._announce()
        return pub

    def create_subscription(
        self, kind: Kind, topic: str, callback: Callable[[object], None], depth: int = DEFAULT_DEPTH
    ) -> DdsSubscription:
        """Create a subscription; see :meth:`Node.create_subscription`."""
        self._check_open()
        if not callable(callback):
            raise TypeError("callback must be callable")
        sub = DdsSubscription(self, check_kind(kind), self.resolve(topic), callback, check_depth(depth))
        self._subscriptions.append(sub)
        self._waitset.attach(sub._condition)
        self._announce()
        return sub

    def spin_once(self, timeout_s: Optional[float] = 0.0) -> int:
        """Wait up to ``timeout_s`` in the WaitSet, then deliver every available sample.

        Samples of one subscription keep their arrival order; samples of
        several subscriptions are merged by source timestamp (write order on
        this host). If a callback raises, the samples not yet delivered are
        kept and delivered by the next call.

        Returns
        -------
        int
            Number of samples delivered.
        """
        self._check_open()
        if not self._pending:
            if timeout_s is None:
                timeout_ns = _INFINITE_NS
            else:
                timeout_ns = max(0, int(float(timeout_s) * 1e9))
            self._waitset.wait(timeout_ns)
        if not self._pending:
            streams = []
            for i, sub in enumerate(self._subscriptions):
                if sub._condition.is_triggered():
                    taken = sub._take_all()
                    if taken:
                        streams.append([(ts, i, k, sub, v) for k, (ts, v) in enumerate(taken)])
            if len(streams) == 1:
                merged = streams[0]
            else:
                merged = heapq.merge(*streams, key=lambda e: (e[0], e[1], e[2]))
            self._pending.extend((e[3], e[4]) for e in merged)
        count = 0
        while self._pending:
            sub, value = self._pending.popleft()
            count += 1
            sub.callback(value)
        return count

    def close(self) -> None:
        """Delete the participant and all its entities; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._pending.clear()
        entities = []
        if self._discovery is not None:
            try:  # tell the ROS graph the node is gone (as rmw_destroy_node does)
                self._discovery.write(m.ParticipantEntitiesInfo_(gid=_gid(self._participant)))
            except DDSException:
                pass
        if self._waitset is not None:
            for sub in self._subscriptions:
                self._waitset.detach(sub._condition)
            if self._idle_guard is not None:
                self._waitset.detach(self._idle_guard)
                entities.append(self._idle_guard)
            entities.append(self._waitset)
        entities += [s._condition for s in self._subscriptions]
        entities += [s._reader for s in self._subscriptions]
        entities += [p._writer for p in self._publishers]
        if self._discovery is not None:
            entities += [self._discovery, self._discovery.topic]
        entities += list(self._topics.values())
        entities.append(self._participant)
        for entity in entities:
            entity.__del__()  # dds_delete now, not whenever Python collects it
        self._subscriptions.clear()
        self._publishers.clear()
        self._topics.clear()
        _release_domain(self.domain_id)

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
