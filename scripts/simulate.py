#!/usr/bin/env python3
"""One in-process closed-loop run of Multi-AMC, AMC or APPC; prints its metrics.

The same core objects run inside the graph's nodes, so for the same
configuration and seed this run is what the graph must reproduce.
"""
from __future__ import annotations

if __name__ == "__main__":  # first of all: Ctrl-C/SIGTERM at any moment exit 130/143, one line, no traceback
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("simulate.py")

import argparse
import csv
import sys

import _cli


def _theta_arg(text: str):
    """``--theta``: a float for one component, a list of floats for several."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or comma-separated numbers, got {text!r}") from None
    return values[0] if len(values) == 1 else values


def scenario_parser(description: str) -> argparse.ArgumentParser:
    """Flags shared by simulate.py and run_graph.py (a scenario on top of a config file)."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(_cli.DEFAULT_CONFIG), help="scenario YAML (default: %(default)s)")
    parser.add_argument("--scheme", choices=("multi-amc", "amc", "appc"), help="control scheme (default: the file's)")
    parser.add_argument("--theta", type=_theta_arg,
                        help="true parameter θ*: a number, or for p >= 2 comma-separated components in the order "
                             "of the config's parameters, e.g. 0.8,1.2 (default: the file's)")
    parser.add_argument("--case", choices=("ideal", "noisy"), help="ideal, or input noise + 1-sample delay")
    parser.add_argument("--seed", type=int, help="seed of the initial state and the noise (default: the file's)")
    parser.add_argument("--duration", type=float, help="run length in seconds (default: the file's)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME:=VALUE",
                        help="override any field of the file, e.g. sample_time:=0.05 (repeatable)")
    parser.add_argument("--accept-failed-checks", action="store_true",
                        help="run even if the bank fails scripts/verify_bank.py")
    return parser


def scenario_overrides(args) -> dict:
    """Configuration overrides from the scenario flags that were given."""
    overrides = _cli.param_overrides(args.param)
    names = {"scheme": "scenario.scheme", "theta": "scenario.theta", "case": "scenario.case",
             "seed": "scenario.seed", "duration": "scenario.duration"}
    overrides.update({field: getattr(args, flag) for flag, field in names.items() if getattr(args, flag) is not None})
    return overrides


def format_metrics(config, metrics: dict) -> str:
    """One-screen summary of a run's metrics.

    For p = 1 θ* carries its unit and θσ is one number; for p ≥ 2 both are
    tuples in the order of the config's parameters, named (with their units)
    on a line of their own.
    """
    def show(value, unit=""):
        return "n/a" if value is None or value != value else f"{value:.4g}{unit}"
    final = metrics.get("final_theta_sigma")
    final = "(" + ", ".join(show(v) for v in final) + ")" if isinstance(final, (list, tuple)) else show(final)
    lines = [
        f"scheme {config.scheme}, θ* = {_theta(config)}, case {config.case}, seed {config.seed}, "
        f"{config.steps} steps of {config.sample_time:g} s",
    ]
    if config.parameter_count > 1:
        lines.append(f"  parameters θ = ({', '.join(f'{n} in {u}' for n, u in zip(config.parameter_names, config.parameter_units))})")
    lines += [
        f"  RMS of y - y_m over the first 50 s : {show(metrics['rms'])} m",
        f"  convergence to final controller    : {show(metrics['convergence_s'], ' s')}",
        f"  switches of σ                      : {show(metrics['switches'])}",
        f"  final σ, θσ                        : {show(metrics.get('final_sigma'))}, {final}",
        f"  diverged                           : {'YES' if metrics['diverged'] else 'no'}",
    ]
    return "\n".join(lines)


def _theta(config) -> str:
    """θ* with its unit for one parameter, as a tuple for several."""
    if config.parameter_count == 1:
        return f"{config.theta:g} {config.parameter_units[0]}"
    return "(" + ", ".join(f"{v:g}" for v in config.theta_vector) + ")"


def run_metrics(trajectories) -> dict:
    """Metrics of run 0 of a Trajectories as plain Python values (final θσ: a float for p = 1, else a list)."""
    m = {k: v[0].item() for k, v in trajectories.metrics().items()}
    final = trajectories.theta_sigma[0, -1]
    m["final_theta_sigma"] = float(final[0]) if final.size == 1 else [float(v) for v in final]
    m["final_sigma"] = None if trajectories.sigma is None else int(trajectories.sigma[0, -1]) + 1
    return m


def write_csv(path: str, trajectories) -> None:
    """Columns t, y, y_ref, u, θσ, sigma (1-based), beta_1..beta_N; sigma/beta empty for APPC.

    θσ is one column ``theta_sigma`` for p = 1 and ``theta_sigma_1..theta_sigma_p`` for p ≥ 2.
    """
    tr = trajectories
    n = 0 if tr.beta is None else tr.beta.shape[-1]
    p = tr.theta_sigma.shape[-1]
    theta_names = ["theta_sigma"] if p == 1 else [f"theta_sigma_{j + 1}" for j in range(p)]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "y", "y_ref", "u"] + theta_names + ["sigma"] + [f"beta_{i + 1}" for i in range(n)])
        for k, t in enumerate(tr.time):
            sigma = "" if tr.sigma is None else tr.sigma[0, k] + 1
            beta = [] if tr.beta is None else [repr(float(b)) for b in tr.beta[0, k]]
            w.writerow([f"{t:.10g}", repr(float(tr.y[0, k])), repr(float(tr.y_ref[0, k])), repr(float(tr.u[0, k]))]
                       + [repr(float(v)) for v in tr.theta_sigma[0, k]] + [sigma] + beta)


def main(argv=None) -> int:
    parser = scenario_parser(__doc__)
    parser.add_argument("--csv", metavar="PATH", help="write the trajectories to a CSV file")
    args = parser.parse_args(argv)
    if args.csv:
        _cli.require_output_file(args.csv, "--csv")
    config = _cli.load_config_or_exit(args.config, scenario_overrides(args))
    _cli.require_verified_bank(config, args.accept_failed_checks)
    from multiamc_core.design import SingularDesignError
    from multiamc_core.simulation import simulate
    try:
        tr = simulate(config, config.scheme, [config.theta_vector], [config.case], [config.seed])
    except SingularDesignError as exc:
        _cli.fail(f"{config.source}: APPC: {exc}")
    if args.csv:
        write_csv(args.csv, tr)
        print(f"trajectories written to {args.csv}", file=sys.stderr)
    print(format_metrics(config, run_metrics(tr)))
    return 1 if tr.diverged[0] else 0


if __name__ == "__main__":
    raise SystemExit(main())
