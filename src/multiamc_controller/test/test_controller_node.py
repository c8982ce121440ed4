"""The controller node pairs y(k) with the command of the same step, on an in-memory transport."""
import pathlib

import numpy as np

from multiamc_core.config import load_config
from multiamc_core.schemes import build_controller
from multiamc_controller.controller_node import ControllerNode
from multiamc_transport.runtime import RUNTIME_PARAMETERS
from multiamc_transport.testing import FakeNode

CONFIG = pathlib.Path(__file__).resolve().parents[3] / "config" / "two_cart.yaml"
BETAS = [tuple(np.eye(7)[6]), tuple(np.eye(7)[5]), tuple(np.eye(7)[4]), tuple(np.eye(7)[3])]


def _controller(scheme="multi-amc", **runtime):
    config = load_config(CONFIG, {"scenario.scheme": scheme})
    node = FakeNode()
    return config, node, ControllerNode(config, node, dict(RUNTIME_PARAMETERS, **runtime))


def _command(node, k, beta):
    node.deliver("diagnostics", (float(k), 7.0))
    node.deliver("beta", beta)


def test_u_k_uses_beta_k_never_beta_k_minus_1():
    config, node, ctrl = _controller()
    ys = [0.3, -0.2, 0.1]
    node.deliver("y", ys[0])
    ctrl.process_ready_steps()
    assert node.published["u"] == []
    _command(node, 0, BETAS[0])
    _command(node, 1, BETAS[1])  # β(1) before y(1)
    ctrl.process_ready_steps()
    assert len(node.published["u"]) == 1
    node.deliver("y", ys[1])
    node.deliver("y", ys[2])
    ctrl.process_ready_steps()
    assert len(node.published["u"]) == 2
    _command(node, 2, BETAS[2])
    ctrl.process_ready_steps()
    core = build_controller(config, "multi-amc", 1)
    for k in range(3):
        u = core.step(np.array([ys[k] - 1.0]), np.array([BETAS[k]]))
        assert node.published["u"][k] == u[0]
    assert node.published["y_ref"] == [1.0, 1.0, 1.0]


def test_a_command_that_overtakes_its_diagnostics_waits_for_them():
    config, node, ctrl = _controller()
    node.deliver("y", 0.3)
    node.deliver("beta", BETAS[1])
    ctrl.process_ready_steps()
    assert node.published["u"] == []
    node.deliver("diagnostics", (0.0, 6.0))
    ctrl.process_ready_steps()
    core = build_controller(config, "multi-amc", 1)
    assert node.published["u"] == [core.step(np.array([0.3 - 1.0]), np.array([BETAS[1]]))[0]]


def test_realtime_holds_beta_without_the_supervisor_then_follows_a_restarted_one():
    config, node, ctrl = _controller(mode="realtime", command_wait=0.0)
    core = build_controller(config, "multi-amc", 1)
    _command(node, 0, BETAS[1])
    node.deliver("y", 0.5)
    ctrl.process_ready_steps()
    for k in range(1, 4):  # the supervisor is gone: β(0) is held
        node.deliver("y", 0.5)
        ctrl.process_ready_steps()
    node.deliver("diagnostics", (2.0, 7.0))  # a late leftover of the old supervisor: dropped
    _command(node, 6, BETAS[3])  # a restarted supervisor, at step 6
    for k in range(4, 8):
        node.deliver("y", 0.5)
        ctrl.process_ready_steps()
    expected = [core.step(np.array([0.5 - 1.0]), np.array([b]))[0]
                for b in [BETAS[1]] * 6 + [BETAS[3]] + [BETAS[3]]]
    np.testing.assert_array_equal(node.published["u"], expected)
    assert ctrl.held_commands == 6


def test_rejected_commands_and_outputs_keep_the_last_good_ones():
    config, node, ctrl = _controller()
    core = build_controller(config, "multi-amc", 1)
    _command(node, 0, BETAS[1])
    node.deliver("y", 0.2)
    _command(node, 1, BETAS[2][:-1])  # wrong length
    node.deliver("y", float("nan"))
    ctrl.process_ready_steps()
    expected = [core.step(np.array([0.2 - 1.0]), np.array([BETAS[1]]))[0] for _ in range(2)]
    np.testing.assert_array_equal(node.published["u"], expected)
    assert dict(ctrl.guard.rejected) == {"beta": 1, "y": 1}


def test_appc_controller_takes_theta_sigma():
    config, node, ctrl = _controller("appc")
    assert "theta_sigma" in node.callbacks and "beta" not in node.callbacks
    node.deliver("y", 0.5)
    node.deliver("diagnostics", (0.0, 1.0))
    node.deliver("theta_sigma", 0.5)
    ctrl.process_ready_steps()
    assert len(node.published["u"]) == 1


def test_reference_continues_past_the_duration():
    config = load_config(CONFIG, {"scenario.duration": 1.0})
    ctrl = ControllerNode(config, FakeNode(), dict(RUNTIME_PARAMETERS))
    assert ctrl.y_ref(299) == 1.0 and ctrl.y_ref(300) == 0.0 and ctrl.y_ref(600) == 1.0
