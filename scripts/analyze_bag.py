#!/usr/bin/env python3
"""Offline analysis of recorded runs (rosbag2/MCAP bags written by multiamc_bag).

For each bag: check that it is complete (one sample per step on every loop
topic), print its scenario and the metrics (docs/algorithm.md §11) -- RMS of e = y - y_m
over the first 50 s (the whole run if it is shorter), convergence time to the final controller (Multi-AMC,
AMC), switches of σ (Multi-AMC), final σ and θσ, deadline misses (real-time
runs) -- and draw the paper's figures (y vs y_m, θσ(t), β_1..β_4 and β_5..β_7)
for each θ* and case, with the bags of that scenario overlaid (Multi-AMC solid,
AMC dash-dotted, APPC dashed).

With θ ∈ R^p (p ≥ 2, the scenario's "parameters"), θ* and θσ are printed as
tuples of their p components (in the order of the parameters, named on a line
of their own), the JSON has them as lists, θσ(t) is drawn one panel per
component, and for more than 8 candidates β is drawn as a heat map.

An incomplete bag (a recovered one, a run that was stopped, a missing sample)
is analysed over the steps it holds: the output says it is incomplete and where
it ends, the RMS over the first 50 s is given only if all those steps are
there (otherwise n/a, and the RMS over the steps held is printed beside it),
and the metrics that need the end of the run are n/a unless the topics they
use are held to the end. A bag that cannot be
read is reported in one line; the others are still analysed.

Exit status: 0 every bag complete and analysed; 1 some bag incomplete or
unreadable (the rest analysed); 2 bad usage or an unwritable --json/--out;
130/143 interrupted by Ctrl-C/SIGTERM.

A bag whose recorder was killed (no metadata.yaml) is first rebuilt with
``scripts/recover_bag.py BAG`` (or ``ros2 run multiamc_bag recover_bag BAG``).
"""
from __future__ import annotations

if __name__ == "__main__":  # first of all: Ctrl-C/SIGTERM at any moment exit 130/143, one line, no traceback
    import _venv
    _venv.use_project_python()  # ./scripts/x.py started with a python3 without the project's packages
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("analyze_bag.py")

import argparse
import json
import math
import os
import sys
from collections import defaultdict
from pathlib import Path

import _cli


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bags", nargs="+", metavar="BAG", help="bag directories (metadata.yaml + .mcap)")
    parser.add_argument("--out", help="folder for the figures (default: figures/ in the run folder that holds the "
                                      "bag; for bags of several runs, in the folder that holds those run folders, "
                                      "e.g. OUT/figures for run_graph.py --compare's OUT/<scheme>/bag)")
    parser.add_argument("--no-figures", action="store_true", help="print the metrics only")
    parser.add_argument("--json", metavar="PATH",
                        help="also write the scenarios and metrics of all bags as strict JSON (null for n/a)")
    return parser.parse_args(argv)


def show(value, fmt="{:.4g}", unit=""):
    """``value`` formatted, or 'n/a' for None, NaN and ±inf."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return fmt.format(value) + unit


def strict(value):
    """``value`` with every NaN/±inf float replaced by None, so ``json.dumps(allow_nan=False)`` accepts it."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    return value


def show_theta(value, fmt="{:.4g}", unit=""):
    """θ* or θσ: one number with ``unit`` (p = 1, e.g. ' N/m'), or a tuple of its p components (p ≥ 2; each n/a if
    missing)."""
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(show(v, fmt) for v in value) + ")"
    return show(value, fmt, unit)


def summary(run, metrics: dict, held) -> str:
    s = run.scenario
    ts = run.sample_time
    rms = _cli.rms_label(held.expected_steps, ts)
    y_unit = _cli.unit(run.output_unit)
    theta_unit = _cli.unit(run.parameter_units[0]) if run.parameter_count == 1 else ""
    if isinstance(s.get("theta"), list) or run.parameter_count > 1:
        theta = show_theta(s.get("theta"), "{}")
    else:  # p = 1 as before θ ∈ R^p
        theta = show(s.get("theta"), "{}", theta_unit)
    lines = [
        f"{run.path}",
        f"  scheme {s.get('scheme')}, θ* = {theta}, case {show(s.get('case'), '{}')}, "
        f"seed {show(s.get('seed'), '{}')}, {held.expected_steps} steps of {ts:g} s, mode {s.get('mode', 'n/a')}",
    ]
    if run.parameter_count > 1:
        names = s.get("parameters") or [f"θ_{j + 1}" for j in range(run.parameter_count)]
        units = s.get("parameter_units")
        lines.append(f"  parameters θ = ({', '.join(names if units is None else (f'{n} in {u}' for n, u in zip(names, units)))})")
    if metrics["complete"]:
        lines += [
            f"  {rms}: {show(metrics['rms'], unit=y_unit)}",
            f"  convergence to final controller    : {show(metrics['convergence_s'], unit=' s')}",
            f"  switches of σ                      : {show(metrics['switches'], '{}')}",
            f"  final σ, θσ                        : {show(metrics['final_sigma'], '{}')}, "
            f"{show_theta(metrics['final_theta_sigma'], unit=theta_unit)}",
            f"  diverged                           : {'YES' if metrics['diverged'] else 'no'}",
        ]
    else:
        p, held_s = metrics["steps_held"], metrics["held_s"]
        end = "no complete step" if p == 0 else f"every topic at steps 0..{p - 1} ({held_s:g} s)"
        lines += [
            f"  INCOMPLETE run: the bag holds {end} of the scenario's {held.expected_steps} steps "
            f"({held.expected_steps * ts:g} s); "
            + (f"the last step recorded on any topic is {held.last_step}" if held.last_step >= 0
               else "no step was recorded at all"),
            f"  first problem: {held.problem}",
            "  each metric below is computed only if the bag holds every step it needs; n/a otherwise",
        ]
        if metrics["rms"] is not None:
            lines.append(f"  {rms}: {show(metrics['rms'], unit=y_unit)} "
                         "(y and y_m held for all of it)")
        else:
            held_rms = metrics["rms_held_s"]
            lines.append(f"  {rms}: n/a (y and y_m held for only {held_rms:g} s of it)")
            if held_rms > 0:
                lines.append(f"  RMS of y - y_m over the {held_rms:g} s held   : {show(metrics['rms_held'], unit=y_unit)}")
        needs_end = "n/a (needs the diagnostics to the end of the run)"
        convergence = show(metrics["convergence_s"], unit=" s")
        if metrics["convergence_s"] is None and s.get("scheme") != "appc":
            convergence = "n/a (needs β to the end of the run)"
        switches = show(metrics["switches"], "{}")
        if metrics["switches"] is None and s.get("scheme") == "multi-amc":
            switches = needs_end + ("" if metrics["switches_held"] is None
                                    else f"; {metrics['switches_held']} within the diagnostics held")
        final = (f"{show(metrics['final_sigma'], '{}')}, "
                 f"{show_theta(metrics['final_theta_sigma'], unit=theta_unit)}")
        if metrics["final_sigma"] is None and metrics["final_theta_sigma"] is None:
            final = "n/a (the run's last step is missing)"
        if p:
            final += (f"; at the last step every topic holds, {p - 1} (t = {(p - 1) * ts:g} s): "
                      f"σ {show(metrics['last_sigma'], '{}')}, "
                      f"θσ {show_theta(metrics['last_theta_sigma'], unit=theta_unit)}")
        if metrics["diverged"] is None:
            diverged = f"not within the {metrics['y_held_s']:g} s of y held (n/a after)"
        else:
            diverged = "YES" if metrics["diverged"] else "no"
        lines += [
            f"  convergence to final controller    : {convergence}",
            f"  switches of σ                      : {switches}",
            f"  final σ, θσ                        : {final}",
            f"  diverged                           : {diverged}",
        ]
    if "deadline_misses" in s:
        lines.append(f"  deadline misses                    : {show(s['deadline_misses'], '{}')}")
    for key, label in (("restarts", "restarted node"), ("failures", "FAILED node")):
        lines += [f"  {label}: {text}" for text in s.get(key) or []]
    return "\n".join(lines)


def default_figures_folder(runs) -> Path:
    """figures/ in the run folder holding the bag, or for several runs' bags in the folder holding their run
    folders: never a run's own figures/, which the overlay's file names would overwrite."""
    folders = sorted({Path(run.path).resolve().parent for run in runs})
    if len(folders) == 1:
        return folders[0] / "figures"
    common = Path(os.path.commonpath(folders))
    if common == Path(common.anchor):
        _cli.fail(f"the bags' run folders have nothing in common but {common}: give --out for the figures")
    return common / "figures"


def main(argv=None) -> int:
    args = parse_args(argv)
    # Outputs first: an unwritable path fails now, not after the analysis.
    if args.json:
        _cli.require_output_file(args.json, "--json")
    if args.out and not args.no_figures:
        _cli.require_output_dir(args.out, "--out")
    from multiamc_bag import BagError, read_bag, run_metrics
    from multiamc_bag.reader import completeness
    runs, report, bad, incomplete = [], [], [], 0
    for bag in args.bags:
        try:
            run = read_bag(bag, complete=False)
            held = completeness(run)
            metrics = run_metrics(run, held)
        except BagError as exc:
            message = str(exc)
        except Exception as exc:  # a damaged bag this reader did not foresee: still one line, the rest go on
            message = f"{bag}: cannot be analysed ({type(exc).__name__}: {exc})"
        else:
            if not held.complete:
                incomplete += 1
                print(f"warning: {run.path}: incomplete run: {held.problem}", file=sys.stderr)
            print(summary(run, metrics, held))
            runs.append(run)
            report.append({"bag": str(run.path), "complete": held.complete, "problem": held.problem,
                           "scenario": run.scenario, "metrics": metrics})
            continue
        print(f"error: {message}", file=sys.stderr)
        bad.append(bag)
        report.append({"bag": str(bag), "error": message})
    if args.json:
        text = json.dumps(strict(report), indent=2, allow_nan=False)
        _cli.write_output_or_exit(args.json, text + "\n", "--json")
        print(f"metrics written to {args.json}")
    if runs and not args.no_figures:
        from multiamc_bag.figures import plot_runs
        out = Path(args.out) if args.out else _cli.require_output_dir(
            default_figures_folder(runs), "figures folder (the default of --out)")
        groups = defaultdict(list)
        for run in runs:
            theta = run.scenario.get("theta")
            groups[(tuple(theta) if isinstance(theta, list) else theta, run.scenario.get("case"))].append(run)
        for group in groups.values():
            for path in plot_runs(group, out):
                print(f"figure {path}")
    if bad or incomplete:
        parts = [f"{len(runs)} of {len(args.bags)} bags analysed"]
        if incomplete:
            parts.append(f"{incomplete} incomplete")
        if bad:
            parts.append(f"{len(bad)} could not be read: {', '.join(map(str, bad))}")
        print(f"analyze_bag.py: {'; '.join(parts)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
