"""Performance signals (14)/(15) and the hysteresis switching logic (16)-(17)."""
from __future__ import annotations

import numpy as np

SIGNALS = ("sum", "max_average")  # eq. (14), eq. (15)


class PerformanceSignals:
    """J_i(t) from the weighted errors (ε_i m_s)², for a batch of runs.

    ``sum`` is eq. (14): J_i(t) = Σ_{τ≤t} (ε_i m_s)². ``max_average`` is
    eq. (15): J_i(t) = max_{0<q≤t} (1/q) Σ_{τ≤q} (ε_i m_s)². The error at t = 0
    is zero (no estimate has been updated yet), so (15) averages q samples.

    Parameters
    ----------
    robust : array_like of bool, shape (B,)
        Per run: use (15) instead of (14).
    shape : tuple (B, N)
    """

    def __init__(self, robust, shape: tuple[int, int]):
        self._robust = np.asarray(robust, dtype=bool)[:, None]
        self._sum = np.zeros(shape)
        self._max_average = np.zeros(shape)
        self._t = 0

    def reset(self) -> None:
        self._sum[...] = 0.0
        self._max_average[...] = 0.0
        self._t = 0

    def update(self, weighted_error) -> np.ndarray:
        """Add the errors of step t; return J(t), shape (B, N)."""
        self._sum = self._sum + weighted_error
        if self._t > 0:
            self._max_average = np.maximum(self._max_average, self._sum / self._t)
        self._t += 1
        return np.where(self._robust, self._max_average, self._sum)


class HysteresisSwitch:
    """σ(t) = l(σ(t-1), J(t)), σ(0) = i0 (eqs. 16-17), for a batch of runs.

    Keeps σ while J_σ < min_j J_j + h; otherwise switches to the least index
    attaining the minimum. Indices are 0-based here (i0 = 7 in the paper is 6).
    """

    def __init__(self, initial_index: int, hysteresis: float, batch: int):
        if hysteresis <= 0:
            raise ValueError("hysteresis h must be > 0")
        self.initial_index = initial_index
        self.hysteresis = hysteresis
        self.sigma = np.full(batch, initial_index, dtype=int)
        self._runs = np.arange(batch)

    def reset(self) -> None:
        self.sigma[...] = self.initial_index

    def update(self, performance) -> np.ndarray:
        """Apply (17) with J(t) of shape (B, N); return σ(t)."""
        best = np.argmin(performance, axis=-1)  # least index on ties
        current = performance[self._runs, self.sigma]
        minimum = performance[self._runs, best]
        self.sigma = np.where(current < minimum + self.hysteresis, self.sigma, best)
        return self.sigma
