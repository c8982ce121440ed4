"""The Monte Carlo: every scheme, case and θ* ∈ R^p, batched per scheme."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .config import SCHEMES, Config
from .family import TwoCart
from .paper import paper_value
from .simulation import simulate


def run_seed(seed: int, theta, run: int) -> np.random.SeedSequence:
    """Seed of one run: the same initial state for every scheme and case at (seed, θ*, run); θ* a float or (p,)."""
    return np.random.SeedSequence([seed, *(int(round(t * 1e6)) for t in np.atleast_1d(theta)), run])


@dataclass
class Row:
    """One line of Tables 2/3 (means over the runs that did not diverge).

    ``theta`` is a float for p = 1 and a list of p floats for p ≥ 2.
    """

    case: str
    theta: float | list[float]
    scheme: str
    rms: float | None
    rms_runs: list[float | None]
    convergence_s: float | None
    switches: float | None
    diverged: int
    paper_rms: float | None
    paper_convergence_s: float | None

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _mean(values: np.ndarray) -> float | None:
    values = values[np.isfinite(values)]
    return float(values.mean()) if values.size else None


def monte_carlo(config: Config, cases: Sequence[str], thetas, runs: int, seed: int,
                schemes: Sequence[str] = SCHEMES, steps: int | None = None,
                progress: Callable[[int], None] | None = None) -> tuple[list[Row], float]:
    """Simulate ``runs`` runs per (case, θ*, scheme); one batched loop per scheme.

    ``thetas`` is (K, p), or a list of K numbers for p = 1. Returns the rows
    (ordered case, θ*, scheme) and the wall time in seconds. ``progress(n)`` is
    called with the number of steps just simulated. The paper's values are
    attached for the paper's own family (the two carts with unknown stiffness).
    """
    points = config.points(thetas)
    scalar = config.parameter_count == 1
    labels = [float(t[0]) if scalar else [float(v) for v in t] for t in points]
    grid = [(c, t, r) for c in cases for t in range(len(points)) for r in range(runs)]
    case_of = [g[0] for g in grid]
    index_of = np.array([g[1] for g in grid])
    theta_of = points[index_of]
    seeds = [run_seed(seed, labels[t], r) for _, t, r in grid]
    paper = isinstance(config.plant, TwoCart)
    start = time.perf_counter()
    metrics = {}
    for scheme in schemes:
        trajectories = simulate(config, scheme, theta_of, case_of, seeds, steps, on_step=progress)
        metrics[scheme] = trajectories.metrics()
    wall = time.perf_counter() - start
    rows = []
    for case in cases:
        for t, theta in enumerate(labels):
            mask = np.array([c == case for c in case_of]) & (index_of == t)
            for scheme in schemes:
                m = {k: v[mask] for k, v in metrics[scheme].items()}
                ok = ~m["diverged"]
                rms_runs = [float(v) if good else None for v, good in zip(m["rms"], ok)]
                paper_rms, paper_conv = paper_value(case, theta, scheme) if paper else (None, None)
                rows.append(Row(case, theta, scheme, _mean(m["rms"][ok]), rms_runs,
                                _mean(m["convergence_s"][ok]), _mean(m["switches"][ok]),
                                int(m["diverged"].sum()), paper_rms, paper_conv))
    return rows, wall
