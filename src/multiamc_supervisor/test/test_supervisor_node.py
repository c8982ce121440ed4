"""The supervisor node on real rclpy: in-process, fed the in-process simulation's y and u by peer nodes."""
import os
import pathlib
import subprocess
import time

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from std_msgs.msg import Float64, Float64MultiArray

from multiamc_core.config import load_config
from multiamc_core.simulation import make_plant, simulate
from multiamc_graph.testing import RclpyHarness, clock_message, next_domain
from multiamc_graph.topics import loop_qos
from multiamc_supervisor.supervisor_node import SupervisorNode

ROOT = pathlib.Path(__file__).resolve().parents[3]
CONFIG = ROOT / "config" / "two_cart.yaml"
INSTALL = ROOT / "ros2_ws" / "install"
NS = f"/supervisor_test_{os.getpid()}"


HARNESS = RclpyHarness(CONFIG, NS)
spin_until = HARNESS.spin_until


@pytest.fixture
def ros():
    """rclpy.init with the node's command line on a domain of its own; every node destroyed after."""
    yield HARNESS.init
    HARNESS.close()


class Peers:
    """Plays the plant (y, y_history) and the controller (u; reads diagnostics, beta, theta_sigma)."""

    def __init__(self):
        qos = loop_qos()
        self.plant = rclpy.create_node("plant")
        self.controller = rclpy.create_node("controller")
        self.y = self.plant.create_publisher(Float64, "y", qos)
        self.history = self.plant.create_publisher(Float64MultiArray, "y_history", qos)
        self.u = self.controller.create_publisher(Float64, "u", qos)
        self.got = {"diagnostics": [], "beta": [], "theta_sigma": []}
        for topic, kind in (("diagnostics", Float64MultiArray), ("beta", Float64MultiArray),
                            ("theta_sigma", Float64MultiArray)):
            self.controller.create_subscription(kind, topic, lambda m, t=topic: self.got[t].append(
                tuple(m.data) if isinstance(m.data, (list, tuple)) or hasattr(m.data, "tolist") else m.data), qos)
        self.nodes = [self.plant, self.controller]


def _matched(peers, supervisor):
    return (peers.y.get_subscription_count() >= 1 and peers.u.get_subscription_count() >= 1
            and peers.history.get_subscription_count() >= 1)


@pytest.mark.parametrize("scheme", ["multi-amc", "appc"])
def test_supervisor_equals_the_in_process_supervisor_whatever_the_arrival_order(ros, scheme):
    overrides = {"scenario.duration": 3.0, "scenario.case": "noisy", "scenario.theta": 0.4,
                 "scenario.seed": 2, "scenario.scheme": scheme}
    ros(*(f"{k}:={v}" for k, v in overrides.items()))
    config = load_config(CONFIG, overrides)
    ref = simulate(config, scheme, [0.4], ["noisy"], [2])
    history = make_plant(config, [0.4], ["noisy"], [2]).past_outputs[0].tolist()
    peers = Peers()
    supervisor = SupervisorNode()
    nodes = [supervisor, *peers.nodes]
    assert spin_until(nodes, lambda: _matched(peers, supervisor))
    # every u first, then y(0..9), the history last: the pairing of y(k) with u(k-1) owes nothing to arrival order
    for u in ref.u[0]:
        peers.u.publish(Float64(data=float(u)))
    for y in ref.y[0][:10]:
        peers.y.publish(Float64(data=float(y)))
    time.sleep(0.05)
    peers.history.publish(Float64MultiArray(data=history))
    assert spin_until(nodes, lambda: supervisor.step == 10)
    # a stranger on y mid-run: set aside, counted
    intruder = rclpy.create_node("intruder")
    stranger = intruder.create_publisher(Float64, "y", loop_qos())
    assert spin_until(nodes + [intruder], lambda: stranger.get_subscription_count() >= 1)
    stranger.publish(Float64(data=5.0))
    stranger.publish(Float64(data=6.0))
    assert spin_until(nodes + [intruder], lambda: supervisor.y_steps.foreign == 2)
    for y in ref.y[0][10:]:
        peers.y.publish(Float64(data=float(y)))
    assert spin_until(nodes + [intruder], lambda: supervisor.done and len(peers.got["theta_sigma"]) == 30)
    assert spin_until(nodes + [intruder], lambda: len(peers.got["diagnostics"]) == 30)
    assert supervisor.outcome is None
    diagnostics = np.array(peers.got["diagnostics"])
    np.testing.assert_array_equal(diagnostics[:, 0], np.arange(30))
    if ref.sigma is not None:
        np.testing.assert_array_equal(diagnostics[:, 1] - 1, ref.sigma[0])
    np.testing.assert_allclose(peers.got["theta_sigma"], ref.theta_sigma[0], rtol=0, atol=1e-9)
    if scheme == "appc":
        assert peers.got["beta"] == [] and "beta" not in supervisor.pubs
    else:
        np.testing.assert_allclose(np.array(peers.got["beta"]), ref.beta[0], rtol=0, atol=1e-9)
    report = supervisor.report()
    assert report["steps"] == 30 and report["foreign"] == {"y": 2, "u": 0} and report["rejected"] == {}


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_in_real_time_the_diagnostics_of_a_step_wait_for_its_u_and_its_beta_does_not(ros, mode):
    """β(k) goes out at once. In real time the diagnostics(k) and θσ(k) wait for u(k), off the loop's critical
    path, except at the first step (they place the process's commands); in lock-step they go with β(k)."""
    ros(f"mode:={mode}")
    config = load_config(CONFIG)
    ref = simulate(config, "multi-amc", [config.theta], [config.case], [config.seed])
    history = make_plant(config, [config.theta], [config.case], [config.seed]).past_outputs[0].tolist()
    peers = Peers()
    supervisor = SupervisorNode()
    nodes = [supervisor, *peers.nodes]
    assert spin_until(nodes, lambda: _matched(peers, supervisor))
    peers.history.publish(Float64MultiArray(data=history))
    counts = lambda: tuple(len(peers.got[t]) for t in ("beta", "diagnostics", "theta_sigma"))  # noqa: E731
    peers.y.publish(Float64(data=float(ref.y[0][0])))
    assert spin_until(nodes, lambda: counts() == (1, 1, 1))  # step 0: everything at once
    peers.u.publish(Float64(data=float(ref.u[0][0])))
    for k in (1, 2):
        peers.y.publish(Float64(data=float(ref.y[0][k])))
        assert spin_until(nodes, lambda: counts()[0] == k + 1)
        spin_until(nodes, lambda: False, timeout=0.3)  # anything else on its way arrives
        assert counts() == ((k + 1, k, k) if mode == "realtime" else (k + 1,) * 3)
        peers.u.publish(Float64(data=float(ref.u[0][k])))
        assert spin_until(nodes, lambda: counts() == (k + 1,) * 3)
    np.testing.assert_array_equal(np.array(peers.got["diagnostics"])[:, 0], [0, 1, 2])
    np.testing.assert_allclose(peers.got["theta_sigma"], ref.theta_sigma[0][:3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array(peers.got["beta"]), ref.beta[0][:3], rtol=0, atol=1e-9)


def test_a_y_history_of_the_wrong_length_is_refused_and_the_run_goes_on_as_without_one(ros):
    """A plant's y_history with 2 values for a 4th-order model: refused (counted, logged) and the supervisor warms
    up as with no y_history at all: β(0..n) from the initial estimates, then the filters' history from the
    signals; it never waits for a good one."""
    ros("scenario.duration:=2.0")
    config = load_config(CONFIG, {"scenario.duration": 2.0})
    ref = simulate(config, "multi-amc", [config.theta], [config.case], [config.seed])
    peers = Peers()
    supervisor = SupervisorNode()
    nodes = [supervisor, *peers.nodes]
    assert spin_until(nodes, lambda: _matched(peers, supervisor))
    peers.history.publish(Float64MultiArray(data=[0.0, 0.0]))
    assert spin_until(nodes, lambda: supervisor.history_refused)
    for k in range(20):
        peers.y.publish(Float64(data=float(ref.y[0][k])))
        peers.u.publish(Float64(data=float(ref.u[0][k])))
    assert spin_until(nodes, lambda: supervisor.done and len(peers.got["beta"]) == 20)
    assert supervisor.outcome is None and supervisor.warm_up and supervisor.history is not None
    assert supervisor.report()["rejected"] == {"y_history": 1}
    np.testing.assert_array_equal(np.array(peers.got["diagnostics"])[:, 0], np.arange(20))


@pytest.mark.parametrize("mode, clock", [("lockstep", False), ("lockstep", True), ("realtime", True),
                                         ("realtime", False)])
def test_a_plant_in_the_other_mode_is_warned_of_once(ros, capfd, mode, clock):
    """Nodes started by hand with different modes: a lock-step supervisor that gets no clock, or a real-time one
    beside a clock's publisher, says so once, at y's step 20; a plant in its own mode goes unremarked."""
    from rosgraph_msgs.msg import Clock
    ros(f"mode:={mode}")
    config = load_config(CONFIG)
    ref = simulate(config, "multi-amc", [config.theta], [config.case], [config.seed])
    peers = Peers()
    ticks = peers.plant.create_publisher(Clock, "/clock", loop_qos()) if clock else None
    supervisor = SupervisorNode()
    nodes = [supervisor, *peers.nodes]
    assert spin_until(nodes, lambda: _matched(peers, supervisor) and (ticks is None or ticks.get_subscription_count()
                                                                      or mode == "realtime"))
    peers.history.publish(Float64MultiArray(data=make_plant(config, [config.theta], [config.case],
                                                            [config.seed]).past_outputs[0].tolist()))
    for k in range(25):
        peers.y.publish(Float64(data=float(ref.y[0][k])))
        if ticks is not None:
            ticks.publish(clock_message(k, config.sample_time))
        peers.u.publish(Float64(data=float(ref.u[0][k])))
        assert spin_until(nodes, lambda: len(peers.got["beta"]) == k + 1)
    logged = capfd.readouterr().err
    assert supervisor.outcome is None
    warned = {("lockstep", False): "lock-step, but no clock has come on /clock by y's step 20: is the plant running "
                                   "with mode:=realtime?",
              ("realtime", True): f"real time, but {NS}/plant publishes /clock: if that is the plant in lock-step, "
                                  "start every node with the same mode"}.get((mode, clock))
    if warned is None:
        assert "same mode" not in logged, logged
    else:
        assert logged.count(warned) == 1, logged


def test_a_restarted_supervisor_resumes_when_its_first_u_is_of_a_later_step_than_its_first_y(ros):
    """Its y and u subscriptions match at different moments: here it gets y from step 2 on, u from step 3 on."""
    from multiamc_core.schemes import build_supervisor
    ros("mode:=realtime", "resume:=true")
    config = load_config(CONFIG)
    ref = simulate(config, "multi-amc", [config.theta], [config.case], [config.seed])
    y, u = ref.y[0], ref.u[0]
    peers = Peers()
    for k in range(2):  # before the restarted supervisor exists: delivered to nobody (volatile)
        peers.y.publish(Float64(data=float(y[k])))
    for k in range(3):
        peers.u.publish(Float64(data=float(u[k])))
    supervisor = SupervisorNode()
    nodes = [supervisor, *peers.nodes]
    assert spin_until(nodes, lambda: peers.y.get_subscription_count() >= 1 and peers.u.get_subscription_count() >= 1
                      and supervisor.ready)  # a restarted supervisor takes no y_history
    end = 15
    for k in range(2, end):
        peers.y.publish(Float64(data=float(y[k])))
    for k in range(3, end):
        peers.u.publish(Float64(data=float(u[k])))
    assert spin_until(nodes, lambda: supervisor.step == end)
    n = config.family.order
    t = 3 + n + 1  # the history is y(4..t-1) and u(3..t-1)
    reference = build_supervisor(config, "multi-amc", [config.case])
    reference.reset(y[t - 1:t - n - 1:-1][None], u[t - 1:t - n - 2:-1][None])
    expected = [reference.step(y[k:k + 1], u[k - 1:k]).theta_sigma[0] for k in range(t, end)]
    assert spin_until(nodes, lambda: len(peers.got["diagnostics"]) == len(peers.got["theta_sigma"]) == end - t)
    assert [row[0] for row in peers.got["diagnostics"]] == list(range(t, end))
    np.testing.assert_allclose(peers.got["theta_sigma"], expected, rtol=0, atol=1e-12)


def test_supervisor_parameters_are_read_only_with_descriptions(ros):
    ros()
    supervisor = SupervisorNode()
    HARNESS._spun.append(supervisor)
    assert supervisor.get_parameter("estimator.gain").value == 0.5
    assert supervisor.get_parameter("switching.initial_index").value == 7
    for name in ("estimator.gain", "switching.hysteresis", "scenario.theta", "bank.nominal", "mode"):
        (descriptor,) = supervisor.describe_parameters([name])
        assert descriptor.read_only and descriptor.description, name
        value = supervisor.get_parameter(name)
        (result,) = supervisor.set_parameters([Parameter(name, value.type_, value.value)])
        assert not result.successful, name
    assert not supervisor.has_parameter("initial_state_range")  # the plant's own field


def test_a_bad_supervisor_parameter_exits_2_naming_the_field():
    from multiamc_bringup.graph import workspace_environment
    env = dict(workspace_environment(INSTALL), ROS_DOMAIN_ID=str(next_domain()))
    exe = INSTALL / "multiamc_supervisor" / "lib" / "multiamc_supervisor" / "supervisor_node"
    out = subprocess.run([str(exe), "--ros-args", "--params-file", str(CONFIG), "-r", f"__ns:={NS}",
                          "-p", "scenario.theta:=7.0"], capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 2, out.stderr
    assert "scenario.theta: must be inside" in out.stdout + out.stderr
    assert "Traceback" not in out.stdout + out.stderr


def test_a_bad_field_of_the_supervisors_own_section_exits_2_naming_it(tmp_path):
    # the node's own section (/**/supervisor) wins over a plain -p, so the override comes as a second params file
    from multiamc_bringup.graph import workspace_environment
    env = dict(workspace_environment(INSTALL), ROS_DOMAIN_ID=str(next_domain()))
    exe = INSTALL / "multiamc_supervisor" / "lib" / "multiamc_supervisor" / "supervisor_node"
    extra = tmp_path / "bad.yaml"
    extra.write_text("/**/supervisor:\n  ros__parameters:\n    estimator:\n      filter_pole: 1.5\n")
    out = subprocess.run([str(exe), "--ros-args", "--params-file", str(CONFIG), "--params-file", str(extra),
                          "-r", f"__ns:={NS}"], capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 2, out.stderr
    assert "estimator.filter_pole: must be inside the unit circle" in out.stdout + out.stderr
