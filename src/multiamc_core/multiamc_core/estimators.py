"""Parametric model and projected normalised gradient estimators, eqs. (8)-(13), for θ ∈ R^p.

For the θ-affine family D0(θ) y = N0(θ) u, i.e. ``D_0 y - N_0 u = Σ_j θ_j (N_j u - D_j y)``;
filtered by 1/Λp: ``ζ = (D_0 y - N_0 u)/Λp``, ``φ_j = (N_j u - D_j y)/Λp``, ``ζ = θ*ᵀφ``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .family import AffinePlantFamily
from .filters import FilterBank


@dataclass(frozen=True)
class EstimatorSettings:
    """Tuning of the gradient law.

    Attributes
    ----------
    gain : float or ndarray (p,)
        Adaptive gain: Γ = γI (a float γ > 0) or the diagonal of Γ (p positive entries).
    delta0 : float
        Forgetting of the dynamic normalisation n_d, 0 < δ0 ≤ 1.
    nd_weight : float
        Weight w of n_d in m_s² = 1 + φᵀφ + w·n_d (printed: 1).
    filter_poly : ndarray
        Λp(z), Schur, degree n (descending powers).
    dead_zone : float
        Dead zone g0 ≥ 0 on the update (the paper's Remark 2): θ_i is updated
        only while |ε_i m_s| > g0. 0 (the default, as printed) is no dead zone.
    """

    gain: float | np.ndarray
    delta0: float
    nd_weight: float
    filter_poly: np.ndarray
    dead_zone: float = 0.0


class RegressorFilters:
    """ζ(t) and φ(t) from y(t) and u(t - 1), for a batch of runs.

    Filters start from the true signal history (past outputs, zero past
    inputs), so ``ζ = θ*ᵀφ`` holds exactly from t = 0 in the ideal case.
    Polynomials that are identically zero get no filter.
    """

    def __init__(self, family: AffinePlantFamily, filter_poly, batch: int):
        n, p = family.order, family.parameter_count
        lam = np.asarray(filter_poly, dtype=float)
        if lam.shape[-1] != n + 1:
            raise ValueError(f"Λp must have degree {n}")
        numerators = np.concatenate([family.num_base[None], family.num_slopes])
        if np.any(numerators[:, 0] != 0):
            raise ValueError("the plant family must be strictly proper")
        # y-filters: D_0 (→ ζ) and the non-zero D_j (→ -φ_j); u-filters: the non-zero N_0 (→ -ζ), N_j (→ φ_j)
        dens = np.concatenate([family.den_base[None], family.den_slopes])
        self._y_index = np.array([0] + [j for j in range(1, p + 1) if np.any(dens[j])])
        self._u_index = np.array([j for j in range(p + 1) if np.any(numerators[j])])
        self._on_y = FilterBank(dens[self._y_index], np.broadcast_to(lam, (self._y_index.size, n + 1)), batch)
        # N_j/Λp is strictly proper: feed u(t - 1) through z·N_j/Λp
        shifted = np.concatenate([numerators[self._u_index, 1:], np.zeros((self._u_index.size, 1))], axis=-1)
        self._on_u = FilterBank(shifted, np.broadcast_to(lam, (self._u_index.size, n + 1)), batch)
        self._phi = np.zeros((batch, p))
        self._u_base = bool(self._u_index.size) and self._u_index[0] == 0
        self._u_slopes = self._u_index[self._u_index > 0] - 1
        self._y_slopes = self._y_index[1:] - 1
        # every φ_j has both a u-part and a y-part, in order: φ is one subtraction
        self._dense = np.array_equal(self._u_slopes, np.arange(p)) and np.array_equal(self._y_slopes, np.arange(p))

    def reset(self, past_outputs, past_inputs=None) -> None:
        """Start from the signal history, newest first: y(t-1), y(t-2), ... and u(t-1), u(t-2), ...

        ``t`` is the next step to be processed; past inputs default to zero
        (the plant at rest before the loop closes).
        """
        self._on_y.reset(past_outputs)
        # the u-filter is fed u(t - 1) at step t: its own history is u(t - 2), u(t - 3), ...
        self._on_u.reset(None if past_inputs is None else np.asarray(past_inputs, dtype=float)[:, 1:])

    def step(self, y, u_prev) -> tuple[np.ndarray, np.ndarray]:
        """(ζ(t), φ(t)) from y(t) and u(t - 1), each (B,); ζ has shape (B,), φ (B, p)."""
        on_y = self._on_y.step(y)
        on_u = self._on_u.step(u_prev) if self._u_index.size else None
        if self._dense:
            phi = on_u[:, int(self._u_base):] - on_y[:, 1:]
        else:
            phi = self._phi.copy()
            if self._u_slopes.size:
                phi[:, self._u_slopes] += on_u[:, int(self._u_base):]
            phi[:, self._y_slopes] -= on_y[:, 1:]
        zeta = on_y[:, 0] - on_u[:, 0] if self._u_base else on_y[:, 0]
        return zeta, phi


class GradientEstimators:
    """N projected normalised gradient estimators sharing one regressor, eqs. (8)-(11), θ_i ∈ R^p.

    ``ε_i = (ζ - θ_iᵀφ)/m_s²``, ``θ_i ← Pr_Ω_i(θ_i + Γ ε_i φ)``,
    ``m_s² = 1 + φᵀφ + w·n_d``, ``n_d(t) = δ0 n_d(t-1) + u(t-1)² + y(t-1)²``, n_d(0) = 0.
    Γ is γI or diagonal, and Ω_i = [L_i, U_i] is a box: the projection in the
    Γ⁻¹-weighted norm onto a box is then the coordinate-wise clip to [L_i, U_i]
    (the weighted distance is a sum of independent coordinate terms).
    The first update is at t = 1 (θ_i(0) is the initial estimate). With a dead
    zone g0 > 0 (Remark 2) the update is switched off where |ε_i m_s| ≤ g0:
    ``θ_i ← Pr(θ_i + Γ ε_i φ)`` if |ε_i m_s| > g0, else θ_i is kept. The
    weighted errors returned for the performance signals are not affected.

    Parameters
    ----------
    family : AffinePlantFamily
    settings : EstimatorSettings
    lower, upper : array_like, shape (N, p)
        Projection box Ω_i of each estimator.
    initial : array_like, shape (N, p)
        θ_i(0), inside Ω_i.
    batch : int
        Number of runs B.
    """

    def __init__(self, family, settings: EstimatorSettings, lower, upper, initial, batch: int):
        self.settings = settings
        p = family.parameter_count
        self.lower = np.asarray(lower, dtype=float).reshape(-1, p)
        self.upper = np.asarray(upper, dtype=float).reshape(-1, p)
        self._initial = np.asarray(initial, dtype=float).reshape(-1, p)
        self.regressor = RegressorFilters(family, settings.filter_poly, batch)
        self.theta = np.broadcast_to(self._initial, (batch,) + self._initial.shape).copy()  # (B, N, p)
        self._nd = np.zeros(batch)
        self._previous_y = np.zeros(batch)

    def reset(self, past_outputs, past_inputs=None) -> None:
        """Initial estimates, n_d = 0, regressor filters on the true history (see RegressorFilters.reset)."""
        self.theta[...] = self._initial
        self._nd[...] = 0.0
        self._previous_y = np.zeros_like(self._nd)
        self.regressor.reset(past_outputs, past_inputs)

    def step(self, y, u_prev, update: bool = True) -> np.ndarray:
        """Feed y(t), u(t - 1) (B,); return the weighted errors (ε_i m_s)², shape (B, N).

        With ``update=False`` (t = 0) the filters advance but the estimates keep
        their initial values and the errors are reported as 0.
        """
        s = self.settings
        zeta, phi = self.regressor.step(y, u_prev)
        if not update:
            self._previous_y = np.asarray(y, dtype=float)
            return np.zeros(self.theta.shape[:2])
        self._nd = s.delta0 * self._nd + np.square(u_prev) + np.square(self._previous_y)
        self._previous_y = np.asarray(y, dtype=float)
        ms2 = (1.0 + (phi * phi).sum(axis=-1) + s.nd_weight * self._nd)[:, None]
        phi = phi[:, None, :]
        eps = (zeta[:, None] - np.einsum("bnp,bxp->bn", self.theta, phi)) / ms2
        weighted = eps * eps * ms2
        step = s.gain * eps[..., None] * phi
        if s.dead_zone > 0:
            step = np.where((weighted > s.dead_zone * s.dead_zone)[..., None], step, 0.0)
        self.theta = np.minimum(np.maximum(self.theta + step, self.lower), self.upper)  # Pr_Ω_i: clip per coordinate
        return weighted
