"""An exact stability-margin certificate for one candidate over a box of parameters (the edge theorem).

Candidate C_i = S_i/R_i closes the loop ``P(z, θ) = z^τ·D0(z, θ)·R_i + N0(z, θ)·S_i``,
affine in θ. Over a box B = [L, U] ⊂ R^p the set {P(·, θ) : θ ∈ B} is therefore a
polytope of polynomials, the convex hull of its 2^p vertex polynomials. Its
leading coefficient is lead(D0(θ)), affine too: when it keeps one sign at the
vertices the degree is the same over all of B. The edge theorem (Bartlett, Hollot
and Lin, 1988) then says that every root of every member lies in a simply
connected region (here the disc |z| ≤ ρ) if and only if this holds on the
p·2^(p-1) edges of the box.

The polynomials decided are the exact ones (:func:`exact_closed_loop`): the
stored floats of the family, of θ's box and of R_i and S_i are rational numbers,
and the loop's sums and products are formed in rationals, with no rounding.
Floats only estimate roots (to order the vertices and to find a witness).

Each vertex polynomial is decided with the exact Schur–Cohn test (a k-fold root
cluster, which the designer's pole placement makes, moves by (ε·|p|)^(1/k) under
an eigenvalue solver's rounding: 5e-3 for k = 7, too far to trust its side of ρ).
Each edge is a segment ``(1 - λ)·a + λ·b``, λ ∈ [0, 1], with endpoints a, b whose
roots lie strictly inside |z| < ρ. By the boundary crossing theorem and zero
exclusion (Bhattacharyya, Chapellat and Keel, 1995, ch. 1-2), a member has a root
on |z| = ρ iff ``a(ρw)/b(ρw)`` is real and negative at some |w| = 1, that is, at a
real zero ω of the trigonometric polynomial ``Im(a(ρe^{jω})·conj(b(ρe^{jω})))``
where the real part is negative. Writing that imaginary part as
``sin ω · Σ_m d_m U_{m-1}(cos ω)`` (Chebyshev polynomials of the second kind)
makes its zeros those of a polynomial in x = cos ω on (-1, 1), plus ω = 0 and π,
and ``Re(a·conj(b))`` is a polynomial in x too (Chebyshev T). Both are formed in
exact rational arithmetic from a, b and the bits of ρ, the zeros are isolated
with Sturm sequences and the sign of the real part is decided at each
(:mod:`multiamc_core.exact`): no eigenvalue solver, so the verdict is the same
on every CPU and BLAS build. (Floats failed here: for the shipped two-cart bank
the colleague-matrix roots put a(w)·conj(b(w)) 90° off the real axis at a
"zero", and a crossing that does not exist was found on one machine's CPU and
not on another's.) At each crossing λ = |a| / (|a| + |b|), in floats.

:func:`certify` bisects on ρ for the smallest proven radius (the candidate's
certified margin) and keeps, from the last radius that failed, a witness θ in the
box whose largest root modulus reaches that radius.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from . import exact
from .design import closed_loop
from .family import box_edges, box_vertices
from .polynomials import max_root_modulus

TOLERANCE = 1e-4  # bisection stops when the bracket [failed, proven] is this narrow
ROOT_WIDTH = Fraction(1, 2 ** 40)  # a crossing's cos ω is located to this width (for its λ only)


@dataclass(frozen=True)
class Certificate:
    """Result of :func:`certify` for one candidate over one box.

    Attributes
    ----------
    margin : float or None
        The smallest proven ρ (to :data:`TOLERANCE`, rounded up) with every root
        of every member in |z| ≤ ρ, over every delay checked; None when nothing
        below 1 is proven (the box is not certified Schur).
    witness : ndarray (p,) or None
        A θ of the box with max|root| ≥ ``requested`` (None when the box is
        certified at the requested radius).
    witness_root : float or None
        max|root| at the witness (largest over the delays).
    requested : float
        The radius asked for.
    degree_constant : bool
        Do the exact vertex loops' leading coefficients, lead(D0(θ_v)), keep one
        sign on the box (the condition of the edge theorem)?
    """

    margin: float | None
    witness: np.ndarray | None
    witness_root: float | None
    requested: float
    degree_constant: bool

    @property
    def certified(self) -> bool:
        """Is the box proven at the requested radius?"""
        return self.margin is not None and self.margin <= self.requested


def edge_crossings(a, b, rho: float) -> np.ndarray:
    """The λ ∈ [0, 1] at which ``(1 - λ)·a + λ·b`` has a root on |z| = ρ, sorted.

    Whether there is one is decided exactly on the bits of a, b and ρ (see the module docstring); a zero of
    Im(a·conj b) where Re vanishes too (a root on the circle) counts as a crossing. The λ are then floats.

    Parameters
    ----------
    a, b : sequence of float or Fraction, length n + 1
        Real polynomials of one degree (descending powers), both with every root
        strictly inside |z| < ρ; decided as the rationals they are.
    rho : float
        Radius of the circle.
    """
    n = len(a) - 1
    a_up, b_up = (p + [0] * (n + 1 - len(p)) for p in _scaled_integers(rho, a, b))
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    c = {m: sum(a_up[k] * b_up[k - m] for k in range(max(0, m), min(n, n + m) + 1)) for m in range(-n, n + 1)}
    t, u = _chebyshev_power_bases(n)
    imaginary, real = [0] * max(n, 1), [0] * (n + 1)  # Im = sin ω · imaginary(cos ω), Re = real(cos ω)
    real[0] = c[0]
    for m in range(1, n + 1):
        for i, coefficient in enumerate(u[m - 1]):
            imaginary[i] += (c[m] - c[-m]) * coefficient
        for i, coefficient in enumerate(t[m]):
            real[i] += (c[m] + c[-m]) * coefficient
    crossings = [Fraction(x) for x in (1, -1) if exact.sign_at(real, Fraction(x)) <= 0]  # ω = 0, π: sin ω = 0
    imaginary = exact.deflate(exact.deflate(exact.to_integers(imaginary)[0], 1), -1)
    if len(imaginary) > 1:  # else a and b are proportional (or Im vanishes only at ω = 0, π)
        zeros, real_sequence = exact.sturm_sequence(imaginary), exact.sturm_sequence(real)
        for interval in exact.isolate_roots(zeros, Fraction(-1), Fraction(1)):
            if exact.sign_at_root(real, real_sequence, zeros, interval) <= 0:
                crossings.append(sum(exact.refine_root(zeros, interval, ROOT_WIDTH)) / 2)
    x = np.array([float(x) for x in crossings])
    w = x + 1j * np.sqrt(np.clip(1 - x ** 2, 0, None))
    scale = rho ** np.arange(n, -1, -1)
    va, vb = np.abs(np.polyval(a * scale, w)), np.abs(np.polyval(b * scale, w))
    return np.sort(va / np.maximum(va + vb, np.finfo(float).tiny))


def roots_inside(p, rho: float) -> bool:
    """Whether every root of p (descending powers; floats or Fractions) lies in |z| < ρ, decided exactly on the
    rationals p and ρ are: the Schur–Cohn test of p(ρw) (multiamc_core.exact)."""
    if not rho > 0:
        raise ValueError(f"the radius must be positive, not {rho}")
    (scaled,) = _scaled_integers(rho, p)
    return exact.schur_stable(scaled)


def _scaled_integers(rho: float, *polys) -> list[list[int]]:
    """Each p(ρw) (p in descending powers of z; floats or Fractions) in ascending powers of w, exactly, all times
    one common positive integer (:func:`multiamc_core.exact.to_integers`)."""
    r = Fraction(float(rho))
    return exact.to_integers(*([Fraction(c) * r ** j for j, c in enumerate(p[::-1])] for p in polys))


def first_outside(polys, roots: np.ndarray, rho: float) -> int | None:
    """The polynomial of largest max|root| (``roots``, floats) among those with a root outside |z| < ρ, or None.

    Each polynomial is decided exactly (:func:`roots_inside`); the floats only order them, so that the worst is
    named. (A solver's roots of a k-fold cluster may be off by (ε·|p|)^(1/k), 5e-3 for k = 7: far more than
    their last bits.)"""
    for k in np.argsort(-np.asarray(roots), kind="stable"):
        if not roots_inside(polys[k], rho):
            return int(k)
    return None


def exact_closed_loop(family, theta, r, s, delay: int = 0) -> list[Fraction]:
    """``z^τ·D0(z, θ)·R + N0(z, θ)·S`` at one θ (p,), descending powers, in exact rationals: the stored floats of
    the family, θ, R and S are rational numbers, and the sums and products are formed without rounding (the
    polynomial the certificates decide; :func:`~multiamc_core.design.closed_loop` is its float estimate). For a
    family behind an integrator (``family.integrated``), D0·(z - 1) and z·N0 are formed from the plant's."""
    theta = [Fraction(float(t)) for t in np.ravel(theta)]
    plant = family.integrated or family  # behind an integrator: the plant's coefficients, times z - 1 and z exactly

    def affine(base, slopes):
        return [Fraction(float(c)) + sum((t * Fraction(float(row[i])) for t, row in zip(theta, slopes)), Fraction(0))
                for i, c in enumerate(base)]
    den, num = affine(plant.den_base, plant.den_slopes), affine(plant.num_base, plant.num_slopes)
    if family.integrated is not None:
        den, num = exact_multiply(den, [1, -1]), num + [Fraction(0)]
    return exact_add(exact_multiply(den + [Fraction(0)] * delay, r), exact_multiply(num, s))


def exact_multiply(p, q) -> list[Fraction]:
    """The product of two polynomials (descending powers; floats or Fractions), in exact rationals."""
    out = [Fraction(0)] * (len(p) + len(q) - 1)
    q = [Fraction(c) for c in q]
    for i, a in enumerate(p):
        a = Fraction(a)
        for j, b in enumerate(q):
            out[i + j] += a * b
    return out


def exact_add(p, q) -> list[Fraction]:
    """The sum of two polynomials of possibly different lengths (descending powers), in exact rationals."""
    n = max(len(p), len(q))
    return [Fraction(a) + Fraction(b) for a, b in zip([0] * (n - len(p)) + list(p), [0] * (n - len(q)) + list(q))]


def one_sign(values) -> bool:
    """Are all ``values`` non-zero and of one sign (the leading coefficients of a polytope of one degree)?"""
    return all(v > 0 for v in values) or all(v < 0 for v in values)


def _chebyshev_power_bases(n: int) -> tuple[list[list[int]], list[list[int]]]:
    """T_0..T_n and U_0..U_n in ascending powers of x, integer coefficients (T_{m+1} = 2x T_m - T_{m-1})."""
    bases = ([[1], [0, 1]], [[1], [0, 2]])
    for table in bases:
        for m in range(2, n + 1):
            following = [0] + [2 * v for v in table[m - 1]]
            for i, v in enumerate(table[m - 2]):
                following[i] -= v
            table.append(following)
    return bases


def _edge_test(loop, vertices: np.ndarray, rho: float):
    """Decide the box at radius ρ from its vertex polynomials ``loop`` = (exact, floats, float max|root|): the
    2^p exact polynomials, their floats (2^p, deg + 1) and their max|root| (2^p,).

    Returns (proven, witness θ or None): the witness is the worst of the vertices,
    the crossings and the midpoints between crossings on the failing edges.
    """
    exact_polys, polys, roots = loop
    k = first_outside(exact_polys, roots, rho)
    if k is not None:
        return False, vertices[k]
    best, witness = -np.inf, None
    for i, j in box_edges(vertices.shape[1]):
        lam = edge_crossings(exact_polys[i], exact_polys[j], rho)
        if lam.size == 0:
            continue
        trial = np.concatenate([lam, (lam[:-1] + lam[1:]) / 2])
        points = (1 - trial)[:, None] * vertices[i] + trial[:, None] * vertices[j]
        worst = max_root_modulus((1 - trial)[:, None] * polys[i] + trial[:, None] * polys[j])
        k = int(np.argmax(worst))
        if worst[k] > best:
            best, witness = worst[k], points[k]
    return witness is None, witness


def certify(family, r, s, lower, upper, requested: float = 1.0, delays=(0,), tolerance: float = TOLERANCE) -> Certificate:
    """The certified margin of candidate S/R over the box [lower, upper], for every delay in ``delays``.

    Parameters
    ----------
    family : AffinePlantFamily
    r, s : array_like
        The candidate's R (monic) and S, descending powers of z.
    lower, upper : array_like, shape (p,)
        The box.
    requested : float
        The radius to certify (1: Schur); a witness is kept when it is not proven.
    delays : sequence of int
        Input delays τ of the loops checked (the margin is the worst of them).
    tolerance : float
        Width of the final bisection bracket.
    """
    _check_box(lower, upper)
    vertices = box_vertices(lower, upper)
    loops = _vertex_loops(family, vertices, r, s, delays)
    vertex_roots = [roots for _, _, roots in loops]
    if not one_sign(_leads(loops)):
        roots = np.max(vertex_roots, axis=0)
        k = int(np.argmax(roots))
        return Certificate(None, vertices[k], float(roots[k]), requested, False)

    def proven(rho):
        return _prove_loops(loops, vertices, rho)

    ok, witness = proven(1.0)
    margin = None
    if ok:  # Schur is proven: bisect between 0 and 1 (a start from the worst vertex's float root, never provable,
        low, high = 0.0, 1.0  # would put the margin's last bits at the eigenvalue solver's mercy)
        witness = vertices[int(np.argmax(np.max(vertex_roots, axis=0)))]
        while high - low > tolerance:
            mid = (low + high) / 2
            ok_mid, found = proven(mid)
            if ok_mid:
                high = mid
            else:
                low, witness = mid, found
        margin = high
        if margin > requested >= low:  # the request lies inside the last bracket: decide it directly
            ok_request, found = proven(requested)
            if ok_request:
                margin = requested
            else:
                witness = found
    if margin is not None and margin <= requested:
        return Certificate(margin, None, None, requested, True)
    root = max(float(max_root_modulus(closed_loop(family, np.asarray(witness)[None], r, s, tau))[0]) for tau in delays)
    return Certificate(margin, np.asarray(witness, dtype=float), root, requested, True)


def _check_box(lower, upper) -> None:
    """A box is [lower, upper] with lower <= upper in every coordinate (equal: a face, a point)."""
    if np.any(np.asarray(lower, dtype=float) > np.asarray(upper, dtype=float)):
        raise ValueError(f"a box needs lower <= upper in every coordinate, got {list(np.ravel(lower))} and "
                         f"{list(np.ravel(upper))}")


def _vertex_loops(family, vertices: np.ndarray, r, s, delays) -> list[tuple]:
    """For each delay: (the exact vertex polynomials, their floats, their float max|root|)."""
    out = []
    for tau in delays:
        polys = closed_loop(family, vertices, r, s, tau)
        out.append(([exact_closed_loop(family, v, r, s, tau) for v in vertices], polys, max_root_modulus(polys)))
    return out


def _leads(loops) -> list[Fraction]:
    """The exact vertex loops' leading coefficients, lead(D0(θ_v)): the same for every delay (z^τ pads the end)."""
    return [p[0] for p in loops[0][0]]


def _prove_loops(loops, vertices, rho: float):
    """:func:`_edge_test` over the loops of several delays: (proven, witness of the first that fails)."""
    for loop in loops:
        ok, witness = _edge_test(loop, vertices, rho)
        if not ok:
            return False, witness
    return True, None


def prove(family, r, s, lower, upper, rho: float, delays=(0,)) -> tuple[bool, np.ndarray | None]:
    """Is every root of the candidate's loop in |z| < ρ for every θ of the box and every delay? (True, None)
    or (False, a witness θ). One radius, no bisection (the designer's test); the degree must be constant."""
    _check_box(lower, upper)
    vertices = box_vertices(lower, upper)
    loops = _vertex_loops(family, vertices, r, s, delays)
    leads = _leads(loops)
    if not one_sign(leads):
        return False, vertices[int(np.argmin(np.abs(np.array(leads, dtype=float))))]
    return _prove_loops(loops, vertices, rho)
