"""Exact root decisions for polynomials with integer coefficients: Sturm's theorem, the Schur–Cohn test.

A float is a rational number, so a decision taken on float inputs can be made
exactly: the result then depends on the inputs' bits only, not on an eigenvalue
solver, a BLAS kernel or a SIMD path. Polynomials here are lists of Python
integers in ascending powers (``p[i]`` multiplies x^i); points are Fractions.

The Sturm sequence is built with sign-preserving pseudo-remainders made
primitive (each step scales by a positive number only), so sign variations
count distinct real roots as the textbook sequence over the rationals does. A
polynomial with multiple roots gets the sequence of its square-free part, which
has the same roots but not always the same sign.
"""
from __future__ import annotations

from fractions import Fraction
from math import gcd

MAX_BISECTIONS = 200  # an interval of width 2 halved this often is far narrower than floats near ±1 are apart


def to_integers(*coefficients) -> list[list[int]]:
    """Sequences of floats or Fractions (ascending powers), each times one common positive integer: integers,
    exactly (a float's denominator is a power of two)."""
    exact = [[Fraction(c) for c in seq] for seq in coefficients]
    scale = 1
    for f in (f for seq in exact for f in seq):
        scale = scale * f.denominator // gcd(scale, f.denominator)
    return [_trim([int(f * scale) for f in seq]) for seq in exact]


def deflate(p: list[int], root: int) -> list[int]:
    """p with every factor (x - root) divided out, up to a positive factor."""
    while len(p) > 1 and sign_at(p, Fraction(root)) == 0:
        p = _quotient(p, [-root, 1])
    return p


def schur_stable(p: list[int]) -> bool:
    """Whether every root of p lies strictly inside the unit circle (Schur–Cohn–Jury): |p_0| < |p_n|, and the same
    for (p_n·p - p_0·p*)/x, p* = x^n p(1/x), down to degree 0 (each made primitive)."""
    p = _trim(list(p))
    while len(p) > 1:
        if abs(p[0]) >= abs(p[-1]):
            return False
        n = len(p) - 1
        p = _primitive([p[-1] * p[i + 1] - p[0] * p[n - 1 - i] for i in range(n)])
    return bool(p)


def sign_at(p: list[int], x: Fraction) -> int:
    """The sign (-1, 0, 1) of p(x)."""
    num, den = x.numerator, x.denominator
    acc, power = 0, 1
    for c in reversed(p):  # Horner on p(x)·den^deg, den > 0
        acc = acc * num + c * power
        power *= den
    return (acc > 0) - (acc < 0)


def sturm_sequence(p: list[int]) -> list[list[int]]:
    """p, p', and the negated remainders down to the last non-zero one, g = gcd(p, p'); each divided by g when
    p has a multiple root (then it is the sequence of p/g, which has p's roots, each once)."""
    seq = [_primitive(p), _primitive([i * c for i, c in enumerate(p)][1:])]
    while seq[-1]:
        seq.append(_negated_remainder(seq[-2], seq[-1]))
    seq.pop()
    if len(seq[-1]) > 1:
        seq = [_quotient(s, seq[-1]) for s in seq]
    return seq


def count_roots(seq: list[list[int]], low: Fraction, high: Fraction) -> int:
    """The distinct roots in (low, high] of the first polynomial of the Sturm sequence ``seq``."""
    return _variations(seq, low) - _variations(seq, high)


def isolate_roots(seq: list[list[int]], low: Fraction, high: Fraction) -> list[tuple[Fraction, Fraction]]:
    """Intervals (a, b], each holding one distinct root in (low, high] of the polynomial whose Sturm sequence is
    ``seq``, in order (``low`` must not be a root)."""
    pending, out = [(low, high, count_roots(seq, low, high))], []
    while pending:
        a, b, n = pending.pop()
        if n == 1:
            out.append((a, b))
        elif n > 1:
            mid = _split(seq, a, b)
            left = count_roots(seq, a, mid)
            pending += [(mid, b, n - left), (a, mid, left)]
    return out


def refine_root(seq: list[list[int]], interval: tuple[Fraction, Fraction], width: Fraction) -> tuple[Fraction, Fraction]:
    """The interval (a, b] of one root halved until b - a ≤ ``width``."""
    a, b = interval
    while b - a > width:
        mid = _split(seq, a, b)
        a, b = (a, mid) if count_roots(seq, a, mid) else (mid, b)
    return a, b


def sign_at_root(q: list[int], q_seq: list[list[int]], p_seq: list[list[int]],
                 interval: tuple[Fraction, Fraction]) -> int:
    """The sign of q (its Sturm sequence ``q_seq``) at the one root of p (``p_seq``) in ``interval`` = (a, b]:
    the interval is halved until q has no root in it, and q's sign is taken at its end. 0 if q vanishes there
    (or so nearly that MAX_BISECTIONS do not separate them).

    The sign is q's own, not that of the square-free polynomial that ``q_seq`` starts with when q has a multiple
    root: the two differ by the sign of gcd(q, q'), which is negative where a double root's square is."""
    a, b = interval
    for _ in range(MAX_BISECTIONS):
        if count_roots(q_seq, a, b) == 0:
            return sign_at(q, b)
        a, b = refine_root(p_seq, (a, b), (b - a) / 2)
    return 0


def _split(seq: list[list[int]], a: Fraction, b: Fraction) -> Fraction:
    """A point inside (a, b) that is not a root (a root as an end would be counted in two intervals)."""
    mid = (a + b) / 2
    while sign_at(seq[0], mid) == 0:
        mid = (mid + b) / 2
    return mid


def _variations(seq: list[list[int]], x: Fraction) -> int:
    signs = [s for s in (sign_at(p, x) for p in seq) if s]
    return sum(u != v for u, v in zip(signs, signs[1:]))


def _negated_remainder(p: list[int], q: list[int]) -> list[int]:
    """-(c·p mod q) for some c > 0, made primitive."""
    return _primitive([-c for c in _pseudo_division(p, q)[1]])


def _quotient(p: list[int], g: list[int]) -> list[int]:
    """c·p / g for some c > 0, made primitive (g divides p)."""
    return _primitive(_pseudo_division(p, g)[0])


def _pseudo_division(p: list[int], g: list[int]) -> tuple[list[int], list[int]]:
    """(quotient, remainder) of c·p by g for some c > 0: c·p = quotient·g + remainder, deg remainder < deg g."""
    p, quotient, scale, sign = list(p), [0] * max(len(p) - len(g) + 1, 0), abs(g[-1]), 1 if g[-1] > 0 else -1
    while p and len(p) >= len(g):
        shift, factor = len(p) - len(g), sign * p[-1]
        p, quotient = [scale * c for c in p], [scale * c for c in quotient]  # scale·p - factor·x^shift·g cancels
        quotient[shift] += factor  # p's leading term
        for i, c in enumerate(g):
            p[i + shift] -= factor * c
        _trim(p)
    return quotient, p


def _primitive(p: list[int]) -> list[int]:
    g = gcd(*p)
    return _trim([c // g for c in p]) if g > 1 else _trim(list(p))


def _trim(p: list[int]) -> list[int]:
    while p and p[-1] == 0:
        p.pop()
    return p
