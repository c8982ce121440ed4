"""Record one run of the node graph as a rosbag2 (MCAP, Jazzy) bag.

Step convention: every message is stamped (log time = publish time) with the
sim time of its step, ``k * Ts_ns`` integer nanoseconds (``Ts_ns = round(Ts * 1e9)``),
as ``ros2 bag record --use-sim-time`` would; ``y_history`` is stamped 0. So each
recorded sample is placed at its step k = log_time_ns / Ts_ns exactly.

Topics (``NS`` = the namespace; types from the graph's topic table): ``NS/y``, ``NS/u``,
``NS/y_ref`` (std_msgs/msg/Float64); ``NS/theta_sigma`` (θσ, p values), ``NS/beta``,
``NS/diagnostics`` = [k, σ (1-based), J_1..J_M, θ_1..θ_M] (each θ_i its p values),
``NS/y_history`` = y(-1..-n) (std_msgs/msg/Float64MultiArray, empty layout);
``/clock`` (rosgraph_msgs/msg/Clock). The scenario is stored as JSON in
``metadata.yaml`` ``custom_data['multiamc_scenario']`` (and in ``scenario.json``).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from multiamc_graph.topics import CLOCK, FLOAT64, FLOAT64_ARRAY, TOPICS

from .message_types import TYPESTORE
from .storage import SCENARIO_FILE, SCENARIO_KEY, BagStorage, offered_qos, scenario_json, write_atomically

#: The scenario's true θ* (p values), written by the recorder beside each θσ so that a plot of the bag (or the
#: live view) draws θσ against θ*. No node publishes it: it is the bag's, and the live view's, own topic.
THETA_STAR_TOPIC = "theta_star"
#: Relative topic name (or absolute, for /clock) -> message type: the graph's topic table and θ*.
TOPIC_TYPES = {**{name: topic.type for name, topic in TOPICS.items()}, THETA_STAR_TOPIC: FLOAT64_ARRAY}
HISTORY_TOPIC = "y_history"

_Float64 = TYPESTORE.types[FLOAT64]
_Float64Array = TYPESTORE.types[FLOAT64_ARRAY]
_EMPTY_LAYOUT = TYPESTORE.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
_Clock = TYPESTORE.types[CLOCK]
_Time = TYPESTORE.types["builtin_interfaces/msg/Time"]
_serialize = TYPESTORE.serialize_cdr


def _encode_float(value) -> memoryview:
    return _serialize(_Float64(data=float(value)), FLOAT64)


def _encode_array(value) -> memoryview:
    data = np.array(value, dtype=np.float64).ravel()
    return _serialize(_Float64Array(layout=_EMPTY_LAYOUT, data=data), FLOAT64_ARRAY)


def _encode_clock(value) -> memoryview:
    sec, nanosec = divmod(int(value), 1_000_000_000)
    return _serialize(_Clock(clock=_Time(sec=sec, nanosec=nanosec)), CLOCK)


_ENCODERS = {FLOAT64: _encode_float, FLOAT64_ARRAY: _encode_array, CLOCK: _encode_clock}


def encode_array(values) -> bytes:
    """The CDR bytes of a std_msgs/msg/Float64MultiArray holding ``values`` (no layout), as a node sends it."""
    return bytes(_encode_array(values))


def sample_time_ns(sample_time: float) -> int:
    """Ts in integer nanoseconds; Ts must be a whole number of nanoseconds."""
    ts_ns = round(sample_time * 1e9)
    if not (sample_time > 0 and ts_ns >= 1 and abs(ts_ns - sample_time * 1e9) <= 1e-6 * ts_ns):
        raise ValueError(f"sample_time must be a positive whole number of nanoseconds, got {sample_time!r} s")
    return ts_ns


def full_topic(namespace: str, topic: str) -> str:
    """Absolute name of a relative topic in ``namespace`` ('/clock' stays as it is)."""
    return topic if topic.startswith("/") else f"{namespace.rstrip('/')}/{topic}"


class BagRecorder:
    """Writes the messages of one run into a new bag directory.

    Parameters
    ----------
    path : path-like
        Bag directory to create; an existing one is never overwritten (FileExistsError).
    namespace : str
        Absolute namespace of the loop topics, e.g. '/multiamc'.
    sample_time : float
        Ts in seconds (a whole number of nanoseconds).
    scenario : dict
        JSON-serialisable description of the run (scheme, theta, case, seed, steps,
        mode, config, ...); stored with ``namespace`` and ``sample_time`` added.
    qos_depth : int
        History depth stated in the offered QoS (reliable, volatile, keep-last).
    flush_interval_s : float
        Wall-clock seconds between chunks written to disk: a writer killed with
        SIGKILL loses at most about this much of the run (see recover.py).

    Not thread-safe: call ``write`` from one thread (or under the caller's lock). A program that
    may be interrupted by a signal wraps writes and ``close`` in
    :meth:`multiamc_bag.signals.Interrupts.protected`.
    """

    def __init__(self, path, namespace: str, sample_time: float, scenario: dict, *, qos_depth: int = 10,
                 flush_interval_s: float = 1.0):
        if not namespace.startswith("/"):
            raise ValueError(f"namespace must be absolute (start with '/'), got {namespace!r}")
        self.path = Path(path)
        self.namespace = namespace
        self.sample_time = float(sample_time)
        self._ts_ns = sample_time_ns(self.sample_time)
        stored = dict(scenario)
        for key, value in (("namespace", namespace), ("sample_time", self.sample_time)):
            if stored.setdefault(key, value) != value:
                raise ValueError(f"scenario[{key!r}] = {stored[key]!r} contradicts the recorder's {value!r}")
        self.scenario = stored
        text = scenario_json(stored)
        self._qos = offered_qos(qos_depth)
        self._writer = BagStorage(self.path, {SCENARIO_KEY: text})
        self.file = self._writer.file  # the .mcap file
        try:
            write_atomically(self.path / SCENARIO_FILE, text + "\n")
        except BaseException:
            self._writer.abort()
            raise
        self._topics: dict[str, tuple] = {}
        self._flush_interval = float(flush_interval_s)
        self._next_flush = time.monotonic() + self._flush_interval

    def _add_topic(self, topic: str) -> tuple:
        try:
            msgtype = TOPIC_TYPES[topic]
        except KeyError:
            raise ValueError(f"{self.path}: unknown topic {topic!r} (expected one of {', '.join(TOPIC_TYPES)})") from None
        msgdef, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
        channel = self._writer.add_topic(full_topic(self.namespace, topic), msgtype, msgdef=msgdef,
                                         rihs01=TYPESTORE.hash_rihs01(msgtype), offered_qos_profiles=self._qos)
        self._topics[topic] = entry = (channel, _ENCODERS[msgtype])
        return entry

    def write(self, topic: str, step: int, value) -> None:
        """Record one message.

        Parameters
        ----------
        topic : str
            'y', 'u', 'y_ref', 'theta_sigma', 'beta', 'diagnostics', 'y_history', '/clock' or 'theta_star'.
        step : int
            Step k >= 0 of the message; it is stamped k·Ts (``y_history``: always 0).
        value : float, sequence of float, or int
            Float64 topics: a float; arrays: the data (N,) (``theta_sigma``: (p,)); '/clock': the sim time in ns.
        """
        if self._writer is None:
            raise RuntimeError(f"{self.path}: recorder is closed")
        entry = self._topics.get(topic) or self._add_topic(topic)
        self._write(topic, entry[0], step, entry[1](value))

    def write_serialized(self, topic: str, step: int, data: bytes) -> None:
        """Record one message received serialized (CDR), as it came; see :meth:`write`."""
        if self._writer is None:
            raise RuntimeError(f"{self.path}: recorder is closed")
        entry = self._topics.get(topic) or self._add_topic(topic)
        self._write(topic, entry[0], step, data)

    def _write(self, topic: str, channel: int, step: int, data) -> None:
        if step < 0:
            raise ValueError(f"{self.path}: {topic}: step must be >= 0, got {step}")
        stamp = 0 if topic == HISTORY_TOPIC else int(step) * self._ts_ns
        self._writer.write(channel, stamp, data)
        if time.monotonic() >= self._next_flush:
            self._writer.flush()
            self._next_flush = time.monotonic() + self._flush_interval

    def update_scenario(self, **fields) -> None:
        """Add what is known only at the end of a run (e.g. deadline misses) to the stored scenario."""
        if self._writer is None:
            raise RuntimeError(f"{self.path}: recorder is closed")
        self.scenario = {**self.scenario, **fields}
        text = scenario_json(self.scenario)
        self._writer.set_custom_data(SCENARIO_KEY, text)
        write_atomically(self.path / SCENARIO_FILE, text + "\n")

    def close(self) -> None:
        """Finish the bag (index, metadata.yaml with ros_distro jazzy). Idempotent."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()

    def abandon(self) -> None:
        """Give up a bag that cannot be finished (its disk refuses): close the file as it is, for recover_bag."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.abandon()

    def __enter__(self) -> "BagRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
