"""Performance signals (14)/(15) and their robust variants, and the hysteresis switching logic (16)-(17)."""
from __future__ import annotations

import numpy as np

# The switching signals a case can select (cases.<case>.signal), with e_i(t) = (ε_i m_s)²(t):
#   sum                 eq. (14): J_i(t) = Σ_{τ≤t} e_i(τ)
#   max_average         eq. (15): J_i(t) = max_{0<q≤t} (1/q) Σ_{τ≤q} e_i(τ)
#   max_average_warmup  (15) whose running maximum starts after W samples (supervisor switching.warmup):
#                       J_i(t) = (1/t) Σ_{τ≤t} e_i(τ)                       for 0 < t < W,
#                       J_i(t) = max_{W≤q≤t} (1/q) Σ_{τ≤q} e_i(τ)           for t ≥ W
#   forgetting          (14) with exponential forgetting λ (supervisor switching.forgetting):
#                       J_i(t) = λ J_i(t-1) + e_i(t),  J_i(0) = e_i(0) = 0
SIGNALS = ("sum", "max_average", "max_average_warmup", "forgetting")
DEFAULT_WARMUP = 0  # W: with W ≤ 1, max_average_warmup is (15)
DEFAULT_FORGETTING = 1.0  # λ: with λ = 1, forgetting is (14)


class PerformanceSignals:
    """J_i(t) from the weighted errors (ε_i m_s)², for a batch of runs.

    ``sum`` is eq. (14): J_i(t) = Σ_{τ≤t} (ε_i m_s)². ``max_average`` is
    eq. (15): J_i(t) = max_{0<q≤t} (1/q) Σ_{τ≤q} (ε_i m_s)². The error at t = 0
    is zero (no estimate has been updated yet), so (15) averages q samples.

    ``max_average_warmup`` is (15) whose running maximum starts at q = W: before
    W samples J_i is the plain running average (1/t) Σ_{τ≤t}, so the first
    transient sets the maximum at most with weight 1/W. ``forgetting`` is the
    exponentially forgotten cost J_i(t) = λ J_i(t-1) + (ε_i m_s)²: bounded when
    the errors are, but (unlike (14)/(15)) not monotone, so A1 of the HSL lemma
    is not guaranteed and switching need not stop; the hysteresis h still
    prevents chattering. See :data:`SIGNALS`. :meth:`one_run` gives one run of
    them in Python floats (:class:`OneRunSignals`), whose update must follow any
    change to :meth:`update` (``test_one_run.py`` holds them to the same bits).

    Parameters
    ----------
    signals : array_like of str, shape (B,)
        Per run, the name of a signal in :data:`SIGNALS`.
    shape : tuple (B, N)
    warmup : int
        W of ``max_average_warmup`` (samples, ≥ 0).
    forgetting : float
        λ of ``forgetting``, in (0, 1].
    """

    def __init__(self, signals, shape: tuple[int, int], warmup: int = DEFAULT_WARMUP,
                 forgetting: float = DEFAULT_FORGETTING):
        kinds = np.asarray(signals)
        unknown = set(kinds.tolist()) - set(SIGNALS)
        if unknown:
            raise ValueError(f"unknown switching signal(s) {sorted(unknown)}; expected one of {', '.join(SIGNALS)}")
        if isinstance(warmup, bool) or int(warmup) != warmup or warmup < 0:
            raise ValueError(f"warm-up W must be a whole number of samples >= 0, got {warmup!r}")
        if not 0 < forgetting <= 1:
            raise ValueError(f"forgetting λ must be in (0, 1], got {forgetting!r}")
        self.warmup = int(warmup)
        self.forgetting = float(forgetting)
        self._robust = (kinds == "max_average")[:, None]
        self._warm = (kinds == "max_average_warmup")[:, None]
        self._forget = (kinds == "forgetting")[:, None]
        self._any_warm = bool(self._warm.any())
        self._any_forget = bool(self._forget.any())
        # (B, N) laid out estimator first, as the estimators' errors are: the sums then run along the batch
        self._sum = np.zeros(shape[::-1]).T
        self._max_average = np.zeros_like(self._sum)
        self._warm_max = np.zeros_like(self._sum) if self._any_warm else None
        self._forgotten = np.zeros_like(self._sum) if self._any_forget else None
        self._t = 0

    def reset(self) -> None:
        self._sum[...] = 0.0
        self._max_average[...] = 0.0
        if self._any_warm:
            self._warm_max[...] = 0.0
        if self._any_forget:
            self._forgotten[...] = 0.0
        self._t = 0

    def update(self, weighted_error) -> np.ndarray:
        """Add the errors of step t; return J(t), shape (B, N)."""
        self._sum = self._sum + weighted_error
        if self._t > 0:
            self._max_average = np.maximum(self._max_average, self._sum / self._t)
        out = np.where(self._robust, self._max_average, self._sum)
        if self._any_warm:
            if self._t > 0:
                average = self._sum / self._t
                self._warm_max = average if self._t <= self.warmup else np.maximum(self._warm_max, average)
            out = np.where(self._warm, self._warm_max, out)
        if self._any_forget:
            self._forgotten = self.forgetting * self._forgotten + weighted_error
            out = np.where(self._forget, self._forgotten, out)
        self._t += 1
        return out

    def one_run(self, run: int = 0) -> OneRunSignals:
        """Run ``run`` of these signals, from their current state, in Python floats (a node's single run)."""
        return OneRunSignals(self, run)


def _maximum(a: float, b: float) -> float:
    """numpy's maximum of two floats: a NaN in either is the result."""
    return a if a >= b or a != a else b


class OneRunSignals:
    """One run of :class:`PerformanceSignals` in Python floats, made by :meth:`PerformanceSignals.one_run`:
    :meth:`PerformanceSignals.update`'s operations in its order, so the same bits (a test compares)."""

    def __init__(self, signals: PerformanceSignals, run: int):
        self._kind = next((kind for kind, chosen in (("max_average", signals._robust),
                                                     ("max_average_warmup", signals._warm),
                                                     ("forgetting", signals._forget)) if chosen[run, 0]), "sum")
        self.warmup, self.forgetting = signals.warmup, signals.forgetting
        zeros = [0.0] * signals._sum.shape[1]
        self._sum = signals._sum[run].tolist()
        self._max_average = signals._max_average[run].tolist()
        self._warm_max = zeros if signals._warm_max is None else signals._warm_max[run].tolist()
        self._forgotten = zeros if signals._forgotten is None else signals._forgotten[run].tolist()
        self._t = signals._t

    def update(self, weighted_error) -> list[float]:
        """Add the errors of step t (N floats); return J(t). The list returned is not changed later."""
        t, kind = self._t, self._kind
        self._t += 1
        self._sum = [s + e for s, e in zip(self._sum, weighted_error)]
        if kind == "sum":
            return self._sum
        if kind == "max_average":
            if t > 0:
                self._max_average = [_maximum(m, s / t) for m, s in zip(self._max_average, self._sum)]
            return self._max_average
        if kind == "max_average_warmup":
            if t > 0:
                average = [s / t for s in self._sum]
                self._warm_max = average if t <= self.warmup else [_maximum(m, a) for m, a in
                                                                   zip(self._warm_max, average)]
            return self._warm_max
        self._forgotten = [self.forgetting * f + e for f, e in zip(self._forgotten, weighted_error)]
        return self._forgotten


class HysteresisSwitch:
    """σ(t) = l(σ(t-1), J(t)), σ(0) = i0 (eqs. 16-17), for a batch of runs.

    Keeps σ while J_σ < min_j J_j + h; otherwise switches to the least index
    attaining the minimum. Indices are 0-based here (i0 = 7 in the paper is 6).

    With a tie band b > 0, every J_j ≤ (1 + b)·min J counts as attaining the
    minimum, so (17)'s "least index" rule decides ties that rounding would
    otherwise decide (docs/algorithm.md, "The knife-edge"). b = 0 is the printed rule.
    :meth:`one_run` gives one run of it in Python (:class:`OneRunSwitch`), which must
    follow any change to :meth:`update`.
    """

    def __init__(self, initial_index: int, hysteresis: float, batch: int, tie_band: float = 0.0):
        if hysteresis <= 0:
            raise ValueError("hysteresis h must be > 0")
        if not 0 <= tie_band < 1:
            raise ValueError(f"tie band must be in [0, 1), got {tie_band!r}")
        self.initial_index = initial_index
        self.hysteresis = hysteresis
        self.tie_band = tie_band
        self.sigma = np.full(batch, initial_index, dtype=int)
        self._runs = np.arange(batch)

    def reset(self) -> None:
        self.sigma[...] = self.initial_index

    def update(self, performance) -> np.ndarray:
        """Apply (17) with J(t) of shape (B, N); return σ(t)."""
        best = np.argmin(performance, axis=-1)  # least index on ties
        minimum = performance[self._runs, best]
        if self.tie_band > 0:
            best = np.argmax(performance <= (minimum * (1.0 + self.tie_band))[:, None], axis=-1)
        current = performance[self._runs, self.sigma]
        self.sigma = np.where(current < minimum + self.hysteresis, self.sigma, best)
        return self.sigma

    def one_run(self, run: int = 0) -> OneRunSwitch:
        """Run ``run`` of this switch, from its current σ, in Python (a node's single run)."""
        return OneRunSwitch(self, run)


class OneRunSwitch:
    """One run of :class:`HysteresisSwitch` in Python, made by :meth:`HysteresisSwitch.one_run`: the same
    decisions as :meth:`HysteresisSwitch.update` (numpy's argmin and argmax rules; a test compares)."""

    def __init__(self, switch: HysteresisSwitch, run: int):
        self.hysteresis, self.tie_band = switch.hysteresis, switch.tie_band
        self.sigma = int(switch.sigma[run])

    def update(self, performance) -> int:
        """Apply (17) with J(t) (N floats); return σ(t)."""
        best = _first_least(performance)
        minimum = performance[best]
        if self.tie_band > 0:
            bound = minimum * (1.0 + self.tie_band)
            best = next((j for j, v in enumerate(performance) if v <= bound), 0)
        if not performance[self.sigma] < minimum + self.hysteresis:
            self.sigma = best
        return self.sigma


def _first_least(values) -> int:
    """numpy's argmin: the first least value's index, or the first NaN's."""
    best = 0
    for j, v in enumerate(values):
        if v != v:
            return j
        if v < values[best]:
            best = j
    return best
