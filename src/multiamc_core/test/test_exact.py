"""Exact real-root decisions: Sturm counts, isolation and signs at roots against roots known by construction."""
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from multiamc_core import exact


def _from_roots(roots, lead=1):
    """The integer polynomial lead·Π(den·x - num) of rational roots, ascending powers."""
    p = np.array([lead], dtype=object)
    for r in roots:
        p = np.convolve(p, np.array([-r.numerator, r.denominator], dtype=object))
    return [int(c) for c in p]


rationals = st.fractions(min_value=-3, max_value=3, max_denominator=50)


@settings(max_examples=150, deadline=None)
@given(roots=st.lists(rationals, min_size=1, max_size=7), low=rationals, width=st.fractions(0, 4, max_denominator=7),
       lead=st.sampled_from([1, -2, 7]))
def test_sturm_counts_the_distinct_roots_in_a_half_open_interval(roots, low, width, lead):
    high = low + width
    p = _from_roots(roots, lead)
    if exact.sign_at(p, low) == 0:
        low -= Fraction(1, 997)  # the count needs a low end that is not a root
    expected = len({r for r in roots if low < r <= high})
    assert exact.count_roots(exact.sturm_sequence(p), low, high) == expected


@settings(max_examples=100, deadline=None)
@given(roots=st.lists(rationals, min_size=1, max_size=6))
def test_isolated_intervals_hold_one_root_each_in_order(roots):
    seq = exact.sturm_sequence(_from_roots(roots))
    intervals = exact.isolate_roots(seq, Fraction(-4), Fraction(4))
    distinct = sorted(set(roots))
    assert len(intervals) == len(distinct)
    for (a, b), r in zip(intervals, distinct):
        assert a < r <= b
        a, b = exact.refine_root(seq, (a, b), Fraction(1, 2 ** 30))
        assert a < r <= b and b - a <= Fraction(1, 2 ** 30)


def test_the_sign_of_q_at_a_root_of_p_is_found_where_q_changes_sign_nearby():
    # p's root √2/2 (x² = 1/2) and q's root 0.7071 are 1e-5 apart: q < 0 at √2/2; q's sign at a coarse
    # interval's end would be wrong
    p = [-1, 0, 2]
    q = [-7071, 10000]  # 10000x - 7071
    seq_p, seq_q = exact.sturm_sequence(p), exact.sturm_sequence(q)
    (interval,) = exact.isolate_roots(seq_p, Fraction(0), Fraction(1))
    assert exact.sign_at_root(q, seq_q, seq_p, interval) == 1  # √2/2 = 0.70711 > 0.7071
    assert exact.sign_at_root([-7072, 10000], exact.sturm_sequence([-7072, 10000]), seq_p, interval) == -1
    assert exact.sign_at_root([-1, 0, 2], exact.sturm_sequence([-1, 0, 2]), seq_p, interval) == 0  # q vanishes


@pytest.mark.parametrize("q", [
    [1, -4, 4],  # (2x - 1)²: its square-free part 2x - 1 is negative at 0.3, q is not
    [3, -11, 8, 4],  # (2x - 1)²·(x + 3)
    [-1, 4, -4],  # -(2x - 1)²: its Sturm sequence is that of (2x - 1)² (made primitive), its sign is not
    _from_roots([Fraction(1, 2)] * 3 + [Fraction(-2)]),
])
def test_the_sign_at_a_root_is_qs_own_when_q_has_a_multiple_root(q):
    p = [-3, 10]  # root 0.3
    seq_p = exact.sturm_sequence(p)
    (interval,) = exact.isolate_roots(seq_p, Fraction(-1), Fraction(1))
    expected = exact.sign_at(q, Fraction(3, 10))
    assert expected != 0 and exact.sign_at_root(q, exact.sturm_sequence(q), seq_p, interval) == expected


def test_a_multiple_root_is_one_root_and_deflation_removes_a_root_at_one():
    p = _from_roots([Fraction(1, 2)] * 3 + [Fraction(-1, 3), Fraction(1), Fraction(1)])
    assert exact.count_roots(exact.sturm_sequence(p), Fraction(-1), Fraction(9, 10)) == 2
    deflated = exact.deflate(p, 1)
    assert len(deflated) == len(p) - 2 and exact.sign_at(deflated, Fraction(1)) != 0


def test_floats_become_integers_with_one_common_factor_exactly():
    values = [0.1, -3.5e-19, 2.0 ** 60, 0.0]
    (ints,) = exact.to_integers(values)
    ratios = {Fraction(i) / Fraction(v) for i, v in zip(ints, values) if v}
    assert len(ratios) == 1 and ratios.pop() > 0
    assert np.array_equal(np.array(ints[:3], dtype=float) / float(ints[0]) * 0.1, np.array(values[:3]))


@settings(max_examples=150, deadline=None)
@given(roots=st.lists(st.fractions(min_value=-2, max_value=2, max_denominator=12), min_size=1, max_size=7),
       lead=st.sampled_from([1, -3]))
def test_schur_cohn_says_inside_exactly_when_every_root_is(roots, lead):
    # real rational roots, multiple ones and ±1 (on the circle: not inside) among them
    assert exact.schur_stable(_from_roots(roots, lead)) == all(abs(r) < 1 for r in roots)


def test_schur_cohn_on_complex_roots_near_the_circle():
    # z² - 2c·z + c² + s² with roots c ± js: modulus² = c² + s²; here 0.6² + 0.8² = 1 exactly, then just inside
    assert not exact.schur_stable([100, -120, 100])  # 100z² - 120z + 100: |root| = 1
    assert exact.schur_stable([99_999, -120_000, 100_000])  # |root|² = 0.99999
    assert not exact.schur_stable([100_001, -120_000, 100_000])
