#!/usr/bin/env python3
"""Run one experiment on the ROS 2 node graph: plant, supervisor and controller as processes.

Starts the three nodes from the colcon install space (what `ros2 run` runs),
waits until every publisher has matched its subscribers, runs the scenario in
lock-step (deterministic; equals scripts/simulate.py) or real-time mode, stops
every node (SIGINT, then SIGTERM), prints a summary and writes it to
OUT/summary.json. Exit status 0 on success, 1 if a node failed.
"""
from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path

import _cli
from simulate import format_metrics, scenario_overrides, scenario_parser

INSTALL = _cli.ROOT / "ros2_ws" / "install"


def summary_of(config, result, metrics: dict, mode: str, namespace: str) -> dict:
    """What summary.json holds."""
    report = result.plant_report
    return {
        "scheme": config.scheme, "theta": config.theta, "case": config.case, "seed": config.seed,
        "steps": config.steps, "mode": mode, "namespace": namespace, "config": config.source,
        "rms": metrics["rms"], "convergence_s": metrics["convergence_s"], "switches": metrics["switches"],
        "final_sigma": metrics["final_sigma"], "final_theta_sigma": metrics["final_theta_sigma"],
        "diverged": metrics["diverged"], "deadline_misses": report.get("deadline_misses"),
        "latency_ms": report.get("latency_ms"), "startup_s": result.startup_s, "wall_s": result.wall_s,
        "steps_per_s": report.get("steps_per_s"), "exit_codes": result.exit_codes,
    }


def _interrupt(signum, frame):
    raise KeyboardInterrupt  # SIGINT and SIGTERM: nodes stopped, bag closed


def run_one(config, overrides, args, out: Path) -> dict:
    """Run the graph once into ``out``; print and return its summary (metrics from the bag)."""
    from multiamc_bag import read_bag, run_metrics
    from multiamc_bringup.graph import Graph, GraphError
    try:
        graph = Graph(config, overrides, args.mode, args.namespace, out, INSTALL, args.domain_id)
    except GraphError as exc:
        _cli.fail(str(exc), code=1)
    print(f"graph: {config.scheme}, θ* = {config.theta:g}, {config.case}, seed {config.seed}, "
          f"{config.steps} steps, {args.mode}, namespace {graph.namespace}", file=sys.stderr)
    try:
        result = graph.run()
    except GraphError as exc:
        _cli.fail(f"{exc} (logs in {out / 'logs'}; bag so far in {graph.bag_path})", code=1)
    except KeyboardInterrupt:
        graph.stop()
        _cli.fail(f"interrupted; every node was stopped and the bag closed ({graph.bag_path})", code=130)
    run = read_bag(graph.bag_path, complete=not (result.failures or result.restarts))
    metrics = run_metrics(run)
    summary = summary_of(config, result, metrics, args.mode, graph.namespace)
    summary["bag"] = str(graph.bag_path)
    summary["rejected"] = {name: rep.get("rejected", {}) for name, rep in result.node_reports.items()}
    summary["failures"] = result.failures
    summary["restarts"] = result.restarts
    summary["foreign"] = result.foreign()
    summary["foreign_publishers"] = result.strangers
    if not args.no_figures:
        from multiamc_bag.figures import plot_runs
        summary["figures"] = [str(p) for p in plot_runs([run], out / "figures")]
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(format_metrics(config, metrics))
    lat = summary["latency_ms"] or {}
    print(f"  deadline misses                    : {summary['deadline_misses']}")
    if lat.get("p50") is not None:
        print(f"  y(k)→u(k) latency p50 / p99 / max  : {lat['p50']:.2f} / {lat['p99']:.2f} / {lat['max']:.2f} ms")
    print(f"  start-up to first step, wall time  : {result.startup_s:.2f} s, {result.wall_s:.2f} s")
    print(f"bag: {graph.bag_path}")
    if summary.get("figures"):
        print(f"figures: {out / 'figures'}")
    rejected = {f"{n}/{t}": c for n, r in summary["rejected"].items() for t, c in r.items()}
    if rejected:
        print(f"  rejected inputs                    : {rejected}")
    print(f"summary: {out / 'summary.json'}")
    for restart in result.restarts:
        print(f"WARNING: {restart}; it was restarted and the run completed", file=sys.stderr)
    for failure in result.failures:
        print(f"FAILED: {failure}", file=sys.stderr)
    return summary


def main(argv=None) -> int:
    parser = scenario_parser(__doc__)
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep", help="default: lockstep")
    parser.add_argument("--namespace", default="/multiamc", help="ROS 2 namespace of the graph (default: %(default)s)")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: the environment's, else 0)")
    parser.add_argument("--out", type=Path,
                        help="output folder (default: runs/<scheme>_<case>_theta<θ*>_seed<seed>_<date-time>)")
    parser.add_argument("--compare", action="store_true",
                        help="run Multi-AMC, AMC and APPC on the scenario and overlay them (OUT/<scheme>/, OUT/figures/)")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    args = parser.parse_args(argv)
    overrides = scenario_overrides(args)
    config = _cli.load_config_or_exit(args.config, overrides)
    _cli.require_verified_bank(config, args.accept_failed_checks)
    for signum in (signal.SIGINT, signal.SIGTERM):  # also when started in the background (SIGINT ignored)
        signal.signal(signum, _interrupt)
    name = "compare" if args.compare else config.scheme
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = args.out or _cli.ROOT / "runs" / f"{name}_{config.case}_theta{config.theta:g}_seed{config.seed}_{stamp}"
    if not args.compare:
        return 1 if run_one(config, overrides, args, out)["failures"] else 0
    from multiamc_bag import read_bag
    from multiamc_bag.figures import plot_runs
    runs = []
    for scheme in ("multi-amc", "amc", "appc"):
        scheme_overrides = dict(overrides, **{"scenario.scheme": scheme})
        scheme_config = _cli.load_config_or_exit(args.config, scheme_overrides)
        summary = run_one(scheme_config, scheme_overrides, args, out / scheme)
        if summary["failures"]:
            _cli.fail(f"{scheme}: a node failed; no comparison drawn", code=1)
        runs.append(read_bag(summary["bag"]))
        print()
    figures = plot_runs(runs, out / "figures")
    print(f"comparison figures ({len(figures)}): {out / 'figures'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
