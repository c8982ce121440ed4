"""C2's sufficient certificate: the overlap cells, a blend that destabilises, sampled blends of proven banks."""
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from multiamc_core.blend_certificate import arrangement_cells, certify_blends, prove_hull
from multiamc_core.certificate import edge_crossings, prove
from multiamc_core.config import load_config
from multiamc_core.design import ControllerBank, blended_closed_loop
from multiamc_core.family import AffinePlantFamily
from multiamc_core.mixer import Mixer
from multiamc_core.polynomials import max_root_modulus

CONFIGS = Path(__file__).resolve().parents[3] / "config"


def _cells(lower, upper, omega):
    return [(c.lower.tolist(), c.upper.tolist(), c.active)
            for c in arrangement_cells(np.array(lower, float), np.array(upper, float), *map(np.array, omega))]


def test_the_cells_are_the_overlaps_and_the_points_where_boxes_only_touch():
    assert _cells([[0], [1], [2.5]], [[2], [3], [4]], ([0.0], [4.0])) == [([1.0], [2.0], (0, 1)),
                                                                         ([2.5], [3.0], (1, 2))]
    assert _cells([[0], [1]], [[1], [2]], ([0.0], [2.0])) == [([1.0], [1.0], (0, 1))]
    # two squares side by side: their common edge, where β splits between them
    assert _cells([[0, 0], [1, 0]], [[1, 1], [2, 1]], ([0.0, 0.0], [2.0, 1.0])) == [([1.0, 0.0], [1.0, 1.0], (0, 1))]


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(["two_cart_designed.yaml", "two_cart_mass_noisy.yaml", "two_cart_mass_grid.yaml"]),
       unit=st.lists(st.floats(0, 1), min_size=2, max_size=2))
def test_the_mixer_weights_only_the_boxes_of_the_cell_holding_theta(name, unit):
    config = load_config(CONFIGS / name)
    family = config.family
    theta = family.lower + np.array(unit[:config.parameter_count]) * (family.upper - family.lower)
    weighted = tuple(int(i) for i in np.flatnonzero(Mixer(config.lower, config.upper).weights(theta[None])[0] > 0))
    if len(weighted) < 2:
        return
    cells = arrangement_cells(config.lower, config.upper, family.lower, family.upper)
    assert any(set(weighted) <= set(c.active) and np.all(c.lower <= theta) and np.all(theta <= c.upper)
               for c in cells), (theta, weighted)


def _destabilising_pair():
    """Two candidates that each stabilise the whole box, while their half-and-half blend does not."""
    family = AffinePlantFamily(np.array([1.0, -0.04, -0.04]), np.array([[0.0, 0.0, 0.01]]), np.array([0.0, -0.95, -0.4]),
                               np.zeros((1, 3)), np.array([0.0]), np.array([1.0]), ("a",), ("-",))
    bank = ControllerBank(numerators=np.array([[-0.79, 0.74, 0.13], [1.65, -0.45, 0.2]]),
                          denominators=np.array([[1.0, 0.03, 0.44], [1.0, 1.3, 0.65]]))
    return family, bank


def _blend(family, bank, theta, beta):
    """The blended loop of C = Σ β_i S_i/R_i over all of the bank, from its definition (two candidates)."""
    (r1, r2), (s1, s2) = bank.denominators, bank.numerators
    den, num = family.denominator(theta)[0], family.numerator(theta)[0]
    controller_num = np.polyadd(beta[0] * np.polymul(s1, r2), beta[1] * np.polymul(s2, r1))
    return np.polyadd(np.polymul(den, np.polymul(r1, r2)), np.polymul(num, controller_num))


def test_a_blend_that_destabilises_two_stabilising_candidates_is_not_proven():
    family, bank = _destabilising_pair()
    for i in range(2):
        assert prove(family, bank.denominators[i], bank.numerators[i], [0.0], [1.0], 1.0)[0]
    blended = max(max_root_modulus(_blend(family, bank, np.array([[t]]), np.array([0.5, 0.5])))
                  for t in np.linspace(0, 1, 11))
    assert blended > 1
    result = certify_blends(family, bank, np.array([[0.0], [0.0]]), np.array([[1.0], [1.0]]))
    assert not result.proven and result.cells == 1 and result.unproven[0].active == (0, 1)


def test_a_third_candidates_double_root_is_divided_out_and_decided_on_its_own():
    """Three candidates active, R_3 with the double root -0.5: the generators Q_1 and Q_2 share R_3, and their
    reduced segment (L_1·R_2, L_2·R_1) leaves the disc (max|root| 1.033) though each end is inside."""
    from fractions import Fraction
    from multiamc_core.blend_certificate import Hull
    a, b = [1.0, -0.96875, 0.6875, -0.65625], [1.0, 1.1875, 1.328125, 0.59375]  # Schur, their segment is not
    exact = lambda p: [Fraction(c) for c in p]  # noqa: E731
    one, double = exact([1.0]), exact([1.0, 1.0, 0.25])
    third = exact(np.polymul(a, [1.0, 1.0, 0.25]))  # L_3 = a·R_3: its degree is n + deg R_3, as every loop's
    hull = Hull((0, 1, 2), {0: [exact(a)], 1: [exact(b)], 2: [third]}, {0: one, 1: one, 2: double})
    q1, q2 = hull.generators()[:2]
    lam = np.linspace(0, 1, 2001)[:, None]
    segment = (1 - lam) * np.array(q1, dtype=float) + lam * np.array(q2, dtype=float)
    assert max_root_modulus(segment).max() > 1.03
    assert not prove_hull(hull)
    assert edge_crossings(q1, q2, 1.0).size > 0  # undivided too: the sign of Re(a·conj b) is Re's own
    stable = Hull((0, 1, 2), {0: [exact(a)], 1: [exact(a)], 2: [third]}, {0: one, 1: one, 2: double})
    assert prove_hull(stable)


@pytest.mark.parametrize("name", ["two_cart.yaml", "two_cart_designed.yaml", "two_cart_mass.yaml"])
def test_the_shipped_designed_banks_are_proven(name):
    config = load_config(CONFIGS / name)
    result = certify_blends(config.family, config.bank, config.lower, config.upper)
    assert result.cells > 0 and result.proven


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(["two_cart_designed.yaml", "two_cart_mass.yaml"]), pick=st.integers(0, 10 ** 6),
       unit=st.lists(st.floats(0, 1), min_size=2, max_size=2),
       weights=st.lists(st.floats(0.001, 1), min_size=4, max_size=4))
def test_no_blend_of_a_proven_cell_leaves_the_disc(name, pick, unit, weights):
    """Any θ of an overlap cell and any β on its boxes (not only the mixer's): soundness, sampled."""
    config = load_config(CONFIGS / name)
    family, bank = config.family, config.bank
    cells = arrangement_cells(config.lower, config.upper, family.lower, family.upper)
    cell = cells[pick % len(cells)]
    theta = cell.lower + np.array(unit[:config.parameter_count]) * (cell.upper - cell.lower)
    beta = np.zeros(bank.size)
    beta[list(cell.active)] = weights[:len(cell.active)]
    beta /= beta.sum()
    assert max_root_modulus(blended_closed_loop(family, bank, theta[None], beta[None], cell.active))[0] < 1
