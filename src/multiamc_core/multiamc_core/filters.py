"""Step-wise LTI filters vectorised over a batch of runs, in fixed-order arithmetic (see :mod:`.arithmetic`).

:class:`DirectFormFilter` keeps past inputs and outputs, so its coefficients
may change between steps (APPC, per-run plants). :class:`FilterBank` runs N
fixed filters on one shared input in transposed direct form II (the state
scipy.signal.lfilter uses), and :class:`OneRunFilterBank` runs one run of a
bank in Python floats. None uses a matrix product: every output is the same
sum of products, in the same order, whatever the batch size or CPU.
"""
from __future__ import annotations

import numpy as np

from .polynomials import pad_left


def _normalised(b, a) -> tuple[np.ndarray, np.ndarray]:
    b = np.asarray(b, dtype=float)
    a = np.asarray(a, dtype=float)
    if np.any(a[..., 0] == 0):
        raise ValueError("leading denominator coefficient a0 must be non-zero")
    return b / a[..., :1], a / a[..., :1]


def _taps_first(coefficients) -> np.ndarray:
    """The last axis (taps) moved to the front."""
    return coefficients.T if coefficients.ndim <= 2 else np.moveaxis(coefficients, -1, 0)


class DirectFormFilter:
    """``a0 y(t) = Σ_j b_j x(t - j) - Σ_{j≥1} a_j y(t - j)`` for a batch of signals.

    The sum runs over the past inputs, then the past outputs, newest first,
    added left to right after ``b_0 x(t)``.

    Parameters
    ----------
    b, a : array_like, shapes (..., nb) and (..., na)
        Coefficients in powers of q⁻¹ (a proper transfer function's descending
        coefficients once both are padded to one length). Leading axes are
        shared by all signals or given per signal.
    shape : tuple of int
        Shape of the signal batch, e.g. ``(B,)``.
    """

    def __init__(self, b, a, shape: tuple[int, ...]):
        self.shape = tuple(shape)
        b, a = _normalised(b, a)
        self._nx, self._ny = b.shape[-1] - 1, a.shape[-1] - 1
        self._history = np.zeros((self._nx + self._ny,) + self.shape)  # taps first: x(t-1..), y(t-1..)
        self.set_coefficients(b, a)

    def set_coefficients(self, b, a) -> None:
        """Replace the coefficients (same orders), keeping the signal history."""
        b, a = _normalised(b, a)
        if b.shape[-1] - 1 != self._nx or a.shape[-1] - 1 != self._ny:
            raise ValueError("set_coefficients cannot change the filter order")
        self._b0 = b[..., 0]
        weights = np.concatenate([_taps_first(b[..., 1:]), _taps_first(-a[..., 1:])])  # contiguous, like the history
        missing = len(self.shape) - (weights.ndim - 1)  # coefficients shared along leading signal axes
        self._weights = weights.reshape(weights.shape[:1] + (1,) * missing + weights.shape[1:]) if missing else weights

    def reset(self, past_inputs=None, past_outputs=None) -> None:
        """Set the history, newest first (``past_inputs[..., 0]`` is x(t-1)); missing is zero."""
        self._history[...] = 0.0
        for offset, size, past in ((0, self._nx, past_inputs), (self._nx, self._ny, past_outputs)):
            if past is not None and size:
                past = np.asarray(past, dtype=float)
                n = min(past.shape[-1], size)
                self._history[offset:offset + n] = _taps_first(past[..., :n])

    def step(self, x) -> np.ndarray:
        """Feed x(t) (shape ``self.shape`` or broadcastable), return y(t)."""
        h = self._history
        products = h * self._weights  # every tap's product at once; the sum below keeps its order
        y = self._b0 * x
        if h.shape[0]:
            y = y + products[0]  # a fresh array of the signals' shape
        for j in range(1, h.shape[0]):
            y += products[j]
        nx = self._nx
        if nx:
            h[1:nx] = h[:nx - 1]  # numpy buffers overlapping copies
            h[0] = x
        if self._ny:
            h[nx + 1:] = h[nx:-1]
            h[nx] = y
        return y


class FilterBank:
    """N fixed SISO filters ``b_i(z)/a_i(z)``, batched, driven by one shared input or one input each.

    The state of each filter is that of transposed direct form II, exactly
    scipy.signal.lfilter's ``zi``: ``y = z_0 + b_0 x``, then
    ``z_m ← (z_(m+1) + b_(m+1) x) - a_(m+1) y``. :meth:`one_run` gives one run
    of it in Python floats (:class:`OneRunFilterBank`): a change to :meth:`step`
    must be made there too (``test_one_run.py`` holds them to the same bits).

    Parameters
    ----------
    numerators, denominators : array_like, shape (N, m)
        Proper filters, padded to a common length m (descending powers).
    batch : int
        Number of runs B.
    """

    def __init__(self, numerators, denominators, batch: int):
        den = np.atleast_2d(np.asarray(denominators, dtype=float))
        num = pad_left(np.atleast_2d(numerators), den.shape[-1])
        b, a = _normalised(num, den)
        self._order = b.shape[-1] - 1
        # filters before runs, so every operation runs along the batch: the outputs are (N, B) transposed
        self._b = b.T[:, :, None].copy()  # (m, N, 1): coefficient j of every filter
        self._a = a.T[:, :, None].copy()
        self._state = np.zeros((self._order, b.shape[0], batch))  # z_m of every filter and run
        self._term, self._other = np.empty_like(self._state), np.empty_like(self._state)

    def reset(self, past_inputs=None, filters=slice(None)) -> None:
        """State of the ``filters`` (an index of the N; default all) from their input's history
        x(-1), x(-2), ... (B, k), newest first; zero past outputs. The other filters keep their state."""
        n = self._order
        self._state[:, filters] = 0.0
        if past_inputs is None or n == 0:
            return
        given = np.asarray(past_inputs, dtype=float)
        past = np.zeros((n, self._state.shape[-1]))
        k = min(given.shape[-1], n)
        past[:k] = given[:, :k].T
        b = self._b[:, filters]
        for m in range(n):  # scipy.signal.lfiltic: zi[m] = Σ_(i>m) b[i] x[i-m-1], added in order of i
            total = b[m + 1] * past[0]
            for i in range(m + 2, n + 1):
                total = total + b[i] * past[i - m - 1]
            self._state[m, filters] = total

    def step(self, x) -> np.ndarray:
        """Feed x(t) (B,), or one input per filter (B, N); return the N outputs (B, N)."""
        x = np.asarray(x, dtype=float)
        xc = x if x.ndim == 1 else x.T  # (B,) or (N, B)
        n, b, z = self._order, self._b, self._state
        if n == 0:
            return (b[0] * xc).T
        y = z[0] + b[0] * xc
        term, other = self._term, self._other
        # every z_m = (z_(m+1) + b_(m+1) x) - a_(m+1) y at once (z_n is absent: z_(n-1) = b_n x - a_n y)
        np.multiply(b[1:], xc, out=term)
        np.add(term[:-1], z[1:], out=term[:-1])
        np.multiply(self._a[1:], y, out=other)
        np.subtract(term, other, out=z)
        return y.T

    def one_run(self, run: int = 0) -> OneRunFilterBank:
        """Run ``run`` of this bank, from its current state, in Python floats (a node's single run)."""
        return OneRunFilterBank(self._b[:, :, 0].T.tolist(), self._a[:, :, 0].T.tolist(),
                                self._state[:, :, run].T.tolist())


class OneRunFilterBank:
    """One run of a :class:`FilterBank` in Python floats: its step's operations in its order, so the same
    bits (a test compares), without the cost of numpy's calls on arrays of one run.

    Parameters
    ----------
    b, a : list of list of float, (N, m)
        Each filter's normalised coefficients (descending powers).
    state : list of list of float, (N, m - 1)
        Each filter's state z_0..z_(m-2).
    """

    def __init__(self, b, a, state):
        self._filters = list(zip(b, a, state))
        self.size = len(self._filters)  # N

    def step(self, inputs) -> list[float]:
        """Feed each filter its x(t) (N floats); return the N outputs."""
        outputs = []
        for x, (b, a, z) in zip(inputs, self._filters):
            n = len(z)
            if n == 0:
                outputs.append(b[0] * x)
                continue
            y = z[0] + b[0] * x
            for m in range(n - 1):
                z[m] = (b[m + 1] * x + z[m + 1]) - a[m + 1] * y
            z[n - 1] = b[n] * x - a[n] * y
            outputs.append(y)
        return outputs
