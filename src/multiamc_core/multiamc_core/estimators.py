"""Parametric model and projected normalised gradient estimators, eqs. (8)-(13), for θ ∈ R^p.

For the θ-affine family D0(θ) y = N0(θ) u, i.e. ``D_0 y - N_0 u = Σ_j θ_j (N_j u - D_j y)``;
filtered by 1/Λp: ``ζ = (D_0 y - N_0 u)/Λp``, ``φ_j = (N_j u - D_j y)/Λp``, ``ζ = θ*ᵀφ``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arithmetic import ordered_dot, ordered_dot_of_floats, ordered_sum
from .family import AffinePlantFamily
from .filters import FilterBank, OneRunFilterBank
from .polynomials import max_root_modulus, pad_left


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
        # N_j/Λp is strictly proper: feed u(t - 1) through z·N_j/Λp
        shifted = np.concatenate([numerators[self._u_index, 1:], np.zeros((self._u_index.size, 1))], axis=-1)
        ny = self._y_index.size
        # one bank: the y-filters (columns :ny) and the u-filters (ny:), each fed its own input
        self._bank = FilterBank(np.concatenate([dens[self._y_index], shifted]),
                                np.broadcast_to(lam, (ny + self._u_index.size, n + 1)), batch)
        self._on_y, self._on_u = slice(0, ny), slice(ny, None)
        self._input = np.empty((ny + self._u_index.size, batch)).T  # (B, N), laid out as the bank's state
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
        self._bank.reset(past_outputs, self._on_y)
        # the u-filter is fed u(t - 1) at step t: its own history is u(t - 2), u(t - 3), ...
        self._bank.reset(None if past_inputs is None else np.asarray(past_inputs, dtype=float)[:, 1:], self._on_u)

    def step(self, y, u_prev) -> tuple[np.ndarray, np.ndarray]:
        """(ζ(t), φ(t)) from y(t) and u(t - 1), each (B,); ζ has shape (B,), φ (B, p)."""
        self._input[:, self._on_y] = np.asarray(y, dtype=float)[:, None]
        self._input[:, self._on_u] = np.asarray(u_prev, dtype=float)[:, None]
        out = self._bank.step(self._input)
        on_y, on_u = out[:, self._on_y], out[:, self._on_u]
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
    :meth:`one_run` gives one run of them in Python floats (:class:`OneRunEstimators`):
    a change to :meth:`step` must be made there too (``test_one_run.py`` holds them
    to the same bits).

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
        # coordinate, estimator, run: every operation of the step runs along the batch
        self._theta = np.broadcast_to(self._initial.T[:, :, None], (p, self._initial.shape[0], batch)).copy()
        self._lower_t, self._upper_t = self.lower.T[:, :, None], self.upper.T[:, :, None]  # (p, N, 1)
        gain = np.asarray(settings.gain, dtype=float)
        self._gain = float(gain) if gain.ndim == 0 else gain.reshape(-1, 1, 1)
        self._nd = np.zeros(batch)
        self._previous_y = np.zeros(batch)
        self.keep_internals = False  # True: each step leaves its internals in self.internals (for analysis)
        self.internals: EstimatorInternals | None = None
        self.error_bounds: ErrorBounds | None = None  # per-run robust options; None: the printed law

    @property
    def theta(self) -> np.ndarray:
        """The estimates θ_i of every run, (B, N, p) (a view of the state)."""
        return self._theta.T

    def reset(self, past_outputs, past_inputs=None) -> None:
        """Initial estimates, n_d = 0, regressor filters on the true history (see RegressorFilters.reset)."""
        self._theta[...] = self._initial.T[:, :, None]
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
            if self.keep_internals:
                self._keep(zeta, phi, np.full(phi.shape[0], np.nan), np.zeros(self.theta.shape[:2]))
            return np.zeros(self._theta.shape[1:]).T  # (B, N), laid out as the errors of later steps
        self._nd = s.delta0 * self._nd + np.square(u_prev) + np.square(self._previous_y)
        self._previous_y = np.asarray(y, dtype=float)
        ms2 = (1.0 + ordered_dot(phi, phi)) + s.nd_weight * self._nd
        if self.error_bounds is not None:
            ms2 = self.error_bounds.normalisation(phi, self._nd, ms2[:, None])[:, 0]
        phi_t, theta = phi.T, self._theta  # (p, B), (p, N, B)
        fitted = theta[0] * phi_t[0]  # θ_iᵀφ, left to right
        for j in range(1, theta.shape[0]):
            fitted = fitted + theta[j] * phi_t[j]
        eps = (zeta - fitted) / ms2  # (N, B)
        weighted = eps * eps * ms2
        step = self._gain * eps * phi_t[:, None, :]
        if s.dead_zone > 0:
            step = np.where(weighted > s.dead_zone * s.dead_zone, step, 0.0)
        if self.error_bounds is not None:
            step = self.error_bounds.dead_zone(step.T, (eps * ms2).T, self._nd, self.lower, self.upper, s.gain).T
        step += theta
        self._theta = np.minimum(np.maximum(step, self._lower_t, out=step), self._upper_t, out=step)  # Pr_Ω_i
        if self.keep_internals:
            self._keep(zeta, phi, ms2, (eps * np.sqrt(ms2)).T)
        return weighted.T

    def one_run(self, run: int = 0) -> OneRunEstimators | None:
        """Run ``run`` of these estimators, from their current state, in Python floats (a node's single run);
        None where the step has options the floats do not mirror (the robust error bounds, kept internals)."""
        if self.error_bounds is not None or self.keep_internals:
            return None
        return OneRunEstimators(self, run)

    def _keep(self, zeta, phi, ms2, eps_ms) -> None:
        """Copy this step's signals into :attr:`internals` (only with ``keep_internals``)."""
        self.internals = EstimatorInternals(zeta=np.array(zeta, dtype=float), phi=np.array(phi, dtype=float),
                                            ms2=np.array(ms2, dtype=float), nd=self._nd.copy(),
                                            eps_ms=np.array(eps_ms, dtype=float))


class OneRunEstimators:
    """One run of :class:`GradientEstimators` and its regressor in Python floats, made by
    :meth:`GradientEstimators.one_run`: :meth:`GradientEstimators.step`'s operations in its order, so the same
    bits (a test compares), without the cost of numpy's calls on arrays of one run."""

    def __init__(self, estimators: GradientEstimators, run: int):
        s, regressor = estimators.settings, estimators.regressor
        p = estimators.lower.shape[1]
        self._bank = regressor._bank.one_run(run)
        self._y_filters = regressor._on_y.stop
        self._u_filters = regressor._u_index.size
        self._u_base = int(regressor._u_base)
        self._u_slopes, self._y_slopes = regressor._u_slopes.tolist(), regressor._y_slopes.tolist()
        self._dense = regressor._dense
        gain = estimators._gain
        self._gains = [gain] * p if isinstance(gain, float) else gain.ravel().tolist()
        self._delta0, self._nd_weight = float(s.delta0), float(s.nd_weight)
        self._dead_zone2 = float(s.dead_zone) * float(s.dead_zone) if s.dead_zone > 0 else None
        self._boxes = [tuple(zip(lo, hi)) for lo, hi in zip(estimators.lower.tolist(), estimators.upper.tolist())]
        self.theta = [tuple(t) for t in estimators._theta[:, :, run].T.tolist()]  # θ_i, (N, p)
        self._nd = float(estimators._nd[run])
        self._previous_y = float(estimators._previous_y[run])

    def step(self, y: float, u_prev: float, update: bool = True) -> list[float]:
        """Feed y(t), u(t - 1); return the weighted errors (ε_i m_s)² of the N estimators."""
        on = self._bank.step([y] * self._y_filters + [u_prev] * self._u_filters)
        on_y, on_u = on[:self._y_filters], on[self._y_filters:]
        base = self._u_base
        if self._dense:
            phi = [on_u[base + j] - on_y[1 + j] for j in range(len(self._gains))]
        else:
            phi = [0.0] * len(self._gains)
            for j, v in zip(self._u_slopes, on_u[base:]):
                phi[j] += v
            for j, v in zip(self._y_slopes, on_y[1:]):
                phi[j] -= v
        zeta = on_y[0] - on_u[0] if base else on_y[0]
        if not update:
            self._previous_y = y
            return [0.0] * len(self.theta)
        self._nd = self._delta0 * self._nd + u_prev * u_prev + self._previous_y * self._previous_y
        self._previous_y = y
        ms2 = (1.0 + ordered_dot_of_floats(phi, phi)) + self._nd_weight * self._nd
        weighted = []
        for i, (theta, box) in enumerate(zip(self.theta, self._boxes)):
            eps = (zeta - ordered_dot_of_floats(theta, phi)) / ms2  # θ_iᵀφ
            e = eps * eps * ms2
            weighted.append(e)
            moves = self._dead_zone2 is None or e > self._dead_zone2
            # Pr_Ω_i: max, then min; as numpy's, these keep a NaN step (the bounds are never NaN)
            self.theta[i] = tuple(min(max(((g * eps) * f if moves else 0.0) + t, low), high)
                                  for g, f, t, (low, high) in zip(self._gains, phi, theta, box))
        return weighted


@dataclass(frozen=True)
class EstimatorInternals:
    """One step's signals of :class:`GradientEstimators`, kept for analysis (``keep_internals = True``).

    Attributes
    ----------
    zeta : ndarray (B,)
        ζ(t).
    phi : ndarray (B, p)
        φ(t).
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


def _numerators(family) -> np.ndarray:
    """N_0, N_1..N_p of the family, shape (p + 1, n + 1): the error terms of the unmodeled input dynamics."""
    return np.concatenate([np.asarray(family.num_base, dtype=float)[None],
                           np.asarray(family.num_slopes, dtype=float)])


def _impulse(numerator, lam, horizon: int) -> list[float]:
    """Impulse response of numerator/Λp (``numerator`` left-padded to Λp's length, descending powers).

    Transposed direct form II in Python floats (scipy.signal.lfilter's recursion, in its order), from rest.
    """
    lam = np.asarray(lam, dtype=float)
    num = pad_left(np.trim_zeros(np.asarray(numerator, dtype=float), "f"), lam.size)
    a = (lam / lam[0]).tolist()
    response = OneRunFilterBank([(num / lam[0]).tolist()], [a], [[0.0] * (len(a) - 1)])
    return [response.step([1.0 if t == 0 else 0.0])[0] for t in range(horizon)]


def delay_error_gain(numerator, filter_poly, delay: int, delta0: float, horizon: int = 5000) -> float:
    """√G of one numerator N: |(N/Λp)(z^-τ - 1)·u (t)| ≤ √G·√n_d(t) for an unmodeled input delay of τ samples.

    With the delay the plant receives u(t - τ) where the parametric model
    assumes u(t), so ζ - θ*ᵀφ gains η(t) = Σ_j θ*_j η_j(t) + η_0(t) (see
    :func:`delay_error_gains`), each η_j(t) = Σ_k g_k u(t - k), g_k = h_(k-τ) - h_k,
    h the impulse response of N_j/Λp (h_0 = 0: strictly proper). Cauchy-Schwarz
    with the weights of n_d(t) = Σ_(k≥1) δ0^(k-1) (u(t-k)² + y(t-k)²) gives
    |η_j(t)|² ≤ G n_d(t), G = Σ_(k≥1) g_k² δ0^-(k-1) = ‖(N_j/Λp)(z^-τ - 1)‖²_2δ0
    (the paper's norm, up to the one-sample shift of n_d). Finite when δ0 exceeds
    the square of Λp's largest root. ``numerator``: coefficients, descending
    powers (N_U = ``family.num_slopes[0]`` for the two carts); 0 for a zero polynomial.
    """
    lam = np.asarray(filter_poly, dtype=float)
    largest = float(max_root_modulus(lam))
    if not delta0 > largest * largest:
        raise ValueError(f"δ0 = {delta0} must exceed the squared largest root of Λp ({largest * largest:.4g})")
    if delay == 0 or not np.any(numerator):
        return 0.0
    h = _impulse(numerator, lam, horizon)
    g = [(h[k - delay] if k >= delay else 0.0) - h[k] for k in range(horizon)]
    terms, weight = [], 1.0  # δ0^-(k-1), by repeated division (no pow)
    for k in range(1, horizon):
        terms.append(g[k] * g[k] * weight)
        weight /= delta0
    return math.sqrt(math.fsum(terms))


def noise_error_gain(numerator, filter_poly, horizon: int = 5000) -> float:
    """‖N/Λp‖₁ of one numerator N: |(N/Λp)·d (t)| ≤ ‖N/Λp‖₁·d0 for an input disturbance |d| ≤ d0."""
    if not np.any(numerator):
        return 0.0
    return math.fsum(abs(v) for v in _impulse(numerator, np.asarray(filter_poly, dtype=float), horizon))


def delay_error_gains(family, filter_poly, delay: int, delta0: float, horizon: int = 5000) -> np.ndarray:
    """√G_j of N_0, N_1..N_p (shape (p + 1,)), :func:`delay_error_gain` of each numerator of the family.

    The delay's model error is η = η_0 + Σ_j θ*_j η_j with η_j = (N_j/Λp)(z^-τ - 1)u
    (N_0, which carries no θ, enters with weight 1), so
    |η(t)| ≤ (√G_0 + Σ_j |θ*_j| √G_j)·√n_d(t).
    """
    return np.array([delay_error_gain(num, filter_poly, delay, delta0, horizon) for num in _numerators(family)])


def noise_error_gains(family, filter_poly, horizon: int = 5000) -> np.ndarray:
    """‖N_j/Λp‖₁ of N_0, N_1..N_p (shape (p + 1,)): |η_noise| ≤ (‖N_0/Λp‖₁ + Σ_j |θ*_j| ‖N_j/Λp‖₁)·d0."""
    return np.array([noise_error_gain(num, filter_poly, horizon) for num in _numerators(family)])


def parameter_bounds(lower, upper) -> np.ndarray:
    """θ̄ = max(|L|, |U|) per coordinate, with a leading 1 (the weight of N_0): (..., p) -> (..., p + 1).

    The bound on |θ_j| over the box [L, U]; the leading column weighs the
    θ-free error term of N_0 in :class:`ErrorBounds`.
    """
    bar = np.maximum(np.abs(np.asarray(lower, dtype=float)), np.abs(np.asarray(upper, dtype=float)))
    return np.concatenate([np.ones(bar.shape[:-1] + (1,)), bar], axis=-1)


def squared_weighted_sum(weights, gains) -> np.ndarray:
    """(Σ_j a_j g_j)² for ``weights`` a (J,) and ``gains`` g (B, J), expanded as
    Σ_j a_j² g_j² + 2 Σ_(j<k) a_j a_k g_j g_k, so that a single term is exactly a² g²."""
    weights = [float(a) for a in weights]
    gains = np.asarray(gains, dtype=float)
    total = np.zeros(gains.shape[0])
    for j, a in enumerate(weights):
        total = total + (a * a) * (gains[:, j] * gains[:, j])
        for k in range(j + 1, len(weights)):
            total = total + 2.0 * (a * weights[k]) * (gains[:, j] * gains[:, k])
    return total


@dataclass(frozen=True)
class ErrorBounds:
    """Per-run robust options built on an assumed modelling-error bound (a batch of B runs), θ ∈ R^p.

    The model error of the unmodeled input dynamics is η = ζ - θ*ᵀφ =
    η_0 + Σ_j θ*_j η_j with η_j = (N_j/Λp)·(the input's error) (N_0 carries no θ).
    For an estimator projected on the box Ω_i = [L_i, U_i] (so θ* ∈ Ω_i gives
    |θ*_j| ≤ θ̄_ij = max(|L_ij|, |U_ij|)) it is bounded by
    ``η̄_i(t) = Σ_(j=0..p) θ̄_ij·(delay_gain_j·√n_d(t) + noise_gain_j)``, θ̄_i0 = 1
    (see :func:`delay_error_gains`, :func:`noise_error_gains`, :func:`parameter_bounds`).
    Only the terms in ``terms`` (the non-zero numerators) are summed; for the
    two carts (N_0 = 0, p = 1) this is issue 9's |U_i|·(√G·√n_d + ‖N_U/Λp‖₁·d0).

    Attributes
    ----------
    nd_weight : ndarray (B,)
        w of m_s² = 1 + φᵀφ + w n_d per run; where ``derived_nd`` it is
        ``(Σ_j θ̄_j √G_j)²`` (θ̄_j = max |θ_j| over every estimator's box), so that
        w·n_d ≥ η_delay² and |η_delay|/m_s ≤ 1 (for p = 1: θ̄² G).
    derived_nd : ndarray of bool (B,)
        Runs whose normalisation uses ``nd_weight`` instead of the settings' w.
    delay_gain, noise_gain : ndarray (B, p + 1)
        √G_j and ‖N_j/Λp‖₁·d0 of each run's assumed bound, j = 0 (N_0), 1..p (0: none).
    relative : ndarray of bool (B,)
        Runs with the relative dead zone: θ_i is updated only while
        |ζ - θ_iᵀφ| > 2/(2 - γ)·η̄_i(t), γ the largest entry of Γ: the threshold
        above which the update cannot increase the Γ⁻¹-weighted |θ* - θ_i| when θ* ∈ Ω_i.
    terms : ndarray of int, optional
        The components j that enter the sums (default: all p + 1).
    """

    nd_weight: np.ndarray
    derived_nd: np.ndarray
    delay_gain: np.ndarray
    noise_gain: np.ndarray
    relative: np.ndarray
    terms: np.ndarray | None = None

    def _terms(self) -> np.ndarray:
        return np.arange(self.delay_gain.shape[-1]) if self.terms is None else np.asarray(self.terms)

    def normalisation(self, phi, nd, ms2) -> np.ndarray:
        """m_s² (B, 1) from φ (B, p): the derived weight where ``derived_nd``, else ``ms2`` as computed."""
        if not self.derived_nd.any():
            return ms2
        derived = ((1.0 + ordered_dot(phi, phi)) + self.nd_weight * nd)[:, None]
        return np.where(self.derived_nd[:, None], derived, ms2)

    def bound(self, nd, lower, upper) -> np.ndarray:
        """η̄_i(t), shape (B, N), for n_d (B,) and the estimators' boxes ``lower``, ``upper`` (N, p)."""
        terms = self._terms()
        bar = parameter_bounds(lower, upper)[:, terms]  # (N, J)
        per_run = self.delay_gain[:, terms] * np.sqrt(nd)[:, None] + self.noise_gain[:, terms]  # (B, J)
        return ordered_sum(bar[None, :, :] * per_run[:, None, :], axis=-1)

    def dead_zone(self, step, error, nd, lower, upper, gain) -> np.ndarray:
        """The update ``step`` (B, N, p), zeroed where the relative dead zone holds it; ``error`` = ζ - θ_iᵀφ (B, N)."""
        if not self.relative.any():
            return step
        outside = np.abs(error) > 2.0 / (2.0 - float(np.max(gain))) * self.bound(nd, lower, upper)
        return np.where((self.relative[:, None] & ~outside)[..., None], 0.0, step)
