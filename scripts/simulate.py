#!/usr/bin/env python3
"""One in-process closed-loop run of Multi-AMC, AMC or APPC; prints its metrics.

The same core objects run inside the graph's nodes, so for the same
configuration and seed this run is what the graph must reproduce.
"""
from __future__ import annotations

if __name__ == "__main__":  # first of all: Ctrl-C/SIGTERM at any moment exit 130/143, one line, no traceback
    import _venv
    _venv.use_project_python()  # ./scripts/x.py started with a python3 without the project's packages
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("simulate.py")

import argparse
import contextlib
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
                             "of the config's parameters, e.g. 0.6,0.3 (default: the file's)")
    parser.add_argument("--case", choices=("ideal", "noisy"), help="ideal, or input noise + 1-sample delay")
    parser.add_argument("--seed", type=int, help="seed of the initial state and the noise (default: the file's)")
    parser.add_argument("--duration", type=float, help="run length in seconds (default: the file's)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME:=VALUE",
                        help="override any field of the file, e.g. sample_time:=0.05 (repeatable)")
    parser.add_argument("--accept-failed-checks", action="store_true",
                        help="run even if the bank fails the start-up check (the proofs of scripts/verify_bank.py, without its grids)")
    return parser


def scenario_overrides(args) -> dict:
    """Configuration overrides from the scenario flags that were given."""
    overrides = _cli.param_overrides(args.param)
    names = {"scheme": "scenario.scheme", "theta": "scenario.theta", "case": "scenario.case",
             "seed": "scenario.seed", "duration": "scenario.duration"}
    overrides.update({field: getattr(args, flag) for flag, field in names.items() if getattr(args, flag) is not None})
    return overrides


def format_metrics(config, metrics: dict, seed: str | None = None) -> str:
    """One-screen summary of a run's metrics.

    For p = 1 θ* and θσ are one number each, with the parameter's unit; for p ≥ 2 both are
    tuples in the order of the config's parameters, named (with their units)
    on a line of their own. ``seed``: what the header gives as the seed
    (default the config's; a Monte Carlo run's: its base seed and run).
    """
    def show(value, unit=""):
        return "n/a" if value is None or value != value else f"{value:.4g}{unit}"
    diverged = metrics["diverged"]
    final = metrics.get("final_theta_sigma")
    final = ("(" + ", ".join(show(v) for v in final) + ")" if isinstance(final, (list, tuple))
             else show(final, _cli.unit(config.parameter_units[0])))
    lines = [
        f"scheme {config.scheme}, θ* = {_theta(config)}, case {config.case}, "
        f"seed {config.seed if seed is None else seed}, "
        f"{config.steps} steps of {config.sample_time:g} s",
    ]
    if config.parameter_count > 1:
        lines.append(f"  parameters θ = ({', '.join(f'{n} in {u}' for n, u in zip(config.parameter_names, config.parameter_units))})")
    lines += [
        f"  {_cli.rms_label(config.steps, config.sample_time)}: {show(metrics['rms'], _cli.unit(config.output_unit))}",
        f"  convergence to final controller    : {show(metrics['convergence_s'], ' s')}",
        f"  switches of σ                      : {show(metrics['switches'])}",
        f"  final σ, θσ                        : {show(metrics.get('final_sigma'))}, {final}",
        f"  diverged                           : {'n/a' if diverged is None else 'YES' if diverged else 'no'}",
    ]
    return "\n".join(lines)


def _theta(config) -> str:
    """θ* with its unit for one parameter, as a tuple for several."""
    if config.parameter_count == 1:
        return f"{config.theta[0]:g}{_cli.unit(config.parameter_units[0])}"
    return "(" + ", ".join(f"{v:g}" for v in config.theta) + ")"


class CsvStream:
    """Writes each step as it is simulated: columns t, y, y_ref, u, θσ, sigma (1-based), beta_1..beta_N.

    θσ is one column ``theta_sigma`` for p = 1 and ``theta_sigma_1..theta_sigma_p``
    for p ≥ 2; sigma and beta are empty for APPC. Nothing is held in memory.
    """

    def __init__(self, file, config, mixing: bool):
        self._writer = csv.writer(file)
        self._ts = config.sample_time
        p, n = config.parameter_count, config.bank.size if mixing else 0
        theta_names = ["theta_sigma"] if p == 1 else [f"theta_sigma_{j + 1}" for j in range(p)]
        self._writer.writerow(["t", "y", "y_ref", "u"] + theta_names + ["sigma"] + [f"beta_{i + 1}" for i in range(n)])

    def __call__(self, sample) -> None:
        sigma = "" if sample.sigma is None else int(sample.sigma[0]) + 1
        beta = [] if sample.beta is None else [repr(float(b)) for b in sample.beta[0]]
        self._writer.writerow([f"{sample.k * self._ts:.10g}", repr(float(sample.y[0])), repr(float(sample.y_ref)),
                               repr(float(sample.u[0]))] + [repr(float(v)) for v in sample.theta_sigma[0]]
                              + [sigma] + beta)


class LastSample:
    """Keeps the last sample (for the final σ and θσ) and passes each sample on."""

    def __init__(self, then=None):
        self.sample, self._then = None, then

    def __call__(self, sample) -> None:
        self.sample = sample
        if self._then is not None:
            self._then(sample)


CSV_BYTES_PER_VALUE = 24  # a repr'd float and its comma, for the up-front size estimate


def check_csv_fits(path: str, config) -> None:
    """Refuse, before the run, a CSV that cannot fit on its file system (the estimate is in the message)."""
    import shutil
    from pathlib import Path
    columns = 5 + config.parameter_count + config.bank.size
    need = config.steps * columns * CSV_BYTES_PER_VALUE
    free = shutil.disk_usage(Path(path).resolve().parent).free
    if need > free:
        _cli.fail(f"--csv {path}: {config.steps} steps need about {need / 2**30:.1f} GiB, "
                  f"but only {free / 2**30:.1f} GiB are free there (shorten --duration, or leave out --csv)")


def main(argv=None) -> int:
    parser = scenario_parser(__doc__)
    parser.add_argument("--csv", metavar="PATH", help="write the trajectories to a CSV file (streamed as the run goes)")
    parser.add_argument("--mc-run", type=int, metavar="R",
                        help="replay run R (0-based) of the Monte Carlo row at this θ* and case: its seed is "
                             "monte_carlo.py's for (--seed, θ*, R), so the run has the same bits as in the table")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on long runs")
    args = parser.parse_args(argv)
    if args.mc_run is not None and args.mc_run < 0:
        _cli.fail("--mc-run must be >= 0")
    if args.csv:
        _cli.require_output_file(args.csv, "--csv")
    config = _cli.load_config_or_exit(args.config, scenario_overrides(args))
    _cli.require_verified_bank(config, args.accept_failed_checks)
    if args.csv:
        check_csv_fits(args.csv, config)
    from multiamc_core.design import SingularDesignError
    from multiamc_core.montecarlo import run_seed
    from multiamc_core.simulation import run_metrics
    seed = config.seed if args.mc_run is None else run_seed(config.seed, config.theta, args.mc_run)
    from tqdm import tqdm
    with tqdm(total=config.steps, unit="step", unit_scale=True, file=sys.stderr, leave=False,
              disable=args.no_progress or config.steps < 100_000) as bar:
        try:
            with (open(args.csv, "w", newline="") if args.csv else contextlib.nullcontext()) as f:
                last = LastSample(CsvStream(f, config, config.scheme != "appc") if f else None)
                metrics = run_metrics(config, config.scheme, [config.theta], [config.case], [seed],
                                      on_step=bar.update, on_sample=last)
        except SingularDesignError as exc:
            _cli.fail(f"{config.source}: APPC: {exc}")
        except OSError as exc:
            _cli.fail(f"--csv {args.csv}: {exc.strerror or exc} (the file is incomplete)", code=1)
    if args.csv:
        print(f"trajectories written to {args.csv}", file=sys.stderr)
    m = {k: v[0].item() for k, v in metrics.items()}
    final = last.sample.theta_sigma[0]
    m["final_theta_sigma"] = float(final[0]) if final.size == 1 else [float(v) for v in final]
    m["final_sigma"] = None if last.sample.sigma is None else int(last.sample.sigma[0]) + 1
    if args.mc_run is not None:
        print(f"Monte Carlo run {args.mc_run} of the row θ* = {_theta(config)}, case {config.case}, base seed {config.seed}")
    print(format_metrics(config, m, None if args.mc_run is None else f"{config.seed}, run {args.mc_run}"))
    return 1 if m["diverged"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
