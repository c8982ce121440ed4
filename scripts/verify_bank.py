#!/usr/bin/env python3
"""Check a configuration's controller bank: the full report (the scripts' start-up check is its cheap part).

One check for every number p of parameters (verification.verify_bank; an
interval is a box with p = 1). Each candidate is certified exactly over its box
Ω_i (the edge theorem, see docs/bank_design.md): the "certified" column is its
certified margin ρ_i, the smallest proven radius (to 1e-4) holding every root
of every loop on Ω_i, or a witness θ with its max|root| where nothing at or
below --margin M is proven. The grid cross-check runs on each Ω_i's grid
(vertices included): Ω_i ⊂ Θ_i, with the worst max|root| and where. Then the
cover of Ω, assumption C2 (the blended loop is Schur on a dense grid of Ω)
with its worst point, its sufficient proof over every overlap of the boxes
(any weights β, see docs/bank_design.md; reported, the grid decides), and
Schur-ness of each R_i. Grids: the file's
verification.grid_points per coordinate; by default steps of 0.001 (C2: 0.0005)
for p = 1 and 41 points per coordinate for p ≥ 2.

For p = 1 the report shows each candidate's stability intervals Θ_i on the θ
grid [--grid-min, --grid-max] (by default the paper's (0, 5] when Ω lies inside
it, else Ω widened by its width on each side; beside the printed ones when the
file has them); for p ≥ 2
each Θ_i as the fraction of Ω's grid and of Ω_i's grid it stabilises.

Exit status 0 when every check holds and every candidate is certified at
ρ_i <= M (default: Schur, ρ_i < 1); 1 otherwise. --json OUT writes the family,
the delay, each candidate's box, R, S, certified margin, witness and grid worst
point, the cover and C2 (with "certified" and the overlap cells not proven).

With --propose it also proposes subsets Ω_i that lie inside the stability
intervals Θ_i computed with the --delay, and still cover Ω. Rule (log scale):
shrink each Θ_i = [a, b] by the relative margin m to [a(1+m), b/(1+m)];
make each overlap Ω_i ∩ Ω_{i+1} the middle fraction f (--overlap, default 0.5)
of the neighbours' shrunk common stretch, centred on its geometric centre;
Ω_1 starts at min Ω and Ω_N ends at max Ω. With --shrink the given m is used,
otherwise the smallest m of 0.05, 0.10, ..., 0.30 whose subsets pass every check
(with the delay and without). The exit status is then that of the proposal.
--propose is 1-D only (p = 1).
"""
from __future__ import annotations

if __name__ == "__main__":  # first of all: Ctrl-C/SIGTERM at any moment exit 130/143, one line, no traceback
    import _venv
    _venv.use_project_python()  # ./scripts/x.py started with a python3 without the project's packages
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("verify_bank.py")

import argparse
import math

import _cli
import numpy as np


def _interval_text(intervals) -> str:
    if not intervals:
        return "none (stabilises no θ)"
    return " ∪ ".join(f"[{a:.3f}, {b:.3f}]" for a, b in intervals)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("config", nargs="?", default=str(_cli.DEFAULT_CONFIG), help="scenario YAML (default: %(default)s)")
    parser.add_argument("--delay", type=int, default=0, metavar="N",
                        help="input delay of N samples in the loop (robustness check; default 0)")
    parser.add_argument("--grid-min", type=float, default=None,
                        help="p = 1: lower end of the θ grid on which the Θ_i are searched (default: see --grid-max)")
    parser.add_argument("--grid-max", type=float, default=None,
                        help="p = 1: its upper end (default: the paper's (0, 5] when Ω lies inside it, else Ω "
                             "widened by its width on each side)")
    parser.add_argument("--propose", action="store_true",
                        help="propose subsets inside the delayed intervals that cover Ω (see above)")
    parser.add_argument("--margin", type=float, default=None, metavar="M",
                        help="every candidate must be certified with all roots in |z| <= M over its box "
                             "(default: Schur, |z| < 1)")
    parser.add_argument("--json", metavar="OUT", help="write the certificates, the cover and C2 as JSON to OUT")
    parser.add_argument("--shrink", type=float, default=None, metavar="m",
                        help="--propose: relative margin inside each delayed Θ_i "
                             "(default: smallest of 0.05..0.30 that passes)")
    parser.add_argument("--overlap", type=float, default=None, metavar="F",
                        help="fraction of the neighbours' common stretch given to the overlap (default 0.5)")
    args = parser.parse_args(argv)
    if args.delay < 0:
        _cli.fail("--delay must be >= 0")
    if (args.shrink is not None or args.overlap is not None) and not args.propose:
        _cli.fail("--shrink and --overlap need --propose")
    if args.shrink is not None and args.shrink < 0:
        _cli.fail("--shrink must be >= 0")
    if args.margin is not None and not 0 < args.margin <= 1:
        _cli.fail(f"--margin must be in (0, 1], got {args.margin:g}")
    json_path = _cli.require_output_file(args.json, "--json") if args.json else None
    if args.overlap is not None and not 0 < args.overlap <= 1:
        _cli.fail("--overlap must be in (0, 1]")
    config = _cli.load_config_or_exit(args.config)
    if config.parameter_count > 1 and args.propose:
        _cli.fail(f"--propose is 1-D only (p = 1); {config.source} has p = {config.parameter_count} parameters")
    from multiamc_core.verification import verify_bank
    margin = 1.0 if args.margin is None else args.margin
    one = config.parameter_count == 1  # one parameter: Θ_i are searched on [--grid-min, --grid-max], as intervals
    if not one and (args.grid_min is not None or args.grid_max is not None):
        _cli.fail(f"--grid-min and --grid-max are for one parameter; {config.source} has p = {config.parameter_count}")
    args.region = _interval_region(config, args) if one else None
    report = verify_bank(config, args.delay, margin, ([args.region[0]], [args.region[1]]) if one else None,
                         _progress("checked"))
    if json_path is not None:
        _write_json(json_path, config, report)
    failures = (_interval_text_report if one else _box_text_report)(config, report, args)
    failures.extend(_certificate_failures(report))
    print("FAIL" if failures else "PASS")
    for f in failures:
        print(f"  {f}")
    if args.propose:
        return _propose(config, args)
    return 1 if failures else 0


def _integrator_text(config) -> str:
    """The report's note that every loop is checked behind the controller's integrator (bank.integrator)."""
    return "; every loop with the controller's integrator z/(z - 1)" if config.integrator else ""


def _interval_region(config, args) -> tuple[float, float]:
    """The θ grid [--grid-min, --grid-max] of the Θ_i search (defaults: verification.interval_region); it must
    hold Ω."""
    from multiamc_core.verification import interval_region
    low, high = interval_region(config.family)
    low = low if args.grid_min is None else args.grid_min
    high = high if args.grid_max is None else args.grid_max
    omega = (float(config.family.lower[0]), float(config.family.upper[0]))
    if not (math.isfinite(low) and math.isfinite(high) and low <= omega[0] and omega[1] <= high):
        _cli.fail(f"the θ grid [--grid-min, --grid-max] = [{low:g}, {high:g}] must hold Ω = [{omega[0]:g}, "
                  f"{omega[1]:g}]")
    return low, high


def _interval_text_report(config, report, args) -> list[str]:
    """The one-parameter report: each Θ_i as intervals, the cover, C2, Schur R_i; returns the failure lines."""
    from multiamc_core.verification import GRID_STEP, stable_intervals
    omega = (float(config.family.lower[0]), float(config.family.upper[0]))
    intervals = stable_intervals(report)
    grid = f"θ grid step {GRID_STEP}" if not config.grid_points else f"grid {report.grid_points[0]} points"
    print(f"Bank check: {config.source} ({config.bank_design}, {config.bank.size} candidates, "
          f"input delay {args.delay} samples, {grid}){_integrator_text(config)}")
    print(f"{'':4} {'Θ_i (stable θ)':<28} {'printed Θ_i':<16} {'Ω_i':<16} {'Ω_i⊂Θ_i':<8} {'max|root R_i|':<15} certified")
    for c in report.candidates:
        printed = "-" if config.printed_intervals is None else "[{:g}, {:g}]".format(*config.printed_intervals[c.index])
        subset = "[{:g}, {:g}]".format(c.lower[0], c.upper[0])
        low, high = args.region  # an interval reaching an end of the grid is marked open there
        text = _interval_text(intervals[c.index]).replace(f"{high:.3f}]", f">{high:g}]")
        if low < omega[0] and low != GRID_STEP:
            text = text.replace(f"[{low:.3f},", f"[<{low:g},")
        print(f"C{c.index + 1:<3} {text:<28} {printed:<16} {subset:<16} {'yes' if c.subset_inside else 'NO':<8} "
              f"{c.r_max_root:.3f} {'(Schur)' if c.r_schur else '(NOT Schur)':<9} {_certified_text(c)}")
    print(f"Cover of Ω = [{omega[0]:g}, {omega[1]:g}] by the Ω_i: {'yes' if report.covers else 'NO'}")
    where = f"at θ = {report.c2_worst_theta[0]:.4g}"
    if report.c2_holds:
        print(f"Assumption C2 (blended loop Schur for every θ in Ω): holds; worst max|root| = {report.c2_worst_root:.4f} {where}")
    else:
        bad = report.c2_failures[:, 0]
        print(f"Assumption C2 (blended loop Schur for every θ in Ω): FAILS on {bad.size} grid points in "
              f"[{bad.min():.4g}, {bad.max():.4g}]; worst max|root| = {report.c2_worst_root:.4f} {where}")
    print(_c2_certificate_text(report))
    failures = []
    for c in report.candidates:
        why = []
        if not intervals[c.index]:
            why.append("stabilises no θ")
        if not c.subset_inside:
            why.append(f"Ω_{c.index + 1} ⊄ Θ_{c.index + 1}")
        if not c.r_schur:
            why.append(f"R_{c.index + 1} not Schur")
        if why:
            failures.append(f"C{c.index + 1}: " + ", ".join(why))
    return failures + _bank_failures(report, f"{report.c2_worst_theta[0]:.4g}")


def _box_text_report(config, report, args) -> list[str]:
    """The report for p ≥ 2: Θ_i as fractions of grids, worst points, cover, C2, Schur R_i; returns the failure lines."""
    from multiamc_core.family import format_box, format_point
    family = config.family
    grid = " × ".join(str(v) for v in report.grid_points)
    print(f"Bank check: {config.source} ({config.bank_design}, {config.bank.size} candidates, "
          f"input delay {args.delay} samples, grid {grid} over Ω and over each Ω_i){_integrator_text(config)}")
    print("Parameters: " + ", ".join(f"θ_{j + 1} = {name} ({unit})"
                                     for j, (name, unit) in enumerate(zip(family.names, family.units))))
    print(f"{'':4} {'Θ_i: of Ω':>9} {'of Ω_i':>7}  {'worst max|root| on Ω_i at θ':<30} {'Ω_i':<34} "
          f"{'Ω_i⊂Θ_i':<8} {'max|root R_i|':<15} certified")
    for c in report.candidates:
        worst = f"{c.grid_worst:.4f} at {format_point(c.grid_worst_at)}"
        print(f"C{c.index + 1:<3} {100 * c.region_fraction:>8.1f}% {100 * c.subset_fraction:>6.1f}%  {worst:<30} "
              f"{format_box(c.lower, c.upper):<34} {'yes' if c.subset_inside else 'NO':<8} "
              f"{c.r_max_root:.3f} {'(Schur)' if c.r_schur else '(NOT Schur)':<9} {_certified_text(c)}")
    best = max(report.candidates, key=lambda c: c.region_fraction)
    print(f"Cover of Ω = {format_box(family.lower, family.upper)} by the Ω_i: "
          + ("yes" if report.covers else f"NO (θ = {format_point(report.uncovered)} is in none)"))
    print(f"One candidate for all of Ω: {'yes' if report.single_candidate_suffices else 'no'} "
          f"(best: C{best.index + 1}, {100 * best.region_fraction:.1f}% of Ω's grid)")
    where = f"at θ = {format_point(report.c2_worst_theta)}"
    if report.c2_holds:
        print(f"Assumption C2 (blended loop Schur for every θ in Ω): holds; worst max|root| = "
              f"{report.c2_worst_root:.4f} {where}")
    else:
        print(f"Assumption C2 (blended loop Schur for every θ in Ω): FAILS on {len(report.c2_failures)} of "
              f"{report.c2_points} grid points; worst max|root| = {report.c2_worst_root:.4f} {where}")
    print(_c2_certificate_text(report))
    failures = [f"C{c.index + 1}: " + ", ".join(filter(None, [
        f"Ω_{c.index + 1} ⊄ Θ_{c.index + 1} ({100 * (1 - c.subset_fraction):.1f}% of its grid unstable, worst "
        f"{c.grid_worst:.4f} at {format_point(c.grid_worst_at)})" if not c.subset_inside else "",
        f"R_{c.index + 1} not Schur" if not c.r_schur else ""]))
        for c in report.candidates if not (c.subset_inside and c.r_schur)]
    return failures + _bank_failures(report, format_point(report.c2_worst_theta))


def _c2_certificate_text(report) -> str:
    """The line of C2's sufficient proof over the overlaps (mapping theorem + edge theorem, any β)."""
    from multiamc_core.family import format_box
    cert = report.c2_certificate
    head = "C2 certificate (any blend of the boxes holding θ, mapping + edge theorem)"
    if cert.cells == 0:
        return f"{head}: no overlaps"
    if cert.proven:
        return f"{head}: proven on all {cert.cells} overlap cells"
    first = cert.unproven[0]
    return (f"{head}: not proven on {len(cert.unproven)} of {cert.cells} overlap cells, e.g. "
            f"{format_box(first.lower, first.upper)} (C{', C'.join(str(i + 1) for i in first.active)}); "
            "the grid check above stands there")


def _bank_failures(report, c2_where: str) -> list[str]:
    """The cover's and C2's failure lines."""
    failures = [] if report.covers else ["the subsets do not cover Ω"]
    if not report.c2_holds:
        failures.append(f"assumption C2 fails (worst θ = {c2_where})")
    return failures


def _progress(what: str):
    """A progress callback for large banks (50 candidates or more): a line on stderr every tenth."""
    import sys
    import time
    started, shown = time.perf_counter(), [0]

    def progress(done, total):
        if total >= 50 and (10 * done // total > shown[0] or done == total):
            shown[0] = 10 * done // total
            print(f"{what} {done}/{total} candidates ({time.perf_counter() - started:.0f} s)", file=sys.stderr)

    return progress


def _certified_text(candidate) -> str:
    """The "certified" column: ρ_i, and the witness where it is not proven at the requested radius."""
    from multiamc_core.family import format_point
    cert = candidate.certificate
    shown = "none (not Schur)" if cert.margin is None else f"{cert.margin:.4f}"
    if cert.witness is not None:
        root = f"{cert.witness_root:.4f}"
        if cert.witness_root < cert.requested:  # floats misplace a root cluster; the exact test does not
            root += f" in floats; exactly a root on or outside |z| = {cert.requested:g}"
        shown += f" (witness {format_point(cert.witness)}: {root})"
    return shown if cert.degree_constant else shown + " (degree drops on Ω_i)"


def _certificate_failures(report) -> list[str]:
    """Lines naming the candidates not certified at the requested radius, and any certificate a grid point
    contradicts."""
    from multiamc_core.family import format_point
    limit = "Schur" if report.margin >= 1 else f"<= {report.margin:g}"
    lines = [f"C{c.index + 1}: not certified {limit} over Ω_{c.index + 1} ({_certified_text(c)})"
             for c in report.candidates if not c.certificate.certified]
    return lines + [f"C{c.index + 1}: INTERNAL ERROR: the exact loop at the grid point {format_point(c.contradicted_at)} "
                    f"has a root outside the certified margin {c.certificate.margin:.4f}; the certificate is wrong "
                    f"there: please report this with the file" for c in report.candidates if c.contradicted_at is not None]


def _write_json(path, config, report) -> None:
    """The JSON report of the certificates (see the module docstring)."""
    import json
    family = config.family

    def listed(values):
        return [float(v) for v in np.atleast_1d(values)]

    document = {
        "family": {"den": [listed(row) for row in np.concatenate([family.den_base[None], family.den_slopes])],
                   "num": [listed(row) for row in np.concatenate([family.num_base[None], family.num_slopes])]},
        "delay": report.delay,
        "candidates": [{
            "index": c.index + 1,
            "box": {"lower": listed(c.lower), "upper": listed(c.upper)},
            "R": listed(config.bank.denominators[c.index]), "S": listed(config.bank.numerators[c.index]),
            "certified_margin": c.certificate.margin,
            "witness": None if c.certificate.witness is None else {"theta": listed(c.certificate.witness),
                                                                   "max_root": c.certificate.witness_root},
            "grid_worst": c.grid_worst, "grid_worst_at": listed(c.grid_worst_at),
            "contradicted_at": None if c.contradicted_at is None else listed(c.contradicted_at),
        } for c in report.candidates],
        "cover": report.covers,
        "c2": {"holds": report.c2_holds, "worst": report.c2_worst_root, "at": listed(report.c2_worst_theta),
               "certified": report.c2_certificate.proven, "overlap_cells": report.c2_certificate.cells,
               "unproven_cells": [{"lower": listed(c.lower), "upper": listed(c.upper),
                                   "candidates": [i + 1 for i in c.active]} for c in report.c2_certificate.unproven]},
    }
    try:
        with open(path, "w") as stream:
            json.dump(document, stream, indent=1)
    except OSError as exc:
        _cli.fail(f"--json {path}: cannot write ({exc.strerror})", code=1)


def _propose(config, args) -> int:
    from multiamc_core.verification import (PROPOSAL_OVERLAP, ProposalError, propose_robust_subsets,
                                            propose_subsets)
    overlap = PROPOSAL_OVERLAP if args.overlap is None else args.overlap
    print()
    try:
        if args.shrink is None:
            proposal = propose_robust_subsets(config, args.delay, overlap=overlap, region=args.region)
        else:
            proposal = propose_subsets(config, args.delay, args.shrink, overlap, args.region)
    except ProposalError as exc:
        print(f"Proposal (delay {args.delay}): none: {exc}")
        return 1
    print(f"Proposed subsets inside the Θ_i with input delay {args.delay} "
          f"(margin {proposal.margin:g}, overlap fraction {proposal.overlap:g}):")
    for i, (lo, hi) in enumerate(zip(proposal.lower, proposal.upper)):
        a, b = proposal.intervals[i]
        print(f"  Ω_{i + 1} = [{lo:.4f}, {hi:.4f}]   inside Θ_{i + 1} = [{a:.3f}, {b:.3f}]")
    for rep in (proposal.report, proposal.report_without_delay)[:2 if args.delay else 1]:
        print(f"  with delay {rep.delay}: C2 {'holds' if rep.c2_holds else 'FAILS'}, worst max|root| = "
              f"{rep.c2_worst_root:.4f} at θ = {rep.c2_worst_theta[0]:.4g}; all checks {'pass' if rep.ok else 'FAIL'}")
    print("  YAML (/**: ros__parameters: subsets:):")
    print(f"    lower: [{', '.join(f'{v:.4f}' for v in proposal.lower)}]")
    print(f"    upper: [{', '.join(f'{v:.4f}' for v in proposal.upper)}]")
    print("PROPOSAL PASSES" if proposal.ok else "PROPOSAL FAILS")
    return 0 if proposal.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
