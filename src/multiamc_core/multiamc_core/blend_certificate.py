"""A sufficient certificate of assumption C2 (the blended loop is Schur) over every overlap of the boxes.

With the candidates A active and frozen weights β on the simplex Δ_A (β_i ≥ 0,
Σ β_i = 1), the multicontroller Σ β_i S_i/R_i closes the loop

    P(z; θ, β) = Σ_{i∈A} β_i Q_i(z; θ),   Q_i = Π_{j∈A∖i} R_j · (z^τ D0(z, θ) R_i + N0(z, θ) S_i)

(the D0 term is written with Σ β_i = 1). P is affine in θ for fixed β and
linear in β for fixed θ: it is multi-affine. By the mapping theorem (Zadeh and
Desoer; Bhattacharyya, Chapellat and Keel, 1995, ch. 11) its coefficient vector
over a box B of θ times Δ_A lies in the convex hull of the K = |A|·2^d vertex
polynomials Q_i(θ_v), θ_v the corners of B (formed in exact rationals, as the
candidates' own certificates form theirs). That hull is a polytope of
polynomials of one degree (every generator has the leading coefficient
lead D0(θ_v), which keeps one sign on Ω), so by the edge theorem (Bartlett, Hollot
and Lin, 1988) all its roots lie in |z| < ρ if they do on its edges. Every edge
joins two generators, so deciding every pair with
:func:`~multiamc_core.certificate.edge_crossings` is sufficient. Two
generators share a product of R_k, which every member of their segment keeps:
it is divided out (:meth:`Hull.segments`), and the R_k are decided on their
own, so each segment's degree is that of one candidate's loop plus one R_j. Where it
succeeds C2 is proven for every β, not only the mixer's β(θ); where it fails
nothing is shown and the grid check stands.

Cells: Ω is cut at every box bound, coordinate by coordinate. Each cell of that
arrangement, of any dimension (in each coordinate an interval between two
consecutive cuts, or one cut), has one set A of the closed boxes that contain
it. The mixer's β(θ) is supported on the set of the cell whose relative interior
holds θ: a bump is positive only inside its open box, and where every bump
vanishes β splits among the closed boxes holding θ. Cells with one box are that
candidate's own loop (its certificate covers them); a cell with the set of a
larger cell that contains it lies in that cell's hull and is not checked again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from itertools import combinations, product

import numpy as np

from .certificate import edge_crossings, exact_closed_loop, exact_multiply, first_outside, one_sign, roots_inside
from .family import box_cuts, box_vertices
from .polynomials import max_root_modulus


@dataclass(frozen=True)
class BlendCell:
    """One cell of the arrangement: the box [lower, upper] (some coordinates may be equal) and its boxes A."""

    lower: np.ndarray
    upper: np.ndarray
    active: tuple[int, ...]


@dataclass(frozen=True)
class BlendCertificate:
    """Result of :func:`certify_blends`.

    Attributes
    ----------
    cells : int
        Cells with two or more boxes that were decided (the others are inside them or single-candidate).
    unproven : list of BlendCell
        The cells whose hull is not proven at the radius (empty: C2 is proven on all of Ω).
    radius : float
        The radius ρ of the test (1: Schur).
    """

    cells: int
    unproven: list[BlendCell]
    radius: float

    @property
    def proven(self) -> bool:
        return not self.unproven


def arrangement_cells(lower, upper, omega_low, omega_high) -> list[BlendCell]:
    """The cells of Ω cut at every box bound that lie in two or more closed boxes and in no larger cell with the
    same boxes (see the module docstring). ``lower``, ``upper``: the boxes (N, p)."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    pieces = [[(a, b) for a, b in zip(cuts[:-1], cuts[1:])] + [(a, a) for a in cuts]  # intervals and single cuts
              for cuts in box_cuts(lower, upper, omega_low, omega_high)]

    def boxes_of(low, high):
        return tuple(int(i) for i in np.flatnonzero(np.all((lower <= low) & (high <= upper), axis=1)))

    cells = []
    for choice in product(*pieces):
        low, high = np.array([piece[0] for piece in choice]), np.array([piece[1] for piece in choice])
        active = boxes_of(low, high)
        if len(active) < 2:
            continue
        larger = False  # a cell one dimension up (a cut widened to a neighbouring interval) with the same boxes
        for c in np.flatnonzero(low == high):
            for piece in pieces[c]:
                if piece[0] < piece[1] and (piece[0] == low[c] or piece[1] == low[c]):
                    wide_low, wide_high = low.copy(), high.copy()
                    wide_low[c], wide_high[c] = piece
                    larger |= boxes_of(wide_low, wide_high) == active
        if not larger:
            cells.append(BlendCell(low, high, active))
    return cells


@dataclass(frozen=True)
class Hull:
    """A cell's blend hull, factored. Generator (i, v) is Q_i(θ_v) = L_i(θ_v)·Π_{j∈A∖i} R_j, where L_i(θ_v) =
    z^τ D0(θ_v) R_i + N0(θ_v) S_i is candidate i's own loop at the corner θ_v; all in exact rationals
    (:func:`~multiamc_core.certificate.exact_closed_loop`), descending powers."""

    active: tuple[int, ...]
    loops: dict  # i -> [L_i(θ_v) for each corner v]
    denominators: dict  # i -> R_i

    def generators(self) -> list[list[Fraction]]:
        """The |A|·2^d generators Q_i(θ_v), multiplied out."""
        out = []
        for i in self.active:
            others = [Fraction(1)]
            for j in self.active:
                if j != i:
                    others = exact_multiply(others, self.denominators[j])
            out += [exact_multiply(loop, others) for loop in self.loops[i]]
        return out

    def segments(self):
        """Each pair of generators as a segment's two ends, their common factor divided out: (L_i(θ_v), L_i(θ_w))
        for one candidate (common Π_{j≠i} R_j), (L_i(θ_v)·R_j, L_j(θ_w)·R_i) for two (common Π_{k≠i,j} R_k). A
        member of the whole segment has the roots of the reduced one and those of the common factor's R_k."""
        ends = [(i, v) for i in self.active for v in range(len(self.loops[i]))]
        times = {(i, v, j): exact_multiply(self.loops[i][v], self.denominators[j])
                 for i, v in ends for j in self.active if j != i}  # L_i(θ_v)·R_j
        for (i, v), (j, w) in combinations(ends, 2):
            yield (self.loops[i][v], self.loops[i][w]) if i == j else (times[i, v, j], times[j, w, i])


def hull_of(family, bank, cell: BlendCell, delay: int = 0) -> Hull:
    """The cell's :class:`Hull` (its corners' loops of every active candidate, exactly)."""
    corners = np.unique(box_vertices(cell.lower, cell.upper), axis=0)
    return Hull(cell.active,
                {i: [exact_closed_loop(family, c, bank.denominators[i], bank.numerators[i], delay) for c in corners]
                 for i in cell.active},
                {i: [Fraction(float(c)) for c in bank.denominators[i]] for i in cell.active})


def prove_hull(hull: Hull, rho: float = 1.0) -> bool:
    """Are all roots of every member of the hull in |z| < ρ? Sufficient: the generators' leading coefficients
    of one sign, every R_k and every own loop L_i(θ_v) inside (so every generator is), and no pair's reduced
    segment crossing |z| = ρ (:meth:`Hull.segments`); all decided exactly."""
    leads = []
    for i in hull.active:
        others = math.prod(hull.denominators[j][0] for j in hull.active if j != i)
        leads += [loop[0] * others for loop in hull.loops[i]]
    if not one_sign(leads):
        return False
    if any(not roots_inside(hull.denominators[i], rho) for i in hull.active):
        return False
    loops = [loop for i in hull.active for loop in hull.loops[i]]
    roots = [float(max_root_modulus(np.array(loop, dtype=float))) for loop in loops]  # degrees differ with R_i's
    if first_outside(loops, np.array(roots), rho) is not None:
        return False
    return all(edge_crossings(a, b, rho).size == 0 for a, b in hull.segments())


def certify_blends(family, bank, lower, upper, delay: int = 0, rho: float = 1.0) -> BlendCertificate:
    """Decide C2 on every overlap cell of the boxes [lower_i, upper_i] (N, p) of ``bank`` over ``family``'s Ω
    (see the module docstring), with an input delay of ``delay`` samples."""
    cells = arrangement_cells(lower, upper, family.lower, family.upper)
    unproven = [cell for cell in cells if not prove_hull(hull_of(family, bank, cell, delay), rho)]
    return BlendCertificate(cells=len(cells), unproven=unproven, radius=rho)
