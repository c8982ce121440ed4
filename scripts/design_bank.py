#!/usr/bin/env python3
"""Design a certified bank for a scenario file's plant family and write a complete scenario file.

INPUT needs the sample time and the plant model (with Ω); everything the
designer fills in may be absent: subsets, bank, the Monte Carlo grid, the
estimator gain Γ, the initial index, the initial estimates, AMC's initial
estimate, APPC's target. Other absent fields get the defaults of
config/two_cart.yaml (reference, cases, scenario, the rest of the estimator).

Method (docs/bank_design.md): boxes by a k-d split of Ω, one design pole (the
slowest that reaches the margin within --candidates-max), every candidate proven
by the edge-theorem certificate at --margin over its box (with and without the
--delay), boxes widened into overlaps by --overlap while still proven. Then:
Γ_jj = rate / (mean square of φ_j) (--rate), i0 = the candidate with the smallest
worst max|root| over Ω, AMC's θ(0) and APPC's target at C_i0's nominal point, the
Monte Carlo grid = Ω's (physical) corners and the centres of the overlaps.
Where the plant has no pole at z = 1 on all of Ω, the candidates are designed
behind the controller's integrator z/(z - 1) (bank.integrator: true), so that y
tracks a constant y_m without a static error (--integrator).

The file is written only when the result parses and passes every check of
scripts/verify_bank.py --margin M (certificates, cover, C2); errors are one line,
with nothing written (exit 2: bad flags or INPUT; exit 1: no design).
"""
from __future__ import annotations

if __name__ == "__main__":  # first of all: Ctrl-C/SIGTERM at any moment exit 130/143, one line, no traceback
    import _venv
    _venv.use_project_python()  # ./scripts/x.py started with a python3 without the project's packages
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("design_bank.py")

import argparse
import copy
import os
import shlex
import sys
import tempfile
import time

import _cli

SHARED, PLANT, SUPERVISOR, CONTROLLER = "/**", "plant", "supervisor", "controller"
#: What an absent field becomes (the values of config/two_cart.yaml).
DEFAULTS = {
    SHARED: {
        "reference": {"low": 0.0, "high": 1.0, "period": 60.0},
        "cases": {
            "ideal": {"noise_variance": 0.0, "noise_clip_sigma": 3.0, "input_delay": 0, "signal": "sum"},
            "noisy": {"noise_variance": 0.01, "noise_clip_sigma": 3.0, "input_delay": 1, "signal": "max_average"},
        },
        "scenario": {"scheme": "multi-amc", "case": "ideal", "seed": 0, "duration": 100.0},
    },
    PLANT: {"initial_state_range": 0.5},
    SUPERVISOR: {
        "estimator": {"delta0": 0.99, "nd_weight": 0.0, "filter_pole": 0.85, "filter_gain": 1.0},
        "switching": {"hysteresis": 0.05},
    },
    CONTROLLER: {},
}
MONTE_CARLO_POINTS = 8  # at most: Ω's corners first, then overlap centres


def _merge(base: dict, top: dict) -> dict:
    """``top`` over ``base``, recursively (a copy), in ``top``'s order with ``base``'s other keys after."""
    out = {}
    for key in list(top) + [k for k in base if k not in top]:
        if key in top and isinstance(top[key], dict) and isinstance(base.get(key), dict):
            out[key] = _merge(base[key], top[key])
        else:
            out[key] = copy.deepcopy(top[key] if key in top else base[key])
    return out


def _points(values, p: int, prefix: str):
    """Points (K, p) as the file writes them: a list for p = 1, ``<prefix>1..`` keys otherwise."""
    values = [[float(v) for v in row] for row in values]
    if p == 1:
        return [row[0] for row in values]
    return {f"{prefix}{k + 1}": row for k, row in enumerate(values)}




class _FlowLists(__import__("yaml").SafeDumper):
    """Block mappings, flow lists: ``lower: [0.15, 0.05]``."""


def _represent_list(dumper, data):
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)


_FlowLists.add_representer(list, _represent_list)


def _yaml(sections: dict) -> str:
    import yaml
    keys = {SHARED: "/**", PLANT: "/**/plant", SUPERVISOR: "/**/supervisor", CONTROLLER: "/**/controller"}
    document = {keys[name]: {"ros__parameters": body} for name, body in sections.items() if body}
    return yaml.dump(document, Dumper=_FlowLists, sort_keys=False, allow_unicode=True, width=120)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("input", metavar="INPUT", help="scenario YAML with at least sample_time and plant_model")
    parser.add_argument("--margin", type=float, default=0.95, metavar="M",
                        help="every candidate is proven with all roots in |z| <= M over its box (default 0.95)")
    parser.add_argument("--delay", type=int, default=0, metavar="TAU",
                        help="also prove the loops with an input delay of TAU samples (default 0: none)")
    parser.add_argument("--candidates-max", type=int, default=16, metavar="N", help="budget of candidates (default 16)")
    parser.add_argument("--overlap", type=float, default=None, metavar="F",
                        help="fraction of a box's width it is widened by on each side (default 0.15)")
    parser.add_argument("--rate", type=float, default=None, metavar="G",
                        help="adaptation rate per sample of the gain rule Γ_jj = G / ms(φ_j) (default 0.05)")
    parser.add_argument("--pole", type=float, default=None, metavar="P",
                        help="use this design pole only (default: the slowest of 0.85, 0.8, ..., 0.4 that succeeds)")
    parser.add_argument("--integrator", choices=("auto", "on", "off"), default="auto",
                        help="the controller's integrator z/(z - 1), the internal model of a constant y_m "
                             "(bank.integrator): auto (default) adds it unless the plant has a pole at z = 1 for "
                             "every θ in Ω, so that y tracks y_m's levels without a static error; off leaves it "
                             "out (regulation, or an offset accepted)")
    parser.add_argument("--out", required=True, metavar="NEW.yaml", help="the scenario file to write")
    args = parser.parse_args(argv)
    if not 0 < args.margin < 1:
        _cli.fail(f"--margin must be in (0, 1), got {args.margin:g}")
    if args.delay < 0:
        _cli.fail(f"--delay must be >= 0, got {args.delay}")
    if args.candidates_max < 1:
        _cli.fail(f"--candidates-max must be >= 1, got {args.candidates_max}")
    from multiamc_core import designer
    overlap = designer.DEFAULT_OVERLAP if args.overlap is None else args.overlap
    rate = designer.DEFAULT_RATE if args.rate is None else args.rate
    if not 0 <= overlap < 1:
        _cli.fail(f"--overlap must be in [0, 1), got {overlap:g}")
    if not rate > 0:
        _cli.fail(f"--rate must be > 0, got {rate:g}")
    if args.pole is not None and not 0 <= args.pole < args.margin:
        _cli.fail(f"--pole must be in [0, --margin), got {args.pole:g}")
    poles = designer.POLES if args.pole is None else (args.pole,)
    if os.path.exists(args.out) and os.path.samefile(args.out, args.input):
        _cli.fail(f"--out {args.out} is INPUT itself: the designed file would replace the hand-written one; name "
                  f"another file")
    out = _cli.require_output_file(args.out, "--out")

    from multiamc_core.config import ConfigError, load_sections, parse_plant
    try:
        sections = load_sections(args.input)
        ts, plant = parse_plant(sections, args.input)
    except ConfigError as exc:
        _cli.fail(str(exc))
    family = plant.family()
    args.with_integrator = _integrator_choice(args, family)
    if args.with_integrator:
        family = family.with_integrator()
    delays = (0, args.delay) if args.delay else (0,)
    uncertified = _uncertified_delays(sections, delays)
    for line in uncertified:
        print(f"design: warning: {line}", file=sys.stderr)
    started = time.perf_counter()
    report = None
    for attempt in range(4):  # C2 can fail where the overlaps are wide: halve them
        try:
            result = designer.design(family, args.margin, delays, args.candidates_max, overlap, poles,
                                     progress=lambda line: print(f"design: {line}", file=sys.stderr))
        except designer.DesignError as exc:
            _cli.fail(f"{args.input}: {exc}", code=1)
        text, config = _scenario(args, sections, plant, result, ts, rate, overlap, delays, uncertified)
        report = _verify(config, args.margin, delays)
        if report[0]:
            break
        print(f"design: {report[1]}; overlap {overlap:g} -> {overlap / 2:g}", file=sys.stderr)
        overlap /= 2
    if not report[0]:
        _cli.fail(f"{args.input}: the designed bank fails verification: {report[1]}", code=1)
    _write(out, text)
    print(f"wrote {out}: {result.size} candidates, pole {result.pole:g}, certified margins "
          f"{min(c.margin for c in result.certificates):.4f}..{max(c.margin for c in result.certificates):.4f} "
          f"(<= {args.margin:g}, delays {', '.join(map(str, delays))}), {time.perf_counter() - started:.1f} s")
    return 0


def _integrator_choice(args, family) -> bool:
    """Whether the candidates are designed behind the controller's integrator (--integrator; auto: where the plant
    has no pole at z = 1 somewhere on Ω); says why on stderr, and refuses a plant zero at z = 1 with it (P5)."""
    from multiamc_core.designer import without_pole_at_one
    from multiamc_core.family import format_point
    corner = without_pole_at_one(family)
    where = "" if corner is None else f"at θ = {corner[0]:g}" if corner.size == 1 else f"at θ = {format_point(corner)}"
    chosen = args.integrator == "on" or (args.integrator == "auto" and corner is not None)
    if chosen and corner is None:
        args.integrator_reason = "forced by --integrator on: the plant has a pole at z = 1 for every θ in Ω already"
    elif chosen:
        args.integrator_reason = f"as the plant has no pole at z = 1 {where}"
    if chosen:
        zero = family.numerator_zero_at_one()
        if zero is not None:
            at = f"{zero[0]:g}" if zero.size == 1 else format_point(zero)
            _cli.fail(f"{args.input}: the plant has a zero at z = 1 at θ = {at} (N0(1, θ) = 0), which "
                      f"cancels the controller's integrator z/(z - 1) there, so y cannot track y_m's levels "
                      f"(assumption P5); narrow Ω, or use --integrator off and accept an offset", code=1)
        print(f"design: the candidates are designed behind the controller's integrator z/(z - 1), "
              f"{args.integrator_reason} (bank.integrator: true)", file=sys.stderr)
    elif corner is not None:
        print(f"design: warning: --integrator off, and the plant has no pole at z = 1 {where}: y will settle off "
              f"y_m's levels (a static error; regulation to 0 is not affected)", file=sys.stderr)
    else:
        print("design: no integrator: the plant has a pole at z = 1 for every θ in Ω, so y tracks y_m's levels "
              "without one", file=sys.stderr)
    return chosen


def _uncertified_delays(sections, delays) -> list[str]:
    """One line for each of the file's cases (INPUT's, else the defaults) whose input delay is not among ``delays``."""
    cases = _merge(DEFAULTS[SHARED], sections.get(SHARED, {}))["cases"]
    return [f"the {name} case has an input delay of {tau} sample{'s' if tau != 1 else ''}, which this bank is not "
            f"certified for (design with --delay {tau}; verify_bank.py --delay {tau} checks it)"
            for name, tau in ((name, int(case["input_delay"])) for name, case in cases.items()) if tau not in delays]


def _scenario(args, sections, plant, result, ts, rate, overlap, delays, uncertified):
    """The complete scenario text (header comments + YAML) and its parsed Config."""
    from multiamc_core import designer
    from multiamc_core.config import ConfigError, parse_config
    from multiamc_core.family import format_box, point_value
    from multiamc_core.polynomials import power_of_linear
    family = plant.family()  # the plant's; its loops with the bank: loop
    loop = family.with_integrator() if args.with_integrator else family
    p = family.parameter_count
    given = {name: sections.get(name, {}) for name in (SHARED, PLANT, SUPERVISOR, CONTROLLER)}
    merged = {name: _merge(DEFAULTS[name], given[name]) for name in DEFAULTS}
    shared, supervisor, controller = merged[SHARED], merged[SUPERVISOR], merged[CONTROLLER]
    if plant.state_size == 0:
        merged[PLANT] = {k: v for k, v in merged[PLANT].items() if k != "initial_state_range"}
    shared["subsets"] = {"lower": _points(result.lower, p, "c"), "upper": _points(result.upper, p, "c")}
    shared["bank"] = {"design": "pole_placement", "nominal": _points(result.nominal, p, "c"), "pole": result.pole,
                      **({"integrator": True} if args.with_integrator else {})}
    i0, worst = designer.initial_index(loop, result.bank)
    thetas = designer.monte_carlo_grid(result, plant, MONTE_CARLO_POINTS)
    shared["monte_carlo"] = {"thetas": _points(thetas, p, "t")}
    scenario = shared["scenario"]
    if "theta" not in scenario:
        scenario["theta"] = point_value(thetas[min(len(thetas) - 1, len(thetas) // 2)])
    est = supervisor["estimator"]
    lam = power_of_linear(float(est["filter_pole"]), family.order, float(est["filter_gain"]))
    reference = shared["reference"]
    half = float(reference["period"]) / 2 / ts
    gain = designer.round_sig(designer.regressor_gains(family, result.bank, result.nominal, lam,
                                                       (float(reference["low"]), float(reference["high"]), half), rate,
                                                       args.with_integrator))
    est["gain"] = point_value(gain)
    supervisor["switching"]["initial_index"] = i0 + 1
    supervisor["multi_amc"] = {"initial_estimates": _points(result.nominal, p, "c")}
    supervisor["amc"] = {"initial_estimate": point_value(result.nominal[i0])}
    controller["appc"] = {"target_candidate": i0 + 1, "target_theta": point_value(result.nominal[i0])}
    margins = ", ".join(f"{c.margin:.4f}" for c in result.certificates)
    command = " ".join(["scripts/design_bank.py"] + [shlex.quote(a) for a in (args.input, "--margin", f"{args.margin:g}")]
                       + (["--delay", str(args.delay)] if args.delay else [])
                       + (["--pole", f"{args.pole:g}"] if args.pole is not None else [])
                       + (["--integrator", args.integrator] if args.integrator != "auto" else [])
                       + ["--candidates-max", str(args.candidates_max), "--overlap", f"{overlap:g}",
                          "--rate", f"{rate:g}", "--out", shlex.quote(args.out)])
    header = [
        f"# Made by: {command}",
        f"# from {args.input}'s plant family, Ω = {format_box(family.lower, family.upper)}.",
        f"# {result.size} candidates by pole placement at (z - {result.pole:g})^{2 * loop.order - 1} at their nominal "
        f"points (poles tried: {'; '.join(f'{q:g}: {why}' for q, why in result.poles_tried)})"
        + (f"; behind the controller's integrator z/(z - 1), {args.integrator_reason}." if args.with_integrator
           else "."),
        f"# Certified margins (edge theorem: every root of every loop on Ω_i in |z| <= ρ_i, input delays "
        f"{', '.join(map(str, delays))} samples): {margins}.",
        f"# i0 = {i0 + 1}: the smallest worst max|root| over Ω ({worst[i0]:.4f}); AMC's θ(0) and APPC's target at "
        f"C{i0 + 1}'s nominal point.",
        f"# Γ_jj = {rate:g} / (mean square of φ_j over a reference period, geometric mean over the candidates).",
        "# Monte Carlo θ*: Ω's corners (physical ones) and the centres of the overlaps. See docs/bank_design.md.",
    ]
    header += [f"# Not certified: {line}." for line in uncertified]
    text = "\n".join(header) + "\n" + _yaml(merged)
    try:
        config = parse_config(text, str(args.out))
    except ConfigError as exc:
        _cli.fail(f"{args.input}: the designed file does not validate: {exc}", code=1)
    return text, config


def _verify(config, margin: float, delays) -> tuple[bool, str]:
    """verify_bank's verdict on the designed file at the margin, for every delay: (ok, why not)."""
    from multiamc_core.family import format_point
    from multiamc_core.verification import verify_bank
    for delay in delays:
        report = verify_bank(config, delay, margin)
        if not report.covers:
            return False, f"the boxes do not cover Ω (delay {delay})"
        bad = [c for c in report.candidates if not c.certificate.certified]
        if bad:
            return False, f"C{bad[0].index + 1} not certified at {margin:g} with delay {delay}"
        if not report.c2_holds:
            return False, f"C2 fails with delay {delay} (max|root| {report.c2_worst_root:.4f} at θ = {format_point(report.c2_worst_theta)})"
    return True, ""


def _write(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder (never half-written)."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        handle, temporary = tempfile.mkstemp(dir=folder, prefix=".design_bank.", suffix=".yaml")
        with os.fdopen(handle, "w") as stream:
            stream.write(text)
        os.replace(temporary, path)
    except OSError as exc:
        try:
            os.unlink(temporary)
        except (OSError, UnboundLocalError):
            pass
        _cli.fail(f"--out {path}: cannot write ({exc.strerror})", code=1)


if __name__ == "__main__":
    raise SystemExit(main())
