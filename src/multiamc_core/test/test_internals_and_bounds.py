"""The optional recorder of estimator internals, and the robust options built on a modelling-error bound."""
import numpy as np

from multiamc_core.simulation import simulate


def test_recording_internals_changes_nothing_and_is_consistent(config):
    thetas, cases, seeds = [0.1, 0.5], ["ideal", "noisy"], [3, 4]
    plain = simulate(config, "multi-amc", thetas, cases, seeds, steps=300)
    rec = simulate(config, "multi-amc", thetas, cases, seeds, steps=300, record_internals=True)
    assert plain.internals is None
    for name in ("y", "u", "theta_sigma", "beta"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(rec, name))
    i = rec.internals
    assert i["eps_ms"].shape == (2, 300, config.bank.size) and i["phi"].shape == (2, 300, 1)
    assert i["estimates"].shape == (2, 300, config.bank.size, 1)
    np.testing.assert_array_equal(i["estimates"][np.arange(2)[:, None], np.arange(300), rec.sigma], rec.theta_sigma)
    # m_s² = 1 + φᵀφ (n_d weight 0 in the default file); ε_i m_s = (ζ - θ_i(t-1)ᵀφ)/m_s
    np.testing.assert_allclose(i["ms2"][:, 1:], 1 + (i["phi"][:, 1:] ** 2).sum(axis=-1))
    before = i["estimates"][:, :-1]
    fitted = np.einsum("bkmp,bkp->bkm", before, i["phi"][:, 1:])
    expected = (i["zeta"][:, 1:, None] - fitted) / np.sqrt(i["ms2"][:, 1:, None])
    np.testing.assert_allclose(i["eps_ms"][:, 1:], expected, rtol=1e-9, atol=1e-12)
    # the weighted errors (ε_i m_s)² are what the performance signal (14) of the ideal run adds up
    np.testing.assert_allclose(i["performance"][0, -1], np.sum(i["eps_ms"][0] ** 2, axis=0), rtol=1e-9)
    # the ideal run's parametric model holds: ζ = θ* φ
    np.testing.assert_allclose(i["zeta"][0], 0.1 * i["phi"][0, :, 0], atol=1e-9)


# --- robust options on an assumed modelling-error bound (cases.<case>.normalisation / dead_zone) ---------------

import pathlib  # noqa: E402

import pytest  # noqa: E402
import yaml  # noqa: E402
from scipy.signal import lfilter  # noqa: E402

from multiamc_core.config import ConfigError, load_config, parse_config  # noqa: E402
from multiamc_core.schemes import case_error_bounds  # noqa: E402
from multiamc_core.estimators import (ErrorBounds, delay_error_gain, delay_error_gains, noise_error_gain,  # noqa: E402
                                      noise_error_gains)
from multiamc_core.family import AffinePlantFamily  # noqa: E402
from multiamc_core.schemes import build_supervisor  # noqa: E402

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[3] / "config"
NORMALISED = {"cases.noisy.error_bound_delay": 1, "cases.noisy.normalisation": "delay_bound"}
DEAD_ZONE = {"cases.noisy.error_bound_delay": 1, "cases.noisy.error_bound_noise": 0.3,
             "cases.noisy.dead_zone": "relative"}
PLAIN = {"cases.noisy.normalisation": "fixed", "cases.noisy.dead_zone": "fixed"}  # the robust file without either option


def _delay_error(config, u, delay):
    """η(t) / θ* = (N_U/Λp)(z^-τ - 1) u at the estimator's step t (φ at t uses u up to t - 1)."""
    lam = config.estimator.filter_poly
    num = np.pad([config.family.num_slopes[0, 1]], (1, lam.size - 2))  # N_U = Ts⁴ z³ over Λp of degree 4
    shifted = np.concatenate([np.zeros(delay), u[:-delay]])
    return lfilter(num, lam, shifted - u)


def _nd(u, y, delta0):
    nd = np.zeros(u.size)
    for t in range(1, u.size):
        nd[t] = delta0 * nd[t - 1] + u[t - 1] ** 2 + y[t - 1] ** 2
    return nd


@pytest.mark.parametrize("delay", [1, 2])
def test_delay_gain_bounds_the_delay_error_and_is_tight(config, delay):
    est = config.estimator
    root = delay_error_gain(config.family.num_slopes[0], est.filter_poly, delay, est.delta0)
    rng = np.random.default_rng(delay)
    worst = 0.0
    for kind in ("white", "steps", "sine"):
        t = np.arange(800)
        u = {"white": rng.normal(size=t.size) * 50, "steps": 400.0 * (t % 300 == 100),
             "sine": 100 * np.sin(1.9 * 0.1 * t)}[kind]
        eta = _delay_error(config, u, delay)
        nd = _nd(u, np.zeros_like(u), est.delta0)
        assert np.all(eta**2 <= root**2 * nd * (1 + 1e-9) + 1e-18), kind
        worst = max(worst, np.max(np.abs(eta[nd > 0]) / np.sqrt(nd[nd > 0])))
    # the input matched to the bound (time-reversed, δ0-weighted g) attains it: Cauchy-Schwarz is tight
    h = lfilter(np.pad([config.family.num_slopes[0, 1]], (1, est.filter_poly.size - 2)), est.filter_poly,
                np.r_[1.0, np.zeros(1999)])
    g = np.concatenate([np.zeros(delay), h[:-delay]]) - h
    j = np.arange(1, 2000)
    matched = (g[1:] * est.delta0 ** -(j - 1.0))[::-1]  # u(t - j) ∝ g_j δ0^-(j-1), t = 2000
    u = np.r_[matched, 0.0]
    eta, nd = _delay_error(config, u, delay), _nd(u, np.zeros_like(u), est.delta0)
    assert abs(eta[-1]) / np.sqrt(nd[-1]) == pytest.approx(root, rel=1e-6)
    assert worst < root
    assert delay_error_gain(config.family.num_slopes[0], est.filter_poly, 0, est.delta0) == 0.0
    # per numerator of the family: N_0 = 0 (no θ-free term), N_1 = N_U
    np.testing.assert_array_equal(delay_error_gains(config.family, est.filter_poly, delay, est.delta0), [0.0, root])


def test_noise_gain_is_the_l1_norm(config):
    lam = config.estimator.filter_poly
    assert noise_error_gain(config.family.num_slopes[0], lam) == pytest.approx(1e-4 / 0.15**4, rel=1e-9)  # h > 0
    np.testing.assert_array_equal(noise_error_gains(config.family, lam), [0.0, noise_error_gain(config.family.num_slopes[0], lam)])


def test_defaults_keep_the_printed_law(config):
    for case in ("ideal", "noisy"):
        c = config.cases[case]
        assert (c.normalisation, c.dead_zone, c.error_bound_delay, c.error_bound_noise) == ("fixed", "fixed", 0, 0.0)
    assert build_supervisor(config, "multi-amc", ["ideal", "noisy"]).estimators.error_bounds is None


@pytest.mark.parametrize("overrides", [NORMALISED, DEAD_ZONE])
def test_ideal_runs_are_bit_identical_when_only_the_noisy_case_is_robust(overrides):
    base = load_config(CONFIG_DIR / "two_cart_robust.yaml", PLAIN)
    robust = load_config(CONFIG_DIR / "two_cart_robust.yaml", {**PLAIN, **overrides})
    for scheme in ("multi-amc", "amc", "appc"):
        a = simulate(base, scheme, [0.05, 0.3, 0.3], ["ideal", "ideal", "noisy"], [1, 2, 2], steps=400)
        b = simulate(robust, scheme, [0.05, 0.3, 0.3], ["ideal", "ideal", "noisy"], [1, 2, 2], steps=400)
        np.testing.assert_array_equal(a.y[:2], b.y[:2])
        np.testing.assert_array_equal(a.theta_sigma[:2], b.theta_sigma[:2])
        assert not np.array_equal(a.theta_sigma[2], b.theta_sigma[2])  # the noisy run does change


def test_derived_normalisation_bounds_the_delay_error_in_closed_loop():
    cfg = load_config(CONFIG_DIR / "two_cart_robust.yaml", {**PLAIN, **NORMALISED, "cases.noisy.noise_variance": 0.0})
    thetas = [0.05, 0.1, 0.2, 3.5]
    tr = simulate(cfg, "multi-amc", thetas, ["noisy"] * 4, [5, 6, 7, 8], record_internals=True)
    i = tr.internals
    est = cfg.estimator
    w = 3.5**2 * delay_error_gain(cfg.family.num_slopes[0], est.filter_poly, 1, est.delta0) ** 2  # θ̄ = U of Ω
    np.testing.assert_array_equal(build_supervisor(cfg, "multi-amc", ["noisy"]).estimators.error_bounds.nd_weight, [w])
    phi = i["phi"][..., 0]
    np.testing.assert_allclose(i["ms2"][:, 1:], 1 + phi[:, 1:] ** 2 + w * i["nd"][:, 1:], rtol=1e-12)
    theta = np.asarray(thetas)[:, None]
    eta = (i["zeta"] - theta * phi)[:, 1:]
    assert np.all(eta**2 <= w * i["nd"][:, 1:] * (theta / 3.5) ** 2 * (1 + 1e-9))  # |η| ≤ θ*√G √n_d
    assert np.max(np.abs(eta) / np.sqrt(i["ms2"][:, 1:])) <= 1.0  # hence |η|/m_s ≤ θ*/θ̄ ≤ 1
    assert np.max(np.abs(eta) / (theta * np.sqrt(w * i["nd"][:, 1:]) / 3.5)) > 0.2  # tight within 5x in closed loop


def test_relative_dead_zone_never_moves_an_estimate_away_from_a_theta_it_holds():
    """With θ* ∈ Ω_i and the derived threshold 2/(2 - Γ)·η̄_i, |θ* - θ_i| cannot grow (it does without)."""
    thetas = [0.05, 0.1, 0.2, 0.3]
    grew = {}
    for name, overrides in (("without", PLAIN), ("with", {**PLAIN, **DEAD_ZONE})):
        cfg = load_config(CONFIG_DIR / "two_cart_robust.yaml", overrides)
        tr = simulate(cfg, "multi-amc", thetas, ["noisy"] * 4, [9, 10, 11, 12], record_internals=True)
        est = tr.internals["estimates"][..., 0]
        growth = 0.0
        for r, th in enumerate(thetas):
            holds = (cfg.lower[:, 0] <= th) & (th <= cfg.upper[:, 0])
            dist = np.abs(th - est[r][:, holds])
            growth = max(growth, float(np.max(np.diff(dist, axis=0))))
        grew[name] = growth
    assert grew["without"] > 1e-3
    assert grew["with"] <= 1e-12


def test_relative_dead_zone_threshold_by_hand():
    cfg = load_config(CONFIG_DIR / "two_cart_robust.yaml", {**PLAIN, **DEAD_ZONE})
    sup = build_supervisor(cfg, "multi-amc", ["noisy", "ideal"])
    bounds = sup.estimators.error_bounds
    est = cfg.estimator
    root = delay_error_gain(cfg.family.num_slopes[0], est.filter_poly, 1, est.delta0)
    noise = noise_error_gain(cfg.family.num_slopes[0], est.filter_poly) * 0.3
    nd = np.array([4.0, 4.0])
    threshold = 2 / (2 - est.gain) * cfg.upper[:, 0] * (root * 2.0 + noise)  # η̄_i at n_d = 4, times 2/(2 - Γ)
    error = np.stack([threshold * 0.999, threshold * 1.001])  # run 0 (noisy): just inside, then outside
    step = np.ones((2, cfg.bank.size, 1))
    held = bounds.dead_zone(step, error[[0, 0]], nd, cfg.lower, cfg.upper, est.gain)
    np.testing.assert_array_equal(held[..., 0], [[0.0] * 7, [1.0] * 7])
    np.testing.assert_array_equal(bounds.dead_zone(step, error[[1, 1]], nd, cfg.lower, cfg.upper, est.gain), step)


def _robust_text(edit) -> str:
    doc = yaml.safe_load((CONFIG_DIR / "two_cart.yaml").read_text())
    edit(doc["/**"]["ros__parameters"]["cases"]["noisy"], doc["/**/supervisor"]["ros__parameters"])
    return yaml.safe_dump(doc, allow_unicode=True)


@pytest.mark.parametrize("field, edit, rule", [
    ("cases.noisy.normalisation", lambda c, s: c.update(normalisation="delay_bound"), "error_bound_delay >= 1"),
    ("cases.noisy.normalisation", lambda c, s: c.update(normalisation="big"), "one of fixed, delay_bound"),
    ("cases.noisy.dead_zone", lambda c, s: c.update(dead_zone="relative"), "error_bound_delay >= 1 or"),
    ("cases.noisy.dead_zone", lambda c, s: c.update(dead_zone="relative", error_bound_noise=0.3)
     or s["estimator"].update(gain=2.0), "gain < 2"),
    ("cases.noisy.error_bound_delay", lambda c, s: c.update(error_bound_delay=0.5), "whole"),
    ("cases.noisy.error_bound_noise", lambda c, s: c.update(error_bound_noise=-1.0), ">= 0"),
    ("estimator.delta0", lambda c, s: c.update(error_bound_delay=1) or s["estimator"].update(delta0=0.7), "squared largest root"),
])
def test_invalid_robust_fields_are_named(field, edit, rule):
    with pytest.raises(ConfigError) as err:
        parse_config(_robust_text(edit), "robust.yaml")
    assert err.value.field == field
    assert rule in str(err.value)


# --- the bounds for θ ∈ R^p: η = η_0 + Σ_j θ*_j η_j, |θ*_j| ≤ max(|L_j|, |U_j|) on the box ---------------------

MASS = {"cases.noisy.error_bound_delay": 1, "cases.noisy.normalisation": "delay_bound", "cases.noisy.noise_variance": 0.0}


def test_two_parameter_derived_normalisation_bounds_the_delay_error_in_closed_loop():
    cfg = load_config(CONFIG_DIR / "two_cart_mass_grid.yaml", MASS)
    est = cfg.estimator
    roots = delay_error_gains(cfg.family, est.filter_poly, 1, est.delta0)  # N_0 = N_1 = 0: only θ_2 carries an error
    assert roots[0] == roots[1] == 0.0 and roots[2] > 0
    assert roots[2] == delay_error_gain(cfg.family.num_slopes[1], est.filter_poly, 1, est.delta0)
    w = build_supervisor(cfg, "multi-amc", ["noisy"]).estimators.error_bounds.nd_weight[0]
    assert w == pytest.approx((2.0 * roots[2]) ** 2, rel=1e-15)  # θ̄_2 = U_2 of Ω = 2
    thetas = cfg.monte_carlo_thetas[[0, 2, 3, 5]]
    tr = simulate(cfg, "multi-amc", thetas, ["noisy"] * 4, [1, 2, 3, 4], steps=600, record_internals=True)
    i = tr.internals
    phi = i["phi"][:, 1:]
    np.testing.assert_allclose(i["ms2"][:, 1:], 1 + (phi**2).sum(axis=-1) + w * i["nd"][:, 1:], rtol=1e-12)
    eta = i["zeta"][:, 1:] - np.einsum("bkp,bp->bk", phi, thetas)
    bound = (np.abs(thetas) @ roots[1:])[:, None] * np.sqrt(i["nd"][:, 1:])  # Σ_j |θ*_j| √G_j √n_d
    assert np.all(np.abs(eta) <= bound * (1 + 1e-9) + 1e-15)
    assert np.max(np.abs(eta) / np.sqrt(i["ms2"][:, 1:])) <= 1.0
    assert np.max(np.abs(eta) / np.maximum(bound, 1e-300)) > 0.2  # not vacuous


def test_vector_bounds_weigh_each_numerator_with_its_parameter_bound():
    """η̄_i = Σ_j θ̄_ij (√G_j √n_d + ‖N_j/Λp‖₁ d0), θ̄_i0 = 1 for the θ-free N_0; w = (Σ_j θ̄_j √G_j)²."""
    ts = 0.1
    family = AffinePlantFamily(np.poly([1.0, 1.0, 1.0, 1.0]), np.array([[0, ts**2, -2 * ts**2, ts**2, 0], [0.0] * 5]),
                               np.array([0, 0.5 * ts**4, 0, 0, 0]), np.array([[0.0] * 5, [0, ts**4, 0, 0, 0]]),
                               np.array([-1.0, -3.0]), np.array([2.0, 1.0]), ("a", "b"), ("", ""))
    lam = np.poly([0.85] * 4)
    dg = delay_error_gains(family, lam, 1, 0.99)
    ng = noise_error_gains(family, lam)
    assert dg[0] == pytest.approx(0.5 * dg[2]) and dg[1] == 0.0 and ng[0] == pytest.approx(0.5 * ng[2])
    lower, upper = np.array([[-1.0, -3.0], [0.5, -1.0]]), np.array([[0.0, 0.0], [2.0, 1.0]])
    bounds = ErrorBounds(nd_weight=np.zeros(1), derived_nd=np.zeros(1, bool), delay_gain=dg[None], noise_gain=0.2 * ng[None],
                         relative=np.ones(1, bool))
    nd = np.array([9.0])
    bar = np.array([[1.0, 1.0, 3.0], [1.0, 2.0, 1.0]])  # max(|L|, |U|) per box, leading 1 for N_0
    np.testing.assert_allclose(bounds.bound(nd, lower, upper)[0], bar @ (dg * 3.0 + 0.2 * ng), rtol=1e-14)
    step = np.ones((1, 2, 2))
    error = 2 / (2 - 1.5) * bounds.bound(nd, lower, upper) * np.array([[0.99, 1.01]])
    held = bounds.dead_zone(step, error, nd, lower, upper, np.array([0.5, 1.5]))  # γ = the largest entry of Γ
    np.testing.assert_array_equal(held, [[[0.0, 0.0], [1.0, 1.0]]])


def test_case_error_bounds_sum_the_components_over_every_box():
    cfg = load_config(CONFIG_DIR / "two_cart_mass_grid.yaml", MASS)
    est = cfg.estimator
    dg = delay_error_gains(cfg.family, est.filter_poly, 1, est.delta0)
    bounds = case_error_bounds(cfg, ["ideal", "noisy"], cfg.lower, cfg.upper)
    theta_bar = np.maximum(np.abs(cfg.lower), np.abs(cfg.upper)).max(axis=0)
    assert bounds.nd_weight[0] == est.nd_weight and bounds.derived_nd.tolist() == [False, True]
    assert bounds.nd_weight[1] == pytest.approx(float(theta_bar @ dg[1:]) ** 2, rel=1e-14)
    np.testing.assert_array_equal(bounds.terms, [2])  # only N_2 is non-zero


def test_relative_dead_zone_needs_every_gain_entry_below_two():
    over = {"cases.noisy.error_bound_noise": 0.3, "cases.noisy.dead_zone": "relative"}
    with pytest.raises(ConfigError) as err:
        load_config(CONFIG_DIR / "two_cart_mass_grid.yaml", over)  # Γ = diag(100, 2)
    assert err.value.field == "cases.noisy.dead_zone" and "gain < 2" in str(err.value)
    cfg = load_config(CONFIG_DIR / "two_cart_mass_grid.yaml", {**over, "estimator.gain": [1.5, 0.5]})
    assert cfg.cases["noisy"].dead_zone == "relative"
    tr = simulate(cfg, "multi-amc", cfg.monte_carlo_thetas[[2]], ["noisy"], [3], steps=200)
    assert np.all(np.isfinite(tr.theta_sigma))
