"""The supervisor and the controllers of one run in Python floats (OneRunSupervisor and its parts' one-run
twins, OneRunMixing, OneRunPolePlacement) against the arrays: every output of every step, bit for bit
(compared by repr, which tells -0.0 from 0.0)."""
import pathlib

import numpy as np
import pytest

from multiamc_core.config import load_config
from multiamc_core.estimators import EstimatorSettings, GradientEstimators
from multiamc_core.family import AffinePlantFamily
from multiamc_core.schemes import build_controller, build_supervisor
from multiamc_core.simulation import simulate
from multiamc_core.supervisor import OneRunOutput, OneRunSupervisor
from multiamc_core.switching import HysteresisSwitch, PerformanceSignals

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[3] / "config"
STEPS = 700


def _signals(cfg, scheme, case, theta, seed):
    """y(k) and u(k) of an in-process run, and a history of n outputs: realistic inputs that move the estimates."""
    run = simulate(cfg, scheme, [theta], [case], [seed], steps=STEPS)
    rng = np.random.default_rng(seed)
    return run.y[0].tolist(), run.u[0].tolist(), rng.uniform(-0.5, 0.5, cfg.family.order).tolist()


def _replay(cfg, scheme, case, theta, seed):
    """Step the arrays (B = 1) and the floats on the same inputs; a rejected input (held) at a few steps and a
    restart from the signals mid-run, as the node does. Returns the outputs of the floats."""
    y, u, past = _signals(cfg, scheme, case, theta, seed)
    batch = build_supervisor(cfg, scheme, [case])
    twin = OneRunSupervisor(build_supervisor(cfg, scheme, [case]))
    batch.reset(np.array([past]))
    twin.reset(past)
    n, outputs = cfg.family.order, []
    for k in range(STEPS):
        if k == STEPS // 2:  # a restarted supervisor: the history is y(k-1..k-n), u(k-1..k-n-1)
            past_y, past_u = y[k - 1:k - n - 1:-1], u[k - 1:k - n - 2:-1]
            batch.reset(np.array([past_y]), np.array([past_u]))
            twin.reset(past_y, past_u)
        u_prev = u[k - 1] if k else 0.0
        if k % 97 == 5:
            expected, got = batch.held(), twin.held()
        else:
            expected, got = batch.step(np.array([y[k]]), np.array([u_prev])), twin.step(y[k], u_prev)
        assert repr(got) == repr(OneRunOutput.of(expected)), f"step {k}"
        outputs.append(got)
    return outputs


VARIANTS = [  # file, overrides, scheme, case, θ*
    ("two_cart.yaml", {}, "multi-amc", "ideal", 0.05),
    ("two_cart.yaml", {}, "multi-amc", "noisy", 1.0),
    ("two_cart.yaml", {}, "amc", "ideal", 0.3),
    ("two_cart.yaml", {}, "appc", "noisy", 0.5),
    ("two_cart.yaml", {"estimator.dead_zone": 0.02, "switching.tie_band": 1e-3}, "multi-amc", "noisy", 0.2),
    ("two_cart.yaml", {"cases.ideal.signal": "max_average_warmup", "switching.warmup": 25}, "multi-amc", "ideal", 2.0),
    ("two_cart.yaml", {"cases.ideal.signal": "forgetting", "switching.forgetting": 0.97}, "multi-amc", "ideal", 0.1),
    ("paper_as_printed.yaml", {}, "multi-amc", "ideal", 0.5),
    ("two_cart_mass.yaml", {}, "multi-amc", "noisy", [1.2, 0.9]),
    ("two_cart_mass_grid.yaml", {}, "amc", "ideal", [2.0, 0.3]),
]


@pytest.mark.parametrize("path, overrides, scheme, case, theta", VARIANTS)
def test_the_floats_give_the_arrays_bits_at_every_step(path, overrides, scheme, case, theta):
    cfg = load_config(CONFIG_DIR / path, overrides)
    assert build_supervisor(cfg, scheme, [case]).estimators.one_run() is not None  # the floats, not the fallback
    outputs = _replay(cfg, scheme, case, theta, seed=3)
    estimates = np.array([out.estimates for out in outputs])
    assert np.ptp(estimates[:, :, 0], axis=0).max() > 0  # the estimates moved (the printed file's barely do)


def test_the_replays_cover_switches_projections_and_the_mixers_edge():
    cfg = load_config(CONFIG_DIR / "two_cart.yaml")
    outputs = _replay(cfg, "multi-amc", "ideal", 0.05, seed=3)
    sigmas = [out.sigma for out in outputs]
    assert len(set(sigmas)) > 1  # the switch switched
    lower = cfg.lower[:, 0].tolist()
    assert any(out.estimates[i][0] == lower[i] for out in outputs for i in range(len(lower)))  # Pr_Ω_i clipped
    edges = (cfg.family.lower[0], cfg.family.upper[0])
    assert any(out.theta_sigma[0] in edges for out in outputs)  # θσ on Ω's edge: the mixer's arrays path


def test_robust_error_bounds_fall_back_to_the_arrays_with_their_bits():
    cfg = load_config(CONFIG_DIR / "two_cart_robust.yaml")
    assert build_supervisor(cfg, "multi-amc", ["noisy"]).estimators.one_run() is None
    _replay(cfg, "multi-amc", "noisy", 0.5, seed=4)


def test_a_family_with_an_input_term_and_a_missing_output_term():
    """N_0 ≠ 0 (ζ has a u-part) and D_2 = 0 (φ_2 has no y-part): the regressor's other branches, on random
    inputs, with a diagonal gain and the projection active."""
    family = AffinePlantFamily(den_base=np.array([1.0, -1.5, 0.7]), den_slopes=np.array([[0.0, 0.3, -0.1], [0.0, 0.0, 0.0]]),
                               num_base=np.array([0.0, 0.5, 0.2]), num_slopes=np.array([[0.0, 0.1, 0.0], [0.0, 0.0, 0.4]]),
                               lower=np.array([-1.0, 0.0]), upper=np.array([1.0, 2.0]), names=("a", "b"), units=("", ""))
    settings = EstimatorSettings(gain=np.array([0.8, 1.7]), delta0=0.95, nd_weight=0.5,
                                 filter_poly=np.array([1.0, -1.2, 0.36]), dead_zone=0.05)
    lower, upper = np.array([[-1.0, 0.0], [0.0, 1.0]]), np.array([[0.0, 1.0], [1.0, 2.0]])
    batch = GradientEstimators(family, settings, lower, upper, [[-0.5, 0.5], [0.5, 1.5]], 1)
    assert not batch.regressor._dense and batch.regressor._u_base
    rng = np.random.default_rng(7)
    batch.reset(rng.normal(size=(1, 2)), rng.normal(size=(1, 2)))
    twin = batch.one_run()
    signals = PerformanceSignals(["max_average"], (1, 2))
    twin_signals = signals.one_run()
    switch = HysteresisSwitch(1, 0.01, 1, tie_band=0.05)
    twin_switch = switch.one_run()
    clipped = False
    for k, (y, u) in enumerate(rng.normal(scale=2.0, size=(400, 2)).tolist()):
        errors = batch.step(np.array([y]), np.array([u]), update=k > 0)
        got = twin.step(y, u, update=k > 0)
        assert repr(got) == repr(errors[0].tolist()), f"errors, step {k}"
        assert repr(twin.theta) == repr([tuple(t) for t in batch.theta[0].tolist()]), f"θ, step {k}"
        performance = signals.update(errors)
        assert repr(twin_signals.update(got)) == repr(performance[0].tolist()), f"J, step {k}"
        assert twin_switch.update(performance[0].tolist()) == switch.update(performance)[0], f"σ, step {k}"
        clipped |= bool(np.any((batch.theta == lower) | (batch.theta == upper)))
    assert clipped


@pytest.mark.parametrize("values", [[3.0, 1.0, 1.0, 2.0], [1.0, float("nan"), 0.5, float("nan")],
                                    [float("nan"), 0.0], [2.0, 2.0 * (1 + 1e-12), 5.0]])
def test_the_switchs_twin_takes_numpys_index_on_ties_and_nans(values):
    for tie_band in (0.0, 1e-9):
        for sigma in range(len(values)):
            switch = HysteresisSwitch(sigma, 1e-6, 1, tie_band=tie_band)
            twin = switch.one_run()
            assert twin.update(values) == switch.update(np.array([values]))[0]


def test_a_batch_of_more_than_one_run_is_refused():
    cfg = load_config(CONFIG_DIR / "two_cart.yaml")
    with pytest.raises(ValueError, match="batch of 1, got 2"):
        OneRunSupervisor(build_supervisor(cfg, "multi-amc", ["ideal", "noisy"]))


@pytest.mark.parametrize("path", ["two_cart.yaml", "two_cart_mass_grid.yaml"])
def test_the_mixing_bank_in_floats_gives_the_arrays_bits(path):
    cfg = load_config(CONFIG_DIR / path)
    arrays, source = build_controller(cfg, "multi-amc", 1), build_controller(cfg, "multi-amc", 1)
    arrays.reset()
    source.reset()
    twin = source.one_run()
    rng = np.random.default_rng(5)
    for k in range(500):
        error, beta = rng.normal(scale=0.5), rng.dirichlet(np.ones(cfg.bank.size)).tolist()
        expected = arrays.prepare(np.array([error]))
        prepared = twin.prepare(error)
        assert repr(prepared) == repr(expected[0].tolist()), f"u_i, step {k}"
        assert repr(twin.complete(prepared, beta)) == repr(float(arrays.complete(expected, np.array([beta]))[0]))


def test_the_pole_placement_controller_of_one_run_takes_and_gives_floats():
    cfg = load_config(CONFIG_DIR / "two_cart.yaml")
    arrays, source = build_controller(cfg, "appc", 1), build_controller(cfg, "appc", 1)
    arrays.reset()
    source.reset()
    twin = source.one_run()
    for k, theta in enumerate(np.linspace(0.05, 3.0, 40).tolist()):
        error = 0.3 * np.sin(0.4 * k)
        u = twin.complete(twin.prepare(error), (theta,))
        assert isinstance(u, float) and u == float(arrays.step(np.array([error]), np.array([[theta]]))[0])
    with pytest.raises(ValueError, match="batch of 1, got 2"):
        build_controller(cfg, "appc", 2).one_run()
