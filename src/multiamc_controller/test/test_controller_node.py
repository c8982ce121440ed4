"""The controller node on real rclpy: in-process, fed the in-process simulation's y, diagnostics and β by peers."""
import os
import pathlib
import subprocess
import time

import numpy as np
import pytest
import rclpy
from std_msgs.msg import Float64, Float64MultiArray

from multiamc_core.config import load_config
from multiamc_core.simulation import simulate
from multiamc_graph.testing import RclpyHarness, clock_message, next_domain
from multiamc_graph.topics import loop_qos
from multiamc_controller.controller_node import ControllerNode

ROOT = pathlib.Path(__file__).resolve().parents[3]
CONFIG = ROOT / "config" / "two_cart.yaml"
INSTALL = ROOT / "ros2_ws" / "install"
NS = f"/controller_test_{os.getpid()}"


HARNESS = RclpyHarness(CONFIG, NS)
spin_until = HARNESS.spin_until


@pytest.fixture
def ros():
    """rclpy.init with the node's command line on a domain of its own; every node destroyed after."""
    yield HARNESS.init
    HARNESS.close()


class Peers:
    """Plays the plant (y; reads u twice) and the supervisor (diagnostics, beta / theta_sigma)."""

    def __init__(self, command="beta"):
        qos = loop_qos()
        self.plant = rclpy.create_node("plant")
        self.supervisor = rclpy.create_node("supervisor")
        self.y = self.plant.create_publisher(Float64, "y", qos)
        self.command_type = Float64MultiArray  # β, or θσ (p values)
        self.command_topic = command
        self.qos = qos
        self.new_supervisor_process()
        self.u, self.y_ref = [], []
        self.plant.create_subscription(Float64, "u", lambda m: self.u.append(m.data), qos)
        self.supervisor.create_subscription(Float64, "u", lambda m: None, qos)
        self.plant.create_subscription(Float64, "y_ref", lambda m: self.y_ref.append(m.data), qos)
        self.nodes = [self.plant, self.supervisor]

    def new_supervisor_process(self):
        """New writers for diagnostics and the command: their numbers start at 1 again, as after a restart."""
        for pub in (getattr(self, "diagnostics", None), getattr(self, "command", None)):
            if pub is not None:
                self.supervisor.destroy_publisher(pub)
        self.diagnostics = self.supervisor.create_publisher(Float64MultiArray, "diagnostics", self.qos)
        self.command = self.supervisor.create_publisher(self.command_type, self.command_topic, self.qos)

    def matched(self):
        return all(p.get_subscription_count() >= 1 for p in (self.y, self.diagnostics, self.command))

    def send_commands(self, ref, steps):
        for k in steps:
            if self.command_topic == "beta":
                self.command.publish(Float64MultiArray(data=ref.beta[0][k].tolist()))
            else:
                self.command.publish(Float64MultiArray(data=ref.theta_sigma[0][k].tolist()))

    def send_diagnostics(self, steps):
        for k in steps:
            self.diagnostics.publish(Float64MultiArray(data=[float(k), 1.0]))


@pytest.mark.parametrize("scheme", ["multi-amc", "appc"])
def test_controller_equals_the_in_process_controller_across_a_supervisor_restart(ros, scheme):
    overrides = {"scenario.duration": 3.0, "scenario.case": "noisy", "scenario.theta": 0.3,
                 "scenario.seed": 1, "scenario.scheme": scheme}
    ros(*(f"{k}:={v}" for k, v in overrides.items()))
    config = load_config(CONFIG, overrides)
    ref = simulate(config, scheme, [0.3], ["noisy"], [1])
    peers = Peers("beta" if scheme != "appc" else "theta_sigma")
    controller = ControllerNode()
    nodes = [controller, *peers.nodes]
    assert spin_until(nodes, peers.matched)
    # first supervisor process, steps 0..11: commands before their diagnostics, y last
    peers.send_commands(ref, range(12))
    time.sleep(0.05)
    spin_until(nodes, lambda: False, timeout=0.2)  # the commands arrive and wait
    peers.send_diagnostics(range(12))
    for y in ref.y[0][:12]:
        peers.y.publish(Float64(data=float(y)))
    assert spin_until(nodes, lambda: controller.step == 12)
    # the supervisor restarts: new writers, numbered from 1, its first step 12
    peers.new_supervisor_process()
    assert spin_until(nodes, peers.matched)
    for y in ref.y[0][12:]:
        peers.y.publish(Float64(data=float(y)))
    peers.send_commands(ref, range(12, 30))
    time.sleep(0.05)
    peers.send_diagnostics(range(12, 30))
    assert spin_until(nodes, lambda: controller.done and len(peers.u) == 30 and len(peers.y_ref) == 30)
    assert controller.outcome is None
    np.testing.assert_allclose(peers.u, ref.u[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(peers.y_ref, ref.y_ref[0], rtol=0, atol=0)
    report = controller.report()
    assert report["steps"] == 30 and report["held_commands"] == 0 and report["rejected"] == {}


def test_lockstep_controller_waits_for_the_command_of_its_step(ros):
    overrides = {"scenario.duration": 1.0}
    ros("scenario.duration:=1.0")
    config = load_config(CONFIG, overrides)
    ref = simulate(config, "multi-amc", [config.theta], [config.case], [config.seed])
    peers = Peers()
    controller = ControllerNode()
    prepared = []  # the errors the candidates were stepped on, in order
    prepare = controller.controller.prepare
    controller.controller.prepare = lambda error: prepared.append(error) or prepare(error)
    nodes = [controller, *peers.nodes]
    assert spin_until(nodes, peers.matched)
    for y in ref.y[0]:
        peers.y.publish(Float64(data=float(y)))
    peers.send_commands(ref, range(3))
    peers.send_diagnostics(range(3))
    assert spin_until(nodes, lambda: len(peers.u) == 3)
    spin_until(nodes, lambda: False, timeout=0.5)
    assert len(peers.u) == 3  # y(3..9) are there, β(3) is not: u(3) is never computed from β(2)
    # ... but the candidates have stepped on e(3) already, once: β(3) will only be blended in
    assert prepared == [float(ref.y[0][k] - ref.y_ref[0][k]) for k in range(4)]
    peers.send_commands(ref, range(3, 10))
    peers.send_diagnostics(range(3, 10))
    assert spin_until(nodes, lambda: controller.done and len(peers.u) == 10)
    np.testing.assert_allclose(peers.u, ref.u[0], rtol=0, atol=1e-9)


@pytest.mark.parametrize("mode, clock", [("lockstep", False), ("lockstep", True), ("realtime", True),
                                         ("realtime", False)])
def test_a_plant_in_the_other_mode_is_warned_of_once(ros, capfd, mode, clock):
    """As the supervisor: a lock-step controller that gets no clock, or a real-time one beside a clock's publisher
    (whose waits on the wall clock would make a lock-step run depend on timing), says so once, at y's step 20."""
    from rosgraph_msgs.msg import Clock
    ros(f"mode:={mode}")
    config = load_config(CONFIG)
    ref = simulate(config, "multi-amc", [config.theta], [config.case], [config.seed])
    peers = Peers()
    ticks = peers.plant.create_publisher(Clock, "/clock", loop_qos()) if clock else None
    controller = ControllerNode()
    nodes = [controller, *peers.nodes]
    assert spin_until(nodes, lambda: peers.matched() and (ticks is None or ticks.get_subscription_count()
                                                          or mode == "realtime"))
    for k in range(25):
        peers.send_commands(ref, [k])
        peers.send_diagnostics([k])
        peers.y.publish(Float64(data=float(ref.y[0][k])))
        if ticks is not None:
            ticks.publish(clock_message(k, config.sample_time))
        assert spin_until(nodes, lambda: len(peers.u) == k + 1)
    logged = capfd.readouterr().err
    assert controller.outcome is None
    warned = {("lockstep", False): "lock-step, but no clock has come on /clock by y's step 20",
              ("realtime", True): f"real time, but {NS}/plant publishes /clock"}.get((mode, clock))
    if warned is None:
        assert "same mode" not in logged, logged
    else:
        assert logged.count(warned) == 1, logged


def test_a_bad_controller_parameter_exits_2_naming_the_field():
    from multiamc_bringup.graph import workspace_environment
    env = dict(workspace_environment(INSTALL), ROS_DOMAIN_ID=str(next_domain()))
    exe = INSTALL / "multiamc_controller" / "lib" / "multiamc_controller" / "controller_node"
    out = subprocess.run([str(exe), "--ros-args", "--params-file", str(CONFIG), "-r", f"__ns:={NS}",
                          "-p", "scenario.theta:=7.0"], capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 2, out.stderr
    assert "scenario.theta: must be inside" in out.stdout + out.stderr
    assert "Traceback" not in out.stdout + out.stderr


def test_realtime_controller_holds_a_late_command_once_at_its_deadline_and_sleeps_otherwise(ros):
    overrides = {"scenario.duration": 1.0}
    ros("scenario.duration:=1.0", "mode:=realtime")
    config = load_config(CONFIG, overrides)
    ref = simulate(config, "multi-amc", [config.theta], [config.case], [config.seed])
    timeout = 0.5 * config.sample_time  # command_wait's default, 0.5
    peers = Peers()
    controller = ControllerNode()
    nodes = [controller, *peers.nodes]
    assert spin_until(nodes, lambda: peers.matched() and controller.ready)
    calls = []  # every timer callback of the controller from now on

    def counted(callback):
        return lambda: (calls.append(time.monotonic()), callback())
    for timer in controller.timers:
        timer.callback = counted(timer.callback)
    peers.send_commands(ref, range(2))
    peers.send_diagnostics(range(2))
    for y in ref.y[0][:2]:
        peers.y.publish(Float64(data=float(y)))
    assert spin_until(nodes, lambda: len(peers.u) == 2)
    spin_until(nodes, lambda: False, timeout=3 * timeout)
    assert calls == [] and controller.held_commands == 0  # no step waited: no wake-up
    sent = time.monotonic()
    peers.y.publish(Float64(data=float(ref.y[0][2])))  # y(2) without β(2)
    assert spin_until(nodes, lambda: len(peers.u) == 3)
    held_after = time.monotonic() - sent
    spin_until(nodes, lambda: False, timeout=3 * timeout)
    assert len(calls) == 1 and controller.held_commands == 1
    assert timeout <= held_after < timeout + 0.04  # at its deadline, not at the next tick of a polling timer
    peers.send_commands(ref, [2])  # β(2) comes late: dropped, step 3 waits for β(3)
    peers.send_diagnostics([2])
    peers.y.publish(Float64(data=float(ref.y[0][3])))
    peers.send_commands(ref, [3])
    peers.send_diagnostics([3])
    assert spin_until(nodes, lambda: len(peers.u) == 4)
    assert controller.held_commands == 1 and len(calls) == 1
    # u(2) came from β(1), held; u(3) from β(3) on the controller's own state
    assert peers.u[:2] == pytest.approx(ref.u[0][:2], abs=1e-9) and np.isfinite(peers.u[3])
