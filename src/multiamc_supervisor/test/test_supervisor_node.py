"""The supervisor node's pairing of y(k) with u(k-1), on an in-memory transport."""
import pathlib

import numpy as np

from multiamc_core.config import load_config
from multiamc_core.schemes import build_supervisor
from multiamc_supervisor.supervisor_node import SupervisorNode
from multiamc_transport.runtime import RUNTIME_PARAMETERS
from multiamc_transport.testing import FakeNode

CONFIG = pathlib.Path(__file__).resolve().parents[3] / "config" / "two_cart.yaml"


def test_each_step_waits_for_the_previous_input_and_matches_the_core():
    config = load_config(CONFIG)
    node = FakeNode()
    sup = SupervisorNode(config, node, dict(RUNTIME_PARAMETERS))
    history = [0.1, 0.2, 0.25, 0.3]
    ys, us = [0.05, -0.1, 0.3], [2.0, -1.0]
    node.deliver("y", ys[0])
    sup.process_ready_steps()
    assert node.published["beta"] == []  # no history yet
    node.deliver("y_history", tuple(history))
    node.deliver("y", ys[1])
    sup.process_ready_steps()
    assert len(node.published["beta"]) == 1  # step 1 needs u(0)
    node.deliver("u", us[0])
    node.deliver("u", us[1])
    sup.process_ready_steps()
    assert len(node.published["beta"]) == 2
    node.deliver("y", ys[2])
    sup.process_ready_steps()
    core = build_supervisor(config, "multi-amc", ["ideal"])
    core.reset(np.array([history]))
    for k, (y, u_prev) in enumerate(zip(ys, [0.0] + us)):
        out = core.step(np.array([y]), np.array([u_prev]))
        np.testing.assert_array_equal(node.published["beta"][k], out.beta[0])
        assert node.published["theta_sigma"][k] == out.theta_sigma[0]
        diag = node.published["diagnostics"][k]
        assert diag[0] == k and diag[1] == out.sigma[0] + 1
        np.testing.assert_array_equal(diag[2:9], out.performance[0])
        np.testing.assert_array_equal(diag[9:16], out.estimates[0])


def test_appc_supervisor_publishes_no_beta():
    config = load_config(CONFIG, {"scenario.scheme": "appc"})
    node = FakeNode()
    sup = SupervisorNode(config, node, dict(RUNTIME_PARAMETERS))
    node.deliver("y_history", (0.0, 0.0, 0.0, 0.0))
    node.deliver("y", 0.1)
    sup.process_ready_steps()
    assert "beta" not in node.published and len(node.published["theta_sigma"]) == 1
    assert len(node.published["diagnostics"][0]) == 4  # k, σ, J_1, θ_1
