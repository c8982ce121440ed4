"""Pole placement: the Sylvester (Diophantine) solver shared by the bank design and APPC."""
from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from .arithmetic import ordered_sum, solve, solve_exact
from .family import AffinePlantFamily
from .polynomials import add, multiply, power_of_linear

# |det| of the column-normalised Sylvester matrix lies in [0, 1] (Hadamard);
# below this the design equation is numerically singular.
SINGULAR_DET = 1e-13
# a parameter closer than this to one where the Sylvester matrix is singular is refused
SINGULAR_MARGIN = 1e-3


class SingularDesignError(ArithmeticError):
    """The pole-placement equation has no unique solution (D0 and N0 nearly share a root)."""


@dataclass(frozen=True)
class ControllerBank:
    """Candidate controllers C_i = S_i / R_i (R_i monic), descending powers of z.

    Attributes
    ----------
    numerators : ndarray, shape (N, m + 1)
        S_i coefficients.
    denominators : ndarray, shape (N, m + 1)
        R_i coefficients, leading 1.
    """

    numerators: np.ndarray
    denominators: np.ndarray

    @property
    def size(self) -> int:
        """Number of candidates N."""
        return self.numerators.shape[0]


def sylvester_system(den, num, target, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """The linear system ``M x = c`` of ``D·R + N·S = lead(D)·A`` (R monic of ``degree``, S of ``degree``).

    Parameters
    ----------
    den : array_like, shape (..., n + 1)
        Plant denominator D (leading coefficient non-zero).
    num : array_like, shape (..., n + 1)
        Plant numerator N, left-padded (strictly proper: leading entry 0).
    target : array_like, shape (n + degree + 1,)
        Desired closed-loop polynomial A, monic.
    degree : int
        Degree of R and of S.

    Returns
    -------
    matrix : ndarray, shape (..., n + degree, 2 degree + 1)
        Columns for x = [r_1..r_degree, s_0..s_degree]; rows z^(n+degree-1)..z^0.
    rhs : ndarray, shape (..., n + degree)

    Both are linear in (den, num), hence affine in θ for an affine family.
    """
    den = np.asarray(den, dtype=float)
    num = np.asarray(num, dtype=float)
    target = np.asarray(target, dtype=float)
    n = den.shape[-1] - 1
    length = n + degree + 1
    if target.shape[-1] != length:
        raise ValueError(f"target polynomial must have degree {n + degree}")
    batch = np.broadcast_shapes(den.shape[:-1], num.shape[:-1])
    full = np.zeros(batch + (length, 2 * degree + 1))
    for col, shift in enumerate(range(degree - 1, -1, -1)):  # D·z^shift multiplies r_(col+1)
        full[..., length - 1 - shift - n:length - shift, col] = den
    for col, shift in enumerate(range(degree, -1, -1)):  # N·z^shift multiplies s_col
        full[..., length - 1 - shift - n:length - shift, degree + col] = num
    lead = den[..., :1]
    rhs = lead * target / target[..., :1]
    rhs[..., :n + 1] -= den  # move D·z^degree (R's monic term) to the right-hand side
    return full[..., 1:, :], rhs[..., 1:]


def solve_sylvester(matrix, rhs, degree: int, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Solve a :func:`sylvester_system` stably (column scaling, pivoting) in fixed-order arithmetic; return (R, S).

    The per-step solver of APPC: Gaussian elimination of :func:`.arithmetic.solve`,
    so the result has the same bits on every CPU and in any batch.
    ``check=False`` skips the determinant test, for callers that proved
    regularity beforehand (see :func:`singular_parameters`).

    Raises
    ------
    SingularDesignError
        When the column-normalised matrix is numerically singular.
    """
    scaled, scale = _column_normalised(matrix)
    x, det = solve(scaled, rhs)
    if check and np.any(~(det > SINGULAR_DET)):
        raise SingularDesignError(
            f"pole-placement equation singular (|det| of the normalised Sylvester matrix = {np.nanmin(det):.2e})")
    return _split(x / scale, degree)


def _column_normalised(matrix) -> tuple[np.ndarray, np.ndarray]:
    """The matrix with unit columns, and the columns' norms (summed in a fixed order)."""
    matrix = np.asarray(matrix, dtype=float)
    if matrix.shape[-1] != matrix.shape[-2]:
        raise ValueError("pole placement needs as many unknowns as equations")
    scale = np.sqrt(ordered_sum(matrix * matrix, axis=-2))
    if np.any(~(scale > 0)):
        raise SingularDesignError("a column of the Sylvester matrix is zero (zero plant numerator?)")
    return matrix / scale[..., None, :], scale


def _split(x, degree: int) -> tuple[np.ndarray, np.ndarray]:
    r = np.concatenate([np.ones(x.shape[:-1] + (1,)), x[..., :degree]], axis=-1)
    return r, x[..., degree:]


def singular_parameters(matrix0, slope) -> np.ndarray:
    """Real θ where ``matrix0 + θ·slope`` is singular (generalised eigenvalues), sorted."""
    from scipy.linalg import eigvals  # imported here: the nodes import this module, scipy.linalg costs them 1 s
    values = eigvals(matrix0, -slope)
    finite = values[np.isfinite(values)]
    return np.sort(finite[np.abs(finite.imag) < 1e-9 * np.maximum(1, np.abs(finite.real))].real)


def singular_points(family: AffinePlantFamily, degree: int, points, margin: float = 0.0) -> np.ndarray:
    """θ within ``margin`` of Ω where the Sylvester matrix of ``degree`` (of D0(θ), N0(θ)) is singular, shape (K, p).

    Exact along each line searched, since the matrix is affine along a line and
    its singular points there are generalised eigenvalues
    (:func:`singular_parameters`): the lines parallel to each axis through the
    grid of ``points`` per coordinate of the other coordinates (one parameter:
    Ω itself). Where D0 and N0 share a root, pole placement has no unique solution.
    """
    lower, upper = family.lower, family.upper
    p, n = family.parameter_count, family.order
    target = np.zeros(n + degree + 1)
    target[0] = 1.0  # the matrix does not depend on the target
    found = []
    for axis in range(p):
        others = [j for j in range(p) if j != axis]
        rest = np.array(list(product(*(np.linspace(lower[j], upper[j], int(points[j])) for j in others))))
        ends = np.empty((len(rest), 2, p))  # each line from its lower to its upper end
        ends[..., others] = rest[:, None, :]
        ends[..., axis] = lower[axis], upper[axis]
        matrices, _ = sylvester_system(family.denominator(ends), family.numerator(ends), target, degree)
        slack = margin / (upper[axis] - lower[axis])
        for (start, end), (m0, m1) in zip(ends, matrices):
            lam = singular_parameters(m0, m1 - m0)
            found.extend(start + value * (end - start) for value in lam[(lam >= -slack) & (lam <= 1 + slack)])
    return np.array(found).reshape(-1, p)


def solve_pole_placement(den, num, target, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """R (monic) and S of ``degree`` with ``D·R + N·S = lead(D)·A`` (see :func:`sylvester_system`), at design time.

    Solved in exact rational arithmetic and rounded once (:func:`.arithmetic.solve_exact`):
    the coefficients are the same bits on every machine. The regularity test is
    that of :func:`solve_sylvester`.

    Raises
    ------
    SingularDesignError
        When the column-normalised Sylvester matrix is numerically singular.
    """
    matrix, rhs = sylvester_system(den, num, target, degree)
    scaled, _ = _column_normalised(matrix)
    _, det = solve(scaled, rhs)
    if np.any(~(det > SINGULAR_DET)):
        raise SingularDesignError(
            f"pole-placement equation singular (|det| of the normalised Sylvester matrix = {np.nanmin(det):.2e})")
    return _split(solve_exact(matrix, rhs), degree)


def design_bank(family: AffinePlantFamily, nominal, pole: float) -> ControllerBank:
    """Candidates by pole placement at ``(z - pole)^(2n - 1)`` for each nominal θ_i.

    Parameters
    ----------
    family : AffinePlantFamily
    nominal : array_like, shape (N, p)
        Nominal parameters θ_i ∈ R^p of the candidates.
    pole : float
        The repeated closed-loop pole of every candidate (|pole| < 1).
    """
    n = family.order
    target = power_of_linear(pole, 2 * n - 1)
    r, s = solve_pole_placement(family.denominator(nominal), family.numerator(nominal), target, n - 1)
    return ControllerBank(numerators=s, denominators=r)


def blended_closed_loop(family: AffinePlantFamily, bank: ControllerBank, theta, beta, active,
                        delay: int = 0) -> np.ndarray:
    """``z^τ D0 ΠR_j + N0 Σ_i β_i S_i Π_{j≠i} R_j`` over the ``active`` candidates: the loop of C = Σ β_i S_i/R_i.

    Parameters
    ----------
    theta : array_like (G, p)
    beta : array_like (G, N)
    active : sequence of int
        Candidates in the loop (those with β_i > 0 at every θ of the batch).
    """
    r_all = np.array([1.0])
    for j in active:
        r_all = multiply(r_all, bank.denominators[j])
    blend = np.zeros((len(theta), 1))
    for i in active:
        term = np.asarray(beta)[:, i:i + 1] * bank.numerators[i]
        for j in active:
            if j != i:
                term = multiply(term, bank.denominators[j])
        blend = add(blend, term)
    den = family.denominator(theta)
    if delay:
        den = np.concatenate([den, np.zeros(den.shape[:-1] + (delay,))], axis=-1)
    return add(multiply(den, r_all), multiply(family.numerator(theta), blend))


def closed_loop(family: AffinePlantFamily, theta, r, s, delay: int = 0) -> np.ndarray:
    """Characteristic polynomial ``z^τ·D0(θ)·R + N0(θ)·S`` (batched over θ (..., p) and controllers)."""
    den = family.denominator(theta)
    if delay:
        den = np.concatenate([den, np.zeros(den.shape[:-1] + (delay,))], axis=-1)
    return add(multiply(den, r), multiply(family.numerator(theta), s))
