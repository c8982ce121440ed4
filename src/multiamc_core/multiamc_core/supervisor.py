"""The supervisor: estimators, optional switching logic and optional mixer; a batch, or one run in floats."""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .estimators import GradientEstimators
from .mixer import Mixer
from .switching import HysteresisSwitch, PerformanceSignals


@dataclass
class SupervisorOutput:
    """What the supervisor publishes at step k (batch of B runs).

    Attributes
    ----------
    theta_sigma : ndarray (B, p)
        Selected estimate θσ(k) ∈ R^p.
    sigma : ndarray of int (B,)
        Selected estimator index σ(k), 0-based (always 0 with one estimator).
    beta : ndarray (B, N) or None
        Mixing weights β(θσ(k)); None without a mixer (APPC).
    performance : ndarray (B, M)
        Performance signals J_i(k) of the M estimators.
    estimates : ndarray (B, M, p)
        All estimates θ_i(k).
    """

    theta_sigma: np.ndarray
    sigma: np.ndarray
    beta: np.ndarray | None
    performance: np.ndarray
    estimates: np.ndarray


class Supervisor:
    """y(k), u(k-1) → θσ(k), σ(k), β(k), J(k).

    Multi-AMC: N estimators, one per subset, with switching and the mixer.
    AMC: one estimator on Ω with the mixer. APPC: one estimator, no mixer.

    Parameters
    ----------
    estimators : GradientEstimators
    signals : PerformanceSignals
    switch : HysteresisSwitch or None
        None: σ = 0 always (a single estimator).
    mixer : Mixer or None
    """

    def __init__(self, estimators: GradientEstimators, signals: PerformanceSignals,
                 switch: HysteresisSwitch | None, mixer: Mixer | None):
        self.estimators = estimators
        self.signals = signals
        self.switch = switch
        self.mixer = mixer
        self._k = 0
        self._runs = np.arange(estimators.theta.shape[0])
        self._performance = np.zeros(estimators.theta.shape[:2])

    def reset(self, past_outputs, past_inputs=None) -> None:
        """Start from initial estimates on the signal history, newest first: y(t-1..), u(t-1..).

        At the start of a run only the plant's past outputs are known (past
        inputs are zero); a supervisor restarted mid-run passes both.
        """
        self.estimators.reset(past_outputs, past_inputs)
        self.signals.reset()
        if self.switch is not None:
            self.switch.reset()
        self._k = 0
        self._performance[...] = 0.0

    def step(self, y, u_prev) -> SupervisorOutput:
        """Process y(k) (B,) and u(k-1) (B,)."""
        errors = self.estimators.step(y, u_prev, update=self._k > 0)
        performance = self.signals.update(errors)
        theta = self.estimators.theta
        if self.switch is None:
            sigma = np.zeros(theta.shape[0], dtype=int)
        elif self._k == 0:
            sigma = self.switch.sigma.copy()
        else:
            sigma = self.switch.update(performance).copy()
        self._k += 1
        self._performance = performance  # a fresh array each step; _output copies it
        return self._output(sigma)

    def held(self) -> SupervisorOutput:
        """The output for a step whose update is skipped (a rejected input): the current state, unchanged."""
        sigma = np.zeros(self._runs.size, dtype=int) if self.switch is None else self.switch.sigma.copy()
        return self._output(sigma)

    def _output(self, sigma) -> SupervisorOutput:
        theta = self.estimators.theta
        theta_sigma = theta[self._runs, sigma]
        beta = None if self.mixer is None else self.mixer.weights(theta_sigma)
        # copies in the arrays' own layout (batch last)
        return SupervisorOutput(theta_sigma, sigma, beta, self._performance.copy(order="K"), theta.copy(order="K"))


class OneRunOutput(NamedTuple):
    """What a :class:`OneRunSupervisor` publishes at step k: :class:`SupervisorOutput` of one run, in floats.

    Attributes
    ----------
    theta_sigma : tuple of float (p,)
        θσ(k).
    sigma : int
        σ(k), 0-based.
    beta : list of float (N,), or None
        β(θσ(k)); None without a mixer (APPC).
    performance : list of float (M,)
        J_1(k)..J_M(k); not changed later.
    estimates : tuple of tuple of float (M, p)
        θ_1(k)..θ_M(k).
    """

    theta_sigma: tuple
    sigma: int
    beta: list | None
    performance: list
    estimates: tuple

    @classmethod
    def of(cls, out: SupervisorOutput) -> OneRunOutput:
        """Run 0 of a batch's output."""
        return cls(tuple(out.theta_sigma[0].tolist()), int(out.sigma[0]),
                   None if out.beta is None else out.beta[0].tolist(), out.performance[0].tolist(),
                   tuple(tuple(t) for t in out.estimates[0].tolist()))


class OneRunSupervisor:
    """A :class:`Supervisor` of one run, for a node: y(k), u(k-1) as floats → :class:`OneRunOutput`.

    It steps in Python floats, through the one-run twins of the estimators, the signals and the switch and
    the mixer's one point: the same bits as the arrays (a test compares), in less than half their time,
    which matters most in a process woken cold at every sample. Where the estimators have options the twins do
    not mirror (:meth:`GradientEstimators.one_run` gives None), it steps the arrays.

    Parameters
    ----------
    supervisor : Supervisor
        Of a batch of one run; it is reset here and by :meth:`reset`, which then reloads the twins.
    """

    def __init__(self, supervisor: Supervisor):
        if supervisor.estimators.theta.shape[0] != 1:
            raise ValueError(f"a one-run supervisor needs a batch of 1, got {supervisor.estimators.theta.shape[0]}")
        self.batch = supervisor
        self.mixer = supervisor.mixer
        self._load()

    def reset(self, past_outputs, past_inputs=None) -> None:
        """Start from initial estimates on the signal history, newest first (see :meth:`Supervisor.reset`)."""
        self.batch.reset(np.asarray(past_outputs, dtype=float)[None],
                         None if past_inputs is None else np.asarray(past_inputs, dtype=float)[None])
        self._load()

    def _load(self) -> None:
        batch = self.batch
        self._estimators = batch.estimators.one_run()
        self._signals = batch.signals.one_run()
        self._switch = None if batch.switch is None else batch.switch.one_run()
        self._k = batch._k
        self._performance = batch._performance[0].tolist()

    def step(self, y: float, u_prev: float) -> OneRunOutput:
        """Process y(k) and u(k-1)."""
        if self._estimators is None:
            return OneRunOutput.of(self.batch.step(np.array([y]), np.array([u_prev])))
        errors = self._estimators.step(y, u_prev, update=self._k > 0)
        self._performance = self._signals.update(errors)
        if self._switch is None:
            sigma = 0
        elif self._k == 0:
            sigma = self._switch.sigma
        else:
            sigma = self._switch.update(self._performance)
        self._k += 1
        return self._output(sigma)

    def held(self) -> OneRunOutput:
        """The output for a step whose update is skipped: the current state, unchanged."""
        if self._estimators is None:
            return OneRunOutput.of(self.batch.held())
        return self._output(0 if self._switch is None else self._switch.sigma)

    def _output(self, sigma: int) -> OneRunOutput:
        estimates = tuple(self._estimators.theta)  # its rows are replaced, never changed
        theta_sigma = estimates[sigma]
        beta = None if self.mixer is None else self.mixer.weights_of_point(theta_sigma)
        return OneRunOutput(theta_sigma, sigma, beta, self._performance, estimates)
