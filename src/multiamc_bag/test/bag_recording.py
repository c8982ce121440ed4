"""Helpers of the multiamc_bag tests: record a simulated run as the orchestrator would."""
import pathlib

import numpy as np

from multiamc_bag.writer import BagRecorder
from multiamc_core.simulation import simulate

CONFIG = pathlib.Path(__file__).resolve().parents[3] / "config" / "two_cart.yaml"
CONFIG_P2 = CONFIG.with_name("two_cart_mass_grid.yaml")  # θ ∈ R^2, N = 12 candidates
NAMESPACE = "/multiamc"
THETA = 0.05
SCHEMES = ("multi-amc", "amc", "appc")


def run_theta(config):
    """θ* of the runs recorded for ``config``: THETA for p = 1, the configuration's θ* (p,) for p ≥ 2."""
    return THETA if config.parameter_count == 1 else config.theta


def scenario(config, scheme: str, steps: int) -> dict:
    """As Graph.scenario() stores it: θ* a float for p = 1, a list for p ≥ 2; the parameters' names and units."""
    theta = run_theta(config)
    return {"scheme": scheme, "theta": theta if config.parameter_count == 1 else [float(v) for v in theta],
            "parameters": list(config.parameter_names), "parameter_units": list(config.parameter_units),
            "output_unit": config.output_unit, "case": "ideal", "seed": 0, "steps": steps, "mode": "lockstep",
            "config": config.source}


def candidates(tr, scheme: str) -> int:
    """M, the number of estimators: one per candidate for Multi-AMC, one otherwise."""
    return tr.beta.shape[2] if scheme == "multi-amc" else 1


def diagnostics_row(tr, k: int) -> list[float]:
    """[k, σ (1-based), J_1..J_M, θ_1..θ_M] with each θ_i its p values; J and θ stand in from θσ
    (Trajectories lacks them): J_j = θσ_1 + j, θ_j = θσ - j."""
    m = candidates(tr, tr.scheme)
    sigma = 0 if tr.sigma is None else tr.sigma[0, k]
    theta = tr.theta_sigma[0, k]
    return [k, sigma + 1] + [theta[0] + j for j in range(m)] + [float(v) for j in range(m) for v in theta - j]


def write_run(path, config, tr, *, skip=None, duplicate=None, history=(0.1, 0.2, 0.3, 0.4)) -> None:
    """Record run 0 of ``tr`` as the orchestrator would; ``skip``/``duplicate`` = (topic, step) to damage it."""
    steps = tr.y.shape[1]
    ts = config.sample_time
    with BagRecorder(path, NAMESPACE, ts, scenario(config, tr.scheme, steps)) as rec:
        def put(topic, k, value):
            if (topic, k) != skip:
                rec.write(topic, k, value)
            if (topic, k) == duplicate:
                rec.write(topic, k, value)

        put("y_history", 0, list(history))
        for k in range(steps):
            put("/clock", k, round(k * ts * 1e9))
            put("y", k, tr.y[0, k])
            put("theta_sigma", k, tr.theta_sigma[0, k])  # (p,)
            if tr.beta is not None:
                put("beta", k, tr.beta[0, k])
            put("diagnostics", k, diagnostics_row(tr, k))
            put("u", k, tr.u[0, k])
            put("y_ref", k, tr.y_ref[0, k])


def short_trajectories(config, scheme="multi-amc", steps=40):
    return simulate(config, scheme, np.atleast_2d(run_theta(config)), ["ideal"], [0], steps=steps)
