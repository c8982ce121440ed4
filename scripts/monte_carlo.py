#!/usr/bin/env python3
"""Monte Carlo of the paper's Tables 2 (ideal) and 3 (noisy): all schemes, θ*, seeded.

Prints each table in the paper's layout with the paper's numbers beside ours
(RMS of y - y_m over the first 50 s, Multi-AMC's improvement, convergence time
to the final controller) and the divergence counts. The same seed gives the
same output.
"""
from __future__ import annotations

if __name__ == "__main__":  # first of all: Ctrl-C/SIGTERM at any moment exit 130/143, one line, no traceback
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("monte_carlo.py")

import argparse
import json
import platform
import sys

import _cli
import numpy as np


def _fmt(value, digits=3, unit="") -> str:
    return "-" if value is None else f"{value:.{digits}f}{unit}"


def _improvement(ours, multi) -> str:
    if ours is None or multi is None or ours == 0:
        return "-"
    return f"{100 * (ours - multi) / ours:.1f} %"


def _theta_cell(theta, width: int) -> str:
    if isinstance(theta, list):
        return f"{'(' + ', '.join(f'{v:g}' for v in theta) + ')':>{width}}"
    return f"{theta:>{width}g}"


def format_table(rows, case: str) -> str:
    """One table in the paper's layout, ours beside the paper's (θ* a tuple when p >= 2)."""
    title = {"ideal": "Table 2 (ideal case)", "noisy": "Table 3 (noisy case: input noise + 1-sample delay)"}[case]
    width = max([5] + [len(_theta_cell(r.theta, 0)) for r in rows])
    head = (f"{'':10} {'θ*':>{width}} | {'RMS':>7} {'paper':>7} | {'improv.':>8} {'paper':>8} | "
            f"{'conv. s':>7} {'paper':>6} | {'switch':>6} {'div':>4}")
    lines = [title, head, "-" * len(head)]
    names = {"multi-amc": "Multi-AMC", "amc": "AMC", "appc": "APPC"}
    by_theta = {}
    for row in rows:
        if row.case == case:
            by_theta.setdefault(_theta_cell(row.theta, width), {})[row.scheme] = row
    for theta, schemes in by_theta.items():
        multi = schemes.get("multi-amc")
        for scheme, row in schemes.items():
            ours_imp = paper_imp = ""
            if scheme != "multi-amc" and multi is not None:
                ours_imp = _improvement(row.rms, multi.rms)
                paper_imp = _improvement(row.paper_rms, multi.paper_rms)
            lines.append(
                f"{names[scheme]:10} {theta} | {_fmt(row.rms):>7} {_fmt(row.paper_rms):>7} | "
                f"{ours_imp:>8} {paper_imp:>8} | {_fmt(row.convergence_s, 1):>7} {_fmt(row.paper_convergence_s, 1):>6} | "
                f"{_fmt(row.switches, 1):>6} {row.diverged:>4}")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    from multiamc_core.family import format_box
    from multiamc_core.paper import PAPER_THETAS
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(_cli.DEFAULT_CONFIG), help="scenario YAML (default: %(default)s)")
    parser.add_argument("--case", choices=("ideal", "noisy", "both"), default="both", help="default: both")
    parser.add_argument("--thetas", default=None,
                        help="θ* grid: comma-separated numbers for one parameter (0.05,0.1); for p >= 2 points "
                             "separated by ';', components by ',' (\"0.8,1.2;1.5,0.7\"). Default: the file's "
                             "monte_carlo.thetas, else the paper's 0.05,0.1,0.2,0.3,0.5,1.0,2.0 (p = 1)")
    parser.add_argument("--runs", type=int, default=20, help="runs per θ* (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    parser.add_argument("--schemes", default="multi-amc,amc,appc", help="comma-separated subset of multi-amc,amc,appc")
    parser.add_argument("--param", action="append", default=[], metavar="NAME:=VALUE",
                        help="override any field of the file, e.g. estimator.gain:=0.5 (repeatable)")
    parser.add_argument("--json", metavar="PATH", help="write the rows as JSON")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--accept-failed-checks", action="store_true",
                        help="run even if the bank fails scripts/verify_bank.py")
    args = parser.parse_args(argv)
    if args.runs < 1:
        _cli.fail("--runs must be >= 1")
    if args.seed < 0:
        _cli.fail("--seed must be >= 0")
    schemes = [s.strip() for s in args.schemes.split(",") if s.strip()]
    bad = [s for s in schemes if s not in ("multi-amc", "amc", "appc")]
    if bad or not schemes:
        _cli.fail(f"--schemes: unknown scheme(s) {', '.join(bad) or '(none given)'}")
    config = _cli.load_config_or_exit(args.config, _cli.param_overrides(args.param))
    p, family = config.parameter_count, config.family
    if args.thetas is not None:
        thetas = _cli.parse_points(args.thetas, p, "--thetas")
    elif config.monte_carlo_thetas is not None:
        thetas = config.monte_carlo_thetas[:, 0].tolist() if p == 1 else config.monte_carlo_thetas.tolist()
    elif p == 1:
        thetas = list(PAPER_THETAS)
    else:
        _cli.fail(f"{config.source} has p = {p} parameters and names no monte_carlo.thetas: give --thetas")
    points = config.points(thetas)
    outside = [t for t, pt in zip(thetas, points) if np.any(pt < family.lower) or np.any(pt > family.upper)]
    if outside:
        omega = [float(family.lower[0]), float(family.upper[0])] if p == 1 else format_box(family.lower, family.upper)
        _cli.fail(f"--thetas: {outside} outside Ω = {omega}")
    if hasattr(config.plant, "to_physical") and np.any(np.isnan(config.plant.to_physical(points)[0])):
        _cli.fail(f"--thetas: every θ* must be a physical (k > 0, m2 > 0) for {config.source}: "
                  f"needs θ_1/θ_2 > m1 = {config.plant.mass1:g}")
    _cli.require_verified_bank(config, args.accept_failed_checks)
    if args.json:
        _cli.require_output_file(args.json, "--json")  # before the runs, so their results are never lost
    cases = ["ideal", "noisy"] if args.case == "both" else [args.case]

    from tqdm import tqdm
    from multiamc_core.design import SingularDesignError
    from multiamc_core.montecarlo import monte_carlo
    total = len(schemes) * config.steps
    with tqdm(total=total, unit="step", desc=f"{len(cases) * len(thetas) * args.runs} runs × {len(schemes)} schemes",
              disable=args.no_progress, file=sys.stderr, leave=False) as bar:
        try:
            rows, wall = monte_carlo(config, cases, thetas, args.runs, args.seed, schemes, progress=bar.update)
        except SingularDesignError as exc:
            _cli.fail(f"{config.source}: APPC: {exc}")
    print(f"Monte Carlo: {config.source}, {args.runs} runs per θ*, seed {args.seed}, {wall:.2f} s wall")
    for case in cases:
        print()
        print(format_table(rows, case))
    diverged = sum(r.diverged for r in rows)
    print(f"diverged runs: {diverged} of {len(rows) * args.runs}")
    if args.json:
        document = {"config": config.source, "seed": args.seed, "runs": args.runs, "wall_s": wall,
                    "machine": platform.machine(), "rows": [r.as_dict() for r in rows]}
        with open(args.json, "w") as f:
            json.dump(document, f, indent=1)
        print(f"rows written to {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
