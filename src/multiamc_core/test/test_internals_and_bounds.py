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
    assert i["eps_ms"].shape == (2, 300, config.bank.size) and i["phi"].shape == (2, 300)
    np.testing.assert_array_equal(i["estimates"][np.arange(2)[:, None], np.arange(300), rec.sigma], rec.theta_sigma)
    # m_s² = 1 + φ² (n_d weight 0 in the default file); ε_i m_s = (ζ - θ_i(t-1) φ)/m_s
    np.testing.assert_allclose(i["ms2"][:, 1:], 1 + i["phi"][:, 1:] ** 2)
    before = i["estimates"][:, :-1]
    expected = (i["zeta"][:, 1:, None] - before * i["phi"][:, 1:, None]) / np.sqrt(i["ms2"][:, 1:, None])
    np.testing.assert_allclose(i["eps_ms"][:, 1:], expected, rtol=1e-9, atol=1e-12)
    # the weighted errors (ε_i m_s)² are what the performance signal (14) of the ideal run adds up
    np.testing.assert_allclose(i["performance"][0, -1], np.sum(i["eps_ms"][0] ** 2, axis=0), rtol=1e-9)
    # the ideal run's parametric model holds: ζ = θ* φ
    np.testing.assert_allclose(i["zeta"][0], 0.1 * i["phi"][0], atol=1e-9)
