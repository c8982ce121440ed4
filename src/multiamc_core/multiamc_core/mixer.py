"""The mixer β(θ) of eqs. (23)-(24) on boxes: normalised products of smooth bumps over the subsets Ω_i."""
from __future__ import annotations

import math

import numpy as np

from .arithmetic import exp, exp_of_float, ordered_sum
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
    sums to 1 and is 0 outside Ω_i. One point (a node's step) is computed in
    Python floats, with the same operations in the same order: the same bits,
    in a third of the time.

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
        # the same, as Python floats for one point (_one_point): per candidate, per coordinate
        self._boxes = [tuple(zip(c.tolist(), h.tolist())) for c, h in zip(self._centre, self._half)]
        self._omega = list(zip(self._omega_lower[:, 0].tolist(), self._omega_upper[:, 0].tolist()))

    def weights(self, theta) -> np.ndarray:
        """β(θ) for θ of shape (..., p) -> (..., N); for p = 1 also (...) (see family.as_points)."""
        theta = as_points(theta, self.lower.shape[1])
        lead, p = theta.shape[:-1], theta.shape[-1]
        if theta.size == p:  # one point (a node's step): in Python floats where that gives the same bits
            beta = self._one_point(theta.reshape(-1).tolist())
            if beta is not None:
                return np.array(beta).reshape(lead + (len(beta),))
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

    def weights_of_point(self, theta) -> list[float]:
        """β(θ) of one point θ (p floats), as floats: :meth:`weights`' bits, in Python floats where it can."""
        beta = self._one_point(list(theta))
        return beta if beta is not None else self.weights(np.array(theta, dtype=float)).tolist()

    def _one_point(self, theta: list[float]) -> list[float] | None:
        """:meth:`weights` of one finite point with a positive bump, in Python floats: the same operations in
        the same order as the arrays' path, so the same bits (a test checks); None for the other points."""
        if not all(math.isfinite(v) for v in theta):
            return None
        t = [min(max(v, low), high) for v, (low, high) in zip(theta, self._omega)]
        log_bumps = []
        for box in self._boxes:  # Σ_c log ψ(x_c), left to right; -inf outside the open box
            for c, (v, (centre, half)) in enumerate(zip(t, box)):
                x = (v - centre) / half
                gap = 1.0 - x * x
                term = -1.0 / gap if gap > 0.0 else -math.inf
                log_bump = term if c == 0 else log_bump + term
            log_bumps.append(log_bump)
        peak = max(log_bumps)
        if peak == -math.inf:
            return None  # on an edge: the arrays' path splits the weight
        raw = [exp_of_float(b - peak) for b in log_bumps]
        total = raw[0]
        for r in raw[1:]:
            total += r
        return [r / total for r in raw]
