"""The θ-affine plant family and the two-cart benchmark (paper eq. 20).

The plant is ``y = N0(z, θ) / D0(z, θ) · v`` with
``D0 = D_K + θ·D_U`` and ``N0 = θ·N_U`` (scalar θ; SPEC §1.1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from .polynomials import multiply, pad_left


@dataclass(frozen=True)
class AffinePlantFamily:
    """Plant family ``N0/D0`` affine in the unknown scalar θ.

    Parameters
    ----------
    d_known, d_unknown, n_unknown : array_like
        Coefficients of D_K (degree n), D_U and N_U (degree < n), descending powers.
    omega : tuple of float
        The uncertainty set Ω = [lower, upper].
    """

    d_known: np.ndarray
    d_unknown: np.ndarray
    n_unknown: np.ndarray
    omega: tuple[float, float]

    @property
    def order(self) -> int:
        """Degree n of D0."""
        return len(self.d_known) - 1

    def denominator(self, theta) -> np.ndarray:
        """D0(z, θ) for θ of shape (...,) -> (..., n + 1)."""
        theta = np.asarray(theta, dtype=float)[..., None]
        n = self.order + 1
        return pad_left(self.d_known, n) + theta * pad_left(self.d_unknown, n)

    def numerator(self, theta) -> np.ndarray:
        """N0(z, θ) for θ of shape (...,) -> (..., n + 1) (left-padded)."""
        theta = np.asarray(theta, dtype=float)[..., None]
        return theta * pad_left(self.n_unknown, self.order + 1)


@dataclass(frozen=True)
class TwoCart:
    """Two carts of mass M coupled by a spring of stiffness θ, friction b.

    The input force acts on cart 1; the output is the position of cart 2 (m).
    """

    mass: float
    friction: float
    sample_time: float
    omega: tuple[float, float]

    def family(self) -> AffinePlantFamily:
        """The Euler-discretised family of eq. (20)."""
        ts, m, b = self.sample_time, self.mass, self.friction
        cart = np.array([b * ts + m, -m])  # (bTs + M) z - M
        z_minus_1 = np.array([1.0, -1.0])
        d_known = multiply(multiply(z_minus_1, z_minus_1), multiply(cart, cart))
        d_unknown = 2 * ts**2 * multiply(multiply(np.array([1.0, 0.0]), z_minus_1), cart)
        n_unknown = np.array([ts**4, 0.0, 0.0, 0.0])
        return AffinePlantFamily(d_known, d_unknown, n_unknown, self.omega)

    def state_matrix(self, theta: float) -> np.ndarray:
        """Continuous-time A of the state [x1, v1, x2, v2] (free motion)."""
        k, m, b = theta, self.mass, self.friction
        return np.array([
            [0.0, 1.0, 0.0, 0.0],
            [-k / m, -b / m, k / m, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [k / m, 0.0, -k / m, -b / m],
        ])

    def past_outputs(self, state, theta, count: int) -> np.ndarray:
        """Outputs y(-1..-count) of the free motion that passes through ``state`` at t = 0.

        Parameters
        ----------
        state : array_like, shape (B, 4)
            Positions and velocities [x1, v1, x2, v2] at t = 0 (m, m/s).
        theta : array_like, shape (B,)
            True stiffness θ* of each run (N/m).
        count : int
            Number of past samples.

        Returns
        -------
        ndarray, shape (B, count)
            ``[y(-Ts), y(-2Ts), ...]``, newest first.
        """
        state = np.atleast_2d(np.asarray(state, dtype=float))
        theta = np.broadcast_to(np.asarray(theta, dtype=float), state.shape[:1])
        out = np.empty((state.shape[0], count))
        for run, (x0, k) in enumerate(zip(state, theta)):
            backwards = expm(-self.state_matrix(k) * self.sample_time)
            x = x0
            for j in range(count):
                x = backwards @ x
                out[run, j] = x[2]
        return out
