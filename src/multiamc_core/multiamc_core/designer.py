"""Bank design for any θ-affine family: boxes, nominal points and one design pole, every candidate certified.

The method (docs/bank_design.md):

1. For each design pole, from the slowest to the fastest of :data:`POLES`
   (those below the requested margin M), split Ω like a k-d tree: start from Ω as
   one box; for each box pick the nominal point (of 3^p trial points at the
   weights :data:`NOMINAL_WEIGHTS` per axis, log scale on positive axes) whose
   candidate has the smallest max|root| on a small grid of the box; a box is done
   when :func:`certificate.prove` proves its candidate at M (every delay asked for).
   The worst failing box is halved along the axis that gives the better worse
   half. A pole is dropped as soon as the boxes needed exceed the budget.
2. The slowest pole that succeeds wins: a faster pole widens every certified box
   but makes the first transient under a wrong initial candidate violent.
3. Every box is widened by the overlap fraction (of its width, log scale) on each
   side inside Ω, as far as its certificate still holds (halving the fraction up
   to :data:`WIDEN_TRIES` times); mixing needs the overlaps.

Every number is rounded to :data:`DIGITS` significant digits before it is
certified, so what the scenario file says is exactly what was proven; the bank
itself is :func:`design.design_bank` of those nominal points, as the loader builds it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import product

import numpy as np
from scipy.signal import lfilter

from .certificate import Certificate, certify, prove
from .design import ControllerBank, SingularDesignError, closed_loop, design_bank, singular_points
from .family import AffinePlantFamily, box_grid, box_vertices, format_box, format_point
from .polynomials import max_root_modulus, multiply, pad_left

POLES = (0.85, 0.8, 0.75, 0.7, 0.65, 0.6, 0.55, 0.5, 0.45, 0.4)  # tried slowest first
NOMINAL_WEIGHTS = (0.35, 0.5, 0.65)  # trial nominal points per axis (fraction of the box, log scale if positive)
PROXY_POINTS = 5  # per axis: the grid on which trial nominal points are compared
WIDEN_TRIES = 5
INITIAL_INDEX_GRID = 1681  # points over Ω on which the initial candidate is chosen (41 × 41 for p = 2)
SPLIT_SLACK = 0.003  # boxes are split until proven at M - SPLIT_SLACK, leaving room for the overlaps
PEEL_STEPS = 6  # bisection steps on a peeled slab's width
DIGITS = 4
DEFAULT_OVERLAP = 0.15
DEFAULT_RATE = 0.05  # the gain rule's adaptation rate per sample, see regressor_gains


class DesignError(ValueError):
    """No certified bank within the budget, or the family is not stabilisable somewhere in Ω."""


@dataclass(frozen=True)
class BankDesign:
    """A designed bank: boxes (N, p), nominal points (N, p), the pole, the bank and each box's certificate."""

    lower: np.ndarray
    upper: np.ndarray
    nominal: np.ndarray
    pole: float
    bank: ControllerBank
    certificates: list[Certificate]
    poles_tried: list[tuple[float, str]]  # (pole, outcome) in the order tried

    @property
    def size(self) -> int:
        return len(self.lower)


def round_sig(values, digits: int = DIGITS, direction: str = "nearest") -> np.ndarray:
    """Round to ``digits`` significant digits: to the nearest, ``down`` or ``up``."""
    values = np.asarray(values, dtype=float)
    out = np.empty_like(values)
    op = {"nearest": np.round, "down": np.floor, "up": np.ceil}[direction]
    for k, v in np.ndenumerate(values):
        if v == 0 or not np.isfinite(v):
            out[k] = v
            continue
        step = 10.0 ** (np.floor(np.log10(abs(v))) - digits + 1)
        out[k] = float(f"{op(v / step) * step:.{digits + 2}g}")
    return out


def _to_scale(values, logs):
    return np.where(logs, np.log(np.where(logs, values, 1.0)), values)


def _from_scale(values, logs):
    return np.where(logs, np.exp(values), values)


class _Designer:
    """One design run: the family, Ω, the margin, the delays; memoised candidates per (box, pole)."""

    def __init__(self, family: AffinePlantFamily, margin: float, delays, progress=None):
        self.family, self.margin, self.delays = family, margin, tuple(delays)
        self.logs = family.lower > 0
        self.progress = progress or (lambda message: None)

    def candidate(self, lower, upper, pole):
        """(nominal, R, S, proxy max|root|) of the best trial nominal point of the box."""
        p = self.family.parameter_count
        lo, hi = _to_scale(lower, self.logs), _to_scale(upper, self.logs)
        trials = np.array(list(product(NOMINAL_WEIGHTS, repeat=p)))
        nominal = round_sig(_from_scale(lo + trials * (hi - lo), self.logs))
        nominal = np.clip(nominal, lower, upper)
        try:
            bank = design_bank(self.family, nominal, pole)
        except SingularDesignError:
            raise DesignError(f"not stabilisable by pole placement near θ = {format_point(nominal[len(nominal) // 2])}"
                              " in Ω: D0 and N0 (nearly) share a root there") from None
        grid = box_grid(lower, upper, (PROXY_POINTS,) * p).reshape(-1, p)
        worst = np.zeros(len(nominal))
        for tau in self.delays:
            loops = closed_loop(self.family, grid[:, None], bank.denominators, bank.numerators, tau)
            worst = np.maximum(worst, max_root_modulus(loops).max(axis=0))
        k = int(np.argmin(worst))
        return nominal[k], bank.denominators[k], bank.numerators[k], float(worst[k])

    def proven(self, lower, upper, r, s, slack: float = SPLIT_SLACK) -> bool:
        return prove(self.family, r, s, lower, upper, self.margin - slack, self.delays)[0]

    def split(self, lower, upper, pole, limit: int):
        """k-d split of [lower, upper] until every box is proven at the margin, or None past ``limit`` boxes.

        Returns (boxes, worst failing box, its proxy max|root|)."""
        first = self.candidate(lower, upper, pole)
        boxes = [(lower, upper, first, self.proven(lower, upper, first[1], first[2]))]
        while True:
            failing = [b for b in boxes if not b[3]]
            if not failing:
                return boxes, None, None
            worst = max(failing, key=lambda b: b[2][3])
            boxes = [b for b in boxes if b is not worst]
            if len(boxes) + len(failing) > limit:
                return None, worst, worst[2][3]
            for a, b, found in self.cut(worst[0], worst[1], pole):
                boxes.append((a, b, found, self.proven(a, b, found[1], found[2])))

    def cut(self, lo, hi, pole):
        """Two boxes from [lo, hi]: the largest proven slab peeled off one end of one axis, else the halves
        along the axis whose worse half has the smaller proxy max|root|."""
        s_lo, s_hi = _to_scale(lo, self.logs), _to_scale(hi, self.logs)
        best_peel, halves_options = None, []
        for axis in range(len(lo)):
            for side in (0, 1):
                fraction = self.peel(lo, hi, axis, side, pole)
                if fraction is not None and (best_peel is None or fraction[0] > best_peel[0]):
                    best_peel = fraction
            cut = float(round_sig(_from_scale((s_lo + s_hi) / 2, self.logs)[axis]))
            if lo[axis] < cut < hi[axis]:
                pair = self.at(lo, hi, axis, cut)
                found = [self.candidate(a, b, pole) for a, b in pair]
                halves_options.append((max(f[3] for f in found), pair, found))
        if best_peel is not None:
            _, pair, found = best_peel
            return [(a, b, f) for (a, b), f in zip(pair, found)]
        if not halves_options:
            raise DesignError(f"box {format_box(lo, hi)} cannot be split further at {DIGITS} significant digits")
        _, pair, found = min(halves_options, key=lambda o: o[0])
        return [(a, b, f) for (a, b), f in zip(pair, found)]

    @staticmethod
    def at(lo, hi, axis, cut):
        """The two boxes of [lo, hi] cut at ``cut`` on ``axis``."""
        left_hi, right_lo = hi.copy(), lo.copy()
        left_hi[axis], right_lo[axis] = cut, cut
        return [(lo, left_hi), (right_lo, hi)]

    def peel(self, lo, hi, axis, side, pole):
        """(fraction, boxes, candidates) of the widest proven slab at ``side`` (0: lower end) of ``axis``, or None.

        Bisection on the slab's width (log scale on positive axes) over PEEL_STEPS steps."""
        a, b = _to_scale(lo, self.logs)[axis], _to_scale(hi, self.logs)[axis]
        good, low, high = None, 0.0, 1.0
        for _ in range(PEEL_STEPS):
            mid = (low + high) / 2
            cut = float(round_sig(_from_scale(np.array([a + mid * (b - a) if side == 0 else b - mid * (b - a)]),
                                              self.logs[axis:axis + 1])[0]))
            if not lo[axis] < cut < hi[axis]:
                break
            pair = self.at(lo, hi, axis, cut)
            slab = pair[side]
            found = self.candidate(slab[0], slab[1], pole)
            if self.proven(slab[0], slab[1], found[1], found[2]):
                good, low = (mid, pair, found), mid
            else:
                high = mid
        if good is None:
            return None
        mid, pair, found = good
        rest = pair[1 - side]
        return mid, pair, [found, self.candidate(rest[0], rest[1], pole)][::1 - 2 * side]


    def widen(self, lower, upper, r, s, overlap: float):
        """The box widened by ``overlap`` of its width on each side inside Ω, as far as it stays proven."""
        family = self.family
        lo, hi = _to_scale(lower, self.logs), _to_scale(upper, self.logs)
        for attempt in range(WIDEN_TRIES + 1):
            fraction = overlap / 2 ** attempt
            width = (hi - lo) * fraction
            new_lo = np.maximum(round_sig(_from_scale(lo - width, self.logs), direction="down"), family.lower)
            new_hi = np.minimum(round_sig(_from_scale(hi + width, self.logs), direction="up"), family.upper)
            new_lo = np.where(lower <= family.lower, family.lower, new_lo)
            new_hi = np.where(upper >= family.upper, family.upper, new_hi)
            if self.proven(new_lo, new_hi, r, s, slack=0.0):
                return new_lo, new_hi
        return lower, upper


def design(family: AffinePlantFamily, margin: float, delays=(0,), candidates_max: int = 16,
           overlap: float = DEFAULT_OVERLAP, poles=POLES, progress=None) -> BankDesign:
    """A bank whose every candidate is certified at ``margin`` on its box, for every delay in ``delays``.

    Parameters
    ----------
    family : AffinePlantFamily
        With Ω = [family.lower, family.upper].
    margin : float
        The radius M every candidate must be proven at over its box (0 < M < 1).
    delays : sequence of int
        The input delays τ the certificates must hold for.
    candidates_max : int
        The budget of candidates.
    overlap : float
        Fraction of each box's width (log scale on positive axes) it is widened by on each side.
    poles : sequence of float
        Design poles, tried in order (slowest first); those ≥ ``margin`` are skipped.
    progress : callable, optional
        Called with a line of text per pole tried.

    Raises
    ------
    DesignError
        When no pole reaches the margin within the budget (naming the worst box
        and the best max|root| found there), or pole placement is singular in Ω.
    """
    if not 0 < margin < 1:
        raise DesignError(f"the margin must be in (0, 1), got {margin:g}")
    bad = unstabilisable_point(family)
    if bad is not None:
        raise DesignError(f"not stabilisable at θ = {format_point(bad)} in Ω: D0 and N0 share a root there "
                          "(the pole-placement equation is singular)")
    worker = _Designer(family, margin, delays, progress)
    tried, best = [], None
    lower, upper = family.lower.astype(float), family.upper.astype(float)
    for pole in (p for p in poles if p < margin):
        boxes, worst, root = worker.split(lower, upper, pole, candidates_max)
        if boxes is None:
            tried.append((pole, f"more than {candidates_max} boxes (worst {format_box(worst[0], worst[1])}, "
                                f"max|root| {root:.4f})"))
            worker.progress(f"pole {pole:g}: {tried[-1][1]}")
            if best is None or root < best[2]:
                best = (worst[0], worst[1], root, pole)
            continue
        tried.append((pole, f"{len(boxes)} boxes"))
        worker.progress(f"pole {pole:g}: {len(boxes)} boxes proven at {margin:g}; widening into overlaps")
        boxes.sort(key=lambda b: tuple(b[0]))
        widened = [worker.widen(b[0], b[1], b[2][1], b[2][2], overlap) for b in boxes]
        nominal = np.array([b[2][0] for b in boxes])
        bank = design_bank(family, nominal, pole)
        low = np.array([w[0] for w in widened])
        high = np.array([w[1] for w in widened])
        certificates = [certify(family, bank.denominators[i], bank.numerators[i], low[i], high[i], margin, delays)
                        for i in range(len(boxes))]
        return BankDesign(low, high, nominal, pole, bank, certificates, tried)
    if best is None:
        raise DesignError(f"no design pole below the margin {margin:g} to try")
    raise DesignError(f"margin {margin:g} not reached within {candidates_max} candidates for any pole "
                      f"{', '.join(f'{p:g}' for p, _ in tried)}: box {format_box(best[0], best[1])} failed, "
                      f"best max|root| there {best[2]:.4f} (pole {best[3]:g})")


def unstabilisable_point(family: AffinePlantFamily, lines: int = 21) -> np.ndarray | None:
    """A θ in Ω where D0 and N0 share a root (the Sylvester matrix is singular), or None.

    Exact along each line searched (:func:`.design.singular_points`: the lines
    parallel to each axis through a grid of ``lines`` points per other coordinate).
    """
    found = singular_points(family, family.order - 1, (lines,) * family.parameter_count)
    return found[0] if len(found) else None


def initial_index(family: AffinePlantFamily, bank: ControllerBank,
                  grid_size: int = INITIAL_INDEX_GRID) -> tuple[int, np.ndarray]:
    """The candidate with the smallest worst max|root| over Ω's grid, and every candidate's worst (N,).

    The first steps run under the initial candidate whatever θ* is; the smaller
    its worst root over Ω, the milder the transient before the first switch
    (a candidate that destabilises part of Ω has a worst root above 1 there).
    The grid has ⌈grid_size^(1/p)⌉ points per axis (41 × 41 for p = 2).
    """
    p = family.parameter_count
    per_axis = math.ceil(grid_size ** (1 / p) - 1e-9)
    grid = box_grid(family.lower, family.upper, (per_axis,) * p).reshape(-1, p)
    loops = closed_loop(family, grid[:, None], bank.denominators, bank.numerators)
    worst = max_root_modulus(loops).max(axis=0)
    return int(np.argmin(worst)), worst


def without_pole_at_one(family: AffinePlantFamily, tolerance: float = 1e-9) -> np.ndarray | None:
    """A corner of Ω where the plant has no pole at z = 1 (D0(1, θ) ≠ 0, beyond rounding), or None when it has
    one for every θ (D0(1, θ) is affine in θ: zero at every corner means zero on Ω). Then a loop
    u = -(S/R)(y - y_m) with Schur R leaves a static error on a constant y_m, and the controller needs the
    internal model z/(z - 1) (Config.integrator)."""
    corners = box_vertices(family.lower, family.upper)
    at_one = family.at_one(corners)[0]
    scale = np.abs(family.denominator(corners)).sum(axis=-1)
    outside = np.flatnonzero(np.abs(at_one) > tolerance * scale)
    return corners[outside[np.argmax(np.abs(at_one[outside]))]] if outside.size else None


def needs_integrator(family: AffinePlantFamily) -> bool:
    """Does the plant lack a pole at z = 1 somewhere on Ω (:func:`without_pole_at_one`)?"""
    return without_pole_at_one(family) is not None


def regressor_gains(family: AffinePlantFamily, bank: ControllerBank, nominal, filter_poly, reference,
                    rate: float = DEFAULT_RATE, integrator: bool = False) -> np.ndarray:
    """The diagonal Γ: ``Γ_jj = rate / ms_j``, ms_j the mean square of the regressor φ_j.

    ms_j is the geometric mean over the candidates of φ_j's mean square over one
    period of the square-wave reference, in candidate i's loop at its nominal
    θ_i, where ``φ_j / y_m = S (N_j D0 − D_j N0) / (Λp · (D0 R + N0 S))``. With
    m_s² ≈ 1, Γ_jj φ_j² is then about ``rate`` on average: each parameter's error
    shrinks at about the same rate per sample, whatever the parameters' scales.
    ``family`` is the plant's; with ``integrator`` the candidates S/R sit behind
    z/(z - 1), so the controller is z·S / ((z - 1)·R) in that formula.

    Parameters
    ----------
    reference : sequence of float
        (low, high, samples per half period) of the square wave.
    """
    low, high, half = reference
    signal = np.concatenate([np.full(int(half), high), np.full(int(half), low)] * 2)
    nominal = np.asarray(nominal, dtype=float)
    squares = np.empty((bank.size, family.parameter_count))
    loop = family.with_integrator() if integrator else family
    for i in range(bank.size):
        d0, n0 = family.denominator(nominal[i:i + 1])[0], family.numerator(nominal[i:i + 1])[0]
        r, s = bank.denominators[i], bank.numerators[i]
        den = multiply(filter_poly, closed_loop(loop, nominal[i:i + 1], r, s)[0])
        s_plant = np.append(s, 0.0) if integrator else s  # z·S
        for j in range(family.parameter_count):
            num = multiply(s_plant, multiply(family.num_slopes[j], d0) - multiply(family.den_slopes[j], n0))
            phi = lfilter(pad_left(num, den.size), den, signal)
            squares[i, j] = np.mean(phi[len(phi) // 2:] ** 2)  # the second period: past the start from rest
    with np.errstate(divide="ignore"):
        mean_square = np.exp(np.mean(np.log(squares), axis=0))
    if np.any(~(mean_square > 0)):
        raise DesignError("a regressor φ_j is identically zero: θ_j does not enter the plant")
    return rate / mean_square


def monte_carlo_grid(result: BankDesign, plant, limit: int) -> np.ndarray:
    """θ* points (K ≤ ``limit``, p): Ω's corners, then the centres of the overlaps Ω_i ∩ Ω_j, evenly picked.

    Only physical points are kept where the plant model has a physical meaning
    (``plant.to_physical``); its corners are then ``plant.physical_corners()``.
    """
    family = plant.family()
    logs = family.lower > 0
    corners = plant.physical_corners() if hasattr(plant, "physical_corners") else box_vertices(family.lower, family.upper)
    centres = []
    for i in range(result.size):
        for j in range(i + 1, result.size):
            lo, hi = np.maximum(result.lower[i], result.lower[j]), np.minimum(result.upper[i], result.upper[j])
            if np.all(lo < hi):
                centres.append(_from_scale((_to_scale(lo, logs) + _to_scale(hi, logs)) / 2, logs))
    centres = np.array(centres).reshape(-1, family.parameter_count)
    if hasattr(plant, "to_physical") and len(centres):
        centres = centres[~np.isnan(plant.to_physical(centres)[0])]
    room = max(limit - len(corners), 0)
    if len(centres) > room:
        centres = centres[np.round(np.linspace(0, len(centres) - 1, room)).astype(int)]
    points = np.concatenate([corners, centres]) if len(centres) else np.asarray(corners)
    return np.clip(round_sig(points), family.lower, family.upper)
