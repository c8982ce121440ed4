#!/usr/bin/env python3
"""Monte Carlo of the paper's Tables 2 (ideal) and 3 (noisy): all schemes, θ*, seeded.

Prints each table in the paper's layout with the paper's numbers beside ours
(RMS of y - y_m over the first 50 s, Multi-AMC's improvement, convergence time
to the final controller) and the divergence counts. The same seed gives the
same output.
"""
from __future__ import annotations

if __name__ == "__main__":  # first of all: Ctrl-C/SIGTERM at any moment exit 130/143, one line, no traceback
    import _venv
    _venv.use_project_python()  # ./scripts/x.py started with a python3 without the project's packages
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("monte_carlo.py")

import argparse
import json
import os
import platform
import sys

import _cli
import numpy as np


def _fmt(value, digits=3, unit="") -> str:
    return "-" if value is None else f"{value:.{digits}f}{unit}"


def _interval(ci, digits=3) -> str:
    return "" if ci is None else f"[{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"


def _inside(value, ci) -> str:
    """Does the paper's value lie inside our interval? ('' where either is missing)."""
    if value is None or ci is None:
        return ""
    return "yes" if ci[0] <= value <= ci[1] else "no"


def _improvement(ours, multi) -> str:
    if ours is None or multi is None or ours == 0:
        return "-"
    return f"{100 * (ours - multi) / ours:.1f} %"


def _theta_cell(theta, width: int) -> str:
    if len(theta) == 1:
        return f"{theta[0]:>{width}g}"
    return f"{'(' + ', '.join(f'{v:g}' for v in theta) + ')':>{width}}"


def identical_cases(rows, runs: int) -> list[str]:
    """The cases in which every row with two or more runs that did not diverge gave them all the same RMS (no
    randomness: a plant that starts at rest, with no noise)."""
    if runs < 2:
        return []
    out = []
    for case in dict.fromkeys(r.case for r in rows):
        finite = [[v for v in r.rms_runs if v is not None] for r in rows if r.case == case]
        decided = [values for values in finite if len(values) >= 2]  # a row with fewer than two runs says nothing
        if decided and all(len(set(values)) == 1 for values in decided):
            out.append(case)
    return out


def format_table(rows, case: str) -> str:
    """One table in the paper's layout, ours (mean and 95 % t-interval) beside the paper's (θ* a tuple when p >= 2).

    The "in" columns say whether the paper's mean lies inside our interval.
    """
    title = {"ideal": "Table 2 (ideal case)", "noisy": "Table 3 (noisy case: input noise + 1-sample delay)"}[case]
    width = max([5] + [len(_theta_cell(r.theta, 0)) for r in rows])
    head = (f"{'':10} {'θ*':>{width}} | {'RMS':>7} {'95 % CI':>16} {'paper':>7} {'in':>3} | {'improv.':>8} {'paper':>8} | "
            f"{'conv. s':>7} {'95 % CI':>12} {'paper':>6} {'in':>3} | {'switch':>6} {'div':>4}")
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
                f"{names[scheme]:10} {theta} | {_fmt(row.rms):>7} {_interval(row.rms_ci95):>16} {_fmt(row.paper_rms):>7} "
                f"{_inside(row.paper_rms, row.rms_ci95):>3} | {ours_imp:>8} {paper_imp:>8} | "
                f"{_fmt(row.convergence_s, 1):>7} {_interval(row.convergence_ci95, 1):>12} "
                f"{_fmt(row.paper_convergence_s, 1):>6} {_inside(row.paper_convergence_s, row.convergence_ci95):>3} | "
                f"{_fmt(row.switches, 1):>6} {row.diverged:>4}")
        lines.append("")
    return "\n".join(lines)


def memory_estimate(runs_total: int, schemes: int, chunk: int, steps: int, candidates: int) -> int:
    """Bytes the Monte Carlo holds at its peak: each run's metrics and row values, plus one chunk's state."""
    per_run = schemes * (4 * 8 + 2 * 32)  # four metrics per scheme, two per-run lists of Python floats
    per_chunk_run = 8 * (64 + 16 * candidates)  # filters, estimators and candidates of one run in a chunk
    return runs_total * per_run + min(chunk, runs_total) * per_chunk_run + steps * 8


def available_memory() -> int | None:
    """MemAvailable of /proc/meminfo in bytes (None where unknown)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def axis_labels(config) -> tuple[str, str]:
    """(x, y) labels of the spread figure: θ* in the parameters' units and the RMS in the output's, where the
    file gives them (Config.parameter_units, Config.output_unit; "" is none)."""
    units = config.parameter_units
    theta = (f"θ* ({units[0]})" if units[0] else "θ*") if len(units) == 1 else (
        f"θ* ({', '.join(units)})" if all(units) else "θ*")
    rms = f"RMS of y - y_m ({config.output_unit})" if config.output_unit else "RMS of y - y_m"
    return theta, f"{rms}, first 50 s (per run)"


def draw_spread(rows, case: str, path, config) -> None:
    """Each run's RMS per θ* and scheme (a strip plot over a box plot), so the spread behind each mean shows.

    The axes carry the config's units; a failed write raises OutputWriteError (one line, nothing half-written)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = {"multi-amc": "Multi-AMC", "amc": "AMC", "appc": "APPC"}
    colours = {"multi-amc": "tab:blue", "amc": "tab:orange", "appc": "tab:green"}
    picked = [r for r in rows if r.case == case]
    thetas = list(dict.fromkeys(_theta_cell(r.theta, 0) for r in picked))
    schemes = list(dict.fromkeys(r.scheme for r in picked))
    fig, ax = plt.subplots(figsize=(max(6, 1.3 * len(thetas)), 4.2))
    width = 0.8 / len(schemes)
    rng = np.random.default_rng(0)
    for j, scheme in enumerate(schemes):
        for i, theta in enumerate(thetas):
            row = next(r for r in picked if r.scheme == scheme and _theta_cell(r.theta, 0) == theta)
            values = np.array([v for v in row.rms_runs if v is not None])
            x = i + (j - (len(schemes) - 1) / 2) * width
            if values.size:
                ax.boxplot(values, positions=[x], widths=width * 0.8, showfliers=False,
                           medianprops={"color": colours[scheme]}, whiskerprops={"color": "0.6"},
                           boxprops={"color": "0.6"}, capprops={"color": "0.6"})
                ax.scatter(x + rng.uniform(-width / 4, width / 4, values.size), values, s=9, alpha=0.7,
                           color=colours[scheme], label=names[scheme] if i == 0 else None, zorder=3)
            if row.rms_ci95 is not None:
                ax.plot([x, x], row.rms_ci95, color="black", lw=2, zorder=4)
    ax.set_xticks(range(len(thetas)), thetas)
    ax.set_yscale("log")
    xlabel, ylabel = axis_labels(config)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(f"{'Ideal' if case == 'ideal' else 'Noisy'} case: each run's RMS (dots), box, and the mean's "
                 "95 % interval (black)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    try:
        _cli.save_figure(fig, path, "--figure", dpi=110)
    finally:
        plt.close(fig)


def main(argv=None) -> int:
    from multiamc_core.family import format_box
    from multiamc_core.paper import PAPER_THETAS
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(_cli.DEFAULT_CONFIG), help="scenario YAML (default: %(default)s)")
    parser.add_argument("--case", choices=("ideal", "noisy", "both"), default="both", help="default: both")
    parser.add_argument("--thetas", default=None,
                        help="θ* grid: comma-separated numbers for one parameter (0.05,0.1); for p >= 2 points "
                             "separated by ';', components by ',' (\"0.6,0.3;1.5,0.7\"). Default: the file's "
                             "monte_carlo.thetas, else the paper's 0.05,0.1,0.2,0.3,0.5,1.0,2.0 (p = 1)")
    parser.add_argument("--runs", type=int, default=20, help="runs per θ* (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    parser.add_argument("--schemes", default="multi-amc,amc,appc", help="comma-separated subset of multi-amc,amc,appc")
    parser.add_argument("--param", action="append", default=[], metavar="NAME:=VALUE",
                        help="override any field of the file, e.g. estimator.gain:=0.5 (repeatable)")
    parser.add_argument("--json", metavar="PATH", help="write the rows as JSON")
    parser.add_argument("--figure", metavar="PATH",
                        help="draw each run's RMS per θ* and scheme, one figure per case: PATH itself for one case, "
                             "PATH with _ideal/_noisy before the file name's suffix when both cases run; the "
                             "suffix picks the format (.png, .svg, .pdf, ...; none means .png)")
    parser.add_argument("--chunk", type=int, default=None,
                        help="runs simulated together (default 4096; memory grows with it, the numbers do not change)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--accept-failed-checks", action="store_true",
                        help="run even if the bank fails the start-up check (the proofs of scripts/verify_bank.py, without its grids)")
    args = parser.parse_args(argv)
    if args.runs < 1:
        _cli.fail("--runs must be >= 1")
    if args.seed < 0:
        _cli.fail("--seed must be >= 0")
    if args.chunk is not None and args.chunk < 1:
        _cli.fail("--chunk must be >= 1")
    schemes = [s.strip() for s in args.schemes.split(",") if s.strip()]
    bad = [s for s in schemes if s not in ("multi-amc", "amc", "appc")]
    if bad or not schemes:
        _cli.fail(f"--schemes: unknown scheme(s) {', '.join(bad) or '(none given)'}")
    if len(set(schemes)) < len(schemes):
        _cli.fail(f"--schemes {args.schemes}: a scheme named twice")
    config = _cli.load_config_or_exit(args.config, _cli.param_overrides(args.param))
    p, family = config.parameter_count, config.family
    if args.thetas is not None:
        thetas = _cli.parse_points(args.thetas, p, "--thetas")
        _check_theta_items(args.thetas, thetas, p)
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
    figures = _figure_paths(args.figure, cases)  # the suffix checked before the runs
    for path in figures.values():
        _cli.require_output_file(path, "--figure")

    from tqdm import tqdm
    from multiamc_core.design import SingularDesignError
    from multiamc_core.montecarlo import DEFAULT_CHUNK, monte_carlo
    chunk = args.chunk or DEFAULT_CHUNK
    runs_total = len(cases) * len(thetas) * args.runs
    need, have = memory_estimate(runs_total, len(schemes), chunk, config.steps, config.bank.size), available_memory()
    if have is not None and need > have // 2:
        _cli.fail(f"{runs_total} runs per scheme need about {need / 2**30:.1f} GiB, more than half of the "
                  f"{have / 2**30:.1f} GiB available: use fewer --runs or θ*")
    total = len(schemes) * config.steps * runs_total
    with tqdm(total=total, unit="run-step", unit_scale=True, desc=f"{runs_total} runs × {len(schemes)} schemes",
              disable=args.no_progress, file=sys.stderr, leave=False) as bar:
        try:
            rows, wall = monte_carlo(config, cases, thetas, args.runs, args.seed, schemes, progress=bar.update,
                                     chunk=chunk)
        except SingularDesignError as exc:
            _cli.fail(f"{config.source}: APPC: {exc}")
    print(f"Monte Carlo: {config.source}, {args.runs} runs per θ*, seed {args.seed}, {wall:.2f} s wall")
    for case in cases:
        print()
        print(format_table(rows, case))
    diverged = sum(r.diverged for r in rows)
    print(f"diverged runs: {diverged} of {len(rows) * args.runs}")
    print("95 % CI: Student-t interval of the mean over the runs that did not diverge, its lower end clipped at 0 "
          "(an RMS or a time is never negative) and a convergence time's upper end at the run's length (a run that "
          "never settles counts it); 'in': the paper's mean lies inside it")
    alike = identical_cases(rows, args.runs)
    if alike:
        print(f"the {' and '.join(alike)} case{'s' if len(alike) > 1 else ''}: every run of a row is the same run "
              f"(nothing in it is random for this plant, e.g. one that starts at rest, with no noise), so its "
              f"interval has no width")
    sys.stdout.flush()
    status = 0
    if args.json:
        document = {"config": config.source, "seed": args.seed, "runs": args.runs, "wall_s": wall,
                    "machine": platform.machine(), "confidence_interval": "student-t, 95 %",
                    "rows": [r.as_dict() for r in rows]}
        status |= _write(args.json, json.dumps(document, indent=1), "--json")
    for case, path in figures.items():
        try:
            draw_spread(rows, case, path, config)
            print(f"figure written to {path}", file=sys.stderr)
        except _cli.OutputWriteError as exc:
            print(f"error: {exc} (the tables above are complete)", file=sys.stderr)
            status = 1
    return status


def _check_theta_items(text: str, thetas, p: int) -> None:
    """Refuse an empty item of ``--thetas`` (``0.1,,0.2``, a trailing comma) and a θ* given twice."""
    items = text.replace(";", ",").split(",") if p == 1 else [c for point in text.split(";") for c in point.split(",")]
    if any(not item.strip() for item in items):
        _cli.fail(f"--thetas {text}: an empty item (two separators in a row, or one at an end)")
    seen = set()
    for theta in thetas:
        key = tuple(np.atleast_1d(theta).tolist())
        if key in seen:
            _cli.fail(f"--thetas {text}: θ* = {_cli.theta_text(theta)} is given twice")
        seen.add(key)


def _figure_paths(figure, cases) -> dict:
    """Case -> file of ``--figure``: PATH for one case, ROOT_ideal.EXT and ROOT_noisy.EXT for both (ROOT.EXT the
    file name's split; no suffix means .png, as matplotlib names the file). An unsupported suffix exits 2."""
    if not figure:
        return {}
    path = _cli.figure_path(figure, "--figure")
    if len(cases) == 1:
        return {cases[0]: path}
    root, ext = os.path.splitext(path)
    return {case: f"{root}_{case}{ext}" for case in cases}


def _write(path: str, text: str, flag: str) -> int:
    """Write a results file; on a write error say so in one line (the partial file is removed) and return 1."""
    from multiamc_bag.outputs import OutputWriteError, write_output
    try:
        write_output(path, text, flag)
    except _cli.OutputWriteError as exc:
        print(f"error: {exc} (the tables above are complete)", file=sys.stderr)
        return 1
    print(f"rows written to {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
