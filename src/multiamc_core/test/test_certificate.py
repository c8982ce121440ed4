"""The edge-theorem certificate: exact edge crossings, agreement with dense sampling, a pocket the grid misses."""
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from multiamc_core.certificate import (box_edges, certify, edge_crossings, exact_closed_loop, first_outside, prove,
                                       roots_inside)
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
    machine and not on another; dense sampling along every edge of its blend hull agrees with the verdict (each
    edge with its ends' common factor, a product of R_k, divided out, as the certificate decides it)."""
    from multiamc_core.blend_certificate import arrangement_cells, hull_of
    config = shipped[0]
    hulls = [list(hull_of(config.family, config.bank, cell).segments())
             for cell in arrangement_cells(config.lower, config.upper, config.family.lower, config.family.upper)]
    lam = np.linspace(0, 1, 2001)[:, None]
    sampled = [[max_root_modulus((1 - lam) * np.array(a, dtype=float) + lam * np.array(b, dtype=float)).max()
                for a, b in segments] for segments in hulls]

    def no_lapack(*args, **kwargs):
        raise AssertionError("an eigenvalue solver was called")
    monkeypatch.setattr(np.linalg, "eigvals", no_lapack)
    monkeypatch.setattr(np.linalg, "eig", no_lapack)
    verdicts = [[edge_crossings(a, b, 1.0).size for a, b in segments] for segments in hulls]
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


def test_a_vertex_is_decided_exactly_not_by_the_solvers_roots():
    rho = 0.95
    below, on = np.array([[1.0, -np.nextafter(rho, 0)]]), np.array([[1.0, -rho]])  # z - 0.95⁻ and z - 0.95
    # whatever a solver on some machine returns for them, within 1e-12 of the truth:
    for reported in (rho - 1e-12, rho, rho + 1e-12):
        assert first_outside(below, np.array([reported]), rho) is None
        assert first_outside(on, np.array([reported]), rho) == 0
    # nor by a solver's root that is off by more than its last bits (a root cluster): the floats only order them
    assert first_outside(below, np.array([rho + 1e-3]), rho) is None
    assert first_outside(on, np.array([rho - 1e-3]), rho) == 0


def test_an_inverted_box_is_refused():
    family = _pocket_family()
    for check in (certify, lambda *args: prove(*args, 1.0)):
        with pytest.raises(ValueError, match="lower <= upper"):
            check(family, np.array([1.0]), np.array([0.0]), [0.4], [0.3])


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


def _shared_factor_case():
    """p = 1 on [0, 1] with one candidate, the gain 1/64 written with a hidden stable mode: R = (z + 0.5)², S =
    (z + 0.5)²/64. The loop is (z + 0.5)²·(D0(θ) + 1/64), whose second factor is Schur at θ = 0 and at θ = 1 but
    not between (max|root| 1.033 near θ = 0.72). Every coefficient is dyadic: the floats are exact."""
    family = AffinePlantFamily(np.array([1.0, -0.96875, 0.6875, -0.671875]), np.array([[0.0, 2.15625, 0.640625, 1.25]]),
                               np.array([0.0, 0.0, 0.0, 1.0]), np.zeros((1, 4)), np.array([0.0]), np.array([1.0]),
                               ("a",), ("",))
    return family, np.array([1.0, 1.0, 0.25]), np.array([1.0, 1.0, 0.25]) / 64


def test_a_segment_whose_ends_share_a_double_root_is_not_proven_where_it_leaves_the_disc():
    """Re(a·conj b) has the double factor |z + 0.5|² there: its square-free part has the other sign where the
    crossing is, and the certificate once proved this box."""
    family, r, s = _shared_factor_case()
    worst = grid_roots(family, r, s, [0.0], [1.0], (1001,))[1]
    assert worst.max() > 1.03 and worst[0] < 1 and worst[-1] < 1  # the ends inside, the middle out
    cert = certify(family, r, s, [0.0], [1.0])
    assert not cert.certified and cert.margin is None
    assert 0.5 < cert.witness[0] < 0.95 and cert.witness_root > 1
    assert not prove(family, r, s, [0.0], [1.0], 1.0)[0]


def test_a_root_cluster_that_the_solver_puts_inside_is_decided_outside():
    """The loop is one fixed degree-7 polynomial: (z - 0.99466...)^7 rounded, its constant term raised by 1.4e-14.
    Its exact roots reach 1.0044 (a real one in (1, 1.01)); LAPACK's put them all below 0.9995."""
    d0 = np.array([1.0, -6.962645163793336, 20.776469004383465, -34.44266224620778, 34.25886224524657,
                   -20.4456258453367, 6.7788399006076965, -0.9632378948998942])
    family = AffinePlantFamily(d0, np.zeros((1, 8)), np.zeros(8), np.zeros((1, 8)), np.array([0.0]), np.array([1.0]),
                               ("a",), ("",))
    r, s = np.array([1.0]), np.array([0.0])
    assert max_root_modulus(d0) < 0.9996  # what the solver says
    assert not roots_inside(d0, 1.0) and roots_inside(d0, 1.01)  # Schur–Cohn on the exact coefficients
    cert = certify(family, r, s, [0.0], [1.0])
    assert not cert.certified and cert.margin is None
    assert not prove(family, r, s, [0.0], [1.0], 1.0)[0]


@pytest.fixture(scope="module")
def shipped():
    return [load_config(f"config/{name}.yaml") for name in ("two_cart", "two_cart_mass")]


def test_verify_bank_names_a_grid_point_that_contradicts_a_certificate(shipped, monkeypatch):
    """A fault of the certificate shows in the report: with every box claimed at 0.5 (the shipped loops' roots
    reach 0.9-0.98), a grid point whose exact loop has a root outside 0.5 is named and the bank fails; the true
    certificates are contradicted nowhere."""
    from multiamc_core import verification
    from multiamc_core.certificate import Certificate
    config = shipped[0]
    assert all(c.contradicted_at is None for c in verification.verify_bank(config).candidates)
    monkeypatch.setattr(verification, "certify", lambda *args, **kwargs: Certificate(0.5, None, None, 1.0, True))
    report = verification.verify_bank(config)
    assert not report.ok
    for c in report.candidates:
        assert c.contradicted_at is not None and not c.ok
        loop = exact_closed_loop(config.family, c.contradicted_at, config.bank.denominators[c.index],
                                 config.bank.numerators[c.index])
        assert not roots_inside(loop, 0.5)
        assert np.all(config.lower[c.index] <= c.contradicted_at) and np.all(c.contradicted_at <= config.upper[c.index])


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
    if cert.margin is not None:  # whatever was requested, a proven radius bounds every sample's exact loop, by the
        # Schur–Cohn test (a float root of a k-fold cluster may be off by (ε·|p|)^(1/k): 6e-4 for the 5-fold one the
        # designer places at the nominal point of a family that does not depend on θ)
        assert all(roots_inside(exact_closed_loop(family, t, r, s), cert.margin) for t in samples)
    if cert.certified:
        assert prove(family, r, s, family.lower, family.upper, requested)[0]
    else:
        assert cert.witness is not None
        assert np.all(cert.witness >= family.lower - 1e-12) and np.all(cert.witness <= family.upper + 1e-12)
        assert cert.witness_root >= requested - 1e-6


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
