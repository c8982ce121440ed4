"""The mixer β(θ) of eqs. (23)-(24): normalised smooth bumps over the subsets Ω_i."""
from __future__ import annotations

import numpy as np


class Mixer:
    """Mixing weights from bumps ψ(x) = exp(-1/(1 - x²)) centred on each Ω_i = [L_i, U_i].

    Computed in the log domain, since the bumps underflow near the edges.
    Where no bump is positive (θ on the edge of Ω, e.g. 0.04 or 3.5), the
    weight is split equally between the subsets whose closed interval holds
    θ. θ outside Ω is first clipped to Ω. β is always finite, ≥ 0 and sums to 1.

    Parameters
    ----------
    lower, upper : array_like, shape (N,)
        Subset bounds L_i < U_i.
    """

    def __init__(self, lower, upper):
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self._centre = (self.lower + self.upper) / 2
        self._half = (self.upper - self.lower) / 2
        self._omega = (self.lower.min(), self.upper.max())

    def weights(self, theta) -> np.ndarray:
        """β(θ) for θ of shape (...,) -> (..., N)."""
        theta = np.minimum(np.maximum(np.asarray(theta, dtype=float), self._omega[0]), self._omega[1])[..., None]
        x2 = np.square((theta - self._centre) / self._half)
        with np.errstate(divide="ignore", invalid="ignore"):
            log_bump = -1.0 / np.maximum(1.0 - x2, 0.0)  # -inf outside the open subset
            peak = log_bump.max(axis=-1, keepdims=True)
            raw = np.exp(log_bump - peak)
        on_edge = ~np.isfinite(peak[..., 0])
        if np.any(on_edge):
            held = (theta >= self.lower) & (theta <= self.upper)
            raw[on_edge] = held[on_edge]
        return raw / raw.sum(axis=-1, keepdims=True)
