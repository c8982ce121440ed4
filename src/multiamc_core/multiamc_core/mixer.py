"""The mixer β(θ) of eqs. (23)-(24) on boxes: normalised products of smooth bumps over the subsets Ω_i."""
from __future__ import annotations

import numpy as np

from .arithmetic import exp, ordered_sum
from .family import as_points

#: Up to this many bumps (candidates × points), exp is taken of all of them at once (see Mixer.weights).
SMALL_BATCH = 64


class Mixer:
    """Mixing weights from bumps centred on each box Ω_i = [L_i, U_i] ⊂ R^p.

    The pre-normalised weight of Ω_i is the product over the coordinates of the
    paper's bump ψ(x) = exp(-1/(1 - x²)) (|x| < 1, else 0) of the scaled
    coordinate x_c = (θ_c - (U_ic + L_ic)/2) / ((U_ic - L_ic)/2); for p = 1 this
    is eq. (23). β is the normalised vector (24), computed in the log domain
    (log β̃_i = Σ_c log ψ(x_c)), since the bumps underflow near the edges, with
    the fixed-order :func:`.arithmetic.exp` and sums (the same bits on every CPU). Where
    no bump is positive (θ on the boundary of Ω, e.g. 0.04 or 3.5 for the
    two carts), the weight is split equally between the subsets whose closed
    box holds θ. θ outside Ω is first clipped to Ω. β is always finite, ≥ 0,
    sums to 1 and is 0 outside Ω_i.

    Parameters
    ----------
    lower, upper : array_like, shape (N, p)
        Subset bounds L_i < U_i (coordinate-wise).
    """

    def __init__(self, lower, upper):
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        if self.lower.ndim != 2 or self.lower.shape != self.upper.shape:
            raise ValueError(f"the boxes' bounds must both be (N, p), got {self.lower.shape} and {self.upper.shape}")
        self._centre = (self.lower + self.upper) / 2
        self._half = (self.upper - self.lower) / 2
        # Ω's bounds per coordinate, as columns: (p, 1)
        self._omega_lower, self._omega_upper = self.lower.min(axis=0)[:, None], self.upper.max(axis=0)[:, None]
        # coordinate first, then candidate, then a unit axis for the points: (p, N, 1)
        self._centre_t, self._half_t = self._centre.T[:, :, None], self._half.T[:, :, None]
        self._lower_t, self._upper_t = self.lower.T[:, :, None], self.upper.T[:, :, None]

    def weights(self, theta) -> np.ndarray:
        """β(θ) for θ of shape (..., p) -> (..., N); for p = 1 also (...) (see family.as_points)."""
        theta = as_points(theta, self.lower.shape[1])
        lead, p = theta.shape[:-1], theta.shape[-1]
        # candidates before points, so every operation runs along the batch: (N, M) for M points
        t = np.minimum(np.maximum(theta.reshape(-1, p).T, self._omega_lower), self._omega_upper)
        with np.errstate(divide="ignore", invalid="ignore"):
            for c in range(p):  # Σ_c log ψ(x_c), left to right; -inf outside the open box
                x2 = np.square((t[c] - self._centre_t[c]) / self._half_t[c])
                term = -1.0 / np.maximum(1.0 - x2, 0.0)
                log_bump = term if c == 0 else log_bump + term
            peak = log_bump.max(axis=0)
            shifted = log_bump - peak
        # e^-inf = 0 (NaN marks a point on the edge, set below). A batch takes exp of its positive bumps
        # only (most are 0); a few points take it of all at once, which costs fewer numpy calls
        if shifted.size <= SMALL_BATCH:
            raw = exp(shifted)
        else:
            positive = np.flatnonzero(log_bump > -np.inf)
            raw = np.zeros(shifted.shape)
            raw.reshape(-1)[positive] = exp(shifted.reshape(-1)[positive])
        on_edge = ~np.isfinite(peak)
        if on_edge.any():
            held = np.all((t[:, None, :] >= self._lower_t) & (t[:, None, :] <= self._upper_t), axis=0)
            raw[:, on_edge] = held[:, on_edge]
        raw /= ordered_sum(raw, axis=0)
        return raw.T.reshape(lead + raw.shape[:1])
