"""In-process closed-loop simulation of a batch of runs (the reference the graph must match)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .config import Config
from .metrics import DIVERGENCE_LIMIT, convergence_time, rms_error, switch_count
from .plant import Disturbance, RunRandomness, SimulatedPlant
from .reference import square_wave
from .schemes import Scheme

PROGRESS_EVERY = 50  # steps between calls of the progress hook


@dataclass
class Trajectories:
    """Signals of B runs over K steps (time on axis 1).

    ``theta_sigma`` has shape (B, K, p); ``beta`` (B, K, N); ``sigma`` (B, K).
    ``sigma`` and ``beta`` are None for APPC, which has neither.
    """

    scheme: str
    sample_time: float
    y: np.ndarray
    y_ref: np.ndarray
    u: np.ndarray
    theta_sigma: np.ndarray
    sigma: np.ndarray | None
    beta: np.ndarray | None
    diverged: np.ndarray
    internals: dict[str, np.ndarray] | None = None  # estimator internals over time (simulate(record_internals=True))

    @property
    def time(self) -> np.ndarray:
        return np.arange(self.y.shape[1]) * self.sample_time

    def metrics(self) -> dict[str, np.ndarray]:
        """RMS (first 50 s), convergence time and switches per run (NaN where undefined)."""
        b = self.y.shape[0]
        none = np.full(b, np.nan)
        return {
            "rms": rms_error(self.y, self.y_ref, self.sample_time),
            "convergence_s": none if self.beta is None else convergence_time(self.beta, self.sample_time),
            "switches": none if self.sigma is None or self.scheme != "multi-amc" else switch_count(self.sigma).astype(float),
            "diverged": self.diverged,
        }


def make_plant(config: Config, thetas, cases, seeds) -> SimulatedPlant:
    """Plants of a batch: the model's random initial state, then the case's noise and delay.

    ``thetas`` is (B, p), or (B,) for p = 1. The initial state is physical for
    the two-cart models (uniform positions and velocities, past outputs from
    the free motion); a family without a physical model starts at rest.
    """
    thetas = config.points(thetas)
    randomness = RunRandomness(seeds, config.initial_state_range, config.plant.state_size)
    past = config.plant.past_outputs(randomness.initial_state, thetas, config.family.order)
    case = [config.cases[c] for c in cases]
    disturbance = Disturbance(
        variance=np.array([c.noise_variance for c in case]),
        clip_sigma=np.array([c.noise_clip_sigma for c in case]),
        delay=np.array([c.input_delay for c in case]),
    )
    return SimulatedPlant(config.family, thetas, past, disturbance, randomness)


def reference_signal(config: Config, steps: int) -> np.ndarray:
    """y_m(k), k = 0..steps-1."""
    return square_wave(steps, config.sample_time, config.reference_low, config.reference_high,
                       config.reference_period)


def simulate(config: Config, scheme: str, thetas, cases, seeds, steps: int | None = None,
             on_step: Callable[[int], None] | None = None, record_internals: bool = False) -> Trajectories:
    """Run a batch of closed loops.

    Parameters
    ----------
    config : Config
    scheme : {'multi-amc', 'amc', 'appc'}
    thetas : array_like (B, p), or (B,) for p = 1
        True parameter θ* of each run.
    cases : sequence of str (B,)
        'ideal' or 'noisy' per run.
    seeds : sequence (B,)
        Per-run seed (int or numpy SeedSequence).
    steps : int, optional
        Defaults to the configuration's duration.
    on_step : callable, optional
        Progress hook, called with the number of steps done since its last call.
    record_internals : bool, optional
        Also return the estimators' internals in ``Trajectories.internals``:
        ``zeta``, ``ms2``, ``nd`` (B, K), ``phi`` (B, K, p), ``eps_ms`` (signed
        ε_i m_s) and ``performance`` J_i (B, K, M), ``estimates`` (every θ_i) (B, K, M, p).

    A run whose |y| exceeds 1e6 or becomes non-finite is marked diverged; from
    then on its controller sees y = 0, so it cannot disturb the other runs.
    """
    steps = config.steps if steps is None else steps
    thetas = config.points(thetas)
    b = thetas.shape[0]
    plant = make_plant(config, thetas, cases, seeds)
    loop = Scheme(config, scheme, cases)
    loop.reset(plant.past_outputs)
    y_ref = reference_signal(config, steps)
    mixing = scheme != "appc"
    out_y, out_u = np.empty((b, steps)), np.empty((b, steps))
    out_th = np.empty((b, steps, config.parameter_count))
    out_sigma = np.empty((b, steps), dtype=int) if mixing else None
    out_beta = np.empty((b, steps, config.bank.size)) if mixing else None
    diverged = np.zeros(b, dtype=bool)
    u_prev = np.zeros(b)
    recorder = _InternalsRecorder(loop.supervisor.estimators, steps) if record_internals else None
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps):
            y = plant.measure()
            diverged |= ~(np.abs(y) <= DIVERGENCE_LIMIT)
            y_seen = np.where(diverged, 0.0, y)
            u, out = loop.step(y_seen, y_ref[k], u_prev)
            plant.actuate(u)
            u_prev = u
            out_y[:, k], out_u[:, k], out_th[:, k] = y, u, out.theta_sigma
            if mixing:
                out_sigma[:, k] = out.sigma
                out_beta[:, k] = out.beta
            if recorder is not None:
                recorder.record(k, out)
            if on_step is not None and (k + 1) % PROGRESS_EVERY == 0:
                on_step(PROGRESS_EVERY)
    if on_step is not None and steps % PROGRESS_EVERY:
        on_step(steps % PROGRESS_EVERY)
    return Trajectories(scheme, config.sample_time, out_y, np.broadcast_to(y_ref, (b, steps)), out_u,
                        out_th, out_sigma, out_beta, diverged,
                        internals=None if recorder is None else recorder.signals)


class _InternalsRecorder:
    """Collects the estimators' internals and the supervisor's estimates step by step (record_internals)."""

    def __init__(self, estimators, steps: int):
        estimators.keep_internals = True
        self._estimators = estimators
        b, m, p = estimators.theta.shape
        self.signals = {name: np.empty((b, steps)) for name in ("zeta", "ms2", "nd")}
        self.signals["phi"] = np.empty((b, steps, p))
        self.signals.update({name: np.empty((b, steps, m)) for name in ("eps_ms", "performance")})
        self.signals["estimates"] = np.empty((b, steps, m, p))

    def record(self, k: int, out) -> None:
        kept = self._estimators.internals
        for name in ("zeta", "phi", "ms2", "nd", "eps_ms"):
            self.signals[name][:, k] = getattr(kept, name)
        self.signals["estimates"][:, k] = out.estimates
        self.signals["performance"][:, k] = out.performance
