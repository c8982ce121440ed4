"""Arithmetic that gives the same bits on every CPU, BLAS and batch size (docs/algorithm.md, "Reproducibility").

The per-step loop uses only operations IEEE 754 rounds exactly — element-wise
+, −, ×, ÷, sqrt, min/max, comparisons — in an order this code fixes. Matrix
products, einsum, numpy's reductions (their order follows the SIMD width),
numpy's exp/log/power (their SIMD paths round differently) and LAPACK are kept
out of it. The helpers below are the only ways the loop combines several terms:

- :func:`ordered_sum` and :func:`ordered_dot` add terms left to right;
- :func:`exp` is a fixed polynomial after an exact range reduction (:func:`exp_of_float` the same in Python
  floats, for one value);
- :func:`solve` is Gaussian elimination with partial pivoting in a fixed order.

Design-time values that enter the loop (controller coefficients, initial
states) come from :func:`solve_exact` (rationals) or :func:`expm` (a fixed-order
series with Python floats).
"""
from __future__ import annotations

import math
from decimal import Decimal, localcontext
from fractions import Fraction

import numpy as np

def _decimal_constants():
    """ln2/32 split in two (the first with 33 significant bits, so k times it is exact for |k| < 2^20),
    32/ln2, and 2^(j/32), j = 0..31, each rounded once from 40 decimal digits (software arithmetic: the
    same on every machine)."""
    with localcontext() as ctx:
        ctx.prec = 40
        ln2_32 = Decimal(2).ln() / 32
        hi = float(ln2_32)
        hi = math.ldexp(math.floor(math.ldexp(hi, 38)), -38)  # 33 significant bits: k·hi is exact for |k| < 2^20
        lo = float(ln2_32 - Decimal(hi))
        table = np.array([float((ln2_32 * j).exp()) for j in range(32)])
        return hi, lo, float(32 / Decimal(2).ln()), table


# exp's constants are 0-d arrays: numpy combines one with an array faster than a Python number (same bits)
_LN2_32_HI, _LN2_32_LO, _INV_LN2_32, _EXP2_TABLE = (np.array(c) for c in _decimal_constants())
# 1/n!, n = 6..0: the Taylor polynomial of e^r for |r| ≤ ln2/64 (truncation below 1e-17 relative)
_EXP_COEFFICIENTS = tuple(np.array(1.0 / math.factorial(n)) for n in range(6, -1, -1))
_EXP_LOWEST, _EXP_HIGHEST, _EXP_ZERO_BELOW = np.array(-709.0), np.array(709.7), np.array(-708.0)
# the same constants as Python floats, for exp_of_float
_LN2_32_HI_F, _LN2_32_LO_F, _INV_LN2_32_F = (float(c) for c in (_LN2_32_HI, _LN2_32_LO, _INV_LN2_32))
_EXP2_TABLE_F = tuple(float(v) for v in _EXP2_TABLE)
_EXP_COEFFICIENTS_F = tuple(float(c) for c in _EXP_COEFFICIENTS)
_LOW_FIVE_BITS, _FIVE, _EXPONENT_BIAS, _MANTISSA_BITS = (np.array(v, dtype=np.int64) for v in (31, 5, 1023, 52))


#: At most this many sums at once (the product of the other axes) go through ``np.add.accumulate``.
_ACCUMULATE_SUMS = 32


def ordered_sum(values, axis: int = -1) -> np.ndarray:
    """Σ of ``values`` along ``axis``, added left to right (independent of the SIMD width and the array's size).

    A few sums (a single run's step) take one ``np.add.accumulate``, whose partial sums numpy defines as
    r[j] = r[j-1] + a[j]; many (a batch) take one vectorised addition per term, across the sums. Both add
    in the same order, so both give the same bits; only their speed differs.
    """
    values = np.asarray(values, dtype=float)
    axis = axis % values.ndim
    before = (slice(None),) * axis
    terms = values.shape[axis]
    if terms == 0:
        return np.zeros(values.shape[:axis] + values.shape[axis + 1:])
    if values.size <= _ACCUMULATE_SUMS * terms:
        return np.add.accumulate(values, axis=axis)[before + (-1,)]
    total = values[before + (0,)].copy()
    for j in range(1, terms):
        total += values[before + (j,)]
    return total


def ordered_dot(a, b) -> np.ndarray:
    """Σ_j a[..., j]·b[..., j], one product at a time, left to right (broadcast over the leading axes)."""
    return ordered_sum(np.multiply(a, b, dtype=float), axis=-1)  # every product at once; the sum keeps its order


def ordered_dot_of_floats(a, b) -> float:
    """:func:`ordered_dot` of one pair of float sequences in Python floats: a_0·b_0, then each a_j·b_j added
    left to right (the same bits; unlike a sum started at 0.0, it keeps a −0.0 first product)."""
    total = a[0] * b[0]
    for x, y in zip(a[1:], b[1:]):
        total = total + x * y
    return total


def exp(x) -> np.ndarray:
    """e^x element-wise with +, −, ×, ÷ only: error ≤ 2 ulp; results below e^-708 (subnormal) are 0;
    NaN stays NaN, e^-inf = 0, e^+inf = inf.

    x = (32m + j)·ln2/32 + r with |r| ≤ ln2/64 (the multiple of ln2/32 subtracted
    in two exact parts), e^r by Horner's rule on its Taylor polynomial of degree
    6, times the tabled 2^(j/32), times 2^m built exactly from the exponent bits.
    """
    x = np.asarray(x, dtype=float)
    shape, x = x.shape, x.reshape(-1)  # at least 1-D, for the in-place steps
    xs = np.minimum(np.maximum(x, _EXP_LOWEST), _EXP_HIGHEST)
    k = np.multiply(xs, _INV_LN2_32)
    np.rint(k, out=k)
    r = np.multiply(k, _LN2_32_HI)
    np.subtract(xs, r, out=r)
    r -= np.multiply(k, _LN2_32_LO, out=xs)  # r = (x - k·hi) - k·lo
    poly = np.multiply(_EXP_COEFFICIENTS[0], r)
    poly += _EXP_COEFFICIENTS[1]
    for c in _EXP_COEFFICIENTS[2:]:
        poly *= r
        poly += c
    with np.errstate(invalid="ignore"):
        whole = k.astype(np.int64)  # NaN gives an arbitrary integer; poly is NaN there anyway
    poly *= _EXP2_TABLE[np.bitwise_and(whole, _LOW_FIVE_BITS)]
    # 2^m, m = whole >> 5 in [-1023, 1023] for the clipped x, exactly from the IEEE exponent bits; m = -1023
    # (exponent field 0, i.e. 0) only where x < -708, zeroed below
    whole >>= _FIVE
    whole += _EXPONENT_BIAS
    whole <<= _MANTISSA_BITS
    poly *= whole.view(np.float64)
    np.copyto(poly, np.inf, where=x > _EXP_HIGHEST)
    np.copyto(poly, 0.0, where=x < _EXP_ZERO_BELOW)
    return poly.reshape(shape)


def exp_of_float(x: float) -> float:
    """:func:`exp` of one Python float, in Python floats: the same operations in the same order, so the same
    bits (a test checks), at a fraction of the cost of numpy's calls on a one-element array."""
    if not x >= -708.0:  # also NaN, which stays NaN
        return x if x != x else 0.0
    if x > 709.7:
        return math.inf
    k = float(round(x * _INV_LN2_32_F))  # round half to even, as np.rint
    r = (x - k * _LN2_32_HI_F) - k * _LN2_32_LO_F
    poly = _EXP_COEFFICIENTS_F[0] * r
    poly += _EXP_COEFFICIENTS_F[1]
    for c in _EXP_COEFFICIENTS_F[2:]:
        poly *= r
        poly += c
    whole = int(k)
    poly *= _EXP2_TABLE_F[whole & 31]  # the low five bits, as int64's two's complement gives them
    return poly * math.ldexp(1.0, whole >> 5)  # 2^m exactly: m >= -1022 here (x >= -708)


def solve(matrix, rhs) -> tuple[np.ndarray, np.ndarray]:
    """x with ``matrix @ x = rhs`` for a batch, by Gaussian elimination with partial pivoting, fixed order.

    Parameters
    ----------
    matrix : array_like, shape (..., n, n)
    rhs : array_like, shape (..., n)

    Returns
    -------
    x : ndarray (..., n)
    abs_det : ndarray (...)
        |det(matrix)|, the product of the pivots' magnitudes (0 where singular).
    """
    matrix = np.asarray(matrix, dtype=float)
    rhs = np.asarray(rhs, dtype=float)
    n = matrix.shape[-1]
    batch = np.broadcast_shapes(matrix.shape[:-2], rhs.shape[:-1])
    size = np.zeros(batch, dtype=bool).size  # runs in the batch
    a = np.empty((n, n + 1, size))  # the augmented matrix, runs last: every entry is one contiguous vector of runs
    if matrix.shape[:-2] != batch:
        matrix = np.broadcast_to(matrix, batch + (n, n))
    if rhs.shape[:-1] != batch:
        rhs = np.broadcast_to(rhs, batch + (n,))
    a[:, :n] = matrix.reshape(size, n, n).transpose(1, 2, 0)
    a[:, n] = rhs.reshape(size, n).T
    runs = np.arange(size)
    abs_det = np.ones(size)
    product = np.empty_like(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(n - 1):  # (the last row has no choice of pivot and nothing below it)
            magnitude = np.abs(a[k:, k])
            # the pivot is the first row of the largest magnitude, per run (numpy's argmax; a NaN wins). The
            # usual case: one row for the whole batch. Run 0's row p is every run's when the rows above it are
            # smaller and those below no larger (NaN fails both), and then the swap is of plain slices.
            p = int(magnitude[:, 0].argmax()) if size else 0
            if (p == 0 or (magnitude[:p] < magnitude[p]).all()) and (magnitude[p + 1:] <= magnitude[p]).all():
                if p:  # swap rows k and k + p from column k on (the columns left of k are never read again)
                    row_k = a[k, k:].copy()
                    a[k, k:] = a[k + p, k:]
                    a[k + p, k:] = row_k
            else:
                pivot = k + magnitude.argmax(axis=0)
                row_k, row_p = a[k, k:].T.copy(), a[pivot, k:, runs]
                a[pivot, k:, runs] = row_k
                a[k, k:] = row_p.T
            abs_det *= a[k, k]  # signed: |Π| is Π of the magnitudes, bit for bit (rounding is symmetric in sign)
            factor = a[k + 1:, k] / a[k, k]
            a[k + 1:, k + 1:] -= np.multiply(factor[:, None, :], a[k, None, k + 1:], out=product[k + 1:, k + 1:])
        if n:
            abs_det *= a[n - 1, n - 1]
        x = np.empty((n, size))
        rhs_left = a[:, n].copy()
        for i in range(n - 1, 0, -1):  # row r: b_r - a_(r,n-1) x_(n-1) - a_(r,n-2) x_(n-2) - ..., in this order
            x[i] = rhs_left[i] / a[i, i]
            rhs_left[:i] -= a[:i, i] * x[i]
        if n:
            x[0] = rhs_left[0] / a[0, 0]
    return x.T.reshape(batch + (n,)), np.abs(abs_det).reshape(batch)


def solve_exact(matrix, rhs) -> np.ndarray:
    """x with ``matrix @ x = rhs`` in exact rational arithmetic, rounded once to floats.

    The floats given are taken as the exact rationals they are, so the result is
    the correctly rounded solution of the system as stored — the same bits on any
    machine. For the small design-time systems (pole placement, one per candidate).

    Parameters
    ----------
    matrix : array_like, shape (..., n, n)
    rhs : array_like, shape (..., n)

    Raises
    ------
    ZeroDivisionError
        When a matrix of the batch is exactly singular.
    """
    matrix = np.asarray(matrix, dtype=float)
    rhs = np.asarray(rhs, dtype=float)
    batch = np.broadcast_shapes(matrix.shape[:-2], rhs.shape[:-1])
    matrix = np.broadcast_to(matrix, batch + matrix.shape[-2:])
    rhs = np.broadcast_to(rhs, batch + rhs.shape[-1:])
    out = np.empty(batch + rhs.shape[-1:])
    for index in np.ndindex(*batch):
        out[index] = [float(v) for v in _solve_fractions(matrix[index], rhs[index])]
    return out


def _solve_fractions(matrix, rhs) -> list[Fraction]:
    n = len(rhs)
    a = [[Fraction(float(v)) for v in row] + [Fraction(float(c))] for row, c in zip(matrix, rhs)]
    for k in range(n):
        pivot = next((i for i in range(k, n) if a[i][k] != 0), None)
        if pivot is None:
            raise ZeroDivisionError("singular matrix")
        a[k], a[pivot] = a[pivot], a[k]
        for i in range(k + 1, n):
            if a[i][k]:
                f = a[i][k] / a[k][k]
                a[i] = [v - f * w for v, w in zip(a[i], a[k])]
    x = [Fraction(0)] * n
    for i in range(n - 1, -1, -1):
        x[i] = (a[i][n] - sum((a[i][j] * x[j] for j in range(i + 1, n)), Fraction(0))) / a[i][i]
    return x


def expm(a) -> list[list[float]]:
    """e^A of a small square matrix in Python floats, in a fixed order (scaling and squaring, Taylor, degree 18).

    A is scaled by 2^-s so that its 1-norm is at most 1/2, the Taylor series is
    summed by Horner's rule, and the result squared s times. Products are plain
    triple loops, so the result does not depend on a BLAS kernel.
    """
    a = [[float(v) for v in row] for row in np.asarray(a, dtype=float)]
    n = len(a)
    norm = max(math.fsum(abs(a[i][j]) for i in range(n)) for j in range(n)) if n else 0.0
    s = 0
    while norm > 0.5:
        norm /= 2.0
        s += 1
    scale = math.ldexp(1.0, -s)
    x = [[v * scale for v in row] for row in a]
    identity = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    result = identity
    for k in range(18, 0, -1):
        term = matmul(x, result)
        result = [[identity[i][j] + term[i][j] / k for j in range(n)] for i in range(n)]
    for _ in range(s):
        result = matmul(result, result)
    return result


def matmul(a, b) -> list[list[float]]:
    """A·B of lists of Python floats, each entry summed left to right."""
    inner, cols = len(b), len(b[0])
    return [[_left_to_right(row[k] * b[k][j] for k in range(inner)) for j in range(cols)] for row in a]


def matvec(a, x) -> list[float]:
    """A·x of lists of Python floats, each entry summed left to right."""
    return [_left_to_right(r * v for r, v in zip(row, x)) for row in a]


def _left_to_right(terms) -> float:
    total = 0.0
    for t in terms:
        total += t
    return total
