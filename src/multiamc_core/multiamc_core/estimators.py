"""Parametric model and projected normalised gradient estimators, eqs. (8)-(13).

For the θ-affine family, ``D_K y = θ (N_U u - D_U y)``; filtered by 1/Λp:
``ζ = D_K/Λp · y``, ``φ = (N_U u - D_U y)/Λp``, ``ζ = θ* φ`` (SPEC §1.3).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .family import AffinePlantFamily
from .filters import FilterBank
from .polynomials import pad_left


@dataclass(frozen=True)
class EstimatorSettings:
    """Tuning of the gradient law.

    Attributes
    ----------
    gain : float
        Adaptive gain Γ > 0.
    delta0 : float
        Forgetting of the dynamic normalisation n_d, 0 < δ0 ≤ 1.
    nd_weight : float
        Weight w of n_d in m_s² = 1 + φ² + w·n_d (printed: 1).
    filter_poly : ndarray
        Λp(z), Schur, degree n (descending powers).
    dead_zone : float
        Dead zone g0 ≥ 0 on the update (the paper's Remark 2): θ_i is updated
        only while |ε_i m_s| > g0. 0 (the default, as printed) is no dead zone.
    """

    gain: float
    delta0: float
    nd_weight: float
    filter_poly: np.ndarray
    dead_zone: float = 0.0


class RegressorFilters:
    """ζ(t) and φ(t) from y(t) and u(t - 1), for a batch of runs.

    Filters start from the true signal history (past outputs, zero past
    inputs), so ``ζ = θ* φ`` holds exactly from t = 0 in the ideal case.
    """

    def __init__(self, family: AffinePlantFamily, filter_poly, batch: int):
        n = family.order
        lam = np.asarray(filter_poly, dtype=float)
        if lam.shape[-1] != n + 1:
            raise ValueError(f"Λp must have degree {n}")
        if pad_left(family.n_unknown, n + 1)[0] != 0:
            raise ValueError("the plant family must be strictly proper")
        # ζ = D_K/Λp y and the y-part D_U/Λp y of φ share the input y
        self._on_y = FilterBank([pad_left(family.d_known, n + 1), pad_left(family.d_unknown, n + 1)],
                                [lam, lam], batch)
        # N_U/Λp is strictly proper: feed u(t - 1) through z·N_U/Λp
        n_u = np.concatenate([pad_left(family.n_unknown, n + 1)[1:], [0.0]])
        self._on_u = FilterBank([n_u], [lam], batch)

    def reset(self, past_outputs, past_inputs=None) -> None:
        """Start from the signal history, newest first: y(t-1), y(t-2), ... and u(t-1), u(t-2), ...

        ``t`` is the next step to be processed; past inputs default to zero
        (the plant at rest before the loop closes).
        """
        self._on_y.reset(past_outputs)
        # the u-filter is fed u(t - 1) at step t: its own history is u(t - 2), u(t - 3), ...
        self._on_u.reset(None if past_inputs is None else np.asarray(past_inputs, dtype=float)[:, 1:])

    def step(self, y, u_prev) -> tuple[np.ndarray, np.ndarray]:
        """(ζ(t), φ(t)) from y(t) and u(t - 1), each shape (B,)."""
        on_y = self._on_y.step(y)
        phi = self._on_u.step(u_prev)[:, 0] - on_y[:, 1]
        return on_y[:, 0], phi


class GradientEstimators:
    """N projected normalised gradient estimators sharing one regressor, eqs. (8)-(11).

    ``ε_i = (ζ - θ_i φ)/m_s²``, ``θ_i ← Pr_[L_i, U_i](θ_i + Γ ε_i φ)``,
    ``m_s² = 1 + φ² + w·n_d``, ``n_d(t) = δ0 n_d(t-1) + u(t-1)² + y(t-1)²``, n_d(0) = 0.
    The first update is at t = 1 (θ_i(0) is the initial estimate). With a dead
    zone g0 > 0 (Remark 2) the update is switched off where |ε_i m_s| ≤ g0:
    ``θ_i ← Pr(θ_i + Γ ε_i φ)`` if |ε_i m_s| > g0, else θ_i is kept. The
    weighted errors returned for the performance signals are not affected.

    Parameters
    ----------
    family : AffinePlantFamily
    settings : EstimatorSettings
    lower, upper : array_like, shape (N,)
        Projection interval of each estimator.
    initial : array_like, shape (N,)
        θ_i(0), inside [L_i, U_i].
    batch : int
        Number of runs B.
    """

    def __init__(self, family, settings: EstimatorSettings, lower, upper, initial, batch: int):
        self.settings = settings
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self._initial = np.asarray(initial, dtype=float)
        self.regressor = RegressorFilters(family, settings.filter_poly, batch)
        self.theta = np.broadcast_to(self._initial, (batch, self._initial.size)).copy()
        self._nd = np.zeros(batch)
        self._previous_y = np.zeros(batch)
        self.keep_internals = False  # True: each step leaves its internals in self.internals (for analysis)
        self.internals: EstimatorInternals | None = None

    def reset(self, past_outputs, past_inputs=None) -> None:
        """Initial estimates, n_d = 0, regressor filters on the true history (see RegressorFilters.reset)."""
        self.theta[...] = self._initial
        self._nd[...] = 0.0
        self._previous_y = np.zeros_like(self._nd)
        self.regressor.reset(past_outputs, past_inputs)

    def step(self, y, u_prev, update: bool = True) -> np.ndarray:
        """Feed y(t), u(t - 1); return the weighted errors (ε_i m_s)², shape (B, N).

        With ``update=False`` (t = 0) the filters advance but the estimates keep
        their initial values and the errors are reported as 0.
        """
        s = self.settings
        zeta, phi = self.regressor.step(y, u_prev)
        if not update:
            self._previous_y = np.asarray(y, dtype=float)
            if self.keep_internals:
                self._keep(zeta, phi, np.full_like(phi, np.nan), np.zeros_like(self.theta))
            return np.zeros_like(self.theta)
        self._nd = s.delta0 * self._nd + np.square(u_prev) + np.square(self._previous_y)
        self._previous_y = np.asarray(y, dtype=float)
        ms2 = (1.0 + phi * phi + s.nd_weight * self._nd)[:, None]
        phi = phi[:, None]
        eps = (zeta[:, None] - self.theta * phi) / ms2
        weighted = eps * eps * ms2
        step = s.gain * eps * phi
        if s.dead_zone > 0:
            step = np.where(weighted > s.dead_zone * s.dead_zone, step, 0.0)
        self.theta = np.minimum(np.maximum(self.theta + step, self.lower), self.upper)  # projection on Ω_i
        if self.keep_internals:
            self._keep(zeta, phi[:, 0], ms2[:, 0], eps * np.sqrt(ms2))
        return weighted

    def _keep(self, zeta, phi, ms2, eps_ms) -> None:
        """Copy this step's signals into :attr:`internals` (only with ``keep_internals``)."""
        self.internals = EstimatorInternals(zeta=np.array(zeta, dtype=float), phi=np.array(phi, dtype=float),
                                            ms2=np.array(ms2, dtype=float), nd=self._nd.copy(),
                                            eps_ms=np.array(eps_ms, dtype=float))


@dataclass(frozen=True)
class EstimatorInternals:
    """One step's signals of :class:`GradientEstimators`, kept for analysis (``keep_internals = True``).

    Attributes
    ----------
    zeta, phi : ndarray (B,)
        ζ(t) and φ(t).
    ms2 : ndarray (B,)
        m_s²(t) (NaN at t = 0, where nothing is updated).
    nd : ndarray (B,)
        n_d(t).
    eps_ms : ndarray (B, N)
        The signed normalised errors ε_i(t)·m_s(t) (0 at t = 0).
    """

    zeta: np.ndarray
    phi: np.ndarray
    ms2: np.ndarray
    nd: np.ndarray
    eps_ms: np.ndarray

