"""Parametric model and projected normalised gradient estimators, eqs. (8)-(13).

For the θ-affine family, ``D_K y = θ (N_U u - D_U y)``; filtered by 1/Λp:
``ζ = D_K/Λp · y``, ``φ = (N_U u - D_U y)/Λp``, ``ζ = θ* φ`` (SPEC §1.3).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .family import AffinePlantFamily
from .filters import FilterBank
from .polynomials import max_root_modulus, pad_left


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
        self.error_bounds: ErrorBounds | None = None  # per-run robust options; None: the printed law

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
        if self.error_bounds is not None:
            ms2 = self.error_bounds.normalisation(phi, self._nd, ms2)
        phi = phi[:, None]
        eps = (zeta[:, None] - self.theta * phi) / ms2
        weighted = eps * eps * ms2
        step = s.gain * eps * phi
        if s.dead_zone > 0:
            step = np.where(weighted > s.dead_zone * s.dead_zone, step, 0.0)
        if self.error_bounds is not None:
            step = self.error_bounds.dead_zone(step, eps * ms2, self._nd, self.upper, s.gain)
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


def delay_error_gain(family, filter_poly, delay: int, delta0: float, horizon: int = 5000) -> float:
    """√G: the bound |θ*·(N_U/Λp)(z^-τ - 1)·u (t)| ≤ |θ*|·√G·√n_d(t) of an unmodeled input delay of τ samples.

    With the delay the plant receives u(t - τ) where the parametric model assumes
    u(t), so ζ - θ*φ gains η(t) = θ* Σ_j g_j u(t - j), g_j = h_(j-τ) - h_j, h the
    impulse response of N_U/Λp (h_0 = 0: strictly proper). Cauchy-Schwarz with
    the weights of n_d(t) = Σ_(j≥1) δ0^(j-1) (u(t-j)² + y(t-j)²) gives
    |η(t)|² ≤ θ*² G n_d(t), G = Σ_(j≥1) g_j² δ0^-(j-1) = ‖(N_U/Λp)(z^-τ - 1)‖²_2δ0
    (the paper's norm, up to the one-sample shift of n_d). Finite when δ0 exceeds
    the square of Λp's largest root.
    """
    from scipy.signal import lfilter
    lam = np.asarray(filter_poly, dtype=float)
    if not delta0 > max_root_modulus(lam) ** 2:
        raise ValueError(f"δ0 = {delta0} must exceed the squared largest root of Λp ({max_root_modulus(lam) ** 2:.4g})")
    if delay == 0:
        return 0.0
    num = pad_left(np.trim_zeros(np.asarray(family.n_unknown, dtype=float), "f"), lam.size)
    impulse = np.zeros(horizon)
    impulse[0] = 1.0
    h = lfilter(num, lam, impulse)
    g = np.concatenate([np.zeros(delay), h[:-delay]]) - h
    j = np.arange(1, horizon)
    return float(np.sqrt(np.sum(g[1:] ** 2 * delta0 ** -(j - 1.0))))


def noise_error_gain(family, filter_poly, horizon: int = 5000) -> float:
    """‖N_U/Λp‖₁: |θ*·(N_U/Λp)·d (t)| ≤ |θ*|·‖N_U/Λp‖₁·d0 for an input disturbance |d| ≤ d0."""
    from scipy.signal import lfilter
    lam = np.asarray(filter_poly, dtype=float)
    num = pad_left(np.trim_zeros(np.asarray(family.n_unknown, dtype=float), "f"), lam.size)
    impulse = np.zeros(horizon)
    impulse[0] = 1.0
    return float(np.abs(lfilter(num, lam, impulse)).sum())


@dataclass(frozen=True)
class ErrorBounds:
    """Per-run robust options built on an assumed modelling-error bound (a batch of B runs).

    The bound on the model error η = ζ - θ*φ of an estimator projected on
    [L_i, U_i] is ``η̄_i(t) = |U_i|·(delay_gain·√n_d(t) + noise_gain)``
    (see :func:`delay_error_gain`, :func:`noise_error_gain`).

    Attributes
    ----------
    nd_weight : ndarray (B,)
        w of m_s² = 1 + φ² + w n_d per run; where ``derived_nd`` it is
        ``θ̄² G`` (θ̄ = the largest |U_i|), so that w·n_d ≥ η_delay² and |η_delay|/m_s ≤ 1.
    derived_nd : ndarray of bool (B,)
        Runs whose normalisation uses ``nd_weight`` instead of the settings' w.
    delay_gain, noise_gain : ndarray (B,)
        √G and ‖N_U/Λp‖₁·d0 of each run's assumed bound (0: none).
    relative : ndarray of bool (B,)
        Runs with the relative dead zone: θ_i is updated only while
        |ζ - θ_i φ| > 2/(2 - Γ)·η̄_i(t), the threshold above which the update
        cannot increase |θ* - θ_i| when θ* ∈ [L_i, U_i].
    """

    nd_weight: np.ndarray
    derived_nd: np.ndarray
    delay_gain: np.ndarray
    noise_gain: np.ndarray
    relative: np.ndarray

    def normalisation(self, phi, nd, ms2) -> np.ndarray:
        """m_s² (B, 1): the derived weight where ``derived_nd``, else ``ms2`` as computed."""
        if not self.derived_nd.any():
            return ms2
        derived = (1.0 + phi * phi + self.nd_weight * nd)[:, None]
        return np.where(self.derived_nd[:, None], derived, ms2)

    def dead_zone(self, step, error, nd, upper, gain) -> np.ndarray:
        """The update ``step`` (B, N), zeroed where the relative dead zone holds it; ``error`` = ζ - θ_i φ."""
        if not self.relative.any():
            return step
        bound = np.abs(upper)[None, :] * (self.delay_gain * np.sqrt(nd) + self.noise_gain)[:, None]
        outside = np.abs(error) > 2.0 / (2.0 - gain) * bound
        return np.where(self.relative[:, None] & ~outside, 0.0, step)
