"""The edge-theorem certificate: exact edge crossings, agreement with dense sampling, a pocket the grid misses."""
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from multiamc_core.certificate import box_edges, certify, edge_crossings, first_outside, prove, roots_inside
from multiamc_core.config import load_config
from multiamc_core.design import SingularDesignError, closed_loop, design_bank
from multiamc_core.family import AffinePlantFamily, box_vertices
from multiamc_core.polynomials import max_root_modulus
from multiamc_core.verification import grid_roots


def test_edge_crossings_of_a_moving_real_root():
    # (1 - λ)(z - 0.5) + λ(z + 0.5) = z - 0.5 + λ: its root 0.5 - λ is on |z| = 0.3 at λ = 0.2 and 0.8
    assert edge_crossings([1, -0.5], [1, 0.5], 0.3) == pytest.approx([0.2, 0.8], abs=1e-12)
    assert edge_crossings([1, -0.5], [1, 0.5], 0.6).size == 0


def test_edge_crossings_inside_the_circle_and_on_the_real_axis():
    # z² + 0.81(1 - 2λ): roots ±j·0.9·√(1 - 2λ) for λ < 1/2 (on |z| = 0.5 at ω = ±π/2), ±0.9·√(2λ - 1) after (at
    # ω = 0 and π at once): |z| = 0.5 where 0.81·|1 - 2λ| = 0.25
    expected = [(1 - 0.25 / 0.81) / 2] + [(1 + 0.25 / 0.81) / 2] * 2
    assert edge_crossings([1, 0, 0.81], [1, 0, -0.81], 0.5) == pytest.approx(expected, abs=1e-10)
    assert edge_crossings([1, 0, 0.81], [1, 0, -0.81], 0.95).size == 0


def test_edge_crossings_need_no_eigenvalue_solver(shipped, monkeypatch):
    """The verdict must be the same on every CPU and BLAS build: no LAPACK call decides it. On the shipped
    two-cart bank's (5, 6) overlap, the colleague-matrix roots once found a crossing that does not exist on one
    machine and not on another; dense sampling along every edge of its blend hull agrees with the verdict."""
    from multiamc_core.blend_certificate import arrangement_cells, hull_generators
    config = shipped[0]
    hulls = [hull_generators(config.family, config.bank, cell)
             for cell in arrangement_cells(config.lower, config.upper, config.family.lower, config.family.upper)]
    lam = np.linspace(0, 1, 2001)[:, None]
    sampled = [[max_root_modulus((1 - lam) * g[i] + lam * g[j]).max() for j in range(i + 1, len(g))]
               for g in hulls for i in range(len(g))]

    def no_lapack(*args, **kwargs):
        raise AssertionError("an eigenvalue solver was called")
    monkeypatch.setattr(np.linalg, "eigvals", no_lapack)
    monkeypatch.setattr(np.linalg, "eig", no_lapack)
    verdicts = [[edge_crossings(g[i], g[j], 1.0).size for j in range(i + 1, len(g))]
                for g in hulls for i in range(len(g))]
    assert sum(map(len, verdicts)) == 6 * len(hulls) > 0
    for found, worst in zip(verdicts, sampled):
        for crossings, modulus in zip(found, worst):
            assert (crossings > 0) == (modulus >= 1)


@settings(max_examples=80, deadline=None)
@given(moduli=st.lists(st.floats(0.05, 1.5), min_size=1, max_size=6), angles=st.lists(st.floats(0, np.pi), min_size=6,
       max_size=6), rho=st.floats(0.3, 1.2))
def test_roots_inside_agrees_with_the_roots_away_from_the_circle(moduli, angles, rho):
    roots = np.concatenate([[m * np.exp(1j * a), m * np.exp(-1j * a)] for m, a in zip(moduli, angles)])
    p = np.poly(roots).real
    computed = np.abs(np.roots(p))  # a multiple root of the intended ones may split in p's rounded coefficients
    assume(np.all(np.abs(computed - rho) > 1e-6) and np.all(computed < rho) == np.all(np.abs(roots) < rho))
    assert roots_inside(p, rho) == bool(np.all(np.abs(roots) < rho))
    assert roots_inside(-p, rho) == roots_inside(p, rho)


def test_a_vertex_root_next_to_the_radius_is_decided_exactly_not_by_the_solvers_last_bits():
    rho = 0.95
    below, on = np.array([[1.0, -np.nextafter(rho, 0)]]), np.array([[1.0, -rho]])  # z - 0.95⁻ and z - 0.95
    # whatever a solver on some machine returns for them, within 1e-12 of the truth:
    for reported in (rho - 1e-12, rho, rho + 1e-12):
        assert first_outside(below, np.array([reported]), rho) is None
        assert first_outside(on, np.array([reported]), rho) == 0
    assert first_outside(below, np.array([rho + 1e-3]), rho) == 0  # far from ρ the floats decide


def test_box_edges_join_corners_that_differ_in_one_coordinate():
    corners = box_vertices([0, 0, 0], [1, 2, 3])
    edges = box_edges(3)
    assert len(edges) == 12 and len(set(edges)) == 12
    for i, j in edges:
        assert np.count_nonzero(corners[i] != corners[j]) == 1


def _pocket_family():
    """p = 1: D0(z, θ) = (1 - θ) a(z) + θ b(z) with the closed loop D0 itself (S = 0): a narrow unstable pocket."""
    a = np.array([1.0, -1.616307306, 0.913807649, -0.182405791])
    b = np.array([1.0, 1.792481824, 1.085983482, 0.222417309])
    num = np.array([0.0, 0.0, 0.0, 1e-3])
    return AffinePlantFamily(a, (b - a)[None], np.zeros(4), num[None], np.array([0.0]), np.array([1.0]), ("θ",), ("",))


def test_an_unstable_pocket_between_grid_points_is_found():
    family = _pocket_family()
    r, s = np.array([1.0]), np.array([0.0])
    worst = grid_roots(family, r, s, [0.0], [1.0], (41,))[1].max()
    assert worst < 1  # the 41-point grid passes the box
    cert = certify(family, r, s, [0.0], [1.0])
    assert cert.margin is None and not cert.certified
    assert cert.witness_root > 1
    assert not np.any(np.isclose(cert.witness[0], np.linspace(0, 1, 41), atol=1e-3))  # between grid points
    # the witness is genuine: the loop there has a root outside the unit circle
    assert max_root_modulus(closed_loop(family, cert.witness[None], r, s))[0] > 1


@pytest.fixture(scope="module")
def shipped():
    return [load_config(f"config/{name}.yaml") for name in ("two_cart", "two_cart_mass")]


def test_certificate_and_grid_agree_on_the_shipped_banks(shipped, monkeypatch):
    for config in shipped:
        points = (201,) if config.parameter_count == 1 else (21, 21)
        for i in range(config.bank.size):
            r, s = config.bank.denominators[i], config.bank.numerators[i]
            lo, hi = config.lower[i], config.upper[i]
            cert = certify(config.family, r, s, lo, hi)
            worst = grid_roots(config.family, r, s, lo, hi, points)[1].max()
            assert cert.certified == (worst < 1)
            if cert.certified:  # the proven radius bounds every sample and exceeds the grid's worst by little
                assert worst <= cert.margin <= worst + 2e-3


@st.composite
def families(draw):
    """A random θ-affine family of order n = 2..3 with p = 1..2, a candidate, a box and a requested radius."""
    p, n = draw(st.integers(1, 2)), draw(st.integers(2, 3))
    coefficient = st.floats(-1.0, 1.0, allow_nan=False)
    roots = draw(st.lists(st.floats(-1.2, 1.2), min_size=n, max_size=n))
    den_base = np.poly(roots)
    den_slopes = np.array([[0.0] + draw(st.lists(coefficient, min_size=n, max_size=n)) for _ in range(p)]) * 0.3
    num_base = np.array([0.0] * n + [draw(st.floats(0.05, 1.0))])
    num_slopes = np.array([[0.0] + draw(st.lists(coefficient, min_size=n, max_size=n)) for _ in range(p)]) * 0.1
    lower = np.array(draw(st.lists(st.floats(-1.0, 0.5), min_size=p, max_size=p)))
    upper = lower + np.array(draw(st.lists(st.floats(0.05, 1.0), min_size=p, max_size=p)))
    family = AffinePlantFamily(den_base, den_slopes, num_base, num_slopes, lower, upper,
                               tuple(f"t{j}" for j in range(p)), ("",) * p)
    weight = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=p, max_size=p)))
    nominal = lower + weight * (upper - lower)
    pole = draw(st.floats(0.3, 0.8))
    return family, nominal, pole, draw(st.floats(0.85, 1.0))


def _candidate(family, nominal, pole):
    """(R, S) of the candidate designed at ``nominal``; the example is skipped where that is singular or huge."""
    try:
        bank = design_bank(family, nominal[None], pole)
    except SingularDesignError:
        assume(False)
    r, s = bank.denominators[0], bank.numerators[0]
    assume(np.all(np.isfinite(r)) and np.all(np.isfinite(s)) and np.abs(s).max() < 1e6)
    return r, s


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=families(), seed=st.integers(0, 2 ** 16))
def test_certified_means_no_sample_exceeds_and_refused_means_the_witness_does(case, seed):
    family, nominal, pole, requested = case
    r, s = _candidate(family, nominal, pole)
    cert = certify(family, r, s, family.lower, family.upper, requested)
    rng = np.random.default_rng(seed)
    p = family.parameter_count
    samples = family.lower + rng.random((400, p)) * (family.upper - family.lower)
    samples = np.concatenate([samples, box_vertices(family.lower, family.upper)])
    roots = max_root_modulus(closed_loop(family, samples, r, s))
    if cert.certified:
        assert roots.max() <= cert.margin + 1e-9
        assert prove(family, r, s, family.lower, family.upper, requested)[0]
    else:
        assert cert.witness is not None
        assert np.all(cert.witness >= family.lower - 1e-12) and np.all(cert.witness <= family.upper + 1e-12)
        assert cert.witness_root >= requested - 1e-6
    if cert.margin is not None:
        assert roots.max() <= cert.margin + 1e-9  # whatever was requested, a proven radius bounds every sample


@settings(max_examples=25, deadline=None)
@given(case=families())
def test_a_delay_only_adds_to_the_margin_checked(case):
    family, nominal, pole, _ = case
    r, s = _candidate(family, nominal, pole)
    both = certify(family, r, s, family.lower, family.upper, 1.0, (0, 1))
    alone = [certify(family, r, s, family.lower, family.upper, 1.0, (tau,)) for tau in (0, 1)]
    if both.margin is not None:
        assert all(a.margin is not None and a.margin <= both.margin + 1e-12 for a in alone)
        worst = max(a.margin for a in alone)
        assert both.margin == pytest.approx(worst, abs=2e-4)
    else:
        assert any(a.margin is None for a in alone)
