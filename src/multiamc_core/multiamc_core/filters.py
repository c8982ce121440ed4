"""Step-wise LTI filters vectorised over a batch of runs.

:class:`DirectFormFilter` keeps past inputs and outputs, so its coefficients
may change between steps (APPC, per-run plants). :class:`FilterBank` runs N
fixed filters on one shared input in transposed direct form II (the state
scipy.signal.lfilter uses), as one matrix product per step.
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


class DirectFormFilter:
    """``a0 y(t) = Σ_j b_j x(t - j) - Σ_{j≥1} a_j y(t - j)`` for a batch of signals.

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
        self._history = np.zeros(self.shape + (self._nx + self._ny,))
        self.set_coefficients(b, a)

    def set_coefficients(self, b, a) -> None:
        """Replace the coefficients (same orders), keeping the signal history."""
        b, a = _normalised(b, a)
        if b.shape[-1] - 1 != self._nx or a.shape[-1] - 1 != self._ny:
            raise ValueError("set_coefficients cannot change the filter order")
        self._b0 = b[..., 0]
        self._weights = np.concatenate([b[..., 1:], -a[..., 1:]], axis=-1)
        self._shared = self._weights.ndim == 1

    def reset(self, past_inputs=None, past_outputs=None) -> None:
        """Set the history, newest first (``past_inputs[..., 0]`` is x(t-1)); missing is zero."""
        self._history[...] = 0.0
        for offset, size, past in ((0, self._nx, past_inputs), (self._nx, self._ny, past_outputs)):
            if past is not None and size:
                past = np.asarray(past, dtype=float)
                n = min(past.shape[-1], size)
                self._history[..., offset:offset + n] = past[..., :n]

    def step(self, x) -> np.ndarray:
        """Feed x(t) (shape ``self.shape`` or broadcastable), return y(t)."""
        h = self._history
        dot = h @ self._weights if self._shared else np.einsum("...i,...i->...", h, self._weights)
        y = self._b0 * x + dot
        nx = self._nx
        if nx:
            h[..., 1:nx] = h[..., :nx - 1]
            h[..., 0] = x
        if self._ny:
            h[..., nx + 1:] = h[..., nx:-1]
            h[..., nx] = y
        return y


class FilterBank:
    """N fixed SISO filters ``b_i(z)/a_i(z)`` driven by one shared input, batched.

    The state of each filter is that of transposed direct form II, exactly
    scipy.signal.lfilter's ``zi``; the N states are stacked so a step is one
    matrix product.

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
        self._b, self._a = _normalised(num, den)
        count, m = self._a.shape
        self._order = n = m - 1
        self._b0 = self._b[:, 0]
        # TDF-II: y = b0 x + z0 ; z_m <- z_(m+1) - a_(m+1) z0 + (b_(m+1) - a_(m+1) b0) x
        transition = np.zeros((count * n, count * n))
        for i in range(count):
            block = transition[i * n:(i + 1) * n, i * n:(i + 1) * n]
            block[:-1, 1:] = np.eye(n - 1)
            block[:, 0] = -self._a[i, 1:]
        self._transition_t = transition.T.copy()
        self._drive = (self._b[:, 1:] - self._a[:, 1:] * self._b0[:, None]).reshape(-1)
        self._state = np.zeros((batch, count * n))

    def reset(self, past_inputs=None) -> None:
        """State from the input's history x(-1), x(-2), ... (B, k), newest first; zero past outputs."""
        self._state[...] = 0.0
        n = self._order
        if past_inputs is None or n == 0:
            return
        given = np.asarray(past_inputs, dtype=float)
        past = np.zeros((self._state.shape[0], n))
        k = min(given.shape[-1], n)
        past[:, :k] = given[:, :k]
        for m in range(n):  # scipy.signal.lfiltic: zi[m] = Σ_(i>m) b[i] x[i-m-1]
            self._state[:, m::n] = past[:, :n - m] @ self._b[:, m + 1:].T

    def step(self, x) -> np.ndarray:
        """Feed x(t) (B,); return the N outputs (B, N)."""
        xc = np.asarray(x, dtype=float)[:, None]
        n = self._order
        if n == 0:
            return self._b0 * xc
        y = self._state[:, ::n] + self._b0 * xc
        self._state = self._state @ self._transition_t + xc * self._drive
        return y
