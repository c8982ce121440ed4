"""θ ∈ R^p: the affine family from YAML, boxes, the product mixer, vector estimators, the p = 2 example."""
import pathlib

import numpy as np
import pytest
import yaml

from multiamc_core.config import ConfigError, load_config, parse_config
from multiamc_core.design import SingularDesignError, closed_loop
from multiamc_core.estimators import EstimatorSettings, GradientEstimators, RegressorFilters
from multiamc_core.family import AffinePlantFamily, TwoCart, TwoCartMass
from multiamc_core.mixer import Mixer
from multiamc_core.multicontroller import MixingMulticontroller, PolePlacementController
from multiamc_core.simulation import make_plant, simulate
from multiamc_core.verification import verify_bank
from script_loading import load_script

ROOT = pathlib.Path(__file__).resolve().parents[3]
MASS = ROOT / "config" / "two_cart_mass_grid.yaml"  # the hand-made 12-box bank (3 × 4 grid)


@pytest.fixture(scope="module")
def mass():
    return load_config(MASS)


def _mutated(path, edit) -> str:
    doc = yaml.safe_load(path.read_text())
    edit(doc["/**"]["ros__parameters"], doc)
    return yaml.safe_dump(doc, allow_unicode=True)


def _as_affine_tf(g, doc):
    """Replace the physical model of the mass example by the same family written as coefficients."""
    ts = g["sample_time"]
    g["plant_model"] = {
        "model": "affine_tf",
        "parameters": {"names": ["a", "b"], "units": ["1/s²", "1/(kg s²)"]},
        "denominator": {"d0": [1.0, -4.0, 6.0, -4.0, 1.0], "d1": [ts**2, -2 * ts**2, ts**2, 0.0], "d2": [0.0]},
        "numerator": {"n0": [0.0], "n1": [0.0], "n2": [ts**4, 0.0, 0.0, 0.0]},
        "omega": {"lower": [0.15, 0.05], "upper": [3.0, 2.0]},
    }
    doc["/**/plant"]["ros__parameters"].pop("initial_state_range")


# --- the family ---------------------------------------------------------------------------------

def test_mass_family_with_equal_masses_is_the_stiffness_family():
    ts, big_m = 0.1, 1.3
    one = TwoCart(big_m, 0.0, ts, (0.04, 3.5)).family()
    two = TwoCartMass(big_m, ts, (0.1, 1.0), (0.5, 2.0), (0.0, 0.0), (9.0, 9.0)).family()
    for k in (0.05, 0.5, 2.0):
        theta = np.array([2 * k / big_m, k / big_m**2])  # m2 = m1 = M
        np.testing.assert_allclose(two.denominator(theta), one.denominator([k]) / big_m**2, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(two.numerator(theta), one.numerator([k]) / big_m**2, rtol=1e-12, atol=1e-18)


def test_physical_ranges_map_into_omega_and_back(mass):
    plant = mass.plant
    k, m2 = np.meshgrid(np.linspace(0.1, 1.0, 7), np.linspace(0.5, 2.0, 7))
    theta = plant.to_theta(k, m2)
    assert np.all(theta >= mass.family.lower) and np.all(theta <= mass.family.upper)
    back_k, back_m2 = plant.to_physical(theta)
    np.testing.assert_allclose(back_k, k, rtol=1e-12)
    np.testing.assert_allclose(back_m2, m2, rtol=1e-12)
    assert np.isnan(plant.to_physical([0.15, 2.0])[0])  # θ_1/θ_2 < m1: no positive m2


def test_affine_tf_file_gives_the_same_family_and_bank(mass):
    generic = parse_config(_mutated(MASS, _as_affine_tf), "generic.yaml")
    theta = np.array([[0.3, 0.2], [2.0, 1.1]])
    np.testing.assert_allclose(generic.family.denominator(theta), mass.family.denominator(theta), atol=1e-15)
    np.testing.assert_allclose(generic.family.numerator(theta), mass.family.numerator(theta), atol=1e-18)
    np.testing.assert_allclose(generic.bank.numerators, mass.bank.numerators, rtol=1e-9)
    assert generic.parameter_names == ("a", "b") and generic.initial_state_range == 0.0
    # no physical model: the plant starts at rest
    assert np.all(make_plant(generic, theta, ["ideal"] * 2, [1, 2]).past_outputs == 0)
    assert generic.output_unit == "" and mass.output_unit == "m"  # none given; the two carts' positions


def test_affine_tf_output_unit_is_read_and_checked():
    def with_unit(unit):
        def edit(g, doc):
            _as_affine_tf(g, doc)
            g["plant_model"]["output_unit"] = unit
        return edit
    assert parse_config(_mutated(MASS, with_unit("rad")), "generic.yaml").output_unit == "rad"
    with pytest.raises(ConfigError, match=r"plant_model.output_unit: must be a unit string \(e.g. m, rad, V\), "
                                          r"got 3"):
        parse_config(_mutated(MASS, with_unit(3)), "generic.yaml")


# --- configuration errors ------------------------------------------------------------------------

def _set(path, value):
    def edit(g, doc):
        *parents, leaf = path.split(".")
        node = g
        for part in parents:
            node = node[part]
        node[leaf] = value
    return edit


def _generic_then(edit):
    def both(g, doc):
        _as_affine_tf(g, doc)
        edit(g, doc)
    return both


@pytest.mark.parametrize("edit, field, rule", [
    (_set("plant_model.omega.lower", [0.15, 0.05, 0.1]), "plant_model.omega.lower", "2 entries"),
    (_set("plant_model.parameters.units", ["1/s²"]), "plant_model.parameters.units", "p = 2"),
    (_set("plant_model.denominator", {"d0": [1.0, -4.0, 6.0, -4.0, 1.0], "d1": [0.01, -0.02, 0.01, 0.0]}),
     "plant_model.denominator", "d0..d2"),
    (_set("plant_model.numerator.n1", [1.0, 0.0, 0.0, 0.0, 0.0]), "plant_model.numerator.n1", "strictly proper"),
    (_set("plant_model.denominator.d2", [-1.0, 0.0, 0.0, 0.0, 0.0]), "plant_model.denominator",
     "leading coefficient of D0(z, θ) vanishes"),
    (_set("plant_model.numerator.n0", [-1e-5, 0.0, 0.0, 0.0]), "plant_model.numerator", "identically zero"),  # θ_2 = 0.1
])
def test_affine_tf_errors_name_the_field(edit, field, rule):
    with pytest.raises(ConfigError) as err:
        parse_config(_mutated(MASS, _generic_then(edit)), "generic.yaml")
    assert err.value.field == field and rule in str(err.value)


@pytest.mark.parametrize("edit, field, rule", [
    (_set("subsets.lower.c3", [0.15, 0.2754, 0.1]), "subsets.lower.c3", "2 entries"),
    (_set("bank.nominal.c1", [0.251]), "bank.nominal.c1", "2 entries"),
    (_set("scenario.theta", 0.5), "scenario.theta", "list"),
    (_set("scenario.theta", [0.3, 0.4]), "scenario.theta", "no physical plant"),
    (_set("scenario.theta", [0.3, 2.5]), "scenario.theta", "inside Ω"),
    (_set("plant_model.omega.upper", [2.0, 2.0]), "plant_model.omega.upper", "image of the physical ranges"),
    (_set("subsets.upper.c4", [0.473, 1.5]), "subsets", "do not cover Ω"),
    (_set("supervisor_gain", None), "supervisor_gain", "unknown"),
])
def test_p2_errors_name_the_field(edit, field, rule):
    with pytest.raises(ConfigError) as err:
        parse_config(_mutated(MASS, edit), "mass.yaml")
    assert err.value.field == field and rule in str(err.value)


def test_theta_override_is_a_list_for_p2(mass):
    cfg = load_config(MASS, {"scenario.theta": [1.0, 0.5]})
    np.testing.assert_array_equal(cfg.theta, [1.0, 0.5])
    assert cfg.parameter_count == 2 and cfg.theta.shape == (2,)


# --- boxes, mixer, design --------------------------------------------------------------------------

def test_projection_onto_boxes_is_the_coordinate_wise_clip(mass):
    settings = EstimatorSettings(gain=np.array([5e3, 50.0]), delta0=0.99, nd_weight=0.0,
                                 filter_poly=mass.estimator.filter_poly)
    est = GradientEstimators(mass.family, settings, mass.lower, mass.upper, mass.initial_estimates, 3)
    plant = make_plant(mass, [[0.15, 0.05], [1.0, 0.5], [3.0, 2.0]], ["ideal"] * 3, [0, 1, 2])
    est.reset(plant.past_outputs)
    rng = np.random.default_rng(1)
    u_prev, saw_clip = np.zeros(3), False
    for k in range(300):
        y = plant.measure()
        est.step(y, u_prev, update=k > 0)
        assert est.theta.shape == (3, 12, 2)
        assert np.all(est.theta >= mass.lower) and np.all(est.theta <= mass.upper)
        saw_clip |= k > 0 and bool(np.any(est.theta == mass.lower) | np.any(est.theta == mass.upper))
        u_prev = rng.normal(scale=5.0, size=3)
        plant.actuate(u_prev)
    assert saw_clip  # the large gain drives estimates onto their boxes' faces


def test_one_projected_step_equals_the_clipped_gradient_step(mass):
    family = mass.family
    settings = EstimatorSettings(gain=np.array([1e4, 1e3]), delta0=0.99, nd_weight=0.0,
                                 filter_poly=mass.estimator.filter_poly)
    est = GradientEstimators(family, settings, mass.lower, mass.upper, mass.initial_estimates, 1)
    reference = RegressorFilters(family, settings.filter_poly, 1)
    past = np.array([[0.3, -0.2, 0.1, 0.4]])
    est.reset(past)
    reference.reset(past)
    est.step(np.array([0.5]), np.array([0.0]), update=False)
    reference.step(np.array([0.5]), np.array([0.0]))
    theta0 = est.theta[0].copy()
    est.step(np.array([2.0]), np.array([30.0]))
    zeta, phi = reference.step(np.array([2.0]), np.array([30.0]))
    ms2 = 1 + phi[0] @ phi[0]
    eps = (zeta[0] - theta0 @ phi[0]) / ms2
    expected = np.clip(theta0 + settings.gain * eps[:, None] * phi[0], mass.lower, mass.upper)
    np.testing.assert_allclose(est.theta[0], expected, rtol=1e-12, atol=1e-15)
    assert np.any(expected != theta0 + settings.gain * eps[:, None] * phi[0])  # the clip acted


def test_2d_mixer_is_admissible_everywhere(mass):
    mixer = Mixer(mass.lower, mass.upper)
    rng = np.random.default_rng(0)
    theta = rng.uniform(mass.family.lower - 0.2, mass.family.upper + 0.2, size=(4000, 2))
    edges = np.array([[0.15, 0.05], [3.0, 2.0], [0.15, 2.0], [3.0, 0.05], [0.15, 0.12], [0.4, 0.05], [3.0, 1.0],
                      [0.4, 2.0]])
    theta = np.concatenate([theta, edges])
    beta = mixer.weights(theta)
    assert beta.shape == (len(theta), 12)
    assert np.all(np.isfinite(beta)) and np.all(beta >= 0)
    np.testing.assert_allclose(beta.sum(axis=-1), 1.0, atol=1e-12)
    clipped = np.clip(theta, mass.family.lower, mass.family.upper)
    inside = np.all((clipped[:, None] >= mass.lower) & (clipped[:, None] <= mass.upper), axis=-1)
    assert np.all(beta[~inside] == 0)


def test_2d_mixer_at_the_corners_and_edges_of_omega(mass):
    beta = Mixer(mass.lower, mass.upper).weights(np.array([
        [0.15, 0.05], [3.0, 2.0],   # corners: Ω_1 and Ω_12 alone
        [0.15, 0.12],               # left edge, θ_2 in the overlap of Ω_1 and Ω_2
        [0.4, 0.05],                # bottom edge, θ_1 in the overlap of Ω_1 and Ω_5
        [0.3, 0.2],                 # interior of Ω_2 only
        [0.375, 0.125],             # interior overlap of Ω_1, Ω_2, Ω_5, Ω_6
    ]))
    np.testing.assert_array_equal(beta[0], np.eye(12)[0])
    np.testing.assert_array_equal(beta[1], np.eye(12)[11])
    np.testing.assert_array_equal(beta[2], (np.eye(12)[0] + np.eye(12)[1]) / 2)
    np.testing.assert_array_equal(beta[3], (np.eye(12)[0] + np.eye(12)[4]) / 2)
    np.testing.assert_array_equal(beta[4], np.eye(12)[1])
    assert set(np.flatnonzero(beta[5])) == {0, 1, 4, 5}


def test_sylvester_at_vector_theta_places_every_candidate_at_a_star(mass):
    nominal = np.array([[0.251, 0.0806], [0.251, 0.188], [0.251, 0.472], [0.251, 1.12], [0.629, 0.0806],
                        [0.629, 0.188], [0.629, 0.472], [0.629, 1.12], [1.6, 0.0806], [1.6, 0.188], [1.6, 0.472],
                        [1.6, 1.12]])
    char = closed_loop(mass.family, nominal, mass.bank.denominators, mass.bank.numerators)
    np.testing.assert_allclose(char, np.broadcast_to(np.poly(np.full(7, 0.85)), char.shape), rtol=0, atol=1e-9)


def test_appc_coprimeness_lost_on_omega_is_named():
    # D0 = z² + θ_1 z, N0 = z - θ_2: a common root where θ_2 = 0 or θ_2 = -θ_1, which Ω crosses
    family = AffinePlantFamily(np.array([1.0, 0.0, 0.0]), np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]),
                               np.array([0.0, 1.0, 0.0]), np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
                               np.array([0.1, -0.5]), np.array([1.0, 0.5]), ("a", "b"), ("-", "-"))
    with pytest.raises(SingularDesignError, match="singular"):
        PolePlacementController(family, np.poly([0.5, 0.5, 0.5]), 1, (21, 21))
    regular = AffinePlantFamily(family.den_base, family.den_slopes, family.num_base, family.num_slopes,
                                np.array([0.1, 0.2]), np.array([1.0, 0.5]), ("a", "b"), ("-", "-"))
    law = PolePlacementController(regular, np.poly([0.5, 0.5, 0.5]), 2, (21, 21))
    assert np.all(np.isfinite(law.step(np.array([0.1, -0.2]), np.array([[0.5, 0.3], [0.2, 0.4]]))))



def test_appc_refuses_one_parameter_where_the_numerator_vanishes_near_omega():
    # the two carts' N0 = θ Ts⁴ z³ vanishes at θ = 0: within 1e-3 of Ω = [0.0005, 3.5], not of [0.04, 3.5]
    target = np.poly(np.full(7, 0.85))
    with pytest.raises(SingularDesignError, match=r"singular at θ = \(-?0\), within the estimates' range Ω = \[0.0005, 3.5\]"):
        PolePlacementController(TwoCart(1.0, 0.0, 0.1, (0.0005, 3.5)).family(), target, 1)
    PolePlacementController(TwoCart(1.0, 0.0, 0.1, (0.04, 3.5)).family(), target, 1)

# --- estimation, verification, Theorem 2 -------------------------------------------------------------

def test_vector_estimator_converges_under_persistent_excitation(mass):
    theta_star = np.array([[1.0, 0.5], [0.375, 0.125]])
    plant = make_plant(mass, theta_star, ["ideal"] * 2, [3, 4])
    est = GradientEstimators(mass.family, mass.estimator, mass.family.lower[None], mass.family.upper[None],
                             ((mass.family.lower + mass.family.upper) / 2)[None], 2)
    est.reset(plant.past_outputs)
    # each plant in closed loop with the candidate of a box that holds it (C_7, C_6), plus a white
    # dither: persistently exciting
    bank = MixingMulticontroller(mass.bank, 2)
    beta = np.eye(12)[[6, 5]]
    rng = np.random.default_rng(7)
    u_prev = np.zeros(2)
    for k in range(20000):
        y = plant.measure()
        est.step(y, u_prev, update=k > 0)
        u_prev = bank.step(y, beta) + rng.normal(size=2)
        plant.actuate(u_prev)
    np.testing.assert_allclose(est.theta[:, 0], theta_star, rtol=1e-3)


def test_verify_bank_passes_on_the_p2_file(mass, capsys):
    report = verify_bank(mass)
    assert report.ok and report.covers and report.c2_holds
    assert not report.single_candidate_suffices  # Ω is too wide for one candidate
    assert all(c.subset_fraction == 1.0 for c in report.candidates)
    assert report.c2_worst_root < 1 and report.c2_worst_theta.shape == (2,)
    script = load_script("verify_bank")
    assert script.main([str(MASS)]) == 0
    out = capsys.readouterr().out
    assert "\nPASS" in out and "One candidate for all of Ω: no" in out and "C12" in out
    with pytest.raises(SystemExit):
        script.main([str(MASS), "--propose"])
    assert "1-D only" in capsys.readouterr().err


def test_monte_carlo_script_takes_vector_thetas(tmp_path, capsys, monkeypatch):
    import json
    monkeypatch.chdir(ROOT)
    out = tmp_path / "rows.json"
    status = load_script("monte_carlo").main(["--config", str(MASS), "--thetas", "1.0,0.5;0.375,0.125", "--runs", "2",
                                          "--case", "ideal", "--no-progress", "--json", str(out)])
    assert status == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["theta"] for r in rows[::3]] == [[1.0, 0.5], [0.375, 0.125]]
    assert "(0.375, 0.125)" in capsys.readouterr().out


THEOREM_2_POINTS = [  # (k, m2): inside one box, and in overlaps of two and of four boxes
    (0.1, 0.5), (0.27, 2.0), (0.37, 1.1), (0.14, 0.5)]


@pytest.mark.parametrize("scheme", ["multi-amc", "amc", "appc"])
def test_theorem_2_ideal_case_on_the_p2_example(mass, scheme):
    theta = mass.plant.to_theta(*np.array(THEOREM_2_POINTS).T)
    boxes = np.all((theta[:, None] >= mass.lower) & (theta[:, None] <= mass.upper), axis=-1).sum(axis=-1)
    assert set(boxes.tolist()) >= {1, 2, 4}
    grid = np.concatenate([theta, mass.monte_carlo_thetas])
    tr = simulate(mass, scheme, grid, ["ideal"] * len(grid), list(range(len(grid))), steps=3000)
    assert not tr.diverged.any()  # no run diverges, on the test points and on the Monte Carlo grid
    e = tr.y[:len(theta), -150:] - tr.y_ref[:len(theta), -150:]
    amplitude = mass.reference_high - mass.reference_low
    assert np.all(np.sqrt(np.mean(e**2, axis=-1)) < 1e-3 * amplitude)


def test_one_parameter_affine_tf_reproduces_the_two_cart_bank_check():
    """The paper's family written as coefficients (p = 1) gives the two-cart file's bank and intervals."""
    base = ROOT / "config" / "two_cart.yaml"
    physical = load_config(base)
    family = physical.family

    def generic(g, doc):
        g["plant_model"] = {
            "model": "affine_tf",
            "parameters": {"names": ["k"], "units": ["N/m"]},
            "denominator": {"d0": family.den_base.tolist(), "d1": family.den_slopes[0].tolist()},
            "numerator": {"n0": [0.0], "n1": family.num_slopes[0].tolist()},
            "omega": {"lower": [0.04], "upper": [3.5]},
        }
        doc["/**/plant"]["ros__parameters"].pop("initial_state_range")

    config = parse_config(_mutated(base, generic), "generic.yaml")
    np.testing.assert_array_equal(config.bank.numerators, physical.bank.numerators)
    ours, theirs = verify_bank(config), verify_bank(physical)
    assert [c.region_stable.tolist() for c in ours.candidates] == [c.region_stable.tolist() for c in theirs.candidates]
    assert ours.c2_worst_root == theirs.c2_worst_root and ours.ok


# --- node-scoped parse (each node reads the shared section and its own, from flat ROS parameters) -------------

def _flat(tree, prefix=""):
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


@pytest.mark.parametrize("name", ["two_cart", "two_cart_robust", "paper_as_printed", "two_cart_mass", "two_cart_mass_grid", "two_cart_designed"])
def test_each_node_parses_its_own_parameters(name):
    from multiamc_core.config import parse_sections, split_parameters
    path = ROOT / "config" / f"{name}.yaml"
    full = load_config(path)
    doc = yaml.safe_load(path.read_text())
    p = full.parameter_count
    for node in ("plant", "supervisor", "controller"):
        flat = _flat({**doc["/**"]["ros__parameters"], **doc[f"/**/{node}"]["ros__parameters"]})
        cfg = parse_sections(split_parameters(flat, node), f"{node} parameters", node=node)
        np.testing.assert_array_equal(cfg.lower, full.lower)
        np.testing.assert_array_equal(cfg.bank.numerators, full.bank.numerators)
        np.testing.assert_array_equal(cfg.theta, full.theta)
        assert (cfg.initial_state_range is None) == (node != "plant")
        assert (cfg.estimator is None) == (node != "supervisor")
        assert (cfg.appc_target_theta is None) == (node != "controller")
        if node == "supervisor":
            assert cfg.initial_estimates.shape == (full.bank.size, p) and cfg.amc_initial_estimate.shape == (p,)
            np.testing.assert_array_equal(np.atleast_1d(cfg.estimator.gain), np.atleast_1d(full.estimator.gain))
        if node == "controller":
            assert cfg.appc_target_theta.shape == (p,)
