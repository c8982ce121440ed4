"""Helpers of the multiamc_bag tests: record a simulated run as the orchestrator would."""
import pathlib

from multiamc_bag.writer import BagRecorder
from multiamc_core.simulation import simulate

CONFIG = pathlib.Path(__file__).resolve().parents[3] / "config" / "two_cart.yaml"
NAMESPACE = "/multiamc"
THETA = 0.05
SCHEMES = ("multi-amc", "amc", "appc")


def scenario(config, scheme: str, steps: int) -> dict:
    return {"scheme": scheme, "theta": THETA, "case": "ideal", "seed": 0, "steps": steps,
            "mode": "lock-step", "config": str(CONFIG)}


def diagnostics_row(tr, k: int) -> list[float]:
    """[k, σ (1-based), J_1..J_M, θ_1..θ_M]; J and θ columns stand in as θσ (Trajectories lacks them)."""
    m = 7 if tr.scheme == "multi-amc" else 1
    sigma = 0 if tr.sigma is None else tr.sigma[0, k]
    return [k, sigma + 1] + [tr.theta_sigma[0, k] + j for j in range(m)] + [tr.theta_sigma[0, k] - j for j in range(m)]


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
            put("theta_sigma", k, tr.theta_sigma[0, k])
            if tr.beta is not None:
                put("beta", k, tr.beta[0, k])
            put("diagnostics", k, diagnostics_row(tr, k))
            put("u", k, tr.u[0, k])
            put("y_ref", k, tr.y_ref[0, k])


def short_trajectories(config, scheme="multi-amc", steps=40):
    return simulate(config, scheme, [THETA], ["ideal"], [0], steps=steps)
