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


def test_a_restarted_supervisor_places_itself_by_the_clock_and_resumes_from_the_signals():
    from multiamc_core.simulation import simulate
    config = load_config(CONFIG)
    run = simulate(config, "multi-amc", [0.3], ["ideal"], [1], steps=40)
    y, u = run.y[0], run.u[0]
    node = FakeNode()
    sup = SupervisorNode(config, node, dict(RUNTIME_PARAMETERS, resume=True))
    node.deliver("u", u[18])  # before its first y: belongs to an earlier step
    node.deliver("y", y[19])  # no /clock before it: cannot be placed, dropped
    for k in range(20, 32):
        node.deliver("/clock", round(k * 0.1e9))
        node.deliver("y", y[k])
        sup.process_ready_steps()
        node.deliver("u", u[k])
        sup.process_ready_steps()
    steps = [int(d[0]) for d in node.published["diagnostics"]]
    assert steps == list(range(25, 32))  # steps 20..24 became the filters' history
    core = build_supervisor(config, "multi-amc", ["ideal"])
    core.reset(np.array([y[24:20:-1]]), np.array([u[24:19:-1]]))
    for k in range(25, 32):
        out = core.step(np.array([y[k]]), np.array([u[k - 1]]))
        np.testing.assert_array_equal(node.published["beta"][k - 25], out.beta[0])
        assert node.published["theta_sigma"][k - 25] == out.theta_sigma[0]


def test_a_wrong_length_or_non_finite_history_is_rejected_and_a_good_one_awaited():
    config = load_config(CONFIG)
    node = FakeNode()
    sup = SupervisorNode(config, node, dict(RUNTIME_PARAMETERS))
    node.deliver("y_history", (0.1, 0.2, 0.3))
    node.deliver("y_history", (0.1, float("nan"), 0.3, 0.4))
    node.deliver("y", 0.0)
    sup.process_ready_steps()
    assert node.published["diagnostics"] == [] and sup.guard.rejected["y_history"] == 2
    node.deliver("y_history", (0.1, 0.2, 0.3, 0.4))
    sup.process_ready_steps()
    assert len(node.published["diagnostics"]) == 1
