"""The controller node pairs y(k) with the command of the same step, on an in-memory transport."""
import pathlib

import numpy as np

from multiamc_core.config import load_config
from multiamc_core.schemes import build_controller
from multiamc_controller.controller_node import ControllerNode
from multiamc_transport.runtime import RUNTIME_PARAMETERS
from multiamc_transport.testing import FakeNode

CONFIG = pathlib.Path(__file__).resolve().parents[3] / "config" / "two_cart.yaml"


def test_u_k_uses_beta_k_never_beta_k_minus_1():
    config = load_config(CONFIG)
    node = FakeNode()
    ctrl = ControllerNode(config, node, dict(RUNTIME_PARAMETERS))
    betas = [tuple(np.eye(7)[6]), tuple(np.eye(7)[5]), tuple(np.eye(7)[4])]
    ys = [0.3, -0.2, 0.1]
    node.deliver("y", ys[0])
    ctrl.process_ready_steps()
    assert node.published["u"] == []
    node.deliver("beta", betas[0])
    node.deliver("beta", betas[1])  # β(1) before y(1)
    ctrl.process_ready_steps()
    assert len(node.published["u"]) == 1
    node.deliver("y", ys[1])
    node.deliver("y", ys[2])
    ctrl.process_ready_steps()
    assert len(node.published["u"]) == 2
    node.deliver("beta", betas[2])
    ctrl.process_ready_steps()
    core = build_controller(config, "multi-amc", 1)
    for k in range(3):
        u = core.step(np.array([ys[k] - 1.0]), np.array([betas[k]]))
        assert node.published["u"][k] == u[0]
    assert node.published["y_ref"] == [1.0, 1.0, 1.0]


def test_appc_controller_takes_theta_sigma():
    config = load_config(CONFIG, {"scenario.scheme": "appc"})
    node = FakeNode()
    ctrl = ControllerNode(config, node, dict(RUNTIME_PARAMETERS))
    assert "theta_sigma" in node.callbacks and "beta" not in node.callbacks
    node.deliver("y", 0.5)
    node.deliver("theta_sigma", 0.5)
    ctrl.process_ready_steps()
    assert len(node.published["u"]) == 1


def test_reference_continues_past_the_duration():
    config = load_config(CONFIG, {"scenario.duration": 1.0})
    ctrl = ControllerNode(config, FakeNode(), dict(RUNTIME_PARAMETERS))
    assert ctrl.y_ref(299) == 1.0 and ctrl.y_ref(300) == 0.0 and ctrl.y_ref(600) == 1.0
