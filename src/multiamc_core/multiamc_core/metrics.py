"""Run metrics (docs/algorithm.md §11): RMS tracking error, convergence time, switches, divergence."""
from __future__ import annotations

import numpy as np

DIVERGENCE_LIMIT = 1e6  # |y| above this, or non-finite, marks a diverged run
RMS_WINDOW_S = 50.0
CONVERGED_WEIGHT = 0.95


def diverged(y) -> np.ndarray:
    """Per run (last axis = time): did |y| exceed the limit or become non-finite?"""
    y = np.asarray(y, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.any(~np.isfinite(y) | (np.abs(y) > DIVERGENCE_LIMIT), axis=-1)


def rms_error(y, y_ref, sample_time: float, window_s: float = RMS_WINDOW_S) -> np.ndarray:
    """RMS of e = y - y_m over the first ``window_s`` seconds (last axis = time)."""
    n = int(round(window_s / sample_time))
    e = np.asarray(y, dtype=float)[..., :n] - np.asarray(y_ref, dtype=float)[..., :n]
    with np.errstate(over="ignore", invalid="ignore"):
        return np.sqrt(np.mean(e**2, axis=-1))


def convergence_time(beta, sample_time: float) -> np.ndarray:
    """Time after which the final controller's weight stays in [0.95, 1].

    Parameters
    ----------
    beta : array_like, shape (B, K, N)
        Mixing weights over K steps.

    Returns
    -------
    ndarray (B,)
        Seconds; 0 when the final controller held from the start, the run's
        length when its weight is not in the band at the end.
    """
    beta = np.asarray(beta, dtype=float)
    steps = beta.shape[1]
    final = np.argmax(beta[:, -1, :], axis=-1)
    weight = np.take_along_axis(beta, final[:, None, None], axis=-1)[..., 0]
    outside = ~(weight >= CONVERGED_WEIGHT)
    last_outside = np.where(outside.any(axis=1), steps - 1 - np.argmax(outside[:, ::-1], axis=1), -1)
    return (last_outside + 1) * sample_time


def switch_count(sigma) -> np.ndarray:
    """Number of changes of σ (last axis = time)."""
    sigma = np.asarray(sigma)
    return np.count_nonzero(np.diff(sigma, axis=-1), axis=-1)
