"""Design-time checks of a bank (SPEC §1.6): stability intervals, Ω_i ⊂ Θ_i, cover, C2, Schur R_i."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import Config
from .design import closed_loop
from .mixer import Mixer
from .polynomials import add, max_root_modulus, multiply

GRID_STEP = 0.001
ACTIVE_WEIGHT = 1e-12  # candidates with β_i below this are left out of the blended loop


@dataclass
class CandidateReport:
    """Checks of one candidate C_i (0-based ``index``)."""

    index: int
    intervals: list[tuple[float, float]]  # stable grid stretches Θ_i, [first, last] stable θ
    subset: tuple[float, float]
    subset_inside: bool
    r_max_root: float

    @property
    def r_schur(self) -> bool:
        return self.r_max_root < 1

    @property
    def ok(self) -> bool:
        return self.subset_inside and self.r_schur


@dataclass
class BankReport:
    """Result of :func:`verify_bank`."""

    candidates: list[CandidateReport]
    covers: bool
    delay: int
    c2_worst_root: float
    c2_worst_theta: float
    c2_failures: np.ndarray  # θ on the grid where the blended loop is not Schur
    grid_max: float

    @property
    def c2_holds(self) -> bool:
        return self.c2_worst_root < 1

    @property
    def ok(self) -> bool:
        return self.covers and self.c2_holds and all(c.ok for c in self.candidates)


def theta_grid(lower: float, upper: float, step: float = GRID_STEP) -> np.ndarray:
    """Grid from ``lower`` to ``upper`` inclusive, on multiples of ``step``."""
    first, last = int(np.ceil(lower / step - 1e-9)), int(np.floor(upper / step + 1e-9))
    return np.arange(first, last + 1) * step


def stable_stretches(theta: np.ndarray, stable: np.ndarray) -> list[tuple[float, float]]:
    """Contiguous runs of ``stable`` on the grid as (first θ, last θ)."""
    runs, start = [], None
    for t, s in zip(theta, stable):
        if s and start is None:
            start = t
        if not s and start is not None:
            runs.append((start, prev))
            start = None
        prev = t
    if start is not None:
        runs.append((start, theta[-1]))
    return runs


def blended_closed_loop(config: Config, theta, beta, active, delay: int = 0) -> np.ndarray:
    """``z^τ D0 ΠR_j + N0 Σ_i β_i S_i Π_{j≠i} R_j`` over the ``active`` candidates.

    Parameters
    ----------
    theta : array_like (G,)
    beta : array_like (G, N)
    active : sequence of int
        Candidates in the loop (those with β_i > 0 at every θ of the batch).
    """
    bank, family = config.bank, config.family
    theta = np.asarray(theta, dtype=float)
    r_all = np.array([1.0])
    for j in active:
        r_all = multiply(r_all, bank.denominators[j])
    blend = np.zeros(theta.shape + (1,))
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


def blended_max_root(config: Config, theta, delay: int = 0) -> np.ndarray:
    """Largest closed-loop root modulus with the multicontroller C(z; β(θ)), for each θ (G,)."""
    theta = np.asarray(theta, dtype=float)
    beta = Mixer(config.lower, config.upper).weights(theta)
    active = beta > ACTIVE_WEIGHT
    worst = np.empty(theta.shape)
    for pattern in np.unique(active, axis=0):
        rows = np.all(active == pattern, axis=1)
        poly = blended_closed_loop(config, theta[rows], beta[rows], np.flatnonzero(pattern), delay)
        worst[rows] = max_root_modulus(poly)
    return worst


def verify_bank(config: Config, delay: int = 0, grid_max: float = 5.0) -> BankReport:
    """Run every check of SPEC §1.6 on the configuration's bank.

    Parameters
    ----------
    delay : int
        Input delay τ (samples) in the loop, for the robustness check.
    grid_max : float
        Upper end of the grid on which stability intervals are searched.
    """
    family, bank = config.family, config.bank
    omega = config.plant.omega
    grid = theta_grid(GRID_STEP, grid_max)
    candidates = []
    for i in range(bank.size):
        roots = max_root_modulus(closed_loop(family, grid, bank.denominators[i], bank.numerators[i], delay))
        stable = roots < 1
        lo, hi = config.lower[i], config.upper[i]
        on_subset = (grid >= lo - 1e-12) & (grid <= hi + 1e-12)
        candidates.append(CandidateReport(
            index=i, intervals=stable_stretches(grid, stable), subset=(float(lo), float(hi)),
            subset_inside=bool(np.all(stable[on_subset])),
            r_max_root=float(max_root_modulus(bank.denominators[i]))))
    c2_grid = theta_grid(omega[0], omega[1], GRID_STEP / 2)
    worst = blended_max_root(config, c2_grid, delay)
    k = int(np.argmax(worst))
    order = np.argsort(config.lower)
    reach, covers = omega[0], True
    for i in order:
        covers &= config.lower[i] <= reach
        reach = max(reach, config.upper[i])
    covers &= reach >= omega[1]
    return BankReport(candidates, bool(covers), delay, float(worst[k]), float(c2_grid[k]),
                      c2_grid[worst >= 1], grid_max)
