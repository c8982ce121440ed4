"""Controllers that turn the supervisor's command into u(k): the mixing bank and APPC."""
from __future__ import annotations

import numpy as np

from .arithmetic import ordered_dot, ordered_dot_of_floats
from .design import SINGULAR_MARGIN, ControllerBank, SingularDesignError, singular_points, solve_sylvester, sylvester_system
from .family import AffinePlantFamily, format_box, format_point
from .filters import DirectFormFilter, FilterBank, OneRunFilterBank


class Integrator:
    """u(k) = u(k-1) + v(k): z/(z - 1), the internal model of a constant y_m, after the controller's output v (B,);
    one IEEE addition a step, so a batch and one run (:class:`OneRunMixing`'s float addition) give the same bits."""

    def __init__(self, batch: int):
        self._u = np.zeros(batch)

    def reset(self) -> None:
        self._u = np.zeros(self._u.shape)

    def add(self, v) -> np.ndarray:
        self._u = self._u + v
        return self._u

    def value(self, run: int) -> float:
        return float(self._u[run])


class MixingMulticontroller:
    """Output blending ``u = Σ β_i u_i``, ``u_i = -C_i(z) e`` (docs/algorithm.md §6); with ``integrator``,
    ``u = z/(z - 1)·Σ β_i u_i`` (the candidates then see the plant behind the integrator, Config.loop_family).

    Every candidate runs all the time on the same error e = y - y_m and keeps
    its own state (its own past u_i). The command is β, shape (B, N).
    """

    command = "beta"

    def __init__(self, bank: ControllerBank, batch: int, integrator: bool = False):
        self._candidates = FilterBank(bank.numerators, bank.denominators, batch)
        self._integrator = Integrator(batch) if integrator else None

    def reset(self) -> None:
        """Every candidate at rest, the integrator at 0."""
        self._candidates.reset()
        if self._integrator is not None:
            self._integrator.reset()

    def step(self, error, beta) -> np.ndarray:
        """u(k) from e(k) (B,) and β(k) (B, N)."""
        return self.complete(self.prepare(error), beta)

    def prepare(self, error) -> np.ndarray:
        """The part of a step that needs only e(k) (B,): every candidate's u_i(k), (B, N). A node runs it when
        y(k) comes, so that β(k)'s arrival costs only :meth:`complete`."""
        return self._candidates.step(error)

    def complete(self, prepared, beta) -> np.ndarray:
        """u(k) from :meth:`prepare`'s u_i(k) and β(k) (B, N)."""
        v = -ordered_dot(beta, prepared)
        return v if self._integrator is None else self._integrator.add(v)

    def one_run(self, run: int = 0) -> OneRunMixing:
        """Run ``run`` of this bank, from its current state, in Python floats (a node's single run)."""
        held = None if self._integrator is None else self._integrator.value(run)
        return OneRunMixing(self._candidates.one_run(run), held)


class OneRunMixing:
    """One run of :class:`MixingMulticontroller` in Python floats, made by
    :meth:`MixingMulticontroller.one_run`: its :meth:`prepare` and :meth:`complete` with the same operations
    in the same order, so the same bits (a test compares); the blend, on the loop's path, in under a third of the
    arrays' time after an 8 ms sleep."""

    command = "beta"

    def __init__(self, candidates: OneRunFilterBank, integrated: float | None = None):
        self._candidates = candidates
        self._u = integrated  # the integrator's u(k-1); None: no integrator

    def prepare(self, error: float) -> list[float]:
        """Every candidate's u_i(k) from e(k)."""
        return self._candidates.step([error] * self._candidates.size)

    def complete(self, prepared, beta) -> float:
        """u(k) = -Σ β_i u_i, added left to right, from :meth:`prepare`'s u_i(k) and β(k) (N floats); with the
        integrator, that plus u(k-1)."""
        v = -ordered_dot_of_floats(beta, prepared)
        if self._u is None:
            return v
        self._u = self._u + v
        return self._u


class PolePlacementController:
    """Adaptive pole placement: ``R(θ̂) u = -S(θ̂) e`` with D0(θ̂)R + N0(θ̂)S = χ (docs/algorithm.md §8); with
    ``integrator``, ``family`` is the plant behind it (Config.loop_family) and u is integrated as the mixing bank's.

    Re-solved every step; the state is past u and past e, so the law stays
    well defined while its coefficients change. The command is θ̂, shape (B, p).
    The Sylvester system is affine in θ:
    M(θ) = M(0) + Σ_j θ_j (M(e_j) - M(0)), likewise the right-hand side.
    Coprimeness of D0(θ) and N0(θ) over Ω (regularity of M) is checked at
    construction (:func:`.design.singular_points`, exact along the lines parallel
    to each axis through ``grid``, points per coordinate; one parameter: all of
    Ω): no singular point may lie in or within SINGULAR_MARGIN of Ω. Each step
    still checks the matrix it solves (between the lines).

    θ̂ is confined to Ω.
    """

    command = "theta_sigma"

    def __init__(self, family: AffinePlantFamily, target, batch: int, grid=None, integrator: bool = False):
        target = np.asarray(target, dtype=float)
        self._integrator = Integrator(batch) if integrator else None
        p = family.parameter_count
        self._p, self._batch = p, batch
        self._lower, self._upper = family.lower, family.upper
        self._degree = target.shape[-1] - 1 - family.order
        points = np.vstack([np.zeros(p), np.eye(p)])  # θ = 0, e_1, .., e_p
        matrices, rhs = sylvester_system(family.denominator(points), family.numerator(points), target, self._degree)
        self._matrix, self._rhs = matrices[0], rhs[0]
        self._matrix_slopes = list(matrices[1:] - matrices[0])
        self._rhs_slopes = list(rhs[1:] - rhs[0])
        singular = singular_points(family, self._degree, grid or (21,) * p, SINGULAR_MARGIN)
        if len(singular):
            raise SingularDesignError(f"the pole-placement equation is singular at θ = {format_point(singular[0])}, "
                                      f"within the estimates' range Ω = {format_box(self._lower, self._upper)} "
                                      "(D0 and N0 share a root there)")
        placeholder = np.zeros((batch, self._degree + 1))
        placeholder[:, 0] = 1.0
        self._law = DirectFormFilter(placeholder, placeholder, (batch,))

    def _system(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """M(θ), c(θ) for θ of shape (..., p)."""
        matrix = self._matrix + theta[..., 0, None, None] * self._matrix_slopes[0]
        rhs = self._rhs + theta[..., 0, None] * self._rhs_slopes[0]
        for j in range(1, self._p):
            matrix = matrix + theta[..., j, None, None] * self._matrix_slopes[j]
            rhs = rhs + theta[..., j, None] * self._rhs_slopes[j]
        return matrix, rhs

    def reset(self) -> None:
        self._law.reset()
        if self._integrator is not None:
            self._integrator.reset()

    def step(self, error, theta_hat) -> np.ndarray:
        """u(k) from e(k) (B,) and θ̂(k) (B, p)."""
        return self.complete(self.prepare(error), theta_hat)

    def prepare(self, error) -> np.ndarray:
        """e(k) (B,) as it is: the law's coefficients, and so all of its step, wait for θ̂(k) (the same
        two-part step as :class:`MixingMulticontroller`'s)."""
        return np.asarray(error, dtype=float)

    def complete(self, error, theta_hat) -> np.ndarray:
        """u(k) from e(k) (B,) and θ̂(k) (B, p)."""
        theta_hat = np.asarray(theta_hat, dtype=float).reshape(self._batch, self._p)
        if np.any(~((theta_hat >= self._lower) & (theta_hat <= self._upper))):
            raise ValueError(f"APPC needs θ̂ inside Ω = {format_box(self._lower, self._upper)} (where the design is regular)")
        matrix, rhs = self._system(theta_hat)
        r, s = solve_sylvester(matrix, rhs, self._degree)
        self._law.set_coefficients(s, r)
        v = -self._law.step(error)
        return v if self._integrator is None else self._integrator.add(v)

    def one_run(self) -> OneRunPolePlacement:
        """This controller of one run with floats in and out, as a node uses it."""
        if self._batch != 1:
            raise ValueError(f"a one-run controller needs a batch of 1, got {self._batch}")
        return OneRunPolePlacement(self)


class OneRunPolePlacement:
    """A :class:`PolePlacementController` of one run with floats in and out (:class:`OneRunMixing`'s
    interface). Its step stays on the arrays: it solves the design equation at every step."""

    command = "theta_sigma"

    def __init__(self, controller: PolePlacementController):
        self._controller = controller

    def prepare(self, error: float) -> float:
        """e(k) as it is (the law's coefficients wait for θ̂(k))."""
        return error

    def complete(self, error: float, theta_hat) -> float:
        """u(k) from e(k) and θ̂(k) (p floats)."""
        return float(self._controller.complete(np.array([error]), np.asarray(theta_hat, dtype=float)[None])[0])
