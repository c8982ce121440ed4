"""The plant node on real rclpy: in-process against peer nodes that play the supervisor and controller."""
import os
import pathlib
import subprocess
import time

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray

from multiamc_core.config import load_config
from multiamc_core.simulation import make_plant
from multiamc_graph.node import MatchTimeout, RunFailure
from multiamc_graph.parameters import PROCESS_PARAMETERS
from multiamc_graph.testing import RclpyHarness, next_domain
from multiamc_graph.topics import loop_qos
from multiamc_plant.plant_node import PlantNode

ROOT = pathlib.Path(__file__).resolve().parents[3]
CONFIG = ROOT / "config" / "two_cart.yaml"
INSTALL = ROOT / "ros2_ws" / "install"
NS = f"/plant_test_{os.getpid()}"
DOMAIN = next_domain()


HARNESS = RclpyHarness(CONFIG, NS, "settle_time:=0.0")
spin_until = HARNESS.spin_until


@pytest.fixture
def ros():
    """rclpy.init with the node's command line on a domain of its own; every node destroyed after."""
    yield HARNESS.init
    HARNESS.close()


class Loop:
    """Plays supervisor and controller: subscribes to y (twice), /clock (twice), y_history; answers y with u."""

    def __init__(self, answer=None, y_subscriptions=2, history=True, context=None):
        self.node = rclpy.create_node("controller", context=context)  # the graph's publisher of u: no stranger
        qos = loop_qos()
        self.y, self.clock, self.history, self.sent = [], [], [], []
        self.answer = answer
        self.u = self.node.create_publisher(Float64, "u", qos)
        self.subs = [self.node.create_subscription(Float64, "y", self._on_y, qos)]
        self.subs += [self.node.create_subscription(Float64, "y", lambda m: None, qos)
                      for _ in range(y_subscriptions - 1)]
        self.subs += [self.node.create_subscription(Clock, "/clock", lambda m: self.clock.append(
            m.clock.sec * 1_000_000_000 + m.clock.nanosec), qos),
            self.node.create_subscription(Clock, "/clock", lambda m: None, qos)]
        if history:
            self.subscribe_history(self.node)

    def subscribe_history(self, node) -> None:
        """The y_history reader, created by ``node``."""
        self.subs.append(node.create_subscription(Float64MultiArray, "y_history",
                                                  lambda m: self.history.append(list(m.data)), loop_qos()))

    def _on_y(self, msg):
        self.y.append(msg.data)
        if self.answer is not None:
            for u in self.answer(len(self.y) - 1):
                self.sent.append(u)
                self.u.publish(Float64(data=u))


class _Noted:
    """A publisher that notes its topic in ``published`` at each publication."""

    def __init__(self, publisher, topic, published):
        self.publisher, self.topic, self.published = publisher, topic, published

    def publish(self, msg):
        self.published.append(self.topic)
        self.publisher.publish(msg)


def _driven(config, inputs):
    """y(0..) of the core's plant for the scenario, driven by ``inputs``."""
    reference = make_plant(config, [config.theta], [config.case], [config.seed])
    history = reference.past_outputs[0].tolist()
    expected = []
    for u in inputs:
        expected.append(float(reference.measure()[0]))
        reference.actuate(np.array([u]))
    return expected, history


def test_lockstep_plant_applies_each_u_before_the_next_step(ros):
    ros("scenario.duration:=3.0", "scenario.case:=noisy", "scenario.theta:=0.3", "scenario.seed:=4")
    config = load_config(CONFIG, {"scenario.duration": 3.0, "scenario.case": "noisy", "scenario.theta": 0.3,
                                  "scenario.seed": 4})
    inputs = np.sin(np.arange(30)) * 2.0
    published_before = []

    def answer(k):
        published_before.append(len(peer.sent))  # when y(k) came, u(0..k-1) had been sent
        return [float(inputs[k])]
    peer = Loop(answer)
    plant = PlantNode()
    published = []  # the topics of the plant's publications, in order
    for topic in ("y", "/clock"):
        plant.pubs[topic] = _Noted(plant.pubs[topic], topic, published)
    assert spin_until([plant, peer.node], lambda: plant.done)
    assert plant.outcome is None
    assert published_before == list(range(30))  # y(k+1) only after u(k)
    assert published == ["y", "/clock"] * 30  # y(k) first: nothing in the loop waits for the time
    expected, history = _driven(config, inputs)
    assert peer.y == expected  # bit for bit: the same plant driven by the same u
    assert peer.history == [history]
    assert peer.clock == [round(k * 0.1 * 1e9) for k in range(30)]
    report = plant.report()
    assert report["steps"] == 30 and report["deadline_misses"] == 0 and report["foreign"] == {"u": 0}
    assert report["latency_count"] == 30 and 0 < report["latency_ms"]["p50"] <= report["latency_ms"]["max"]


def test_readers_the_graph_api_does_not_list_get_the_whole_settle(ros):
    """Matched, but not (yet) in the graph API: the settle still runs, from the match, and then the run starts."""
    ros("scenario.duration:=1.0", "settle_time:=1.0", "discovery_wait:=0.0")
    peer = Loop(lambda k: [0.0])
    plant = PlantNode()
    plant.get_subscriptions_info_by_topic = lambda topic: []
    created = time.monotonic()
    assert spin_until([plant, peer.node], lambda: peer.history)
    assert time.monotonic() - created >= 1.0
    assert spin_until([plant, peer.node], lambda: plant.done)
    assert plant.outcome is None and len(peer.y) == 10


def test_the_latency_until_u_was_sent_is_measured_apart_from_its_delivery(ros):
    """The peer takes 5 ms to answer y(k) and its u then needs a delivery more: path ≥ 5 ms, and ≤ the whole."""
    ros("scenario.duration:=2.0")
    peer = Loop(lambda k: (time.sleep(0.005), [0.0])[1])
    plant = PlantNode()
    assert spin_until([plant, peer.node], lambda: plant.done)
    report = plant.report()
    path, whole = report["path_latency_ms"], report["latency_ms"]
    assert 5.0 <= path["p50"] <= whole["p50"] and path["max"] <= whole["max"]
    assert whole["p50"] - path["p50"] < 5.0  # the delivery of u, not a second answer's time


@pytest.mark.alone
def test_realtime_plant_holds_a_late_u_and_counts_one_deadline_miss(ros):
    ros("scenario.duration:=1.0", "mode:=realtime")
    config = load_config(CONFIG, {"scenario.duration": 1.0})
    inputs = [0.1 * (k + 1) for k in range(10)]
    # u(3) is sent only together with u(4), after the plant's tick 4 has passed
    peer = Loop(lambda k: [] if k == 3 else [inputs[3], inputs[4]] if k == 4 else [inputs[k]])
    plant = PlantNode()
    assert spin_until([plant, peer.node], lambda: plant.done)
    assert plant.outcome is None
    report = plant.report()
    assert report["steps"] == 10 and report["deadline_misses"] == 1
    assert report["wall_s"] >= 0.95
    expected, _ = _driven(config, inputs[:3] + [inputs[2]] + inputs[4:])  # tick 4 held u(2)
    assert peer.y == expected


def test_lockstep_plant_fails_clearly_when_u_does_not_come(ros):
    ros("scenario.duration:=1.0", "step_timeout:=0.3")
    peer = Loop()
    plant = PlantNode()
    started = time.monotonic()
    assert spin_until([plant, peer.node], lambda: plant.done)
    assert isinstance(plant.outcome, RunFailure)
    assert "no u for step 0 within 0.3 s" in str(plant.outcome)
    assert time.monotonic() - started < 5
    assert len(peer.y) == 1


def test_plant_waits_for_its_subscribers_and_names_the_topic(ros):
    ros("scenario.duration:=1.0", "match_timeout:=0.5")
    peer = Loop(y_subscriptions=1)  # the supervisor's y subscription is missing
    plant = PlantNode()
    assert spin_until([plant, peer.node], lambda: plant.done)
    assert isinstance(plant.outcome, MatchTimeout)
    assert str(plant.outcome) == f"topic {NS}/y: 1 of 2 expected subscribers matched within 0.5 s"
    assert plant.outcome.exit_code == 3
    assert peer.y == [] and peer.history == []  # nothing was sent into the void


@pytest.mark.parametrize("where", ["settled participant", "new participant"])
def test_the_settle_is_counted_per_participant_from_its_first_reader(ros, where):
    """settle_time 2 s. The peer (a participant of its own) has had its y and /clock readers for longer when a
    y_history reader comes, the plant's last: created by the same participant, it has matched the plant's
    writers as it was created, and y_history comes at once; created by a participant new to the plant, it gets
    the whole settle."""
    ros("scenario.duration:=1.0", "settle_time:=2.0")
    peer = Loop(lambda k: [0.0], history=False, context=HARNESS.context())
    plant = PlantNode()
    spin_until([plant, peer.node], lambda: False, timeout=2.5)
    assert peer.y == []  # y_history's reader is missing: no start
    late = peer.node if where == "settled participant" else rclpy.create_node("late", context=HARNESS.context())
    created = time.monotonic()
    peer.subscribe_history(late)
    assert spin_until([plant, peer.node, late], lambda: peer.history)
    waited = time.monotonic() - created
    if where == "settled participant":
        assert waited < 1.0
    else:
        assert waited >= 2.0
    assert spin_until([plant, peer.node, late], lambda: plant.done)
    assert plant.outcome is None and len(peer.y) == 10


def test_a_foreign_u_during_the_run_is_ignored_and_counted(ros):
    ros("scenario.duration:=2.0")
    config = load_config(CONFIG, {"scenario.duration": 2.0})
    inputs = np.cos(np.arange(20))
    intruder = rclpy.create_node("intruder")
    foreign = []

    def answer(k):
        if k == 3:  # after start-up: a second writer on u appears
            foreign.append(intruder.create_publisher(Float64, "u", loop_qos()))
        if k == 10:
            end = time.monotonic() + 5
            while foreign[0].get_subscription_count() < 1 and time.monotonic() < end:
                time.sleep(0.01)
            foreign[0].publish(Float64(data=99.0))  # numbered 1, 2 by its own writer
            foreign[0].publish(Float64(data=98.0))
        return [float(inputs[k])]
    peer = Loop(answer)
    plant = PlantNode()
    assert spin_until([plant, peer.node, intruder], lambda: plant.done)
    assert plant.outcome is None, plant.outcome
    assert plant.report()["foreign"] == {"u": 2}
    assert peer.y == _driven(config, inputs)[0]


def test_a_foreign_publisher_before_the_start_is_refused_by_name(ros):
    ros("scenario.duration:=1.0")
    intruder = rclpy.create_node("intruder")
    intruder.create_publisher(Float64, "u", loop_qos())
    peer = Loop(lambda k: [0.0])
    plant = PlantNode()
    assert spin_until([plant, peer.node, intruder], lambda: plant.done)
    assert isinstance(plant.outcome, RunFailure)
    assert f"{NS}/u: {NS}/intruder" in str(plant.outcome) and "not part of this graph" in str(plant.outcome)
    assert peer.y == []


def test_a_second_plant_of_the_same_name_before_the_start_is_refused(ros):
    ros()
    twin = rclpy.create_node("plant")  # another graph's plant: same namespace, same name
    twin.create_publisher(Float64, "y", loop_qos())
    peer = Loop(lambda k: [0.0])
    plant = PlantNode()
    assert spin_until([plant, peer.node, twin], lambda: plant.done)
    assert isinstance(plant.outcome, RunFailure) and peer.y == []
    assert f"{NS}/y: 2 nodes named {NS}/plant (another graph with this namespace" in str(plant.outcome)


def test_every_scenario_field_is_a_declared_read_only_parameter(ros):
    ros()
    plant = PlantNode()
    sections = yaml.safe_load(CONFIG.read_text())
    expected = set()

    def flatten(prefix, tree):
        for key, value in tree.items():
            if isinstance(value, dict):
                flatten(f"{prefix}{key}.", value)
            else:
                expected.add(prefix + key)
    flatten("", sections["/**"]["ros__parameters"])
    flatten("", sections["/**/plant"]["ros__parameters"])
    declared = set(plant._parameters)
    assert expected <= declared, expected - declared
    assert set(PROCESS_PARAMETERS) <= declared
    assert "estimator.gain" not in declared  # the supervisor's section is not the plant's
    for name in sorted(expected | set(PROCESS_PARAMETERS)):
        (descriptor,) = plant.describe_parameters([name])
        assert descriptor.read_only and descriptor.description, name
        value = plant.get_parameter(name)
        (result,) = plant.set_parameters([Parameter(name, value.type_, value.value)])
        assert not result.successful, name
    assert plant.get_parameter("scenario.theta").value == 0.05


def _node_process(*params, timeout=60):
    from multiamc_bringup.graph import workspace_environment
    env = dict(workspace_environment(INSTALL), ROS_DOMAIN_ID=str(DOMAIN))
    exe = INSTALL / "multiamc_plant" / "lib" / "multiamc_plant" / "plant_node"
    args = [str(exe), "--ros-args", "--params-file", str(CONFIG), "-r", f"__ns:={NS}"]
    for p in params:
        args += ["-p", p]
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout)


def test_a_bad_scenario_parameter_exits_2_naming_the_field():
    out = _node_process("scenario.theta:=7.0")
    assert out.returncode == 2, out.stderr
    assert "scenario.theta: must be inside" in out.stdout + out.stderr
    assert "Traceback" not in out.stdout + out.stderr


@pytest.mark.parametrize("given, said", [("step_timeout:=-1.0", "parameter step_timeout: must be > 0"),
                                         ("discovery_wait:=-0.5", "parameter discovery_wait: must be >= 0"),
                                         ("executor:=threads", "parameter executor: must be one of events, single"),
                                         ("command_wait:=1.5", "parameter command_wait: must be a fraction of "
                                                               "Ts below 1"),
                                         ("rt_priority:=100", "parameter rt_priority: must be 0 (normal scheduling) "
                                                              "or a SCHED_FIFO priority 1-99, got 100")])
def test_a_bad_process_parameter_exits_2_naming_it(given, said):
    out = _node_process(given)
    assert out.returncode == 2, out.stderr
    assert said in out.stdout + out.stderr
    assert "Traceback" not in out.stdout + out.stderr


@pytest.mark.parametrize("given, said", [
    ("estimator.gain:=0.3", "estimator.gain: a field of the supervisor's section ('/**/supervisor'), which the "
                            "plant does not read: give it to the supervisor only"),
    ("bogus_field:=1", "bogus_field: unknown field (in section '/**' or '/**/plant')"),
])
def test_a_field_the_node_does_not_read_is_named_with_where_it_belongs(given, said):
    out = _node_process(given)
    assert out.returncode == 2, out.stderr
    assert said in out.stdout + out.stderr
    assert "Traceback" not in out.stdout + out.stderr
