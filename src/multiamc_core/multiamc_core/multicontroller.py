"""Controllers that turn the supervisor's command into u(k): the mixing bank and APPC."""
from __future__ import annotations

import numpy as np

from .design import (SINGULAR_MARGIN, ControllerBank, SingularDesignError, singular_parameters,
                     solve_sylvester, sylvester_system)
from .family import AffinePlantFamily
from .filters import DirectFormFilter, FilterBank


class MixingMulticontroller:
    """Output blending ``u = Σ β_i u_i``, ``u_i = -C_i(z) e`` (SPEC §1.2).

    Every candidate runs all the time on the same error e = y - y_m and keeps
    its own state (its own past u_i). The command is β, shape (B, N).
    """

    command = "beta"

    def __init__(self, bank: ControllerBank, batch: int):
        self._candidates = FilterBank(bank.numerators, bank.denominators, batch)

    def reset(self) -> None:
        """Every candidate at rest."""
        self._candidates.reset()

    def step(self, error, beta) -> np.ndarray:
        """u(k) from e(k) (B,) and β(k) (B, N)."""
        u_i = self._candidates.step(error)
        return -np.einsum("bi,bi->b", beta, u_i)


class PolePlacementController:
    """Adaptive pole placement: ``R(θ̂) u = -S(θ̂) e`` with D0(θ̂)R + N0(θ̂)S = χ (SPEC §1.5).

    Re-solved every step; the state is past u and past e, so the law stays
    well defined while its coefficients change. The command is θ̂, shape (B,).
    The Sylvester system is affine in θ, so the θ where it is singular are the
    generalised eigenvalues of (M(0), M(1) - M(0)); construction fails when one
    lies in (or within SINGULAR_MARGIN of) Ω, and θ̂ is then confined to Ω.
    """

    command = "theta_sigma"

    def __init__(self, family: AffinePlantFamily, target, batch: int):
        target = np.asarray(target, dtype=float)
        self._omega = family.omega
        self._degree = target.shape[-1] - 1 - family.order
        # the Sylvester system is affine in θ: M(θ) = M(0) + θ·(M(1) - M(0)), likewise the rhs
        (m0, c0), (m1, c1) = (sylvester_system(family.denominator(t), family.numerator(t), target, self._degree)
                              for t in (0.0, 1.0))
        self._matrix, self._matrix_slope = m0, m1 - m0
        self._rhs, self._rhs_slope = c0, c1 - c0
        singular = singular_parameters(self._matrix, self._matrix_slope)
        near = singular[(singular > self._omega[0] - SINGULAR_MARGIN) & (singular < self._omega[1] + SINGULAR_MARGIN)]
        if near.size:
            raise SingularDesignError(f"the pole-placement equation is singular at θ = {near.min():.6g}, "
                                      f"within the estimates' range Ω = {list(self._omega)}")
        placeholder = np.zeros((batch, self._degree + 1))
        placeholder[:, 0] = 1.0
        self._law = DirectFormFilter(placeholder, placeholder, (batch,))

    def reset(self) -> None:
        self._law.reset()

    def step(self, error, theta_hat) -> np.ndarray:
        """u(k) from e(k) (B,) and θ̂(k) (B,)."""
        theta_hat = np.asarray(theta_hat, dtype=float)
        if np.any(~((theta_hat >= self._omega[0]) & (theta_hat <= self._omega[1]))):
            raise ValueError(f"APPC needs θ̂ inside Ω = {list(self._omega)} (where the design is regular)")
        matrix = self._matrix + theta_hat[:, None, None] * self._matrix_slope
        rhs = self._rhs + theta_hat[:, None] * self._rhs_slope
        r, s = solve_sylvester(matrix, rhs, self._degree, check=False)
        self._law.set_coefficients(s, r)
        return -self._law.step(error)
