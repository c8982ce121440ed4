"""The acceptance of the core issue, pinned: Table 2's orderings and the verifier's verdicts."""
import numpy as np
import pytest

from multiamc_core.metrics import convergence_time, rms_error, switch_count
from multiamc_core.montecarlo import monte_carlo
from multiamc_core.paper import PAPER_THETAS
from multiamc_core.verification import GRID_STEP, stable_intervals, verify_bank


def test_metrics_on_hand_made_signals():
    beta = np.zeros((3, 10, 2))
    beta[0, :, 1] = 1.0
    beta[1, :4, 0], beta[1, 4:, 1] = 1.0, 1.0
    beta[2, :, 0] = 0.5
    beta[2, :, 1] = 0.5
    np.testing.assert_allclose(convergence_time(beta, 0.1), [0.0, 0.4, 1.0])
    assert rms_error(np.ones(1000), np.zeros(1000), 0.1) == 1.0
    assert switch_count(np.array([0, 0, 1, 1, 0])) == 2


def test_default_bank_passes_and_the_printed_bank_fails(config, printed_config):
    search = ([GRID_STEP], [5.0])  # the stability intervals Θ_i are searched beyond Ω
    report = verify_bank(config, region=search)
    assert report.ok
    assert report.c2_worst_root == pytest.approx(0.971, abs=1e-3) and report.c2_worst_theta == pytest.approx([0.04])
    expected = [(0.027, 0.110), (0.053, 0.223), (0.104, 0.457), (0.156, 0.700), (0.257, 1.224), (0.504, 2.847)]
    for intervals, (lo, hi) in zip(stable_intervals(report), expected):
        assert intervals == [pytest.approx((lo, hi), abs=1e-9)]
    delayed = verify_bank(config, delay=1)
    assert not delayed.c2_holds and delayed.c2_worst_root == pytest.approx(1.008, abs=1e-3)
    printed = stable_intervals(verify_bank(printed_config, region=search))
    assert all(intervals == [] for intervals in printed[:6])
    assert printed[6][0][0] == pytest.approx(2.494, abs=2e-3)
    assert not verify_bank(printed_config).ok


@pytest.fixture(scope="module")
def ideal_rows(config):
    rows, _ = monte_carlo(config, ["ideal"], PAPER_THETAS, runs=20, seed=0)
    return {(r.theta[0], r.scheme): r for r in rows}


def test_ideal_case_reproduces_table_2_orderings(ideal_rows):
    assert all(r.diverged == 0 for r in ideal_rows.values())
    faster = 0
    for theta in PAPER_THETAS[:-1]:
        multi, amc, appc = (ideal_rows[theta, s] for s in ("multi-amc", "amc", "appc"))
        assert multi.rms < amc.rms and multi.rms < appc.rms, theta
        faster += multi.convergence_s < amc.convergence_s
    assert faster >= 5
    top_multi, top_amc = ideal_rows[2.0, "multi-amc"], ideal_rows[2.0, "amc"]
    assert top_multi.rms == pytest.approx(top_amc.rms, rel=1e-12)
    assert top_multi.switches == 0 and top_multi.convergence_s == 0 == top_amc.convergence_s


def test_noisy_case_does_not_diverge(config):
    rows, _ = monte_carlo(config, ["noisy"], PAPER_THETAS, runs=20, seed=0)
    assert all(r.diverged == 0 for r in rows)


def test_printed_configuration_runs_to_the_end(printed_config):
    rows, _ = monte_carlo(printed_config, ["ideal"], [0.05, 2.0], runs=2, seed=0, steps=300)
    assert len(rows) == 6 and all(r.diverged in (0, 1, 2) for r in rows)


def test_same_seed_same_numbers(config):
    a, _ = monte_carlo(config, ["noisy"], [0.2], runs=3, seed=4, steps=200)
    b, _ = monte_carlo(config, ["noisy"], [0.2], runs=3, seed=4, steps=200)
    assert [r.rms_runs for r in a] == [r.rms_runs for r in b]
