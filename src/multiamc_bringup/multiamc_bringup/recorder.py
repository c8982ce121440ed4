"""The recorder: an rclpy node subscribed (serialized) to every topic of the graph, writing the bag.

Like ``ros2 bag record``, it takes each sample as CDR bytes and writes it as
it came; unlike it, it places every sample at its step first (see
:mod:`multiamc_graph.steps`): the plant's and controller's topics by
sequence number, diagnostics by the k they carry, the supervisor's commands
by the diagnostics of their process, /clock by its sequence number and its
time (the plant publishes k·Ts once per step), y_history at 0. Samples from strangers on a
topic are counted, not recorded; so are samples past the run's last step (a
plant that goes on publishing). Each stored sample may also go, as the same
CDR bytes, to a live view.

It streams: each sample goes to the bag as it comes, and memory holds only
counts (plus the first KEEP_SAMPLES samples of each topic, for a caller that
inspects a short run in-process), so a run of any length fits. A bag write
that fails (a full disk, a file-size limit) stops the recording: the error is
kept in ``write_error`` for the orchestrator, which ends the run.
"""
from __future__ import annotations

import math
import time
from collections import Counter
from functools import partial

from rclpy.node import Node

from multiamc_bag.message_types import TYPESTORE
from multiamc_bag.writer import THETA_STAR_TOPIC, encode_array
from multiamc_graph.executors import MessageAndInfo
from multiamc_graph.latency import LatencyStats
from multiamc_graph.steps import ClockSteps, CommandSteps, SequenceSteps
from multiamc_graph.strangers import node_names
from multiamc_graph.topics import CLOCK, FLOAT64, FLOAT64_ARRAY, graph_topics, message_class, quiet_events, recorder_qos

COMMANDS = ("beta", "theta_sigma")
HISTORY = "y_history"
#: CDR bytes -> message (rosbags' decoder: 3x faster here than rclpy's deserialize_message, which builds a Python
#: message), for the samples whose content places them (diagnostics' k, /clock's time) and for ``values``.
_decode = TYPESTORE.deserialize_cdr


#: Samples per topic that a Recording keeps in memory (the bag holds them all): a short run's, for a caller that
#: inspects it in-process; about 5 MB for the graph's topics.
KEEP_SAMPLES = 5_000
LATE_FACTOR = 1.5  # a y that comes more than this many Ts after the previous one is late (real time)
PENDING_STEPS = 1_000  # steps whose y waits for its u in ArrivalTiming (older ones are dropped: u never came)


class ArrivalTiming:
    """The timing of y and u as the recorder receives them, in bounded memory (an external plant's report): the
    intervals between y samples, how many came more than LATE_FACTOR·Ts after the previous one, and the time from
    y(k) to u(k) (the supervisor's and controller's answer), as :class:`multiamc_graph.latency.LatencyStats`."""

    def __init__(self, sample_time: float):
        self.intervals, self.answers = LatencyStats(), LatencyStats()
        self.late = 0
        self._late_s = LATE_FACTOR * sample_time
        self._last_y: float | None = None
        self._y_at: dict[int, float] = {}  # step -> arrival of its y, until its u comes

    def y(self, k: int, at: float) -> None:
        if self._last_y is not None:
            gap = at - self._last_y
            self.intervals.add(gap)
            self.late += gap > self._late_s
        self._last_y = at
        self._y_at[k] = at
        while len(self._y_at) > PENDING_STEPS:
            del self._y_at[next(iter(self._y_at))]

    def u(self, k: int, at: float) -> None:
        came = self._y_at.pop(k, None)
        if came is not None:
            self.answers.add(max(0.0, at - came))


class Recording:
    """Counts of the samples received per topic; the first KEEP_SAMPLES of each, serialized, with their steps
    (decoded on demand: ``values``)."""

    def __init__(self, topics: list, sample_time: float, keep: int = KEEP_SAMPLES):
        self.types = {t.name: t.type for t in topics}
        self.data: dict[str, list[bytes]] = {name: [] for name in self.types}
        self.steps: dict[str, list[int]] = {name: [] for name in self.types}
        self.counts: Counter = Counter()
        self.keep = keep
        self.foreign: Counter = Counter()
        self.first_y_at: float | None = None
        # times (perf_counter) when the middleware received the samples (arrival_time), not when they were taken
        self.timing = ArrivalTiming(sample_time)
        self.last_at: dict[str, float] = {}  # topic -> its last recorded sample
        self.received = 0  # samples taken from the middleware, recorded or not

    def count(self, topic: str) -> int:
        return self.counts[topic]

    def add(self, topic: str, step: int, data: bytes) -> None:
        self.counts[topic] += 1
        if self.counts[topic] <= self.keep:
            self.data[topic].append(data)
            self.steps[topic].append(step)

    @property
    def values(self) -> dict[str, list]:
        """Decoded samples per topic: floats (Float64), tuples (Float64MultiArray), ns (/clock).

        Only for a run whose topics all fit in memory (at most ``keep`` samples each); the bag has every run.
        """
        longer = [t for t in self.types if self.counts[t] > self.keep]
        if longer:
            raise ValueError(f"{', '.join(longer)}: more than {self.keep} samples; read them from the bag")
        return {name: [_plain(self.types[name], d) for d in data] for name, data in self.data.items()}


def _plain(type_name: str, data: bytes):
    msg = _decode(data, type_name)
    if type_name == FLOAT64:
        return float(msg.data)
    if type_name == FLOAT64_ARRAY:
        return tuple(msg.data.tolist())
    return msg.clock.sec * 1_000_000_000 + msg.clock.nanosec


def arrival_time(info) -> float:
    """``time.perf_counter()`` at which the middleware received a sample: now, less the age of its
    ``received_timestamp`` (system clock, ns). So a sample taken late (the recorder takes them in batches) keeps
    its true arrival. Now, where the middleware gave no time stamp or one in the future (a clock step)."""
    now = time.perf_counter()
    received = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
    if not received:
        return now
    return now - max(0, time.time_ns() - received) * 1e-9


class Recorder(Node):
    """Records one run of the graph.

    Parameters
    ----------
    namespace : str
        The graph's namespace.
    scheme, mode : str
        Which topics the run has.
    sample_time : float
        Ts (s): the plant's /clock sample of step k carries k·Ts.
    bag : multiamc_bag.BagRecorder or None
        Where samples go, besides the in-memory :class:`Recording`.
    context : rclpy.context.Context
    protected : callable
        Returns a context manager around each bag write (a signal waits until the write is done).
    steps : int, optional
        The run's steps; samples of later steps are not recorded (default: no limit).
    live : callable, optional
        ``live(topic, k, data)`` for every stored sample (a live view); must not block.
    clock_topic : str
        Where the graph's /clock is published (the plant's /clock remapped into the namespace); recorded as
        /clock.
    theta_star : array-like, optional
        The scenario's true θ* (p values): written as ``theta_star`` beside each θσ (to the bag and the live
        view); None (a plant that is not ours): not written.
    hold_history : bool
        Subscribe to y_history only at :meth:`release_history`. The plant starts once every subscriber of its
        topics has matched, so the orchestrator holds it back this way until its own stranger check has passed.
    """

    def __init__(self, namespace: str, scheme: str, mode: str, sample_time: float, bag, context, protected,
                 steps: int | None = None, live=None, clock_topic: str = "/clock", theta_star=None,
                 hold_history: bool = False):
        super().__init__("recorder", namespace=namespace, context=context, start_parameter_services=False)
        self.created = time.monotonic()  # with the node, its DDS participant: a stranger check waits from here
        topics = graph_topics(scheme, mode)
        self.recording = Recording(topics, sample_time)
        self.bag = bag
        self.protected = protected
        self.steps = steps
        self.live = live
        self.write_error: OSError | None = None
        self.theta_star = None if theta_star is None else encode_array(theta_star)
        self.by_sequence = {t: SequenceSteps(t) for t in ("y", "u", "y_ref")}
        self.clock = ClockSteps(round(sample_time * 1e9))
        self.commands = {t.name: CommandSteps() for t in topics if t.name in COMMANDS}
        self.strangers: dict[str, list[str]] = {}
        self.names = {t.name: clock_topic if t.name == "/clock" else t.name for t in topics}
        self.held = [t for t in topics if hold_history and t.name == HISTORY]
        for topic in topics:
            if topic not in self.held:
                self._subscribe(topic)

    def _subscribe(self, topic) -> None:
        self.create_subscription(message_class(topic.type), self.names[topic.name],
                                 MessageAndInfo(partial(self._on_sample, topic.name)), recorder_qos(), raw=True,
                                 event_callbacks=quiet_events("subscription"))

    def release_history(self) -> None:
        """Subscribe to y_history now (``hold_history``): the plant can match and start."""
        for topic in self.held:
            self._subscribe(topic)
        self.held = []

    def _store(self, topic: str, k: int, data: bytes, arrived: float) -> None:
        if self.steps is not None and k >= self.steps:
            return
        self.recording.last_at[topic] = arrived
        if topic == "y":
            self.recording.timing.y(k, arrived)
        elif topic == "u":
            self.recording.timing.u(k, arrived)
        self.recording.add(topic, k, data)
        self._write(topic, k, data)
        if topic == "theta_sigma" and self.theta_star is not None:
            self._write(THETA_STAR_TOPIC, k, self.theta_star)

    def _write(self, topic: str, k: int, data: bytes) -> None:
        """One sample to the bag and the live view."""
        if self.bag is not None and self.write_error is None:
            with self.protected():
                try:
                    self.bag.write_serialized(topic, k, data)
                except OSError as exc:  # a full disk, a file-size limit: the orchestrator ends the run
                    self.write_error = exc
        if self.live is not None:
            self.live(topic, k, data)

    def _on_sample(self, topic: str, data: bytes, info) -> None:
        """Place and store one sample, as a protected section: a signal that comes meanwhile is raised once the
        sample is stored. Raised inside rclpy's deserialization (its C++ calls the message class's Python
        ``__init__``), it would come out as a TypeError instead of the interruption (seen once under Ctrl-C)."""
        with self.protected():
            self._take(topic, data, info)

    def _take(self, topic: str, data: bytes, info) -> None:
        self.recording.received += 1
        arrived = arrival_time(info)
        if topic == "y" and self.recording.first_y_at is None:
            self.recording.first_y_at = arrived
        if topic in self.by_sequence:
            k = self.by_sequence[topic].step(info)
            placed = [] if k is None else [(k, data)]
            if k is None:
                self._note_stranger(topic)
        elif topic in self.commands:
            placed = self.commands[topic].on_command(info, data)
        elif topic == "diagnostics":
            row = _decode(data, FLOAT64_ARRAY).data
            k = int(row[0]) if len(row) and math.isfinite(row[0]) else self.recording.count(topic)
            placed = [(k, data)]
            for command, placement in self.commands.items():
                for step, command_data in placement.on_diagnostics(info, k):
                    self._store(command, step, command_data, arrived)
        elif topic == "/clock":
            clock = _decode(data, CLOCK).clock
            k = self.clock.step(info, clock.sec * 1_000_000_000 + clock.nanosec)
            placed = [] if k is None else [(k, data)]
            if k is None:
                self._note_stranger(topic)
        else:  # y_history
            placed = [(0, data)]
        for k, d in placed:
            self._store(topic, k, d, arrived)

    def _note_stranger(self, topic: str) -> None:
        """Count a sample from outside the graph; name the topic's publishers the first time."""
        self.recording.foreign[topic] += 1
        if topic not in self.strangers:
            name = self.resolve_topic_name(self.names[topic])
            self.strangers[topic] = node_names(self.get_publishers_info_by_topic(name))
