#!/usr/bin/env python3
"""Run one experiment on the ROS 2 node graph: plant, supervisor and controller as processes.

Starts the three nodes from the colcon install space (what `ros2 run` runs),
records every topic into OUT/bag (rosbag2, MCAP), runs the scenario in
lock-step (deterministic; equals scripts/simulate.py) or real-time mode,
prints a summary and writes it to OUT/summary.json, then returns while a
process of its own draws the figures from the bag into OUT/figures (its
output in OUT/logs/figures.log). With --plant external it starts only the supervisor and
controller and waits for a plant node of your own that follows the plant
contract (docs/graph.md). --foxglove serves the run live to Foxglove.
Ctrl-C or SIGTERM at any moment stops the nodes and closes the bag (a second
one skips the figures); an interrupted run's summary says so. Exit status 0
on success, 1 if a node failed, 2 for bad arguments, 130 or 143 when
interrupted.
"""
from __future__ import annotations

if __name__ == "__main__":  # first of all, before the slow imports: signals stop the run cleanly
    import _venv
    _venv.use_project_python()  # ./scripts/x.py started with a python3 without the project's packages
    from multiamc_bag.signals import Interrupts
    INTERRUPTS = Interrupts("run_graph.py").install()
    from multiamc_bringup import workspace  # its environment is read while this process imports numpy and rclpy
    workspace.start_reading(_venv.ROOT / "ros2_ws" / "install")

import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import _cli
from multiamc_bag.signals import Interrupted
from multiamc_core.family import point_value
from multiamc_graph.scheduling import describe, of_reports, valid_priority
from simulate import format_metrics, scenario_overrides, scenario_parser

INSTALL = _cli.ROOT / "ros2_ws" / "install"
MAX_NAMESPACE = 200  # characters: the longest topic name under it (diagnostics, ...) stays within 255
_NAMESPACE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")


def strict(value):
    """``value`` as plain JSON: arrays as lists, every non-finite float replaced by None (strict JSON)."""
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        value = value.tolist()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    return value


#: An incomplete run's metrics over the steps its bag holds (multiamc_bag.run_metrics), in summary.json's "held".
HELD_METRICS = ("steps_held", "held_s", "rms_held", "rms_held_s", "switches_held", "last_sigma", "last_theta_sigma",
                "y_held_s", "diverged_held")


def summary_of(config, graph, result, metrics: dict | None, error: str | None = None) -> dict:
    """What summary.json holds: only what this run's own nodes and recorder did (metrics None: nothing could be
    measured; ``error``: why the run failed)."""
    report = graph.reports.get("plant", {})
    summary = {
        "scheme": config.scheme, "theta": point_value(config.theta),
        "case": config.case, "seed": config.seed,
        "steps": config.steps, "mode": graph.mode, "namespace": graph.namespace, "config": config.source,
        "bag": str(graph.bag_path), "interrupted": graph.interrupts.interrupted,
        "steps_completed": graph.steps_completed(),
        "deadline_misses": report.get("deadline_misses"), "latency_ms": report.get("latency_ms"),
        "path_latency_ms": report.get("path_latency_ms"),
        "steps_per_s": report.get("steps_per_s"), "plant": graph.plant, "node_start": graph.start_methods(),
        "scheduling": of_reports(graph.reports),
    }
    for key in ("rms", "convergence_s", "switches", "final_sigma", "final_theta_sigma", "diverged"):
        summary[key] = None if metrics is None else metrics.get(key)
    if metrics is not None and not metrics.get("complete", True):  # what the steps the bag holds do tell
        summary["held"] = {key: metrics.get(key) for key in HELD_METRICS}
    if error is None and result is not None and result.failures:
        error = "; ".join(result.failures)  # a node failed and the loop went on without it: the run failed
    summary["error"] = error
    if result is None:
        from multiamc_bringup.graph import foreign_counts
        recording = graph.recorder.recording if graph.recorder is not None else None
        summary.update(failures=list(graph.failures) + ([error] if error else []), restarts=list(graph.restarts),
                       rejected={name: rep.get("rejected", {}) for name, rep in graph.reports.items()},
                       foreign=foreign_counts(graph.reports, recording))
        if graph.plant == "external":  # who the plant was, as far as the run saw it
            summary["external_plant"] = {"node": graph.plant_node}
    else:
        summary.update(startup_s=result.startup_s, wall_s=result.wall_s, exit_codes=result.exit_codes,
                       rejected={name: rep.get("rejected", {}) for name, rep in result.node_reports.items()},
                       failures=result.failures, restarts=result.restarts, foreign=result.foreign(),
                       foreign_publishers=result.strangers)
        if graph.plant == "external":
            summary["external_plant"] = {k: v for k, v in result.plant.items() if k != "source"}
    return strict(summary)


def write_summary(out: Path, summary: dict, interrupts) -> None:
    """OUT/summary.json; a failed write exits 1 with one line naming the path and the reason."""
    with interrupts.protected():
        _cli.write_output_or_exit(out / "summary.json", json.dumps(summary, indent=1, allow_nan=False) + "\n")


def partial_metrics(graph) -> dict | None:
    """The metrics of a run that did not end normally, over the steps its bag holds (None: no readable bag)."""
    from multiamc_bag import BagError, read_bag, run_metrics
    from multiamc_bag.reader import completeness
    if graph.bag is None or not (graph.bag_path / "metadata.yaml").is_file():
        return None
    try:
        run = read_bag(graph.bag_path, complete=False)
        return run_metrics(run, completeness(run))
    except BagError:
        return None


def print_summary(config, summary: dict, out: Path) -> None:
    metrics = {k: summary.get(k) for k in ("rms", "convergence_s", "switches", "final_sigma",
                                            "final_theta_sigma", "diverged")}
    print(format_metrics(config, metrics))
    lat = summary.get("latency_ms") or {}
    external = summary.get("external_plant")
    if external is not None:
        interval = external.get("y_interval_ms") or {}
        timing = (f", y every {interval['p50']:.1f} ms (p50), max gap {interval['max']:.1f} ms, "
                  f"{external['late_y']} late" if interval.get("p50") is not None and external["late_y"] is not None
                  else "")
        print(f"  plant                              : external, {external['node']}{timing}")
        ts_ms = config.sample_time * 1e3
        if external["late_y"] is not None and interval.get("p50") and abs(interval["p50"] - ts_ms) > 0.2 * ts_ms:
            print(f"  warning: the plant's y came every {interval['p50']:.1f} ms (p50), not every Ts = {ts_ms:g} ms: "
                  f"its sample time and the scenario's disagree")
        answer = external.get("y_to_u_ms") or {}
        if answer.get("p50") is not None:
            print(f"  y(k)→u(k) seen by the recorder     : {answer['p50']:.2f} / {answer['p99']:.2f} / "
                  f"{answer['max']:.2f} ms (p50 / p99 / max)")
    else:
        print(f"  deadline misses                    : {summary['deadline_misses']}")
    if lat.get("p50") is not None:
        print(f"  y(k)→u(k) latency p50 / p99 / max  : {lat['p50']:.2f} / {lat['p99']:.2f} / {lat['max']:.2f} ms")
    path = summary.get("path_latency_ms") or {}
    if path.get("p50") is not None:
        print(f"    of it y(k) sent → u(k) sent      : {path['p50']:.2f} / {path['p99']:.2f} / {path['max']:.2f} ms "
              f"(y → supervisor → β → controller)")
    if summary.get("mode") == "realtime" and summary.get("scheduling"):
        print(f"  scheduling                         : {describe(summary['scheduling'])}")
    if summary.get("startup_s") is not None:
        print(f"  start-up to first step, wall time  : {summary['startup_s']:.2f} s, {summary['wall_s']:.2f} s")
    rejected = {f"{n}/{t}": c for n, r in summary.get("rejected", {}).items() for t, c in r.items()}
    if rejected:
        print(f"  rejected inputs                    : {rejected}")
    foreign = {f"{n}/{t}": c for n, r in summary.get("foreign", {}).items() for t, c in r.items()}
    if foreign:
        print(f"  samples from outside the graph     : {foreign} (publishers: {summary['foreign_publishers']})")
    print(f"bag: {summary['bag']}")
    print(f"summary: {out / 'summary.json'}")


def run_one(config, overrides, args, out: Path, interrupts, live=None) -> dict:
    """Run the graph once into ``out``; print and return its summary (metrics from the bag)."""
    from multiamc_bag import BagError, read_bag, run_metrics
    from multiamc_bringup.graph import Graph, GraphError  # rclpy loads in Graph.run, after its nodes are forked
    try:
        priority = {} if args.rt_priority is None else {"*": {"rt_priority": args.rt_priority}}
        graph = Graph(config, overrides, args.mode, args.namespace, out, INSTALL, args.domain_id,
                      node_parameters=priority, interrupts=interrupts, plant=args.plant,
                      plant_timeout=args.plant_timeout, live=live)
    except GraphError as exc:
        _cli.fail(str(exc), code=1)

    theta = ",".join(f"{v:g}" for v in config.theta)
    print(f"graph: {config.scheme}, θ* = {theta}, {config.case}, seed {config.seed}, {config.steps} steps, "
          f"{args.mode}, namespace {graph.namespace}", file=sys.stderr)
    try:
        result = graph.run()
    except GraphError as exc:
        write_summary(out, summary_of(config, graph, None, partial_metrics(graph), str(exc)), interrupts)
        logs = f"logs in {out / 'logs'}; " if (out / "logs").is_dir() else ""
        _cli.fail(f"{exc} ({logs}{graph.bag_state}; summary in {out / 'summary.json'})", code=1)
    except Interrupted:
        write_summary(out, summary_of(config, graph, None, partial_metrics(graph)), interrupts)
        print(f"interrupted after {graph.steps_completed()} of {config.steps} steps: every node was stopped; "
              f"the bag is closed and readable ({graph.bag_path}); summary in {out / 'summary.json'}",
              file=sys.stderr)
        raise
    try:
        run = read_bag(graph.bag_path, complete=not (result.failures or result.restarts))
    except BagError as exc:
        write_summary(out, summary_of(config, graph, result, partial_metrics(graph), str(exc)), interrupts)
        _cli.fail(f"{exc} (logs in {out / 'logs'}; summary in {out / 'summary.json'})", code=1)
    summary = summary_of(config, graph, result, run_metrics(run))
    write_summary(out, summary, interrupts)
    print_summary(config, summary, out)
    for restart in result.restarts:
        print(f"WARNING: {restart}; it was restarted and the run completed", file=sys.stderr)
    for failure in result.failures:
        print(f"FAILED: {failure}", file=sys.stderr)
    if not args.no_figures and not interrupts.hurry:
        draw_in_background([graph.bag_path], out / "figures", out / "logs" / "figures.log")
    return summary


def draw_in_background(bags: list, folder: Path, log: Path) -> None:
    """Draw the figures of ``bags`` into ``folder`` with scripts/analyze_bag.py in a process of its own, which
    goes on after this command returns (matplotlib's import and drawing would double a short run's time)."""
    try:
        with open(log, "w", encoding="utf-8") as sink:
            child = subprocess.Popen([sys.executable, str(_cli.ROOT / "scripts" / "analyze_bag.py"), "--out",
                                      str(folder), *map(str, bags)], stdin=subprocess.DEVNULL, stdout=sink,
                                     stderr=subprocess.STDOUT, start_new_session=True)
    except OSError as exc:
        print(f"warning: the figures were not drawn ({exc.filename or log}: {exc.strerror or exc}); "
              f"draw them with scripts/analyze_bag.py {' '.join(map(str, bags))}", file=sys.stderr)
        return
    print(f"figures: {folder} (being drawn from the bag in the background, pid {child.pid}; log {log})")


def refused_run(out: Path) -> bool:
    """Whether ``out`` holds only the summary.json of a run refused before its start (no step, an error): a
    retry may write there."""
    if [p.name for p in out.iterdir()] != ["summary.json"]:
        return False
    try:
        summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(summary, dict) and summary.get("steps_completed") == 0 and bool(summary.get("error")) \
        and not summary.get("interrupted")


def check_arguments(args) -> None:
    """Refuse bad graph arguments before anything is created (exit 2, naming the flag)."""
    if not _NAMESPACE.match(args.namespace):
        _cli.fail(f"--namespace {args.namespace!r}: not a ROS 2 namespace (absolute, '/'-separated names of "
                  f"letters, digits and '_', not starting with a digit), e.g. /multiamc")
    from multiamc_graph.environment import EnvironmentProblem, check_domain_id, environment_domain_id
    try:
        if args.domain_id is not None:
            check_domain_id(args.domain_id, f"--domain-id {args.domain_id}")
        else:
            environment_domain_id()
    except EnvironmentProblem as exc:
        _cli.fail(str(exc))
    if len(args.namespace) > MAX_NAMESPACE:
        _cli.fail(f"--namespace: {len(args.namespace)} characters; at most {MAX_NAMESPACE} (a topic name under it "
                  f"must stay within ROS 2's 255)")
    if args.out is not None and args.out.is_symlink() and not args.out.exists():
        _cli.fail(f"--out {args.out}: a dangling symbolic link (to {os.readlink(args.out)}); give a folder")
    if args.out is not None and args.out.is_dir() and any(args.out.iterdir()) and not refused_run(args.out):
        _cli.fail(f"--out {args.out}: already holds files (a previous run?); choose a new or empty folder")
    if not (INSTALL / "setup.bash").exists():
        _cli.fail(f"{INSTALL / 'setup.bash'} not found: build the workspace first (./scripts/build)")
    if args.rt_priority is not None and args.mode != "realtime":
        _cli.fail(f"--rt-priority {args.rt_priority}: real-time scheduling is for --mode realtime (lock-step "
                  f"has no deadlines)")
    if args.rt_priority is not None and not valid_priority(args.rt_priority):
        _cli.fail(f"--rt-priority {args.rt_priority}: 0 (normal scheduling) or a SCHED_FIFO priority 1-99")
    if not args.plant_timeout > 0:
        _cli.fail(f"--plant-timeout {args.plant_timeout:g}: must be > 0 seconds")
    if args.foxglove is not None:
        from multiamc_bringup.live_view import parse_address
        try:
            parse_address(args.foxglove)
        except ValueError as exc:
            _cli.fail(f"--foxglove {exc}")


def start_live_view(args, config):
    """The --foxglove server, or None; exit 2 (one line, nothing started) if it cannot listen."""
    if args.foxglove is None:
        return None
    from multiamc_bringup.live_view import LiveView, LiveViewError, parse_address
    host, port = parse_address(args.foxglove)
    try:
        live = LiveView(host, port, args.namespace, config.sample_time)
    except LiveViewError as exc:
        _cli.fail(f"--foxglove {args.foxglove}: {exc}; the run was not started")
    print(f"live view: {live.url} (in Foxglove: Open connection, Foxglove WebSocket; "
          f"layout docs/foxglove/multiamc.json)", file=sys.stderr, flush=True)
    return live


def require_room(config, out: Path, runs: int) -> None:
    """Refuse, before anything is created, a run whose bags cannot fit on the disk of ``out`` (with the estimate)."""
    import shutil
    from multiamc_bringup.graph import estimate_bag_bytes
    folder = next(p for p in (out, *out.parents) if p.exists())
    usage = shutil.disk_usage(folder)
    if usage.total == 0:  # /proc, /sys: no disk; the folder check that follows says why nothing can go there
        return
    need, free = runs * estimate_bag_bytes(config), usage.free
    if need > free:
        _cli.fail(f"--out {out}: {runs} bag(s) of {config.steps} steps need about {need / 1e9:.3g} GB "
                  f"(~{need / runs / config.steps:.0f} bytes a step), and only {free / 1e9:.3g} GB are free there")


def main(argv=None, interrupts=None) -> int:
    from multiamc_bag.signals import Interrupts
    interrupts = interrupts or Interrupts("run_graph.py")
    parser = scenario_parser(__doc__)
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep", help="default: lockstep")
    parser.add_argument("--rt-priority", type=int, metavar="PRIORITY",
                        help="--mode realtime: the SCHED_FIFO priority (1-99) of every thread of the three nodes, "
                             "where the system permits it (root, or `ulimit -r` at least PRIORITY), else normal "
                             "scheduling and a warning; 0: normal scheduling (default: 50)")
    parser.add_argument("--namespace", default="/multiamc", help="ROS 2 namespace of the graph (default: %(default)s)")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: the environment's, else 0)")
    parser.add_argument("--out", type=Path,
                        help="output folder, new or empty (default: runs/<scheme>_<case>_theta<θ*>_seed<seed>_<date-time>)")
    parser.add_argument("--compare", action="store_true",
                        help="run Multi-AMC, AMC and APPC on the scenario and overlay them (OUT/<scheme>/, OUT/figures/)")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--plant", choices=("own", "external"), default="own",
                        help="own: start the project's plant node; external: wait for a plant node of yours that "
                             "follows the plant contract in docs/graph.md (default: %(default)s)")
    parser.add_argument("--plant-timeout", type=float, default=60.0, metavar="SECONDS",
                        help="--plant external: how long to wait for the plant's first y (default: %(default)g)")
    parser.add_argument("--foxglove", nargs="?", const="127.0.0.1:8765", metavar="[HOST:]PORT",
                        help="serve the run live over the Foxglove WebSocket protocol (default address "
                             "127.0.0.1:8765)")
    args = parser.parse_args(argv)
    check_arguments(args)
    overrides = scenario_overrides(args)
    config = _cli.load_config_or_exit(args.config, overrides)
    _cli.require_verified_bank(config, args.accept_failed_checks)
    name = "compare" if args.compare else config.scheme
    stamp = time.strftime("%Y%m%d-%H%M%S")
    theta = "-".join(f"{v:g}" for v in config.theta)
    out = args.out or _cli.ROOT / "runs" / f"{name}_{config.case}_theta{theta}_seed{config.seed}_{stamp}"
    require_room(config, out, 3 if args.compare else 1)
    live = start_live_view(args, config)
    try:
        _cli.require_output_dir(out, "--out")
        if not args.compare:
            return 1 if run_one(config, overrides, args, out, interrupts, live).get("failures") else 0
        return compare(args, overrides, out, interrupts, live)
    except Interrupted as exc:
        return exc.code
    finally:
        if live is not None:
            live.close()


def compare(args, overrides, out: Path, interrupts, live=None) -> int:
    """Multi-AMC, AMC and APPC on one scenario, each in OUT/<scheme>/, overlaid in OUT/figures/."""
    from multiamc_bag import read_bag
    runs = []
    for scheme in ("multi-amc", "amc", "appc"):
        scheme_overrides = dict(overrides, **{"scenario.scheme": scheme})
        scheme_config = _cli.load_config_or_exit(args.config, scheme_overrides)
        summary = run_one(scheme_config, scheme_overrides, args, out / scheme, interrupts, live)
        if summary.get("failures"):
            _cli.fail(f"{scheme}: a node failed; no comparison drawn", code=1)
        runs.append(read_bag(summary["bag"]))
        print()
    if not args.no_figures and not interrupts.hurry:
        (out / "logs").mkdir(exist_ok=True)
        draw_in_background([run.path for run in runs], out / "figures", out / "logs" / "figures.log")
    return 0


if __name__ == "__main__":
    _cli.exit_now(main(interrupts=INTERRUPTS))  # the bag, the summary and the nodes are done by now
