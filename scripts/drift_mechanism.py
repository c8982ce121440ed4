#!/usr/bin/env python3
"""Why Multi-AMC's estimate makes an excursion at every reference step in the noisy case.

Runs one Multi-AMC closed loop (the Monte Carlo's run 0 of the given seed and θ*)
three times on the same configuration: the noisy case as configured (input
noise + the 1-sample unmodeled delay), the noise without the delay
(cases.noisy.input_delay = 0) and the delay without the noise
(cases.noisy.noise_variance = 0). Around the reference steps at 30, 60 and 90 s
it plots θσ, every θ_i, every ε_i·m_s, m_s², n_d, φ and the model error
η = ζ − θ*φ (what the parametric model ζ = θ*φ leaves out), and prints a
per-step summary. The estimator internals come from
``simulate(..., record_internals=True)``.

    .venv/bin/python scripts/drift_mechanism.py --previous          # → docs/figures/drift_mechanism.png
    .venv/bin/python scripts/drift_mechanism.py                     # → docs/figures/drift_remedy.png
    .venv/bin/python scripts/drift_mechanism.py --previous --table  # the excursion against the β band, θ* ≤ 1

``--previous`` runs config/two_cart_robust.yaml as it was before the derived
normalisation (the noisy case with the fixed n_d weight 0 and the forgetting
cost λ = 0.99); without it, the file as it is.

The default --output is the tracked figure of the documented run (the default
--config, --theta, --seed and no --param). Any other run must name its figure
with --output; without it the script refuses (exit 2) before any simulation,
so a tracked figure is never overwritten by another run's.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import _cli

ROOT = _cli.ROOT
DEFAULT_CONFIG = ROOT / "config" / "two_cart_robust.yaml"
DEFAULT_THETA, DEFAULT_SEED = 0.1, 0
STEPS_S = (30.0, 60.0, 90.0)  # the reference's steps inside a 100 s run
BEFORE_S, AFTER_S = 1.0, 7.0  # window around each step
PREVIOUS = {"cases.noisy.normalisation": "fixed", "cases.noisy.signal": "forgetting", "switching.forgetting": 0.99}
RUNS = (("noisy (noise + delay)", {}, "k", "-"),
        ("noise, no delay", {"cases.noisy.input_delay": 0}, "tab:blue", "-"),
        ("delay, no noise", {"cases.noisy.noise_variance": 0.0}, "tab:red", "--"))


def run(config_path, overrides, theta, seed):
    from multiamc_core.montecarlo import run_seed
    from multiamc_core.simulation import simulate
    config = _cli.load_config_or_exit(config_path, overrides)
    _require_scalar(config)
    tr = simulate(config, "multi-amc", [theta], ["noisy"], [run_seed(seed, theta, 0)], record_internals=True)
    for name in ("phi", "estimates"):  # p = 1: drop the parameter axis of φ (B, K, 1) and θ_i (B, K, M, 1)
        tr.internals[name] = tr.internals[name][..., 0]
    return config, tr


def _check_theta(config_path, extra, theta):
    """θ* as the config loader checks scenario.theta (inside Ω, physical); else exit 2 naming --theta."""
    from multiamc_core.config import ConfigError, load_config
    try:
        load_config(config_path, {**extra, "scenario.theta": theta})
    except ConfigError as exc:
        _cli.fail(f"--theta {theta:g}: {exc.rule}" if exc.field == "scenario.theta" else str(exc))


def _output(args) -> str:
    """--output, or the tracked figure of the documented run; any other run without --output exits 2."""
    if args.output is not None:
        return args.output
    changed = [flag for flag, differs in (
        ("--config", Path(args.config).resolve() != DEFAULT_CONFIG.resolve()), ("--theta", args.theta != DEFAULT_THETA),
        ("--seed", args.seed != DEFAULT_SEED), ("--param", bool(args.param))) if differs]
    default = ROOT / "docs" / "figures" / ("drift_mechanism.png" if args.previous else "drift_remedy.png")
    if changed:
        _cli.fail(f"{', '.join(changed)} given without --output: the default {default.relative_to(ROOT)} is the "
                  "documented run's tracked figure; name this run's figure with --output PATH")
    return str(default)


def _require_scalar(config):
    if config.parameter_count != 1:
        _cli.fail(f"{config.source}: this study is of a one-parameter family (p = 1), got p = {config.parameter_count}")


def _amc(config_path, overrides, theta, seed):
    from multiamc_core.montecarlo import run_seed
    from multiamc_core.simulation import simulate
    config = _cli.load_config_or_exit(config_path, overrides)
    return config, simulate(config, "amc", [theta], ["noisy"], [run_seed(seed, theta, 0)])


def band(config, sigma_index):
    """θ interval where β_σ(θ) ≥ 0.95 (on a fine grid)."""
    from multiamc_core.mixer import Mixer
    grid = np.linspace(config.lower[sigma_index, 0], config.upper[sigma_index, 0], 20001)
    w = Mixer(config.lower, config.upper).weights(grid[:, None])[:, sigma_index]
    inside = grid[w >= 0.95]
    return (float(inside.min()), float(inside.max())) if inside.size else (np.nan, np.nan)


def window_axis(t):
    """Map real time to the concatenated windows around the steps (NaN outside)."""
    x = np.full_like(t, np.nan)
    width = BEFORE_S + AFTER_S
    for k, s in enumerate(STEPS_S):
        inside = (t >= s - BEFORE_S) & (t <= s + AFTER_S)
        x[inside] = t[inside] - (s - BEFORE_S) + k * (width + 1.0)
    return x


def summary(label, config, tr, theta):
    i = tr.internals
    t = tr.time
    sigma_final = int(tr.sigma[0, -1])
    lo, hi = band(config, sigma_final)
    m = tr.metrics()
    lines = [f"{label}: convergence {m['convergence_s'][0]:.1f} s, switches {m['switches'][0]:.0f}, final σ = "
             f"{sigma_final + 1}, β_{sigma_final + 1} ≥ 0.95 for θ in [{lo:.4f}, {hi:.4f}]"]
    eta = i["zeta"][0] - theta * i["phi"][0]
    for s in STEPS_S:
        w = (t >= s) & (t <= s + AFTER_S)
        th = tr.theta_sigma[0, w, 0]
        ms = np.sqrt(i["ms2"][0, w])
        crossings = np.flatnonzero(np.diff(np.sign(i["phi"][0, w])) != 0)
        half_period = np.mean(np.diff(crossings)) * tr.sample_time if crossings.size > 2 else np.nan
        omega = np.pi / half_period
        lines.append(
            f"  step {s:4.0f} s: φ oscillates at ω ≈ {omega:.2f} rad/s, where the delay's relative error "
            f"|e^(-jωTs) - 1| = {2 * np.sin(omega * tr.sample_time / 2):.2f}; "
            f"θσ/θ* in [{th.min() / theta:.2f}, {th.max() / theta:.2f}]")
        lines.append(
            f"  step {s:4.0f} s: θσ {tr.theta_sigma[0, t < s, 0][-1]:.4f} before, range [{th.min():.4f}, {th.max():.4f}] "
            f"in {AFTER_S:g} s; max|u| {np.abs(tr.u[0, w]).max():7.1f}; max|φ| {np.abs(i['phi'][0, w]).max():6.3f}; "
            f"max|η| {np.abs(eta[w]).max():.4f}; max|η|/m_s {np.max(np.abs(eta[w]) / ms):.4f}; "
            f"max m_s² {i['ms2'][0, w].max():8.2f}; max n_d {i['nd'][0, w].max():9.3g}; "
            f"max|ε_σ m_s| {np.abs(i['eps_ms'][0, w, sigma_final]).max():.4f}")
    return "\n".join(lines)


def excursion_table(config_path, extra, seed) -> str:
    """Markdown table: per θ*, the final subset's β ≥ 0.95 band against θσ's range after the step at 90 s."""
    from multiamc_core.paper import PAPER_THETAS
    lines = ["| θ* | final σ | β_σ ≥ 0.95 for θ in | θσ after the step at 90 s | max φ² | Γφ²/m_s² at max φ² | "
             "max abs(η)/m_s | conv. s |", "|---|---|---|---|---|---|---|---|"]
    for theta in [t for t in PAPER_THETAS if t <= 1.0]:
        config, tr = run(config_path, extra, theta, seed)
        i, t = tr.internals, tr.time
        sigma = int(tr.sigma[0, -1])
        lo, hi = band(config, sigma)
        w = (t >= 90.0) & (t <= 90.0 + AFTER_S)
        th = tr.theta_sigma[0, w, 0]
        phi2, ms2 = i["phi"][0, w] ** 2, i["ms2"][0, w]
        k = int(np.argmax(phi2))
        eta = np.abs(i["zeta"][0, w] - theta * i["phi"][0, w]) / np.sqrt(ms2)
        lines.append(f"| {theta:g} | {sigma + 1} | [{lo:.4f}, {hi:.4f}] | [{th.min():.4f}, {th.max():.4f}] "
                     f"({th.min() / theta:.2f}–{th.max() / theta:.2f} θ*) | {phi2.max():.2f} "
                     f"| {config.estimator.gain * phi2[k] / ms2[k]:.3f} | {eta.max():.4f} "
                     f"| {tr.metrics()['convergence_s'][0]:.1f} |")
    return "\n".join(lines)


def plot(results, theta, output, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = ["θσ", "every θ_i", "ε_i·m_s", "m_s²", "n_d", "φ and η = ζ − θ*φ"]
    fig, axes = plt.subplots(len(rows), len(results), figsize=(6.0 * len(results), 14), sharex=True, squeeze=False)
    width = BEFORE_S + AFTER_S
    for col, (label, config, tr, colour, style) in enumerate(results):
        i = tr.internals
        x = window_axis(tr.time)
        sigma_final = int(tr.sigma[0, -1])
        lo, hi = band(config, sigma_final)
        ax = axes[0, col]
        ax.plot(x, tr.theta_sigma[0, :, 0], color=colour, ls=style, lw=1.4)
        ax.axhline(theta, color="0.4", lw=0.8, ls=":")
        ax.axhspan(lo, hi, color="tab:green", alpha=0.12, lw=0)
        for j, edge in enumerate(config.lower[:, 0]):
            if lo < edge < 2 * hi and j != sigma_final:
                ax.axhline(edge, color="tab:orange", lw=0.8, ls="--")
        ax.set_title(f"{label}\nconv. {tr.metrics()['convergence_s'][0]:.1f} s (green: β_{sigma_final + 1} ≥ 0.95; "
                     f"orange: next subset's lower edge)", fontsize=9)
        ax = axes[1, col]
        for j in range(config.bank.size):
            ax.plot(x, i["estimates"][0, :, j], lw=1.0, label=f"θ_{j + 1}")
        ax.axhline(theta, color="0.4", lw=0.8, ls=":")
        ax.set_yscale("log")
        ax = axes[2, col]
        for j in range(config.bank.size):
            ax.plot(x, i["eps_ms"][0, :, j], lw=0.9, label=f"ε_{j + 1}m_s")
        ax.set_ylim(-0.12, 0.12)
        axes[3, col].semilogy(x, i["ms2"][0], color=colour, ls=style, lw=1.0)
        axes[4, col].semilogy(x, np.maximum(i["nd"][0], 1e-6), color=colour, ls=style, lw=1.0)
        ax = axes[5, col]
        ax.plot(x, i["phi"][0], color="0.5", lw=1.0, label="φ")
        ax.plot(x, 10 * (i["zeta"][0] - theta * i["phi"][0]), color="tab:purple", lw=1.0, label="10·η")
        ax.set_ylim(-6, 6)
    for r, name in enumerate(rows):
        axes[r, 0].set_ylabel(name)
    axes[1, -1].legend(fontsize=7, ncol=2, loc="upper right")
    axes[2, -1].legend(fontsize=7, ncol=2, loc="upper right")
    axes[5, -1].legend(fontsize=8, loc="upper right")
    ticks, labels = [], []
    for k, s in enumerate(STEPS_S):
        base = k * (width + 1.0)
        for rel in (0.0, BEFORE_S, BEFORE_S + 3, width):
            ticks.append(base + rel)
            labels.append(f"{s - BEFORE_S + rel:g}")
    for ax in axes.ravel():
        for k in range(len(STEPS_S)):
            ax.axvline(k * (width + 1.0) + BEFORE_S, color="0.7", lw=0.6)
            if k:
                ax.axvspan(k * (width + 1.0) - 1.0, k * (width + 1.0), color="0.9", lw=0)
        ax.set_xticks(ticks)
        ax.set_xticklabels(labels, fontsize=7)
        ax.grid(alpha=0.25)
    for ax in axes[-1]:
        ax.set_xlabel("t (s), windows around the reference steps at 30, 60, 90 s")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    try:
        _cli.save_figure(fig, output, "--output", dpi=80)
    except _cli.OutputWriteError as exc:
        _cli.fail(str(exc), code=1)
    finally:
        plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(DEFAULT_CONFIG), help="(default: %(default)s)")
    parser.add_argument("--theta", type=float, default=DEFAULT_THETA,
                        help=f"true stiffness θ*, inside the file's Ω (default {DEFAULT_THETA:g})")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED,
                        help=f"Monte Carlo seed; run 0 of it is used (default {DEFAULT_SEED})")
    parser.add_argument("--param", action="append", default=[], metavar="NAME:=VALUE",
                        help="extra override applied to all three runs (repeatable)")
    parser.add_argument("--previous", action="store_true",
                        help="the robust file before the derived normalisation (fixed n_d weight, forgetting λ = 0.99)")
    parser.add_argument("--output", default=None,
                        help="figure; its suffix picks the format (none means .png). Default, for the documented "
                             "run only (default --config, --theta and --seed, no --param): the tracked "
                             "docs/figures/drift_mechanism.png with --previous, else drift_remedy.png; any other "
                             "run needs --output")
    parser.add_argument("--table", action="store_true",
                        help="no figure: per θ* ≤ 1 of the paper, the noisy run's excursion after the step at 90 s")
    args = parser.parse_args(argv)
    if args.seed < 0:
        _cli.fail("--seed must be >= 0")
    extra = _cli.param_overrides(args.param)
    if args.previous:
        extra = {**PREVIOUS, **extra}
    _require_scalar(_cli.load_config_or_exit(args.config, extra))  # --config and --param: one line, exit 2
    if args.table:
        print(excursion_table(args.config, extra, args.seed))
        return 0
    _check_theta(args.config, extra, args.theta)
    output = _cli.require_output_file(_cli.figure_path(_output(args), "--output"), "--output")  # before the runs
    results = []
    for label, overrides, colour, style in RUNS:
        config, tr = run(args.config, {**extra, **overrides}, args.theta, args.seed)
        results.append((label, config, tr, colour, style))
        print(summary(label, config, tr, args.theta))
    config, amc = _amc(args.config, {**extra, **RUNS[0][1]}, args.theta, args.seed)
    multi = results[0][2]
    before = int(round(STEPS_S[-1] / multi.sample_time)) - 1
    print(f"AMC on the first run's data: θ̂({before * multi.sample_time:g} s) = {amc.theta_sigma[0, before, 0]:.4f} "
          f"(Multi-AMC θσ = {multi.theta_sigma[0, before, 0]:.4f}), convergence {amc.metrics()['convergence_s'][0]:.1f} s")
    name = Path(args.config).name + (" as before the derived normalisation" if args.previous else "") + "".join(
        f", {k} = {v}" for k, v in extra.items() if not (args.previous and k in PREVIOUS))
    plot(results, args.theta, output,
         f"Multi-AMC, {name}, θ* = {args.theta:g}, Monte Carlo seed {args.seed} run 0")
    print(f"figure written to {output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
