"""The noisy-case options (switching signals, dead zone, delayed subsets) and the chosen robust configuration."""
import pathlib

import numpy as np
import pytest
import yaml

from multiamc_core.config import ConfigError, load_config, parse_config
from multiamc_core.estimators import GradientEstimators
from multiamc_core.montecarlo import monte_carlo
from multiamc_core.paper import PAPER_THETAS
from multiamc_core.simulation import make_plant
from multiamc_core.switching import PerformanceSignals
from multiamc_core.verification import (ProposalError, propose_robust_subsets, subsets_inside_intervals,
                                        verify_bank)

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[3] / "config"


@pytest.fixture(scope="module")
def robust():
    return load_config(CONFIG_DIR / "two_cart_robust.yaml")


def test_new_options_default_to_todays_behaviour(config, printed_config):
    for cfg in (config, printed_config):
        assert cfg.switching_warmup == 0 and cfg.switching_forgetting == 1.0 and cfg.estimator.dead_zone == 0.0
    assert config.cases["noisy"].signal == "max_average" and config.cases["ideal"].signal == "sum"


def test_warmup_and_forgetting_signals_by_hand():
    errors = [0.0, 9.0, 0.0, 0.0, 3.0, 3.0]
    kinds = ["sum", "max_average", "max_average_warmup", "forgetting"]
    sig = PerformanceSignals(kinds, (4, 1), warmup=3, forgetting=0.5)
    outs = np.array([sig.update(np.full((4, 1), e))[:, 0] for e in errors])
    np.testing.assert_allclose(outs[:, 0], [0, 9, 9, 9, 12, 15])  # (14)
    np.testing.assert_allclose(outs[:, 1], [0, 9, 9, 9, 9, 9])  # (15): frozen by the first error
    # warm-up W = 3: running average for t < 3, max over q >= 3 after: 9/1, 9/2, 9/3, max(3, 9/4), max(3, 12/5)...
    np.testing.assert_allclose(outs[:, 2], [0, 9, 4.5, 3, 3, 3])
    np.testing.assert_allclose(outs[:, 3], [0, 9, 4.5, 2.25, 4.125, 5.0625])  # J = λ J + e
    sig.reset()
    np.testing.assert_array_equal(sig.update(np.ones((4, 1)))[:, 0], [1, 0, 0, 1])  # averages start at t = 1


def test_signal_limits_equal_the_printed_signals():
    rng = np.random.default_rng(3)
    errors = rng.exponential(size=(50, 2, 3))
    a = PerformanceSignals(["sum", "max_average"], (2, 3))
    b = PerformanceSignals(["forgetting", "max_average_warmup"], (2, 3), warmup=1, forgetting=1.0)
    for e in errors:
        np.testing.assert_allclose(a.update(e), b.update(e), rtol=1e-12)


def test_signal_arguments_are_checked():
    with pytest.raises(ValueError, match="unknown switching signal"):
        PerformanceSignals(["sum", "mean"], (2, 1))
    with pytest.raises(ValueError, match="forgetting"):
        PerformanceSignals(["forgetting"], (1, 1), forgetting=0.0)
    with pytest.raises(ValueError, match="warm-up"):
        PerformanceSignals(["max_average_warmup"], (1, 1), warmup=-1)


def _estimate_after(config, dead_zone, steps=300):
    from dataclasses import replace
    plant = make_plant(config, [0.3], ["noisy"], [5])
    settings = replace(config.estimator, dead_zone=dead_zone)
    est = GradientEstimators(config.family, settings, config.lower, config.upper, config.initial_estimates, 1)
    est.reset(plant.past_outputs)
    u_prev, rng = np.zeros(1), np.random.default_rng(1)
    for k in range(steps):
        est.step(plant.measure(), u_prev, update=k > 0)
        u_prev = 5 * rng.normal(size=1)
        plant.actuate(u_prev)
    return est.theta.copy()


def test_dead_zone_switches_the_update_off(config):
    assert np.array_equal(_estimate_after(config, 0.0), _estimate_after(config, 0.0))
    moved = _estimate_after(config, 1e-9)
    assert abs(moved[0, 3] - 0.3) < 0.02  # a tiny dead zone still adapts
    np.testing.assert_array_equal(_estimate_after(config, 1e6), config.initial_estimates[None])


def _mutated(path, section, dotted, value):
    doc = yaml.safe_load(path.read_text())
    node = doc[section]["ros__parameters"]
    *parents, leaf = dotted.split(".")
    for p in parents:
        node = node.setdefault(p, {})
    node[leaf] = value
    return yaml.safe_dump(doc, allow_unicode=True)


@pytest.mark.parametrize("section, field, value, rule", [
    ("/**/supervisor", "switching.forgetting", 0.0, "(0, 1]"),
    ("/**/supervisor", "switching.forgetting", 1.5, "(0, 1]"),
    ("/**/supervisor", "switching.forgetting", "slow", "number"),
    ("/**/supervisor", "switching.warmup", -1, ">= 0"),
    ("/**/supervisor", "switching.warmup", 2.5, "whole"),
    ("/**/supervisor", "estimator.dead_zone", -0.1, ">= 0"),
    ("/**", "cases.noisy.signal", "median", "one of"),
    ("/**/supervisor", "switching.forget", 0.9, "unknown"),
])
def test_invalid_new_fields_are_named(section, field, value, rule):
    with pytest.raises(ConfigError) as err:
        parse_config(_mutated(CONFIG_DIR / "two_cart.yaml", section, field, value), "scenario.yaml")
    assert err.value.field == field and rule in str(err.value)


def test_new_fields_load(config):
    text = _mutated(CONFIG_DIR / "two_cart.yaml", "/**/supervisor", "switching.warmup", 30)
    text = _mutated_text(text, "/**/supervisor", "estimator.dead_zone", 0.01)
    cfg = parse_config(_mutated_text(text, "/**", "cases.noisy.signal", "max_average_warmup"))
    assert cfg.switching_warmup == 30 and cfg.estimator.dead_zone == 0.01
    assert cfg.cases["noisy"].signal == "max_average_warmup"


def _mutated_text(text, section, dotted, value):
    doc = yaml.safe_load(text)
    node = doc[section]["ros__parameters"]
    *parents, leaf = dotted.split(".")
    for p in parents:
        node = node.setdefault(p, {})
    node[leaf] = value
    return yaml.safe_dump(doc, allow_unicode=True)


def test_proposal_rule_stays_inside_and_covers():
    intervals = [(0.03, 0.08), (0.06, 0.16), (0.11, 4.0)]
    lower, upper = subsets_inside_intervals(intervals, (0.04, 3.5), margin=0.05, overlap=0.5)
    assert lower[0] == 0.04 and upper[-1] == 3.5
    for (a, b), lo, hi in zip(intervals, lower, upper):
        assert a * 1.05 - 1e-12 <= lo < hi <= b / 1.05 + 1e-12
    assert np.all(lower[1:] < upper[:-1])  # neighbours overlap: Ω covered
    # the overlap is centred (geometrically) on the common shrunk stretch
    p, q = 0.06 * 1.05, 0.08 / 1.05
    assert np.sqrt(lower[1] * upper[0]) == pytest.approx(np.sqrt(p * q))
    with pytest.raises(ProposalError, match="do not overlap"):
        subsets_inside_intervals([(0.03, 0.06), (0.07, 4.0)], (0.04, 3.5), margin=0.0)


def test_delayed_proposal_for_the_default_bank(config, robust):
    proposal = propose_robust_subsets(config, delay=1)
    assert proposal.ok and proposal.margin == 0.05
    assert proposal.report.c2_worst_root < 1 and proposal.report_without_delay.c2_worst_root < 1
    np.testing.assert_allclose(robust.lower[:, 0], proposal.lower, atol=5e-5)  # the shipped file rounds to 4 digits
    np.testing.assert_allclose(robust.upper[:, 0], proposal.upper, atol=5e-5)


def test_robust_configuration_passes_the_bank_check_with_and_without_the_delay(robust):
    for delay in (0, 1):
        report = verify_bank(robust, delay=delay)
        assert report.ok, delay
    assert verify_bank(robust, delay=1).c2_worst_root == pytest.approx(0.988, abs=1e-3)
    noisy, ideal = robust.cases["noisy"], robust.cases["ideal"]
    assert noisy.signal == "sum" and noisy.normalisation == "delay_bound" and noisy.error_bound_delay == 1
    assert noisy.dead_zone == "fixed"
    assert (ideal.signal, ideal.normalisation, ideal.dead_zone) == ("sum", "fixed", "fixed")  # the ideal case as printed-default


@pytest.fixture(scope="module")
def robust_rows(robust):
    rows, _ = monte_carlo(robust, ["ideal", "noisy"], PAPER_THETAS, runs=4, seed=0)
    return {(r.case, r.theta[0], r.scheme): r for r in rows}


@pytest.mark.parametrize("case", ["ideal", "noisy"])
def test_robust_configuration_orderings(robust_rows, case):
    assert all(r.diverged == 0 for k, r in robust_rows.items() if k[0] == case)
    for theta in PAPER_THETAS[:-1]:
        multi, amc, appc = (robust_rows[case, theta, s] for s in ("multi-amc", "amc", "appc"))
        assert multi.rms < amc.rms and multi.rms < appc.rms, theta
    top_multi, top_amc = robust_rows[case, 2.0, "multi-amc"], robust_rows[case, 2.0, "amc"]
    assert top_multi.rms == pytest.approx(top_amc.rms, rel=0.02)


def test_robust_configuration_converges_faster_in_the_ideal_case(robust_rows):
    faster = sum(robust_rows["ideal", t, "multi-amc"].convergence_s < robust_rows["ideal", t, "amc"].convergence_s
                 for t in PAPER_THETAS[:-1])
    assert faster >= 5


def test_robust_configuration_converges_faster_in_the_noisy_case(robust_rows):
    """The reference steps no longer throw the estimate out of its final controller's band (docs/noisy_case.md)."""
    faster = sum(robust_rows["noisy", t, "multi-amc"].convergence_s < robust_rows["noisy", t, "amc"].convergence_s
                 for t in PAPER_THETAS[:-1])
    assert faster >= 4
    assert all(robust_rows["noisy", t, "multi-amc"].convergence_s < 10 for t in PAPER_THETAS[:3])  # was 94-98 s
