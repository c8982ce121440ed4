#!/usr/bin/env python3
"""Offline analysis of recorded runs (rosbag2/MCAP bags written by multiamc_bag).

For each bag: check that it is complete (one sample per step on every loop
topic; otherwise exit 1 naming the topic and step), print its scenario and the
metrics of SPEC §1.7 -- RMS of e = y - y_m over the first 50 s, convergence
time to the final controller (Multi-AMC, AMC), switches of σ (Multi-AMC),
final σ and θσ, deadline misses (real-time runs) -- and draw the paper's
figures (y vs y_m, θσ(t), β_1..β_4 and β_5..β_7) for each θ* and case, with the
bags of that scenario overlaid (Multi-AMC solid, AMC dash-dotted, APPC dashed).

A bag whose writer was killed must first be rebuilt: recover_bag BAG.
"""
from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import _cli


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bags", nargs="+", metavar="BAG", help="bag directories (metadata.yaml + .mcap)")
    parser.add_argument("--out", help="folder for the figures (default: figures/ next to the first bag)")
    parser.add_argument("--no-figures", action="store_true", help="print the metrics only")
    parser.add_argument("--json", metavar="PATH", help="also write the scenarios and metrics of all bags as JSON")
    return parser.parse_args(argv)


def show(value, fmt="{:.4g}", unit=""):
    return "n/a" if value is None else fmt.format(value) + unit


def summary(run, metrics: dict) -> str:
    s = run.scenario
    lines = [
        f"{run.path}",
        f"  scheme {s.get('scheme')}, θ* = {s.get('theta')} N/m, case {s.get('case')}, seed {s.get('seed')}, "
        f"{run.steps} steps of {run.sample_time:g} s, mode {s.get('mode', 'n/a')}",
        f"  RMS of y - y_m over the first 50 s : {show(metrics['rms'], unit=' m')}",
        f"  convergence to final controller    : {show(metrics['convergence_s'], unit=' s')}",
        f"  switches of σ                      : {show(metrics['switches'], '{}')}",
        f"  final σ, θσ                        : {show(metrics['final_sigma'], '{}')}, "
        f"{show(metrics['final_theta_sigma'], unit=' N/m')}",
        f"  diverged                           : {'YES' if metrics['diverged'] else 'no'}",
    ]
    if "deadline_misses" in s:
        lines.append(f"  deadline misses                    : {s['deadline_misses']}")
    for key, label in (("restarts", "restarted node"), ("failures", "FAILED node")):
        lines += [f"  {label}: {text}" for text in s.get(key) or []]
    return "\n".join(lines)


def main(argv=None) -> int:
    args = parse_args(argv)
    from multiamc_bag import BagError, read_bag, run_metrics
    runs, report = [], []
    for bag in args.bags:
        try:
            run = read_bag(bag)
        except BagError as exc:
            _cli.fail(str(exc), code=1)
        metrics = run_metrics(run)
        print(summary(run, metrics))
        runs.append(run)
        report.append({"bag": str(run.path), "scenario": run.scenario, "metrics": metrics})
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
        print(f"metrics written to {args.json}")
    if not args.no_figures:
        from multiamc_bag.figures import plot_runs
        out = Path(args.out) if args.out else Path(args.bags[0]).resolve().parent / "figures"
        groups = defaultdict(list)
        for run in runs:
            groups[(run.scenario.get("theta"), run.scenario.get("case"))].append(run)
        for group in groups.values():
            for path in plot_runs(group, out):
                print(f"figure {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
