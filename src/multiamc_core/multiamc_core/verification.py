"""The checks of a bank, one path for every p (an interval is a box with p = 1).

:func:`verify_bank`, the full report (scripts/verify_bank.py): each candidate's
exact certificate over its box Ω_i (module certificate: the edge theorem, the
certified margin by bisection), the grid cross-check on Ω_i, the candidate's
stability region Θ_i sampled on a grid of a region (Ω unless asked otherwise),
Schur R_i, the cover of Ω and assumption C2 (the blended loop is Schur) on a
dense grid of Ω, with the sufficient proof of C2 over the overlaps beside it
(module blend_certificate).

:func:`startup_check`, the gate the scripts run at every start: each box
proven Schur at the radius 1 (no bisection, no grid), Schur R_i, the cover, and
C2 on the points of the same dense grid of Ω that lie in two or more closed
boxes. Elsewhere β is one-hot, so the blended loop is the candidate's own loop,
which its certificate already covers. So a bank the gate passes fails
:func:`verify_bank` at the radius 1 only where a grid's float roots put a
root of a proven loop on or outside the circle (a root cluster within the
solver's rounding of it).

Grids (:func:`grid_points`): the file's ``verification.grid_points`` per
coordinate over Ω and over each Ω_i where it gives them; otherwise steps of
:data:`GRID_STEP` (C2: half steps) for one parameter and
:data:`DEFAULT_GRID_POINTS` per coordinate for more, since a grid costs points^p.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from .blend_certificate import BlendCertificate, certify_blends
from .certificate import Certificate, certify, exact_closed_loop, prove, roots_inside
from .design import blended_closed_loop, closed_loop
from .family import box_grid, format_point, uncovered_point
from .mixer import Mixer
from .polynomials import max_root_modulus

if TYPE_CHECKING:
    from .config import Config

GRID_STEP = 0.001
DEFAULT_GRID_POINTS = 41  # per coordinate, for p ≥ 2 parameters
ACTIVE_WEIGHT = 1e-12  # candidates with β_i below this are left out of the blended loop


PAPER_REGION = (GRID_STEP, 5.0)  # the paper's Table 1 searches the stability intervals on (0, 5]


def interval_region(family) -> tuple[float, float]:
    """Where a one-parameter bank's stability intervals Θ_i are searched by default: the paper's (0, 5] when Ω
    lies inside it, else Ω widened by its width on each side (kept at or above GRID_STEP where Ω is positive)."""
    lo, hi = float(family.lower[0]), float(family.upper[0])
    if PAPER_REGION[0] <= lo and hi <= PAPER_REGION[1]:
        return PAPER_REGION
    width = hi - lo
    return (max(lo - width, GRID_STEP) if lo > 0 else lo - width), hi + width


def grid_points(config: Config, lower, upper, refine: int = 1) -> tuple[int, ...]:
    """Points per coordinate of the verification grid over the box [lower, upper] (see the module docstring).

    ``refine``: the step-based default is that many times finer (C2's half steps).
    """
    if config.grid_points:
        return tuple(config.grid_points)
    if len(lower) > 1:
        return (DEFAULT_GRID_POINTS,) * len(lower)
    return tuple(max(2, int(round(refine * (hi - lo) / GRID_STEP)) + 1) for lo, hi in zip(lower, upper))


def grid_roots(family, r, s, lower, upper, points, delay: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The grid cross-check: a regular grid of the box (vertices included) (G, p) and the loop's max|root| there (G,)."""
    grid = box_grid(lower, upper, points).reshape(-1, len(lower))
    return grid, max_root_modulus(closed_loop(family, grid, r, s, delay))


def blended_max_root(config: Config, theta, delay: int = 0) -> np.ndarray:
    """Largest closed-loop root modulus with the multicontroller C(z; β(θ)), for each θ (G, p) -> (G,)."""
    theta = config.points(theta)
    beta = Mixer(config.lower, config.upper).weights(theta)
    active = beta > ACTIVE_WEIGHT
    worst = np.empty(len(theta))
    for pattern in np.unique(active, axis=0):
        rows = np.all(active == pattern, axis=1)
        poly = blended_closed_loop(config.loop_family, config.bank, theta[rows], beta[rows], np.flatnonzero(pattern),
                                   delay)
        worst[rows] = max_root_modulus(poly)
    return worst


def c2_grid(config: Config) -> np.ndarray:
    """The dense grid of Ω on which C2 is checked, (G, p)."""
    family = config.family
    return box_grid(family.lower, family.upper,
                    grid_points(config, family.lower, family.upper, refine=2)).reshape(-1, config.parameter_count)


# --- the full report -------------------------------------------------------------------------

@dataclass
class CandidateReport:
    """The checks of one candidate C_i (0-based ``index``) over its box Ω_i = [lower, upper].

    ``grid_worst`` is the largest max|root| on Ω_i's grid (vertices included) and
    ``grid_worst_at`` where; ``subset_fraction`` is the share of that grid where
    the loop is Schur. ``region_stable`` marks the points of the report's
    ``region`` grid that the candidate stabilises (its stability region Θ_i).
    ``contradicted_at`` is a grid point whose exact loop has a root outside the
    certified margin (None: there is none). The certificate rules that out, so
    one would be a fault of the certificate; a float root beyond the margin
    where the exact loop is inside is the solver's rounding (root clusters).
    """

    index: int
    lower: np.ndarray
    upper: np.ndarray
    certificate: Certificate
    grid_worst: float
    grid_worst_at: np.ndarray
    subset_fraction: float
    region_stable: np.ndarray
    r_max_root: float
    contradicted_at: np.ndarray | None = None

    @property
    def region_fraction(self) -> float:
        """Share of the region's grid that the candidate stabilises."""
        return float(np.mean(self.region_stable))

    @property
    def subset_inside(self) -> bool:
        """Ω_i ⊂ Θ_i on the grid."""
        return self.subset_fraction == 1.0

    @property
    def r_schur(self) -> bool:
        return self.r_max_root < 1

    @property
    def ok(self) -> bool:
        return self.subset_inside and self.r_schur and self.certificate.certified and self.contradicted_at is None


@dataclass
class _BankWide:
    """The checks of the whole bank: the cover of Ω and C2 (worst max|root| over ``c2_points`` points, and where)."""

    uncovered: np.ndarray | None  # a point of Ω in no Ω_i
    c2_worst_root: float
    c2_worst_theta: np.ndarray | None
    c2_points: int

    @property
    def covers(self) -> bool:
        return self.uncovered is None

    @property
    def c2_holds(self) -> bool:
        return self.c2_worst_root < 1


@dataclass
class BankReport(_BankWide):
    """Result of :func:`verify_bank`; C2 is checked on all of its dense grid of Ω."""

    candidates: list[CandidateReport]
    margin: float
    delay: int
    c2_failures: np.ndarray  # (F, p): points of C2's grid where the blended loop is not Schur
    grid_points: tuple[int, ...]  # per coordinate, over Ω
    region: np.ndarray  # (G, p): the grid on which each region_stable is sampled
    c2_certificate: BlendCertificate  # the sufficient proof of C2 over the overlaps (module blend_certificate)

    @property
    def single_candidate_suffices(self) -> bool:
        """Does one candidate stabilise all of the region's grid (for the default region Ω: no mixing is needed)?"""
        return any(c.region_fraction == 1.0 for c in self.candidates)

    @property
    def ok(self) -> bool:
        """Every candidate certified at the margin and inside its Θ_i on the grid, R_i Schur, the cover and C2."""
        return self.covers and self.c2_holds and all(c.ok for c in self.candidates)


def verify_bank(config: Config, delay: int = 0, margin: float = 1.0, region=None, progress=None) -> BankReport:
    """Run every check on the configuration's bank (see the module docstring).

    Parameters
    ----------
    delay : int
        Input delay τ (samples) in the loops.
    margin : float
        The radius each candidate must be certified at over its box (1: Schur).
    region : (lower, upper), optional
        The box on whose grid each candidate's stability region is sampled (default Ω).
    progress : callable, optional
        Called as ``progress(done, total)`` after each candidate.
    """
    family, bank = config.loop_family, config.bank
    p = config.parameter_count
    low, high = (family.lower, family.upper) if region is None else (np.asarray(b, dtype=float) for b in region)
    region_grid = box_grid(low, high, grid_points(config, low, high)).reshape(-1, p)
    candidates = []
    for i in range(bank.size):
        r, s = bank.denominators[i], bank.numerators[i]
        lower, upper = config.lower[i], config.upper[i]
        grid, roots = grid_roots(family, r, s, lower, upper, grid_points(config, lower, upper), delay)
        k = int(np.argmax(roots))
        certificate = certify(family, r, s, lower, upper, margin, (delay,))
        candidates.append(CandidateReport(
            index=i, lower=lower, upper=upper, certificate=certificate,
            grid_worst=float(roots[k]), grid_worst_at=grid[k], subset_fraction=float(np.mean(roots < 1)),
            region_stable=max_root_modulus(closed_loop(family, region_grid, r, s, delay)) < 1,
            r_max_root=float(max_root_modulus(r)),
            contradicted_at=_contradiction(family, r, s, grid, roots, certificate.margin, delay)))
        if progress is not None:
            progress(i + 1, bank.size)
    grid = c2_grid(config)
    worst = blended_max_root(config, grid, delay)
    k = int(np.argmax(worst))
    return BankReport(uncovered=uncovered_point(config.lower, config.upper, family.lower, family.upper),
                      c2_worst_root=float(worst[k]), c2_worst_theta=grid[k], c2_points=len(grid), candidates=candidates,
                      margin=margin, delay=delay, c2_failures=grid[worst >= 1],
                      grid_points=grid_points(config, family.lower, family.upper), region=region_grid,
                      c2_certificate=certify_blends(family, bank, config.lower, config.upper, delay))


def _contradiction(family, r, s, grid, roots, margin, delay: int) -> np.ndarray | None:
    """The first grid point (worst float root first) whose exact loop has a root outside the certified ``margin``,
    among those whose float roots say so; None if there is none (or no margin was proven)."""
    if margin is None:
        return None
    for k in np.flatnonzero(roots >= margin)[np.argsort(-roots[roots >= margin], kind="stable")]:
        if not roots_inside(exact_closed_loop(family, grid[k], r, s, delay), margin):
            return grid[k]
    return None


def stable_intervals(report: BankReport) -> list[list[tuple[float, float]]]:
    """Each candidate's stable stretches of a one-parameter region's grid as (first θ, last θ): its Θ_i."""
    if report.region.shape[1] != 1:
        raise ValueError("stability intervals need a one-parameter region")
    theta = report.region[:, 0]
    out = []
    for c in report.candidates:
        edges = np.flatnonzero(np.diff(np.concatenate([[0], c.region_stable.astype(int), [0]])))
        out.append([(float(theta[a]), float(theta[b - 1])) for a, b in zip(edges[::2], edges[1::2])])
    return out


# --- the start-up gate -----------------------------------------------------------------------

@dataclass
class StartupCheck(_BankWide):
    """Result of :func:`startup_check`; C2 is checked on the points of its grid in two or more boxes (worst 0, at
    None, when there are none)."""

    unproven: list[tuple[int, np.ndarray]]  # (0-based index, witness θ) of boxes not proven Schur
    r_not_schur: list[int]  # 0-based indices of candidates whose R_i is not Schur

    @property
    def ok(self) -> bool:
        return not self.unproven and not self.r_not_schur and self.covers and self.c2_holds


def startup_check(config: Config, delay: int = 0) -> StartupCheck:
    """The cheap gate of every start (see the module docstring): certificates at radius 1, R_i, cover, C2."""
    family, bank = config.loop_family, config.bank
    unproven = []
    for i in range(bank.size):
        ok, witness = prove(family, bank.denominators[i], bank.numerators[i], config.lower[i], config.upper[i], 1.0,
                            (delay,))
        if not ok:
            unproven.append((i, witness))
    r_not_schur = [int(i) for i in np.flatnonzero(max_root_modulus(bank.denominators) >= 1)]
    grid = c2_grid(config)
    held = np.sum(np.all((grid[:, None] >= config.lower) & (grid[:, None] <= config.upper), axis=-1), axis=-1)
    shared = grid[held >= 2]
    worst, at = 0.0, None
    if len(shared):
        roots = blended_max_root(config, shared, delay)
        k = int(np.argmax(roots))
        worst, at = float(roots[k]), shared[k]
    return StartupCheck(uncovered=uncovered_point(config.lower, config.upper, family.lower, family.upper),
                        c2_worst_root=worst, c2_worst_theta=at, c2_points=len(shared), unproven=unproven,
                        r_not_schur=r_not_schur)


# --- subsets from the delayed stability intervals --------------------------------------------

PROPOSAL_MARGINS = (0.05, 0.10, 0.15, 0.20, 0.25, 0.30)  # tried in order by propose_robust_subsets
PROPOSAL_OVERLAP = 0.5


class ProposalError(ValueError):
    """No subsets satisfy the proposal rule (e.g. neighbouring delayed intervals do not overlap)."""


@dataclass
class SubsetProposal:
    """Subsets Ω_i proposed inside the (delayed) stability intervals, and their checks."""

    lower: np.ndarray
    upper: np.ndarray
    delay: int
    margin: float
    overlap: float
    intervals: list[tuple[float, float]]  # the Θ_i (with the delay) the rule started from
    report: BankReport  # verify_bank with the delay, on the proposed subsets
    report_without_delay: BankReport

    @property
    def ok(self) -> bool:
        return self.report.ok and self.report_without_delay.ok


def _main_stretch(stretches, omega) -> tuple[float, float]:
    """The longest stable stretch that meets Ω (log length)."""
    meets = [(a, b) for a, b in stretches if b >= omega[0] and a <= omega[1]]
    if not meets:
        raise ProposalError("a candidate stabilises no θ in Ω")
    return max(meets, key=lambda ab: np.log(ab[1] / ab[0]))


def subsets_inside_intervals(intervals, omega, margin: float, overlap: float = PROPOSAL_OVERLAP):
    """Subsets Ω_i inside the intervals Θ_i that cover Ω (the proposal rule).

    Rule (log scale, since the Θ_i grow geometrically with θ):

    1. shrink every Θ_i = [a_i, b_i] by the relative ``margin`` m:
       T_i = [a_i (1 + m), b_i / (1 + m)] ∩ Ω;
    2. between neighbours (ordered by a_i) the overlap Ω_i ∩ Ω_{i+1} = [L_{i+1}, U_i]
       is the middle fraction ``overlap`` f of T_i ∩ T_{i+1}, centred on its
       geometric centre c = √(pq): [c (q/p)^(-f/2), c (q/p)^(f/2)];
    3. L_1 = min Ω and U_N = max Ω (these must lie in T_1 and T_N).

    Every Ω_i is then inside T_i ⊂ Θ_i, and the Ω_i cover Ω.

    Raises
    ------
    ProposalError
        When neighbouring shrunk intervals do not overlap, or Ω's ends are not
        inside the first or last one.
    """
    if margin < 0 or not 0 < overlap <= 1:
        raise ValueError("margin must be >= 0 and overlap in (0, 1]")
    intervals = [tuple(map(float, ab)) for ab in intervals]
    order = np.argsort([a for a, _ in intervals])
    shrunk = [(max(a * (1 + margin), omega[0]), min(b / (1 + margin), omega[1])) for a, b in intervals]
    n = len(intervals)
    lower, upper = np.empty(n), np.empty(n)
    first, last = order[0], order[-1]
    if not shrunk[first][0] <= omega[0] or not shrunk[last][1] >= omega[1]:
        raise ProposalError(f"with margin {margin:g} the shrunk intervals do not reach Ω's ends")
    lower[first], upper[last] = omega[0], omega[1]
    for i, j in zip(order[:-1], order[1:]):
        p, q = max(shrunk[i][0], shrunk[j][0]), min(shrunk[i][1], shrunk[j][1])
        if not p < q:
            raise ProposalError(f"with margin {margin:g}, Θ_{i + 1} and Θ_{j + 1} do not overlap")
        centre, half = np.sqrt(p * q), (q / p) ** (overlap / 2)
        lower[j], upper[i] = centre / half, centre * half
    for i in range(n):
        if not (shrunk[i][0] - 1e-12 <= lower[i] < upper[i] <= shrunk[i][1] + 1e-12):
            raise ProposalError(f"with margin {margin:g}, Ω_{i + 1} would not fit inside its interval")
    return lower, upper


def propose_subsets(config: Config, delay: int, margin: float, overlap: float = PROPOSAL_OVERLAP,
                    region: tuple[float, float] | None = None) -> SubsetProposal:
    """Apply :func:`subsets_inside_intervals` to the bank's Θ_i with ``delay`` (sampled on ``region``, default
    :func:`interval_region`), and verify the result. The rule is one-dimensional: ProposalError for p ≥ 2."""
    if config.parameter_count != 1:
        raise ProposalError(f"proposing subsets is 1-D only (p = 1); this configuration has p = {config.parameter_count}")
    omega = (float(config.family.lower[0]), float(config.family.upper[0]))
    low, high = interval_region(config.family) if region is None else region
    delayed = verify_bank(config, delay=delay, region=([low], [high]))
    intervals = [_main_stretch(stretches, omega) for stretches in stable_intervals(delayed)]
    lower, upper = subsets_inside_intervals(intervals, omega, margin, overlap)
    proposed = replace(config, lower=lower[:, None], upper=upper[:, None])
    return SubsetProposal(lower, upper, delay, margin, overlap, intervals, verify_bank(proposed, delay=delay),
                          verify_bank(proposed, delay=0))


def propose_robust_subsets(config: Config, delay: int, margins=PROPOSAL_MARGINS,
                           overlap: float = PROPOSAL_OVERLAP, region: tuple[float, float] | None = None) -> SubsetProposal:
    """The proposal with the smallest margin (of ``margins``, in order) whose subsets pass every check.

    Raises
    ------
    ProposalError
        When no margin gives subsets that pass (the last failure is named).
    """
    why = "no margin given"
    for margin in margins:
        try:
            proposal = propose_subsets(config, delay, margin, overlap, region)
        except ProposalError as exc:
            why = str(exc)
            continue
        if proposal.ok:
            return proposal
        why = (f"with margin {margin:g}, C2 worst max|root| = {proposal.report.c2_worst_root:.4f} "
               f"at θ = {format_point(proposal.report.c2_worst_theta)}")
    raise ProposalError(f"no margin in {list(margins)} gives subsets that pass with delay {delay}: {why}")
