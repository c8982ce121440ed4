"""Read a recorded run back into per-step arrays; check it is complete; compute its metrics.

Each sample is placed at step k = log_time_ns / Ts_ns (see writer.py); a log
time that is not a whole number of steps is an error.
"""
from __future__ import annotations

import json
import math
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from multiamc_core.metrics import RMS_WINDOW_S, convergence_time, diverged, rms_error, switch_count

from .storage import METADATA_FILE, SCENARIO_KEY, BagError, bag_folder, read_metadata
from .writer import HISTORY_TOPIC, full_topic, sample_time_ns

SCALAR_TOPICS = ("y", "u", "y_ref", "theta_sigma")  # one message per step each (theta_sigma: p values)
MAX_STEPS = 100_000_000  # a sanity bound: a step number beyond it is a corrupt log time, not a run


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
    y, u, y_ref : ndarray (K,)
        Output, input and reference y_m (for the two carts m, N, m; ``output_unit``).
    theta_sigma : ndarray (K, p)
        Selected estimate θσ, its p components (in ``parameter_units``; the two carts: the stiffness in N/m).
        p is the number of the scenario's ``parameters`` (or of its θ* list);
        where it names neither, the length of the θσ messages. A bag from
        before θ ∈ R^p (theta_sigma a std_msgs/Float64) reads as p = 1.
    beta : ndarray (K, N) or None
        Mixing weights; None for APPC.
    sigma : ndarray (K,) of int or None
        Selected estimator, 0-based; None for APPC.
    performance : ndarray (K, M)
        J_1..J_M from the diagnostics.
    estimates : ndarray (K, M, p)
        θ_1..θ_M from the diagnostics (each θ_i its p values, row-major).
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

    @property
    def output_unit(self) -> str:
        """Unit of y as the scenario gives it ("" none); a bag from before the field is the two carts' (m)."""
        return self.scenario.get("output_unit", "m")

    @property
    def parameter_count(self) -> int:
        """p, the number of unknown parameters."""
        return self.theta_sigma.shape[1]

    @property
    def parameter_names(self) -> list[str] | None:
        """The scenario's parameter names (None in a bag from before they were recorded)."""
        return self.scenario.get("parameters")

    @property
    def parameter_units(self) -> list[str]:
        """The units of θ's p components ("" none), as the scenario records them; a bag from before they were
        recorded: N/m for p = 1 (the two carts' stiffness), none for p ≥ 2."""
        units = self.scenario.get("parameter_units")
        if units is not None:
            return list(units)
        return ["N/m"] if self.parameter_count == 1 else [""] * self.parameter_count

    @property
    def theta_star(self) -> np.ndarray | None:
        """θ* of the scenario as (p,), or None if not recorded."""
        theta = self.scenario.get("theta")
        return None if theta is None else np.atleast_1d(np.asarray(theta, dtype=float))

    def topic(self, name: str) -> str:
        """Absolute name of a relative topic of this run."""
        return full_topic(self.scenario.get("namespace", "/"), name)


SCHEMES = ("multi-amc", "amc", "appc")


def recover_hint(bag: Path) -> str:
    """A command that rebuilds ``bag`` and works as printed.

    From a repository checkout: this Python and the absolute path of
    ``scripts/recover_bag.py`` (nothing to source); otherwise ``ros2 run``.
    """
    recovered = bag.with_name(bag.name + ".recovered")
    if recovered.is_dir():
        return f"a recovered copy exists: analyse {recovered}"
    script = Path(__file__).resolve().parents[3] / "scripts" / "recover_bag.py"
    if script.is_file():
        command = f"{shlex.quote(sys.executable)} {shlex.quote(str(script))} {shlex.quote(str(bag))}"
    else:
        command = f"ros2 run multiamc_bag recover_bag {shlex.quote(str(bag))}"
    return f"rebuild it with: {command}"


def bag_directory(path) -> Path:
    """``path`` as a bag directory; a BagError says plainly what it is otherwise.

    A bag directory holds ``metadata.yaml`` and one ``.mcap`` file. A
    directory holding an ``.mcap`` but no metadata.yaml is a bag whose writer
    did not finish (the error says how to rebuild it).
    """
    bag = bag_folder(path)
    has_meta = (bag / METADATA_FILE).is_file()
    mcaps = [p for p in bag.glob("*.mcap") if p.is_file()]
    if not has_meta:
        if not mcaps:
            inside = [p for p in sorted(bag.iterdir()) if p.is_dir() and (p / METADATA_FILE).is_file()]
            hint = f"; a run folder? its bag is {inside[0]}" if len(inside) == 1 else \
                f"; the bags in it: {', '.join(map(str, inside))}" if inside else ""
            raise BagError(f"{bag}: not a bag directory (no metadata.yaml, no .mcap file){hint}")
        if all(p.stat().st_size == 0 for p in mcaps):
            raise BagError(f"{bag}: no metadata.yaml and an empty .mcap file: nothing was recorded")
        raise BagError(f"{bag}: no metadata.yaml: its recording was not closed (writer killed?); "
                       + recover_hint(bag))
    return bag


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def validate_scenario(scenario, where: str) -> dict:
    """The scenario read from a bag, checked field by field; BagError naming ``where`` and the field."""
    if not isinstance(scenario, dict):
        raise BagError(f"{where}: the scenario is {type(scenario).__name__}, expected a JSON object")

    def bad(key, rule):
        raise BagError(f"{where}: scenario field {key!r} {rule}, got {scenario.get(key)!r}")

    for key in ("sample_time", "namespace", "scheme"):
        if key not in scenario:
            raise BagError(f"{where}: the scenario lacks {key!r}")
    if not _number(scenario["sample_time"]) or scenario["sample_time"] <= 0:
        bad("sample_time", "must be a positive number of seconds")
    try:
        sample_time_ns(float(scenario["sample_time"]))
    except ValueError:
        bad("sample_time", "must be a whole number of nanoseconds")
    if not isinstance(scenario["namespace"], str) or not scenario["namespace"].startswith("/"):
        bad("namespace", "must be an absolute ROS namespace (a string starting with '/')")
    if scenario["scheme"] not in SCHEMES:
        bad("scheme", f"must be one of {', '.join(SCHEMES)}")
    if "steps" in scenario and not (isinstance(scenario["steps"], int) and not isinstance(scenario["steps"], bool)
                                    and 1 <= scenario["steps"] <= MAX_STEPS):
        bad("steps", f"must be a whole number in 1..{MAX_STEPS} (a run has at least one step)")
    theta = scenario.get("theta")
    if theta is not None and not (_number(theta) or (isinstance(theta, list) and theta and all(map(_number, theta)))):
        bad("theta", "must be a finite number or a non-empty list of finite numbers")
    for key in ("parameters", "parameter_units"):
        value = scenario.get(key)
        if value is not None and not (isinstance(value, list) and value and all(isinstance(v, str) for v in value)):
            bad(key, "must be a non-empty list of strings")
    names = scenario.get("parameters")
    if names is not None:
        if isinstance(theta, list) and len(theta) != len(names):
            bad("theta", f"must have one value per parameter ({len(names)}: {', '.join(names)})")
        if _number(theta) and len(names) != 1:
            bad("theta", f"must be a list of {len(names)} values (one per parameter)")
        units = scenario.get("parameter_units")
        if units is not None and len(units) != len(names):
            bad("parameter_units", f"must have one unit per parameter ({len(names)})")
    for key in ("seed", "deadline_misses"):
        if scenario.get(key) is not None and not (isinstance(scenario[key], int) and not isinstance(scenario[key], bool)):
            bad(key, "must be a whole number")
    for key in ("case", "mode", "output_unit"):
        if scenario.get(key) is not None and not isinstance(scenario[key], str):
            bad(key, "must be a string")
    for key in ("restarts", "failures"):
        value = scenario.get(key)
        if value is not None and not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
            bad(key, "must be a list of strings")
    return scenario


def load_scenario(bag: Path) -> dict:
    """The scenario stored in a bag's metadata.yaml, validated (BagError naming the field otherwise)."""
    bag = bag_directory(bag)
    meta = bag / METADATA_FILE
    try:
        info = read_metadata(bag)
    except UnicodeDecodeError as exc:
        raise BagError(f"{meta}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start}); "
                       "not a rosbag2 metadata file") from None
    except OSError as exc:
        raise BagError(f"{meta}: cannot be read ({exc.strerror or exc})") from None
    if not isinstance(info, dict):
        raise BagError(f"{meta}: not a rosbag2 metadata file (no rosbag2_bagfile_information mapping)")
    custom = info.get("custom_data") or {}
    if not isinstance(custom, dict):
        raise BagError(f"{meta}: custom_data is not a mapping; not a multiamc recording")
    text = custom.get(SCENARIO_KEY)
    if text is None:
        raise BagError(f"{meta}: no custom_data[{SCENARIO_KEY!r}]; not a multiamc recording")
    if not isinstance(text, str):
        raise BagError(f"{meta}: custom_data[{SCENARIO_KEY!r}] is not a string")
    try:
        scenario = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BagError(f"{meta}: custom_data[{SCENARIO_KEY!r}] is not JSON ({exc})") from None
    return validate_scenario(scenario, f"{meta}: custom_data[{SCENARIO_KEY!r}]")


def parameter_count(scenario: dict) -> int | None:
    """p of a validated scenario: its number of parameter names, else the length of a θ* list; None if it says
    neither (a bag from before θ ∈ R^p, where p = 1, or one written without them)."""
    names = scenario.get("parameters")
    if names is not None:
        return len(names)
    theta = scenario.get("theta")
    return len(theta) if isinstance(theta, list) else None


def _read_messages(bag: Path, scenario: dict, ts_ns: int) -> dict[str, tuple[list, list]]:
    """Per relative topic: (steps, decoded values) in bag order."""
    names = {full_topic(scenario["namespace"], t): t for t in (*SCALAR_TOPICS, "beta", "diagnostics", HISTORY_TOPIC, "/clock")}
    out: dict[str, tuple[list, list]] = {}
    limit = min(MAX_STEPS, 2 * int(scenario.get("steps", MAX_STEPS)) + 1000)
    try:
        with AnyReader([bag]) as reader:
            connections = [c for c in reader.connections if c.topic in names]
            for connection, stamp, raw in reader.messages(connections=connections):
                topic = names[connection.topic]
                step, rest = divmod(stamp, ts_ns)
                if rest:
                    raise BagError(f"{bag}: {connection.topic}: log time {stamp} ns is not a whole step of {ts_ns} ns")
                if step > limit:
                    raise BagError(f"{bag}: {connection.topic}: log time {stamp} ns is step {step}, far beyond the "
                                   f"scenario's {scenario.get('steps')} steps")
                try:
                    msg = reader.deserialize(raw, connection.msgtype)
                    if topic == "/clock":
                        value = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
                    elif topic == "theta_sigma":  # p values; one (a Float64) in a bag from before θ ∈ R^p
                        value = np.atleast_1d(msg.data)
                    else:
                        value = msg.data
                except Exception as exc:  # a foreign type or a damaged payload
                    raise BagError(f"{bag}: {connection.topic}: a message cannot be decoded as "
                                   f"{connection.msgtype} ({type(exc).__name__}: {exc})") from None
                steps, values = out.setdefault(topic, ([], []))
                steps.append(step)
                values.append(value)
    except BagError:
        raise
    except Exception as exc:  # rosbags raises several types for damaged files
        raise BagError(f"{bag}: cannot be read ({type(exc).__name__}: {exc}); if its writer was killed, "
                       + recover_hint(bag)) from None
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
        try:
            return _place(*msgs.get(topic, ([], [])), k, None)
        except (TypeError, ValueError) as exc:
            raise BagError(f"{bag}: {full_topic(scenario['namespace'], topic)}: not numbers ({exc})") from None

    n_theta = width("theta_sigma")
    p = parameter_count(scenario) or n_theta or 1  # a scenario that does not say: θσ's length (1 in an old bag)
    if n_theta not in (None, p):
        raise BagError(f"{bag}: {full_topic(scenario['namespace'], 'theta_sigma')}: {n_theta} values; expected "
                       f"p = {p} (the scenario's parameters)")
    try:
        theta_sigma = _place(*msgs.get("theta_sigma", ([], [])), k, p)
    except (TypeError, ValueError) as exc:
        raise BagError(f"{bag}: {full_topic(scenario['namespace'], 'theta_sigma')}: not numbers ({exc})") from None
    n_beta = width("beta")
    beta = None if n_beta is None else _place(*msgs["beta"], k, n_beta)
    n_diag = width("diagnostics") or 2
    if n_diag < 2 or (n_diag - 2) % (1 + p):
        raise BagError(f"{bag}: {full_topic(scenario['namespace'], 'diagnostics')}: {n_diag} values; "
                       f"expected [k, σ, J_1..J_M, θ_1..θ_M] with p = {p} values per θ_i (2 + M + M·p)")
    diag = _place(*msgs.get("diagnostics", ([], [])), k, n_diag)
    m = (n_diag - 2) // (1 + p)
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
        y=scalar("y"), u=scalar("u"), y_ref=scalar("y_ref"), theta_sigma=theta_sigma,
        beta=beta, sigma=sigma, performance=diag[:, 2:2 + m], estimates=diag[:, 2 + m:].reshape(k, m, p),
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
    if run.scenario.get("mode") == "lockstep" or "/clock" in run.sample_steps:  # the graph's mode name
        topics.append("/clock")
    return topics


def check_complete(run: RecordedRun) -> None:
    """Every loop topic has exactly one sample per step 0..K-1 (K = the scenario's steps).

    Also: /clock equals k·Ts, each diagnostics message carries its own step,
    and there is one y_history message (at most one with an external plant,
    which need not publish it). Raises BagError naming the topic and the
    first bad step.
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
    if n_history != 1 and not (n_history == 0 and run.scenario.get("plant") == "external"):
        raise BagError(f"{run.path}: {run.topic(HISTORY_TOPIC)}: expected one message, found {n_history}")


@dataclass
class Completeness:
    """How much of the run a bag holds.

    Attributes
    ----------
    complete : bool
        ``check_complete`` passes.
    problem : str or None
        Its first complaint (topic and step) when not complete.
    expected_steps : int
        The scenario's steps (the steps recorded when it does not say).
    held_steps : int
        P: every loop topic has exactly one good sample at each step 0..P-1
        (the prefix the metrics of an incomplete run are computed over).
    last_step : int
        The last step recorded on any loop topic (-1: none).
    """

    complete: bool
    problem: str | None
    expected_steps: int
    held_steps: int
    last_step: int


def held_prefix(run: RecordedRun, topics, limit: int | None = None) -> int:
    """P: each of ``topics`` has exactly one sample at every step 0..P-1 (P <= ``limit``, default the scenario's steps).

    Diagnostics also count as missing from the first one that carries a wrong k,
    and /clock from the first wrong time.
    """
    held = min(int(run.scenario.get("steps", run.steps)) if limit is None else limit, run.steps)
    for topic in topics:
        steps = run.sample_steps.get(topic)
        if steps is None or steps.size == 0:
            return 0
        counts = np.bincount(steps, minlength=held + 1)[:held]
        bad = np.flatnonzero(counts != 1)
        if bad.size:
            held = int(bad[0])
        if topic == "diagnostics":
            wrong = np.flatnonzero(run.diagnostics_k[:held] != np.arange(held))
            held = int(wrong[0]) if wrong.size else held
        if topic == "/clock" and run.clock is not None:
            wrong = np.flatnonzero(run.clock[:held] != np.arange(held) * sample_time_ns(run.sample_time))
            held = int(wrong[0]) if wrong.size else held
    return held


def completeness(run: RecordedRun) -> Completeness:
    """What part of the run ``run`` (read with ``complete=False``) holds; never raises for a damaged run."""
    expected = int(run.scenario.get("steps", run.steps))
    try:
        check_complete(run)
        problem = None
    except BagError as exc:
        problem = str(exc)
    return Completeness(complete=problem is None, problem=problem, expected_steps=expected,
                        held_steps=held_prefix(run, loop_topics(run), expected), last_step=run.steps - 1)


def _finite(value):
    """A float, or None if it is NaN or infinite (strict JSON has neither)."""
    value = float(value)
    return value if math.isfinite(value) else None


def _theta_value(theta):
    """θσ of one step (p,) as metrics hold it: a float (or None) for p = 1, else a list of them."""
    return _finite(theta[0]) if theta.size == 1 else [_finite(v) for v in theta]


def run_metrics(run: RecordedRun, held: Completeness | None = None) -> dict:
    """The metrics (docs/algorithm.md §11), computed as the in-process simulation does, over steps the bag holds.

    Each metric is computed only if the bag holds every step it needs, else it
    is None: the RMS over the first 50 s needs y and y_m at each of those steps;
    convergence time, switches and the final σ and θσ need β, the diagnostics
    and θσ up to the scenario's last step; "diverged" needs y to the end (an
    incomplete y that already diverged is True). For a complete run this is
    the plain computation. Every float is finite or None.

    Returns
    -------
    dict
        complete (bool), steps_held (P: every loop topic held at steps 0..P-1),
        held_s (P·Ts), rms (in ``output_unit``), convergence_s (s; None for APPC), switches
        (σ changes; None unless multi-amc), final_sigma (1-based; None for
        APPC or not a valid σ), final_theta_sigma (``parameter_units``; p = 1 a float, p ≥ 2 a
        list of p values, each None if not finite), diverged (bool or
        None). For an incomplete run also: rms_held and rms_held_s (the RMS
        over the steps of the 50 s window for which y and y_m are held, and
        their length in s; None if none), switches_held (σ changes within the
        held diagnostics), last_sigma and last_theta_sigma (at step P-1),
        y_held_s and diverged_held (y over its held steps).
    """
    ts = run.sample_time
    held = completeness(run) if held is None else held
    n_run = held.expected_steps if not held.complete else run.steps
    window = min(int(round(RMS_WINDOW_S / ts)), n_run)

    def rms(n):
        return None if n <= 0 else _finite(rms_error(run.y[:n], run.y_ref[:n], ts, window_s=n * ts))

    def sigma_at(k):
        if run.sigma is None or k < 0 or k >= run.steps or run.sigma[k] < 0:
            return None
        return int(run.sigma[k]) + 1

    def switches(n):
        if run.scheme != "multi-amc" or run.sigma is None or n <= 0 or (run.sigma[:n] < 0).any():
            return None
        return int(switch_count(run.sigma[:n]))

    p_y = held_prefix(run, ["y", "y_ref"], n_run)
    p_diag = held_prefix(run, ["diagnostics"], n_run)
    p_theta = held_prefix(run, ["theta_sigma"], n_run)
    whole_beta = run.beta is not None and held_prefix(run, ["beta"], n_run) == n_run
    diverged_held = bool(diverged(run.y[:p_y])) if p_y else False
    metrics = {
        "complete": held.complete,
        "steps_held": run.steps if held.complete else held.held_steps,
        "held_s": round((run.steps if held.complete else held.held_steps) * ts, 9),
        "rms": rms(window) if p_y >= window else None,
        "convergence_s": _finite(convergence_time(run.beta[None, :n_run], ts)[0]) if whole_beta else None,
        "switches": switches(n_run) if p_diag == n_run else None,
        "final_sigma": sigma_at(n_run - 1) if p_diag == n_run else None,
        "final_theta_sigma": _theta_value(run.theta_sigma[n_run - 1]) if n_run and p_theta == n_run else None,
        "diverged": diverged_held if p_y == n_run else (True if diverged_held else None),
    }
    if held.complete:
        return metrics
    p = held.held_steps
    metrics.update({
        "rms_held": rms(min(p_y, window)),
        "rms_held_s": round(min(p_y, window) * ts, 9),
        "switches_held": switches(p_diag),
        "last_sigma": sigma_at(p - 1),
        "last_theta_sigma": _theta_value(run.theta_sigma[p - 1]) if p else None,
        "y_held_s": round(p_y * ts, 9),
        "diverged_held": diverged_held,
    })
    return metrics
