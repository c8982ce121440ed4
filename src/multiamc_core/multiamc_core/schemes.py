"""The three schemes behind one interface: y(k), y_m(k), u(k-1) → u(k) and diagnostics.

A scheme is a :class:`~multiamc_core.supervisor.Supervisor` followed by a
controller; the supervisor node and the controller node run the same two
objects one sample at a time, the Monte Carlo a batch at a time.
"""
from __future__ import annotations

import numpy as np

from .config import Config
from .design import closed_loop
from .estimators import (ErrorBounds, GradientEstimators, delay_error_gains, noise_error_gains, parameter_bounds,
                         squared_weighted_sum)
from .mixer import Mixer
from .multicontroller import MixingMulticontroller, PolePlacementController
from .supervisor import Supervisor, SupervisorOutput
from .switching import HysteresisSwitch, PerformanceSignals


def signal_kinds(config: Config, cases) -> np.ndarray:
    """Per run: the name of the case's switching signal (see switching.SIGNALS)."""
    return np.array([config.cases[c].signal for c in cases])


def build_supervisor(config: Config, scheme: str, cases) -> Supervisor:
    """The supervisor of ``scheme`` for a batch whose runs have the given cases."""
    batch = len(cases)
    family = config.family
    if scheme == "multi-amc":
        estimators = GradientEstimators(family, config.estimator, config.lower, config.upper,
                                        config.initial_estimates, batch)
        switch = HysteresisSwitch(config.initial_index, config.hysteresis, batch, config.switching_tie_band)
    elif scheme in ("amc", "appc"):
        estimators = GradientEstimators(family, config.estimator, family.lower[None], family.upper[None],
                                        config.amc_initial_estimate[None], batch)
        switch = None
    else:
        raise ValueError(f"unknown scheme {scheme!r}")
    # None: the printed law
    estimators.error_bounds = case_error_bounds(config, cases, estimators.lower, estimators.upper)
    signals = PerformanceSignals(signal_kinds(config, cases), estimators.theta.shape[:2],
                                 warmup=config.switching_warmup, forgetting=config.switching_forgetting)
    mixer = None if scheme == "appc" else Mixer(config.lower, config.upper)
    return Supervisor(estimators, signals, switch, mixer)


def appc_target(config: Config) -> np.ndarray:
    """χ = D0(θ_t)R_t + N0(θ_t)S_t: the target candidate's nominal closed loop."""
    i = config.appc_target_candidate
    bank = config.bank
    return closed_loop(config.loop_family, config.appc_target_theta[None], bank.denominators[i],
                       bank.numerators[i])[0]


def build_controller(config: Config, scheme: str, batch: int):
    """The controller of ``scheme``: the mixing bank, or APPC."""
    if scheme == "appc":
        return PolePlacementController(config.loop_family, appc_target(config), batch, config.grid_points or None,
                                       config.integrator)
    if scheme in ("multi-amc", "amc"):
        return MixingMulticontroller(config.bank, batch, config.integrator)
    raise ValueError(f"unknown scheme {scheme!r}")


def command_of(controller, output: SupervisorOutput) -> np.ndarray:
    """The part of the supervisor's output that ``controller`` consumes (β or θσ)."""
    return output.beta if controller.command == "beta" else output.theta_sigma


class Scheme:
    """Supervisor + controller in one process (the in-process simulation)."""

    def __init__(self, config: Config, scheme: str, cases):
        self.name = scheme
        self.supervisor = build_supervisor(config, scheme, cases)
        self.controller = build_controller(config, scheme, len(cases))

    def reset(self, past_outputs) -> None:
        self.supervisor.reset(past_outputs)
        self.controller.reset()

    def step(self, y, y_ref, u_prev) -> tuple[np.ndarray, SupervisorOutput]:
        """u(k) and the supervisor's output from y(k), y_m(k), u(k-1)."""
        out = self.supervisor.step(y, u_prev)
        u = self.controller.step(np.asarray(y) - y_ref, command_of(self.controller, out))
        return u, out


def case_error_bounds(config: Config, cases, lower, upper) -> ErrorBounds | None:
    """Per-run :class:`ErrorBounds` of a batch whose runs have the given cases; None where no case uses them.

    ``lower``, ``upper`` (N, p) are the estimators' boxes Ω_i. The derived n_d
    weight bounds the delay's model error η = η_0 + Σ_j θ*_j η_j for every θ*
    in them: |θ*_j| ≤ θ̄_j = max_i max(|L_ij|, |U_ij|) and |η_j| ≤ √G_j √n_d give
    w = (√G_0 + Σ_j θ̄_j √G_j)², i.e. θ̄² G for the two carts (N_0 = 0, p = 1),
    bit for bit as before the generalisation.
    """
    chosen = [config.cases[c] for c in cases]
    if all(c.normalisation == "fixed" and c.dead_zone == "fixed" for c in chosen):
        return None
    est = config.estimator
    lam = est.filter_poly
    family = config.family
    numerators = np.concatenate([family.num_base[None], family.num_slopes])
    terms = np.flatnonzero(np.any(numerators != 0, axis=-1))  # the error terms that exist (N_0 = 0: no θ-free term)
    theta_bar = parameter_bounds(np.asarray(lower, dtype=float).reshape(-1, family.parameter_count),
                                 np.asarray(upper, dtype=float).reshape(-1, family.parameter_count)).max(axis=0)
    delay = np.array([delay_error_gains(family, lam, c.error_bound_delay, est.delta0) for c in chosen])  # (B, p + 1)
    noise = noise_error_gains(family, lam)[None, :] * np.array([c.error_bound_noise for c in chosen])[:, None]
    derived = np.array([c.normalisation == "delay_bound" for c in chosen])
    weight = squared_weighted_sum(theta_bar[terms], delay[:, terms])
    return ErrorBounds(nd_weight=np.where(derived, weight, est.nd_weight), derived_nd=derived,
                       delay_gain=delay, noise_gain=noise, relative=np.array([c.dead_zone == "relative" for c in chosen]),
                       terms=terms)
