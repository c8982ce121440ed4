"""Read a recorded run back into per-step arrays; check it is complete; compute its metrics.

Each sample is placed at step k = log_time_ns / Ts_ns (see writer.py); a log
time that is not a whole number of steps is an error.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from multiamc_core.metrics import convergence_time, diverged, rms_error, switch_count

from .storage import SCENARIO_KEY, BagError, read_metadata
from .writer import HISTORY_TOPIC, full_topic, sample_time_ns

SCALAR_TOPICS = ("y", "u", "y_ref", "theta_sigma")


@dataclass
class RecordedRun:
    """One run read from a bag; arrays are indexed by step k = 0..steps-1.

    Missing samples (only in a run read with ``complete=False``) are NaN, or -1
    in ``sigma``; of duplicated samples the last one is kept.

    Attributes
    ----------
    path : Path
    scenario : dict
        As recorded (scheme, theta, case, seed, sample_time, steps, mode, namespace, config, ...).
    sample_time : float
        Ts (s).
    steps : int
        K = 1 + the last step recorded on any loop topic.
    y, u, y_ref, theta_sigma : ndarray (K,)
        Output (m), input (N), reference y_m (m), selected estimate θσ (N/m).
    beta : ndarray (K, N) or None
        Mixing weights; None for APPC.
    sigma : ndarray (K,) of int or None
        Selected estimator, 0-based; None for APPC.
    performance, estimates : ndarray (K, M)
        J_1..J_M and θ_1..θ_M from the diagnostics.
    diagnostics_k : ndarray (K,)
        The step number each diagnostics message carries.
    y_history : ndarray (n,) or None
        y(-1), ..., y(-n).
    clock : ndarray (K,) of int64 or None
        /clock sim time (ns); None when not recorded (real-time mode).
    sample_steps : dict of str to ndarray of int
        Per relative topic name ('y', ..., '/clock'), the step of every message, in bag order.
    """

    path: Path
    scenario: dict
    sample_time: float
    steps: int
    y: np.ndarray
    u: np.ndarray
    y_ref: np.ndarray
    theta_sigma: np.ndarray
    beta: np.ndarray | None
    sigma: np.ndarray | None
    performance: np.ndarray
    estimates: np.ndarray
    diagnostics_k: np.ndarray
    y_history: np.ndarray | None
    clock: np.ndarray | None
    sample_steps: dict

    @property
    def time(self) -> np.ndarray:
        """t = k·Ts (s), shape (K,)."""
        return np.arange(self.steps) * self.sample_time

    @property
    def scheme(self) -> str:
        return self.scenario.get("scheme", "")

    def topic(self, name: str) -> str:
        """Absolute name of a relative topic of this run."""
        return full_topic(self.scenario.get("namespace", "/"), name)


def load_scenario(bag: Path) -> dict:
    """The scenario stored in a bag's metadata.yaml."""
    if not bag.is_dir():
        raise BagError(f"{bag}: no such bag directory")
    info = read_metadata(bag)
    if info is None:
        raise BagError(f"{bag}: no metadata.yaml (if its writer was killed, run: recover_bag {bag})")
    text = (info.get("custom_data") or {}).get(SCENARIO_KEY)
    if text is None:
        raise BagError(f"{bag}/metadata.yaml: no custom_data[{SCENARIO_KEY!r}]; not a multiamc recording")
    try:
        scenario = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BagError(f"{bag}/metadata.yaml: custom_data[{SCENARIO_KEY!r}] is not JSON ({exc})") from None
    for key in ("sample_time", "namespace", "scheme"):
        if key not in scenario:
            raise BagError(f"{bag}/metadata.yaml: the scenario lacks {key!r}")
    return scenario


def _read_messages(bag: Path, scenario: dict, ts_ns: int) -> dict[str, tuple[list, list]]:
    """Per relative topic: (steps, decoded values) in bag order."""
    names = {full_topic(scenario["namespace"], t): t for t in (*SCALAR_TOPICS, "beta", "diagnostics", HISTORY_TOPIC, "/clock")}
    out: dict[str, tuple[list, list]] = {}
    try:
        with AnyReader([bag]) as reader:
            connections = [c for c in reader.connections if c.topic in names]
            for connection, stamp, raw in reader.messages(connections=connections):
                topic = names[connection.topic]
                step, rest = divmod(stamp, ts_ns)
                if rest:
                    raise BagError(f"{bag}: {connection.topic}: log time {stamp} ns is not a whole step of {ts_ns} ns")
                msg = reader.deserialize(raw, connection.msgtype)
                if topic == "/clock":
                    value = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
                else:
                    value = msg.data
                steps, values = out.setdefault(topic, ([], []))
                steps.append(step)
                values.append(value)
    except BagError:
        raise
    except Exception as exc:  # rosbags raises several types for damaged files
        raise BagError(f"{bag}: cannot be read ({type(exc).__name__}: {exc}); "
                       f"if its writer was killed, run: recover_bag {bag}") from None
    return out


def _place(steps: list, values: list, k: int, width: int | None) -> np.ndarray:
    shape = (k,) if width is None else (k, width)
    arr = np.full(shape, np.nan)
    if steps:
        arr[np.asarray(steps)] = np.asarray(values, dtype=float).reshape((len(steps),) + shape[1:])
    return arr


def read_bag(path, complete: bool = True) -> RecordedRun:
    """Read a multiamc bag.

    Parameters
    ----------
    path : path-like
        Bag directory (metadata.yaml + .mcap).
    complete : bool
        If True (default), ``check_complete`` must pass; False reads what is
        there (e.g. a recovered bag), leaving gaps as NaN.

    Raises
    ------
    BagError
        Unreadable bag, no scenario, inconsistent message sizes, or (``complete``) an incomplete run.
    """
    bag = Path(path)
    scenario = load_scenario(bag)
    sample_time = float(scenario["sample_time"])
    ts_ns = sample_time_ns(sample_time)
    msgs = _read_messages(bag, scenario, ts_ns)
    loop = [t for t in (*SCALAR_TOPICS, "beta", "diagnostics", "/clock") if t in msgs]
    k = 1 + max((max(msgs[t][0]) for t in loop), default=-1)

    def width(topic: str) -> int | None:
        sizes = {len(v) for v in msgs.get(topic, ([], []))[1]}
        if len(sizes) > 1:
            raise BagError(f"{bag}: {full_topic(scenario['namespace'], topic)}: messages of different lengths {sorted(sizes)}")
        return sizes.pop() if sizes else None

    def scalar(topic: str) -> np.ndarray:
        return _place(*msgs.get(topic, ([], [])), k, None)

    n_beta = width("beta")
    beta = None if n_beta is None else _place(*msgs["beta"], k, n_beta)
    n_diag = width("diagnostics") or 2
    if n_diag < 2 or n_diag % 2:
        raise BagError(f"{bag}: {full_topic(scenario['namespace'], 'diagnostics')}: {n_diag} values; "
                       "expected [k, σ, J_1..J_M, θ_1..θ_M]")
    diag = _place(*msgs.get("diagnostics", ([], [])), k, n_diag)
    m = (n_diag - 2) // 2
    sigma = None
    if scenario["scheme"] != "appc":
        sigma = np.where(np.isfinite(diag[:, 1]), np.nan_to_num(diag[:, 1]) - 1, -1).astype(int)
    history = msgs.get(HISTORY_TOPIC)
    clock = None
    if "/clock" in msgs:
        clock = np.full(k, -1, dtype=np.int64)
        clock[np.asarray(msgs["/clock"][0], dtype=int)] = msgs["/clock"][1]
    run = RecordedRun(
        path=bag, scenario=scenario, sample_time=sample_time, steps=k,
        y=scalar("y"), u=scalar("u"), y_ref=scalar("y_ref"), theta_sigma=scalar("theta_sigma"),
        beta=beta, sigma=sigma, performance=diag[:, 2:2 + m], estimates=diag[:, 2 + m:],
        diagnostics_k=diag[:, 0],
        y_history=None if history is None else np.asarray(history[1][-1], dtype=float),
        clock=clock,
        sample_steps={t: np.asarray(s, dtype=int) for t, (s, _) in msgs.items()},
    )
    if complete:
        check_complete(run)
    return run


def loop_topics(run: RecordedRun) -> list[str]:
    """Relative names of the topics that must carry one message per step."""
    topics = [*SCALAR_TOPICS, "diagnostics"]
    if run.scheme != "appc":
        topics.append("beta")
    if run.scenario.get("mode") == "lock-step" or "/clock" in run.sample_steps:
        topics.append("/clock")
    return topics


def check_complete(run: RecordedRun) -> None:
    """Every loop topic has exactly one sample per step 0..K-1 (K = the scenario's steps).

    Also: /clock equals k·Ts, each diagnostics message carries its own step,
    and there is one y_history message. Raises BagError naming the topic and
    the first bad step.
    """
    expected = int(run.scenario.get("steps", run.steps))
    for topic in loop_topics(run):
        name = f"{run.path}: {run.topic(topic)}"
        steps = run.sample_steps.get(topic)
        if steps is None or steps.size == 0:
            raise BagError(f"{name}: no messages")
        if steps.max() >= expected:
            raise BagError(f"{name}: step {int(steps[steps >= expected].min())} beyond the scenario's {expected} steps")
        counts = np.bincount(steps, minlength=expected)
        bad = np.flatnonzero(counts != 1)
        if bad.size:
            first = int(bad[0])
            what = "missing" if counts[first] == 0 else f"recorded {counts[first]} times"
            end = f" (the bag ends at step {steps.max()} of {expected})" if first > steps.max() else ""
            raise BagError(f"{name}: step {first} {what}{end}")
    ts_ns = sample_time_ns(run.sample_time)
    if run.clock is not None:
        wrong = np.flatnonzero(run.clock != np.arange(run.steps) * ts_ns)
        if wrong.size:
            k = int(wrong[0])
            raise BagError(f"{run.path}: /clock: step {k} carries {run.clock[k]} ns, expected {k * ts_ns} ns")
    wrong = np.flatnonzero(run.diagnostics_k != np.arange(run.steps))
    if wrong.size:
        k = int(wrong[0])
        raise BagError(f"{run.path}: {run.topic('diagnostics')}: step {k} carries k = {run.diagnostics_k[k]:g}")
    n_history = run.sample_steps.get(HISTORY_TOPIC, np.empty(0)).size
    if n_history != 1:
        raise BagError(f"{run.path}: {run.topic(HISTORY_TOPIC)}: expected one message, found {n_history}")


def run_metrics(run: RecordedRun) -> dict:
    """The metrics of SPEC §1.7, computed as the in-process simulation does.

    Returns
    -------
    dict
        rms (m, y - y_m over the first 50 s), convergence_s (s; None for APPC),
        switches (σ changes; None unless multi-amc), final_sigma (1-based; None
        for APPC), final_theta_sigma (N/m), diverged (bool).
    """
    ts = run.sample_time
    return {
        "rms": float(rms_error(run.y, run.y_ref, ts)),
        "convergence_s": None if run.beta is None else float(convergence_time(run.beta[None], ts)[0]),
        "switches": int(switch_count(run.sigma)) if run.scheme == "multi-amc" and run.sigma is not None else None,
        "final_sigma": None if run.sigma is None or run.steps == 0 else int(run.sigma[-1]) + 1,
        "final_theta_sigma": float(run.theta_sigma[-1]) if run.steps else None,
        "diverged": bool(diverged(run.y)),
    }
