"""The Monte Carlo: every scheme, case and θ* ∈ R^p, in batches of bounded size, with confidence intervals.

A run's bits do not depend on the batch it is simulated in, so the rows are
the same for any ``chunk``; means and spreads are exactly rounded sums
(``math.fsum``), so they do not depend on the order of the runs either.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .config import SCHEMES, Config
from .family import TwoCart, point_value
from .paper import paper_value
from .simulation import run_metrics

DEFAULT_CHUNK = 4096  # runs simulated together; memory is O(chunk) (a few kB a run), whatever the number of runs
CONFIDENCE = 0.95


NEGATIVE_THETA_TAG = 1 << 64  # after the seed: θ*'s micro-units follow zig-zag coded (numpy's entries are >= 0)


def run_seed(seed: int, theta, run: int) -> np.random.SeedSequence:
    """Seed of one run: the same initial state for every scheme and case at (seed, θ*, run); θ* a float or (p,).

    θ* enters in micro-units. SeedSequence takes non-negative integers only, so a θ* with a negative component
    enters zig-zag coded (v -> 2v, -v -> 2v - 1) after NEGATIVE_THETA_TAG, which no θ* of the other form can
    give there; a θ* with none keeps the entries (and so the seeds) it always had."""
    micro = [int(round(t * 1e6)) for t in np.atleast_1d(theta)]
    if min(micro) < 0:
        micro = [NEGATIVE_THETA_TAG, *(2 * v if v >= 0 else -2 * v - 1 for v in micro)]
    return np.random.SeedSequence([seed, *micro, run])


@dataclass
class Row:
    """One line of Tables 2/3 (means over the runs that did not diverge).

    ``theta`` is θ*, a tuple of p floats (a number in :meth:`as_dict`, for p = 1).
    ``rms_ci95`` and ``convergence_ci95`` are the 95 % t-intervals ``[lo, hi]``
    of the means (None with fewer than two finite runs); ``*_runs`` hold each
    run's value (None where it diverged or is undefined).
    """

    case: str
    theta: tuple[float, ...]
    scheme: str
    rms: float | None
    rms_ci95: list[float] | None
    rms_runs: list[float | None]
    convergence_s: float | None
    convergence_ci95: list[float] | None
    convergence_runs: list[float | None]
    switches: float | None
    diverged: int
    paper_rms: float | None
    paper_convergence_s: float | None

    def as_dict(self) -> dict:
        return {**self.__dict__, "theta": point_value(self.theta)}


def mean(values) -> float | None:
    """Exactly rounded mean of the finite values (None if there are none)."""
    values = [float(v) for v in values if v is not None and math.isfinite(v)]
    return math.fsum(values) / len(values) if values else None


def t_interval(values, confidence: float = CONFIDENCE, upper: float = math.inf) -> list[float] | None:
    """Student-t confidence interval ``[lo, hi]`` of the mean of the finite values (None for fewer than two).

    ``mean ± t_(1-α/2, n-1) · s/√n``, s the sample standard deviation; the sums are exactly rounded.
    The metrics are never negative, so the lower end is clipped at 0, and the upper one at ``upper`` (a
    convergence time is at most the run's length, which a run that never settles counts).
    """
    from scipy.special import stdtrit  # the t quantile (scipy.stats costs a second to import)
    values = [float(v) for v in values if v is not None and math.isfinite(v)]
    n = len(values)
    if n < 2:
        return None
    centre = math.fsum(values) / n
    spread = math.sqrt(math.fsum((v - centre) * (v - centre) for v in values) / (n - 1))
    half = float(stdtrit(n - 1, 0.5 + confidence / 2)) * spread / math.sqrt(n)
    return [max(centre - half, 0.0), min(centre + half, upper)]


def monte_carlo(config: Config, cases: Sequence[str], thetas, runs: int, seed: int,
                schemes: Sequence[str] = SCHEMES, steps: int | None = None,
                progress: Callable[[int], None] | None = None, chunk: int = DEFAULT_CHUNK) -> tuple[list[Row], float]:
    """Simulate ``runs`` runs per (case, θ*, scheme), ``chunk`` runs at a time.

    ``thetas`` is (K, p), or a list of K numbers for p = 1. Returns the rows
    (ordered case, θ*, scheme) and the wall time in seconds. ``progress(n)`` is
    called with the number of run-steps just simulated (steps × runs of a chunk).
    The paper's values are attached for the paper's own family (the two carts
    with unknown stiffness).
    """
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    points = config.points(thetas)
    labels = [tuple(float(v) for v in t) for t in points]
    grid = [(c, t, r) for c in cases for t in range(len(points)) for r in range(runs)]
    paper = isinstance(config.plant, TwoCart)
    start = time.perf_counter()
    per_run = {}
    for scheme in schemes:
        parts = []
        for first in range(0, len(grid), chunk):
            part = grid[first:first + chunk]
            hook = None if progress is None else (lambda n, size=len(part): progress(n * size))
            parts.append(run_metrics(config, scheme, points[[g[1] for g in part]], [g[0] for g in part],
                                     [run_seed(seed, labels[g[1]], g[2]) for g in part], steps, on_step=hook))
        per_run[scheme] = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    wall = time.perf_counter() - start
    run_length = (config.steps if steps is None else steps) * config.sample_time  # s: a run that never settles
    case_of = np.array([g[0] for g in grid])
    index_of = np.array([g[1] for g in grid])
    rows = []
    for case in cases:
        for t, theta in enumerate(labels):
            mask = (case_of == case) & (index_of == t)
            for scheme in schemes:
                m = {k: v[mask] for k, v in per_run[scheme].items()}
                ok = ~m["diverged"]
                rms_runs = [float(v) if good else None for v, good in zip(m["rms"], ok)]
                conv_runs = [float(v) if good and math.isfinite(v) else None for v, good in zip(m["convergence_s"], ok)]
                paper_rms, paper_conv = paper_value(case, theta[0], scheme) if paper else (None, None)
                rows.append(Row(case, theta, scheme, mean(rms_runs), t_interval(rms_runs), rms_runs,
                                mean(conv_runs), t_interval(conv_runs, upper=run_length), conv_runs,
                                mean(m["switches"][ok]), int(np.count_nonzero(m["diverged"])), paper_rms, paper_conv))
    return rows, wall
