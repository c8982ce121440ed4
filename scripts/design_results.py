#!/usr/bin/env python3
"""Results of a designed bank: the Theorem 2 check, a Γ sweep, and (p = 1) the pole/first-transient trade-off.

- Theorem 2: ideal case, --long s runs, the RMS of y - y_m over the last 15 s
  at each level of the square wave (the worse of the two, worst run) relative to
  the reference amplitude, per θ* of the file's grid and scheme.
- Γ sweep: the file's Γ times each factor of a log grid (--factors), the same for
  every scheme; Monte Carlo (ideal, --runs runs, seed 0, RMS over the first 50 s);
  a plot of each scheme's RMS (mean over θ*) and Multi-AMC's wins against the factor.
- --tradeoff: for each design pole of the scalar file, the candidates the designer
  needs at --margin and the Monte Carlo RMS of every scheme, plotted.

- --transient THETA: the first 15 s of one run (seed 0) of each scheme at that θ*:
  y - y_m, u and Multi-AMC's σ (the first-transient mechanism).

Writes OUT.md (tables) and OUT_gain.png (and OUT_tradeoff.png, OUT_transient.png).
"""
from __future__ import annotations

if __name__ == "__main__":  # first of all: Ctrl-C/SIGTERM at any moment exit 130/143, one line, no traceback
    import _venv
    _venv.use_project_python()  # ./scripts/x.py started with a python3 without the project's packages
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("design_results.py")

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import _cli
import numpy as np

SCHEMES = ("multi-amc", "amc", "appc")
TAIL_S = 15.0


def settled_windows(y_ref, tail: int) -> list[slice]:
    """The last ``tail`` samples of the last stretch at each level of the square wave: where y has settled on
    the high level and on the low one (one level's tail alone would not see an offset at the other: at the end of
    a 300 s run of a 60 s period starting high, y_m = 0)."""
    windows = []
    for level in np.unique(y_ref):
        end = int(np.flatnonzero(y_ref == level)[-1]) + 1
        windows.append(slice(max(end - tail, 0), end))
    return windows


def theorem2(config, thetas, runs: int, duration: float) -> list[tuple]:
    """(θ*, scheme, worst tail RMS / amplitude, diverged runs) for the ideal case."""
    from dataclasses import replace
    from multiamc_core.simulation import simulate
    long = replace(config, duration=duration)
    amplitude = abs(config.reference_high - config.reference_low)
    tail = int(round(TAIL_S / config.sample_time))
    rows = []
    for scheme in SCHEMES:
        points = np.repeat(config.points(thetas), runs, axis=0)
        seeds = [1000 * k + r for k in range(len(thetas)) for r in range(runs)]
        tr = simulate(long, scheme, points, ["ideal"] * len(points), seeds)
        err = np.max([np.sqrt(np.mean((tr.y[:, w] - tr.y_ref[:, w]) ** 2, axis=1)) for w in settled_windows(
            tr.y_ref[0], tail)], axis=0) / amplitude
        for k, theta in enumerate(thetas):
            chunk = slice(k * runs, (k + 1) * runs)
            rows.append((theta, scheme, float(np.max(err[chunk])), int(np.sum(tr.diverged[chunk]))))
    return rows


def sweep(config_path: str, thetas, factors, runs: int) -> dict:
    """factor -> {scheme: [mean RMS per θ*]} (None for a θ* where every run diverged) and divergences."""
    from multiamc_core.config import load_config
    from multiamc_core.family import point_value
    from multiamc_core.montecarlo import monte_carlo
    base = np.atleast_1d(load_config(config_path).estimator.gain)
    out = {}
    for factor in factors:
        config = load_config(config_path, {"estimator.gain": point_value(base * factor)})
        rows, _ = monte_carlo(config, ["ideal"], thetas, runs, 0, SCHEMES)
        out[factor] = {s: [r.rms for r in rows if r.scheme == s] for s in SCHEMES}
        out[factor]["diverged"] = {s: sum(r.diverged for r in rows if r.scheme == s) for s in SCHEMES}
        print(f"Γ × {factor:g}: done", file=sys.stderr)
    return out


def wins(table: dict) -> int:
    """θ* at which Multi-AMC's RMS is below both AMC's and APPC's."""
    return sum(1 for m, a, b in zip(table["multi-amc"], table["amc"], table["appc"])
               if m is not None and (a is None or m < a) and (b is None or m < b))


def theorem2_table(config, thetas, runs: int, long: float) -> list[str]:
    """The Theorem 2 section of the report."""
    lines = [f"## Theorem 2: ideal case, {long:g} s runs, RMS of y - y_m over the last {TAIL_S:g} s at each level "
             f"of y_m (the worse, worst of {runs} runs) / amplitude", "",
             "| θ* | " + " | ".join(SCHEMES) + " |", "|---|" + "---|" * len(SCHEMES)]
    rows = theorem2(config, thetas, runs, long)
    for theta in thetas:
        cells = [f"{e:.2e}" + (f" ({d} div.)" if d else "") for t, s, e, d in rows if t == theta]
        lines.append(f"| {_cli.theta_text(theta)} | " + " | ".join(cells) + " |")
    worst = max(e for *_, e, _ in rows)
    return lines + ["", f"Worst: {worst:.2e} (the goal is < 1e-3).", ""]


def sweep_table(args, config, thetas, factors, plt) -> list[str]:
    """The Γ sweep section of the report and its figure."""
    lines = []
    table = sweep(args.config, thetas, factors, args.runs)
    gain = np.atleast_1d(config.estimator.gain)
    lines += [f"## Γ sweep: Γ = factor × {_cli.theta_text(gain)}, ideal, {args.runs} runs, seed 0 (RMS over the first 50 s)",
              "", "| factor | " + " | ".join(f"{s} mean RMS" for s in SCHEMES) + " | Multi-AMC below both | diverged |",
              "|---|" + "---|" * (len(SCHEMES) + 2)]
    means = {s: [] for s in SCHEMES}
    for factor in factors:
        row = table[factor]
        for s in SCHEMES:
            values = [v for v in row[s] if v is not None]
            means[s].append(float(np.mean(values)) if values else np.nan)
        lines.append(f"| {factor:g} | " + " | ".join(f"{means[s][-1]:.3f}" for s in SCHEMES)
                     + f" | {wins(row)} of {len(thetas)} | " + ", ".join(f"{s} {row['diverged'][s]}" for s in SCHEMES) + " |")
    lines += ["", "Per θ* at factor 1 (the designer's Γ):", "", "| θ* | " + " | ".join(SCHEMES) + " |",
              "|---|" + "---|" * len(SCHEMES)]
    one = table[min(factors, key=lambda f: abs(np.log(f)))]
    for k, theta in enumerate(thetas):
        lines.append(f"| {_cli.theta_text(theta)} | " + " | ".join(
            "div." if one[s][k] is None else f"{one[s][k]:.3f}" for s in SCHEMES) + " |")
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    for s in SCHEMES:
        ax.semilogx(factors, means[s], "o-", label=s)
    ax.set_xlabel("Γ / designer's Γ")
    ax.set_ylabel("RMS of y - y_m, first 50 s (mean over θ*)")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    bx.semilogx(factors, [wins(table[f]) for f in factors], "s-k")
    bx.set_xlabel("Γ / designer's Γ")
    bx.set_ylabel(f"θ* where Multi-AMC beats both (of {len(thetas)})")
    bx.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"{args.config}: the same Γ for every scheme")
    fig.tight_layout()
    fig.savefig(f"{args.out}_gain.png", dpi=90)
    return lines + ["", f"Figure: {Path(args.out).name}_gain.png", ""]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("config", help="a designed scenario file")
    parser.add_argument("--out", required=True, help="prefix of the outputs (OUT.md, OUT_gain.png, ...)")
    parser.add_argument("--runs", type=int, default=20, help="runs per θ* (default 20)")
    parser.add_argument("--long", type=float, default=300.0,
                        help="length of the Theorem 2 runs, s (default 300; 0: no Theorem 2 check)")
    parser.add_argument("--factors", default="0.1,0.316,1,3.16,10", help="Γ factors (default 0.1,0.316,1,3.16,10; '': no sweep)")
    parser.add_argument("--tradeoff", default=None, metavar="POLES", help="p = 1: comma-separated design poles")
    parser.add_argument("--margin", type=float, default=0.95, help="--tradeoff: the designer's margin (default 0.95)")
    parser.add_argument("--transient", default=None, metavar="THETA", help="a θ* (comma-separated components)")
    args = parser.parse_args(argv)
    try:
        factors = [float(v) for v in args.factors.split(",") if v.strip()]
    except ValueError:
        _cli.fail(f"--factors: expected comma-separated numbers, got {args.factors!r}")
    config = _cli.load_config_or_exit(args.config)
    if config.monte_carlo_thetas is None:
        _cli.fail(f"{config.source} names no monte_carlo.thetas")
    from multiamc_core.family import point_value
    p = config.parameter_count
    if args.tradeoff and p != 1:
        _cli.fail(f"--tradeoff: the pole trade-off is for a one-parameter file; {args.config} has p = {p}")
    if args.long <= 0 and not factors and not args.tradeoff and not args.transient:
        _cli.fail("nothing to do: --long 0, no --factors, no --tradeoff and no --transient")
    thetas = [point_value(theta) for theta in config.monte_carlo_thetas]  # as the tables show them
    md = Path(f"{args.out}.md")
    _cli.require_output_file(md, "--out")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = [f"# Results of {args.config}", "",
             f"Command: `scripts/design_results.py {args.config} --out {args.out} --runs {args.runs} --long {args.long:g} "
             f"--factors '{args.factors}'" + (f" --tradeoff {args.tradeoff}" if args.tradeoff else "")
             + (f" --transient {args.transient}" if args.transient else "") + "`", "",
             ]
    if args.long > 0:
        lines += theorem2_table(config, thetas, args.runs, args.long)
    if factors:
        lines += sweep_table(args, config, thetas, factors, plt)
    if args.transient:
        lines += _transient(config, _cli.parse_points(args.transient, p, "--transient")[0], args.out, plt)
    if args.tradeoff:
        lines += _tradeoff(args, [float(v) for v in args.tradeoff.split(",")], plt)
    md.write_text("\n".join(lines) + "\n")
    print(f"wrote {md}")
    return 0


def _transient(config, theta, out: str, plt) -> list[str]:
    """y - y_m, u and σ over the first 15 s of one ideal run (seed 0) of each scheme at θ*."""
    from multiamc_core.simulation import simulate
    steps = int(round(15.0 / config.sample_time))
    time = np.arange(steps + 1)[:steps] * config.sample_time
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    lines = [f"## First transient at θ* = {_cli.theta_text(theta)} (ideal, seed 0)", "",
             "| scheme | max abs(y - y_m), first 15 s | max abs(u) | RMS over the first 50 s |", "|---|---|---|---|"]
    for scheme in SCHEMES:
        tr = simulate(config, scheme, config.points([theta]), ["ideal"], [0])
        err, u = (tr.y[0] - tr.y_ref[0])[:steps], tr.u[0][:steps]
        axes[0].plot(time, err, label=scheme)
        axes[1].plot(time, u, label=scheme)
        if scheme == "multi-amc":
            axes[2].step(time, tr.sigma[0][:steps] + 1, where="post", label=f"{scheme}: σ")
        rms = float(np.sqrt(np.mean((tr.y[0] - tr.y_ref[0])[:int(round(50 / config.sample_time))] ** 2)))
        lines.append(f"| {scheme} | {np.max(np.abs(err)):.3f} | {np.max(np.abs(u)):.3f} | {rms:.3f} |")
    axes[0].set_ylabel(f"y - y_m ({config.output_unit})" if config.output_unit else "y - y_m")
    axes[1].set_ylabel("u (N)")
    axes[2].set_ylabel("σ (1-based)")
    axes[2].set_xlabel("t (s)")
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{config.source}: θ* = {_cli.theta_text(theta)}")
    fig.tight_layout()
    fig.savefig(f"{out}_transient.png", dpi=90)
    return lines + ["", f"Figure: {Path(out).name}_transient.png", ""]


def _tradeoff(args, poles, plt) -> list[str]:
    """For each pole: candidates needed at the margin and each scheme's Monte Carlo RMS (worst over θ*)."""
    from multiamc_core.config import load_config
    from multiamc_core.montecarlo import monte_carlo
    root = Path(__file__).resolve().parent
    counts, worst = [], {s: [] for s in SCHEMES}
    lines = [f"## Pole / first-transient trade-off (designer at margin {args.margin:g}, ideal, {args.runs} runs)", "",
             "| pole | candidates | " + " | ".join(f"{s} worst RMS" for s in SCHEMES) + " |",
             "|---|---|" + "---|" * len(SCHEMES)]
    with tempfile.TemporaryDirectory() as folder:
        for pole in poles:
            out = Path(folder) / f"pole{pole}.yaml"
            done = subprocess.run([sys.executable, str(root / "design_bank.py"), args.config, "--margin",
                                   f"{args.margin:g}", "--pole", f"{pole:g}", "--candidates-max", "40", "--out", str(out)],
                                  capture_output=True, text=True)
            if done.returncode != 0:
                reason = done.stderr.strip().splitlines()[-1].replace("|", "\\|")  # a table cell
                lines.append(f"| {pole:g} | (no design: {reason}) |")
                continue
            config = load_config(out)
            thetas = config.monte_carlo_thetas[:, 0].tolist()
            rows, _ = monte_carlo(config, ["ideal"], thetas, args.runs, 0, SCHEMES)
            counts.append((pole, config.bank.size))
            for s in SCHEMES:
                values = [r.rms for r in rows if r.scheme == s and r.rms is not None]
                worst[s].append(max(values) if values else np.nan)
            lines.append(f"| {pole:g} | {config.bank.size} | " + " | ".join(f"{worst[s][-1]:.3f}" for s in SCHEMES) + " |")
    fig, ax = plt.subplots(figsize=(6, 4))
    xs = [c[0] for c in counts]
    for s in SCHEMES:
        ax.plot(xs, worst[s], "o-", label=f"{s}: worst RMS over θ*")
    ax.set_xlabel("design pole")
    ax.set_ylabel("RMS of y - y_m, first 50 s")
    twin = ax.twinx()
    twin.plot(xs, [c[1] for c in counts], "s--k", label="candidates")
    twin.set_ylabel(f"candidates certified at {args.margin:g}")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{args.out}_tradeoff.png", dpi=90)
    return lines + ["", f"Figure: {Path(args.out).name}_tradeoff.png", ""]


if __name__ == "__main__":
    raise SystemExit(main())
