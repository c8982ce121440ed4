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


def _float_list(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError("expected at least one θ*")
    return values


def _fmt(value, digits=3, unit="") -> str:
    return "-" if value is None else f"{value:.{digits}f}{unit}"


def _improvement(ours, multi) -> str:
    if ours is None or multi is None or ours == 0:
        return "-"
    return f"{100 * (ours - multi) / ours:.1f} %"


def format_table(rows, case: str) -> str:
    """One table in the paper's layout, ours beside the paper's."""
    title = {"ideal": "Table 2 (ideal case)", "noisy": "Table 3 (noisy case: input noise + 1-sample delay)"}[case]
    head = (f"{'':10} {'θ*':>5} | {'RMS':>7} {'paper':>7} | {'improv.':>8} {'paper':>8} | "
            f"{'conv. s':>7} {'paper':>6} | {'switch':>6} {'div':>4}")
    lines = [title, head, "-" * len(head)]
    names = {"multi-amc": "Multi-AMC", "amc": "AMC", "appc": "APPC"}
    by_theta = {}
    for row in rows:
        if row.case == case:
            by_theta.setdefault(row.theta, {})[row.scheme] = row
    for theta, schemes in by_theta.items():
        multi = schemes.get("multi-amc")
        for scheme, row in schemes.items():
            ours_imp = paper_imp = ""
            if scheme != "multi-amc" and multi is not None:
                ours_imp = _improvement(row.rms, multi.rms)
                paper_imp = _improvement(row.paper_rms, multi.paper_rms)
            lines.append(
                f"{names[scheme]:10} {theta:>5g} | {_fmt(row.rms):>7} {_fmt(row.paper_rms):>7} | "
                f"{ours_imp:>8} {paper_imp:>8} | {_fmt(row.convergence_s, 1):>7} {_fmt(row.paper_convergence_s, 1):>6} | "
                f"{_fmt(row.switches, 1):>6} {row.diverged:>4}")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    from multiamc_core.paper import PAPER_THETAS
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(_cli.DEFAULT_CONFIG), help="scenario YAML (default: %(default)s)")
    parser.add_argument("--case", choices=("ideal", "noisy", "both"), default="both", help="default: both")
    parser.add_argument("--thetas", type=_float_list, default=list(PAPER_THETAS),
                        help="comma-separated θ* (default: the paper's 0.05,0.1,0.2,0.3,0.5,1.0,2.0)")
    parser.add_argument("--runs", type=int, default=20, help="runs per θ* (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    parser.add_argument("--schemes", default="multi-amc,amc,appc", help="comma-separated subset of multi-amc,amc,appc")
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
    config = _cli.load_config_or_exit(args.config)
    omega = config.plant.omega
    outside = [t for t in args.thetas if not omega[0] <= t <= omega[1]]
    if outside:
        _cli.fail(f"--thetas: {outside} outside Ω = {list(omega)}")
    _cli.require_verified_bank(config, args.accept_failed_checks)
    if args.json:
        _cli.require_output_file(args.json, "--json")  # before the runs, so their results are never lost
    cases = ["ideal", "noisy"] if args.case == "both" else [args.case]

    from tqdm import tqdm
    from multiamc_core.montecarlo import monte_carlo
    total = len(schemes) * config.steps
    with tqdm(total=total, unit="step", desc=f"{len(cases) * len(args.thetas) * args.runs} runs × {len(schemes)} schemes",
              disable=args.no_progress, file=sys.stderr, leave=False) as bar:
        rows, wall = monte_carlo(config, cases, args.thetas, args.runs, args.seed, schemes, progress=bar.update)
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
