#!/usr/bin/env python3
"""Ablation of the noisy-case options: which configuration makes Multi-AMC reliable with the delay?

Runs a fixed, named list of variants of a base configuration (default:
config/two_cart.yaml) through both cases of the Monte Carlo (20 runs per θ*,
the paper's 7 θ*, seeds 0 and 1, all three schemes), checks each variant's bank
with and without the 1-sample delay, applies the selection criterion below
(fixed in this file before any result was looked at), and writes a Markdown
report (default results/ablation.md).

    .venv/bin/python scripts/ablation.py            # about 5.5 min on 2 cores (329 s for results/ablation.md)
    .venv/bin/python scripts/ablation.py --runs 5 --seeds 0 --output /tmp/a.md   # quick look, about 2 min
"""
from __future__ import annotations

if __name__ == "__main__":  # first of all: Ctrl-C/SIGTERM at any moment exit 130/143, one line, no traceback
    import _venv
    _venv.use_project_python()  # ./scripts/x.py started with a python3 without the project's packages
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("ablation.py")

import argparse
import datetime as _dt
import subprocess
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import yaml

import _cli

ROOT = _cli.ROOT
PRINTED_CONFIG = ROOT / "config" / "paper_as_printed.yaml"
DELAY = 1  # the noisy case's unmodeled delay, samples
WARMUP = 50  # W: samples for the closed-loop transient to decay below 1e-3 with the design pole 0.85 (0.85^43)
FORGETTING = (0.99, 0.998)  # λ: memory 1/(1-λ) = 10 s, and 50 s (close to the reference period, 60 s)
ND_WEIGHTS = (1e-3, 1e-2, 1.0)
ORDER_THETA_MAX = 1.0  # orderings are required for θ* ≤ this
EQUAL_RTOL = 0.02  # "Multi-AMC equal to AMC at θ* = 2.0": within 2 % of AMC's RMS
FASTER_AT_LEAST = 4  # of the 6 θ* ≤ 1.0, in each case and seed

CRITERION = f"""\
A variant is **eligible** when all of these hold (each over both cases, ideal and noisy, and both seeds):

1. its bank passes every check of `scripts/verify_bank.py` with the {DELAY}-sample delay **and** without it
   (Ω_i ⊂ Θ_i, cover, C2, Schur R_i);
2. no run of any scheme diverges;
3. for every θ* ≤ {ORDER_THETA_MAX:g}: Multi-AMC's mean RMS is below AMC's and below APPC's;
4. at θ* = 2.0: Multi-AMC's mean RMS equals AMC's within {100 * EQUAL_RTOL:g} %;
5. Multi-AMC's mean convergence time is below AMC's for at least {FASTER_AT_LEAST} of the 6 θ* ≤ {ORDER_THETA_MAX:g}.

Among the eligible variants the one with the **fewest departures from the printed choices** wins; a tie goes to
the smaller mean, over θ* ≤ {ORDER_THETA_MAX:g} and the seeds, of Multi-AMC's RMS / AMC's RMS in the noisy case.
If no variant is eligible, the winner is chosen among those meeting 1 and 2 by the largest number of
(case, seed, θ*) cells meeting 3 and 4, then the fewest departures, then the same RMS ratio, and the report
says that the criterion was not met.

Departures are counted against the paper's Section 6 (`config/paper_as_printed.yaml`), one per knob that differs:
bank design (printed coefficients; every variant here designs by pole placement, as the default configuration does (docs/algorithm.md §12)),
design pole (≠ 0.85, the printed Λp root the default's A* uses), subsets Ω_i, Λp gain, n_d weight,
ideal-case signal ((14) printed), noisy-case signal ((15) printed), dead zone (none printed),
and (added with the variants of the noisy-case excursion, before their results were run through this criterion)
noisy-case n_d weight rule (derived from the delay bound; printed: the fixed w = 1) and noisy-case relative dead
zone (none printed), each counted on its own even where the fixed n_d weight already departs."""


@dataclass
class Variant:
    """A named set of edits to the base YAML; ``subsets='delayed'`` replaces the Ω_i by the verifier's proposal."""

    name: str
    what: str
    edits: dict = field(default_factory=dict)  # (section, dotted field) -> value
    subsets: str | None = None
    dead_zone: str | None = None  # 'floor' | 'bound': computed from the noise (see noise_bound)
    robust: tuple = ()  # noisy-case options on the assumed error bound: 'nd' (derived n_d weight), 'rdz' (relative dead zone)


def _noisy(signal, **extra):
    edits = {("/**", "cases.noisy.signal"): signal}
    edits.update({("/**/supervisor", k.replace("__", ".")): v for k, v in extra.items()})
    return edits


SIGNAL_VARIANTS = [
    ("sum", "noisy case switches on (14)", _noisy("sum")),
    (f"warmup-{WARMUP}", f"noisy case: (15) with a warm-up W = {WARMUP}", _noisy("max_average_warmup", switching__warmup=WARMUP)),
] + [(f"forget-{lam:g}", f"noisy case: forgetting cost, λ = {lam:g}", _noisy("forgetting", switching__forgetting=lam))
     for lam in FORGETTING]

# The remedies of the excursion at the reference steps (docs/noisy_case.md): options of the noisy case built on
# the assumed bound of its modelling error (the 1-sample delay, and |d| ≤ 3σ), zero in the ideal case.
ROBUST_VARIANTS = [
    ("nd-delay", "n_d weight derived from the delay bound (w = θ̄²‖(N_U/Λp)(z⁻¹−1)‖²_2δ0)", ("nd",)),
    ("rdz", "relative dead zone at 2/(2−Γ) × the error bound", ("rdz",)),
    ("nd-delay+rdz", "both", ("nd", "rdz")),
]
ROBUST_WHAT = {"nd": "derived n_d weight", "rdz": "relative dead zone"}

VARIANTS = (
    [Variant("default", "config/two_cart.yaml as it is"),
     Variant("pole-0.9", "bank designed at A* = (z - 0.9)^7, printed subsets", {("/**", "bank.pole"): 0.9})]
    + [Variant(n, w, e) for n, w, e in SIGNAL_VARIANTS]
    + [Variant(f"nd-{w:g}", f"n_d weight w = {w:g} in m_s²", {("/**/supervisor", "estimator.nd_weight"): w}) for w in ND_WEIGHTS]
    + [Variant("deadzone-floor", "dead zone g0 = noise floor of the smallest θ in Ω", dead_zone="floor"),
       Variant("deadzone-bound", "dead zone g0 = noise bound over Ω", dead_zone="bound")]
    + [Variant("delayed", f"subsets proposed inside the {DELAY}-delay intervals", subsets="delayed")]
    + [Variant(f"delayed+{n}", f"delayed subsets; {w}", e, subsets="delayed") for n, w, e in SIGNAL_VARIANTS]
    + [Variant(f"delayed+nd-{w:g}", f"delayed subsets; n_d weight {w:g}", {("/**/supervisor", "estimator.nd_weight"): w},
               subsets="delayed") for w in ND_WEIGHTS[:2]]
    + [Variant("delayed+deadzone-floor", "delayed subsets; dead zone at the noise floor", subsets="delayed", dead_zone="floor"),
       Variant("delayed+deadzone-bound", "delayed subsets; dead zone at the noise bound", subsets="delayed", dead_zone="bound"),
       Variant("pole-0.9+delayed", "pole 0.9 and its delayed subsets", {("/**", "bank.pole"): 0.9}, subsets="delayed")]
    + [Variant(f"pole-0.9+delayed+{n}", f"pole 0.9, its delayed subsets; {w}", {("/**", "bank.pole"): 0.9, **e},
               subsets="delayed") for n, w, e in SIGNAL_VARIANTS[1:3]]
    + [Variant(n, f"noisy case: {w}", robust=r) for n, w, r in ROBUST_VARIANTS[:2]]
    + [Variant(f"delayed+{n}", f"delayed subsets, (15); {w}", subsets="delayed", robust=r) for n, w, r in ROBUST_VARIANTS[:2]]
    + [Variant(f"delayed+forget-0.99+{n}", f"the robust file's departures (delayed subsets, forgetting λ = 0.99); {w}",
               _noisy("forgetting", switching__forgetting=0.99), subsets="delayed", robust=r) for n, w, r in ROBUST_VARIANTS]
    + [Variant("delayed+sum+nd-delay", "delayed subsets; noisy case switches on (14); derived n_d weight",
               _noisy("sum"), subsets="delayed", robust=("nd",))]
)


def set_field(doc: dict, section: str, dotted: str, value) -> None:
    node = doc.setdefault(section, {}).setdefault("ros__parameters", {})
    *parents, leaf = dotted.split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[leaf] = value


def noise_bound(config, theta: float) -> float:
    """Bound on |ζ - θ*φ| from the clipped input noise alone: θ* ‖N_U/Λp‖₁ · clip·σ (noisy case)."""
    from scipy.signal import lfilter
    lam = np.asarray(config.estimator.filter_poly, dtype=float)
    num = np.trim_zeros(np.asarray(config.family.num_slopes[0], dtype=float), "f")
    num = np.concatenate([np.zeros(len(lam) - len(num)), num])  # N_U/Λp, both in descending powers
    impulse = np.zeros(4000)
    impulse[0] = 1.0
    h = lfilter(num, lam, impulse)
    case = config.cases["noisy"]
    return float(theta * np.abs(h).sum() * case.noise_clip_sigma * np.sqrt(case.noise_variance))


def build(base_text: str, variant: Variant):
    """(config, yaml document, notes) of a variant."""
    from multiamc_core.config import parse_config
    from multiamc_core.verification import propose_robust_subsets
    doc = yaml.safe_load(base_text)
    for (section, name), value in variant.edits.items():
        set_field(doc, section, name, value)
    notes = []
    config = parse_config(yaml.safe_dump(doc, allow_unicode=True), variant.name)
    if variant.dead_zone:
        omega = config.plant.omega
        g0 = noise_bound(config, omega[0] if variant.dead_zone == "floor" else omega[1])
        g0 = float(f"{g0:.3g}")
        set_field(doc, "/**/supervisor", "estimator.dead_zone", g0)
        notes.append(f"g0 = {g0:g}")
    if variant.robust:
        noisy = config.cases["noisy"]
        d0 = noisy.noise_clip_sigma * np.sqrt(noisy.noise_variance)  # |d| ≤ 3σ: the clipped noise's bound
        set_field(doc, "/**", "cases.noisy.error_bound_delay", DELAY)
        if "rdz" in variant.robust:
            set_field(doc, "/**", "cases.noisy.error_bound_noise", round(float(d0), 6))
            set_field(doc, "/**", "cases.noisy.dead_zone", "relative")
        if "nd" in variant.robust:
            set_field(doc, "/**", "cases.noisy.normalisation", "delay_bound")
        notes.append(", ".join(f"{ROBUST_WHAT[k]}" for k in variant.robust) + f" (τ̄ = {DELAY}"
                     + (f", d0 = {d0:g}" if "rdz" in variant.robust else "") + ")")
    if variant.subsets == "delayed":
        proposal = propose_robust_subsets(config, DELAY)
        set_field(doc, "/**", "subsets.lower", [round(float(v), 4) for v in proposal.lower])
        set_field(doc, "/**", "subsets.upper", [round(float(v), 4) for v in proposal.upper])
        notes.append(f"margin {proposal.margin:g}")
    config = parse_config(yaml.safe_dump(doc, allow_unicode=True), variant.name)
    if "nd" in variant.robust:
        from multiamc_core.estimators import delay_error_gain
        est = config.estimator
        root = delay_error_gain(config.family.num_slopes[0], est.filter_poly, DELAY, est.delta0)  # N_U
        notes.append(f"w = {config.plant.omega[1]:g}² × {root ** 2:.3g} = {(config.plant.omega[1] * root) ** 2:.3g}")
    return config, doc, notes


def departures(config, printed) -> list[str]:
    """Knobs where ``config`` differs from the paper's Section 6 (see CRITERION)."""
    out = []
    if config.bank_design != printed.bank_design:
        out.append("bank design")
    pole = (config.raw.get("/**", {}).get("bank", {}) or {}).get("pole")
    if pole is not None and abs(pole - 0.85) > 1e-12:
        out.append("design pole")
    if not (np.array_equal(config.lower, printed.lower) and np.array_equal(config.upper, printed.upper)):
        out.append("subsets")
    if not np.allclose(config.estimator.filter_poly, printed.estimator.filter_poly, rtol=1e-9):
        out.append("Λp gain")
    if config.estimator.nd_weight != printed.estimator.nd_weight:
        out.append("n_d weight")
    for case in ("ideal", "noisy"):
        if config.cases[case].signal != printed.cases[case].signal:
            out.append(f"{case} signal")
    if config.estimator.dead_zone != printed.estimator.dead_zone:
        out.append("dead zone")
    if config.cases["noisy"].normalisation != printed.cases["noisy"].normalisation:
        out.append("noisy n_d weight rule")
    if config.cases["noisy"].dead_zone != printed.cases["noisy"].dead_zone:
        out.append("noisy relative dead zone")
    return out


@dataclass
class Result:
    variant: Variant
    notes: list
    departures: list
    checks: dict  # delay -> BankReport
    rows: dict  # (seed, case, theta, scheme) -> Row
    seeds: list
    thetas: list
    wall: float

    def verified(self) -> bool:
        return all(r.ok for r in self.checks.values())

    def diverged(self, case=None) -> int:
        return sum(r.diverged for (s, c, t, sc), r in self.rows.items() if case in (None, c))

    def ordering_cells(self, case):
        """[(seed, θ*, ok)] of criterion 3 (θ* ≤ 1) and 4 (θ* = 2)."""
        cells = []
        for s in self.seeds:
            for t in self.thetas:
                m, a, p = (self.rows[s, case, t, sc] for sc in ("multi-amc", "amc", "appc"))
                if None in (m.rms, a.rms, p.rms):
                    ok = False
                elif t <= ORDER_THETA_MAX:
                    ok = m.rms < a.rms and m.rms < p.rms
                elif abs(t - 2.0) < 1e-9:
                    ok = abs(m.rms - a.rms) <= EQUAL_RTOL * a.rms
                else:
                    continue
                cells.append((s, t, ok))
        return cells

    def faster(self, case, seed) -> int:
        n = 0
        for t in self.thetas:
            if t <= ORDER_THETA_MAX:
                m, a = self.rows[seed, case, t, "multi-amc"], self.rows[seed, case, t, "amc"]
                n += m.convergence_s is not None and a.convergence_s is not None and m.convergence_s < a.convergence_s
        return n

    def eligible(self) -> bool:
        return (self.verified() and self.diverged() == 0
                and all(ok for c in ("ideal", "noisy") for _, _, ok in self.ordering_cells(c))
                and all(self.faster(c, s) >= FASTER_AT_LEAST for c in ("ideal", "noisy") for s in self.seeds))

    def noisy_ratio(self) -> float:
        ratios = [self.rows[s, "noisy", t, "multi-amc"].rms / self.rows[s, "noisy", t, "amc"].rms
                  for s in self.seeds for t in self.thetas if t <= ORDER_THETA_MAX
                  and self.rows[s, "noisy", t, "multi-amc"].rms is not None and self.rows[s, "noisy", t, "amc"].rms]
        return float(np.mean(ratios)) if ratios else float("inf")

    def mean(self, case, theta, scheme, key):
        vals = [getattr(self.rows[s, case, theta, scheme], key) for s in self.seeds]
        vals = [v for v in vals if v is not None]
        return float(np.mean(vals)) if vals else None


def choose(results: list[Result]) -> tuple[Result, bool]:
    """The winner by CRITERION, and whether it is eligible."""
    eligible = [r for r in results if r.eligible()]
    if eligible:
        return min(eligible, key=lambda r: (len(r.departures), r.noisy_ratio())), True
    sound = [r for r in results if r.verified() and r.diverged() == 0] or results
    cells = lambda r: sum(ok for c in ("ideal", "noisy") for _, _, ok in r.ordering_cells(c))
    return min(sound, key=lambda r: (-cells(r), len(r.departures), r.noisy_ratio())), False


def run_variant(base_text, variant, printed, runs, seeds, thetas) -> Result:
    from multiamc_core.montecarlo import monte_carlo
    from multiamc_core.verification import verify_bank
    config, _, notes = build(base_text, variant)
    checks = {d: verify_bank(config, delay=d) for d in (0, DELAY)}
    rows, wall = {}, 0.0
    for seed in seeds:
        out, w = monte_carlo(config, ["ideal", "noisy"], thetas, runs, seed)
        wall += w
        for r in out:
            rows[seed, r.case, r.theta[0], r.scheme] = r
    return Result(variant, notes, departures(config, printed), checks, rows, list(seeds), list(thetas), wall)


def _f(v, d=3):
    return "-" if v is None else f"{v:.{d}f}"


def summary_table(results, winner) -> list[str]:
    lines = ["| variant | what | departures | C2 d=0 (worst root) | C2 d=1 (worst root) | verify d=1 | diverged (ideal/noisy) "
             "| orderings ideal | orderings noisy | faster conv. ideal | faster conv. noisy | noisy RMS M/A | eligible |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        c0, c1 = r.checks[0], r.checks[DELAY]
        cell = lambda c: f"{sum(ok for *_, ok in r.ordering_cells(c))}/{len(r.ordering_cells(c))}"
        fast = lambda c: "/".join(str(r.faster(c, s)) for s in r.seeds)
        name = f"**{r.variant.name}**" if r is winner else r.variant.name
        what = r.variant.what + (f" ({', '.join(r.notes)})" if r.notes else "")
        lines.append(
            f"| {name} | {what} | {len(r.departures)} | {'holds' if c0.c2_holds else 'FAILS'} ({c0.c2_worst_root:.4f}) "
            f"| {'holds' if c1.c2_holds else 'FAILS'} ({c1.c2_worst_root:.4f}) | {'pass' if c1.ok and c0.ok else 'FAIL'} "
            f"| {r.diverged('ideal')}/{r.diverged('noisy')} | {cell('ideal')} | {cell('noisy')} | {fast('ideal')} "
            f"| {fast('noisy')} | {r.noisy_ratio():.5f} | {'yes' if r.eligible() else 'no'} |")
    return lines


def detail_table(r: Result, case: str) -> list[str]:
    from multiamc_core.paper import paper_value
    lines = ["| θ* | Multi-AMC RMS | AMC RMS | APPC RMS | paper M/A/P | order (per seed) | conv. Multi-AMC s | conv. AMC s "
             "| paper conv. M/A | switches |", "|---|---|---|---|---|---|---|---|---|---|"]
    for t in r.thetas:
        m = [r.mean(case, t, sc, "rms") for sc in ("multi-amc", "amc", "appc")]
        paper = [paper_value(case, t, sc) for sc in ("multi-amc", "amc", "appc")]
        marks = []
        for s in r.seeds:
            ok = [o for ss, tt, o in r.ordering_cells(case) if ss == s and tt == t]
            marks.append("-" if not ok else ("ok" if ok[0] else "MISS"))
        lines.append(
            f"| {t:g} | {_f(m[0])} | {_f(m[1])} | {_f(m[2])} | {'/'.join(_f(p[0]) for p in paper)} | {' '.join(marks)} "
            f"| {_f(r.mean(case, t, 'multi-amc', 'convergence_s'), 1)} | {_f(r.mean(case, t, 'amc', 'convergence_s'), 1)} "
            f"| {_f(paper[0][1], 1)}/{_f(paper[1][1], 1)} | {_f(r.mean(case, t, 'multi-amc', 'switches'), 1)} |")
    return lines


def misses(r: Result) -> list[str]:
    """The criteria the variant misses, cell by cell."""
    out = []
    if not r.verified():
        out.append("criterion 1: the bank fails verify_bank with or without the delay")
    if r.diverged():
        out.append(f"criterion 2: {r.diverged()} runs diverge")
    for case in ("ideal", "noisy"):
        bad = [f"θ*={t:g} (seed {s})" for s, t, ok in r.ordering_cells(case) if not ok]
        if bad:
            out.append(f"criteria 3/4, {case}: orderings miss at {', '.join(bad)}")
        for s in r.seeds:
            if r.faster(case, s) < FASTER_AT_LEAST:
                slow = [f"θ*={t:g} ({_f(r.rows[s, case, t, 'multi-amc'].convergence_s, 1)} s vs AMC "
                        f"{_f(r.rows[s, case, t, 'amc'].convergence_s, 1)} s)" for t in r.thetas if t <= ORDER_THETA_MAX
                        and not (r.rows[s, case, t, 'multi-amc'].convergence_s < r.rows[s, case, t, 'amc'].convergence_s)]
                out.append(f"criterion 5, {case}, seed {s}: Multi-AMC faster for {r.faster(case, s)} of 6 θ* only; "
                           f"not faster at {', '.join(slow)}")
    return out


README_TEXT = """\
Two configurations ship. `config/two_cart.yaml` (the default) makes only the departures without which the printed
example does not run at all; `config/two_cart_robust.yaml` adds three more, chosen by `scripts/ablation.py`
(criterion, all variants and numbers in `results/ablation.md`), that make the noisy case (input noise + the 1-sample
unmodeled delay) work; its ideal case is the default's. Reproduce with `.venv/bin/python scripts/monte_carlo.py` and
`.venv/bin/python scripts/monte_carlo.py --config config/two_cart_robust.yaml` (20 runs per θ*, seed 0; the tables
below are those runs).

What each departure does, and why:

- **Bank designed by pole placement** (both files): the printed Table 1 bank stabilises no θ with C1..C6
  (`scripts/verify_bank.py config/paper_as_printed.yaml`), so the bank is redesigned for the printed nominal
  stiffnesses at A* = (z − 0.85)^7.
- **Monic Λp and n_d weight 0** (both files, and the robust file's ideal case): with the printed scaling the
  estimator barely moves (Δθ ≈ 3·10⁻⁵ in 100 s). The ablation confirms that any fixed n_d weight ≥ 10⁻² makes AMC
  and APPC diverge at small θ*, and w = 1 makes most runs of every scheme diverge.
- **Subsets inside the delayed stability intervals** (robust file): with the 1-sample delay, Ω_1, Ω_2 and Ω_5 stick
  out of their candidates' stability intervals and the blended loop is unstable for θ ≈ 0.08–0.17 (C2 fails, worst
  root 1.008). `scripts/verify_bank.py --delay 1 --propose` shrinks every delayed interval by 5 % (log scale) and
  centres each overlap on the neighbours' common stretch; C2 then holds with the delay (worst root 0.988) and
  without it (0.985). The price: AMC uses the same Ω_i in its mixer and gets worse (see 'Price' in
  `results/ablation.md`).
- **n_d weight derived from the delay bound, noisy case** (robust file): at every reference step the controllers'
  input jumps (|u| ≈ 1300 at θ* = 0.1), the one-sample delay's model error η = θ*(N_U/Λp)(z⁻¹ − 1)u is then about
  a fifth of θ*φ and in quadrature with it, and with m_s² = 1 + φ² the gradient law follows it: the estimate swings
  by up to ±40 % and crosses into the neighbouring subset's overlap, so the final controller's weight leaves
  [0.95, 1] after each step and the convergence time is set by the last step at 90 s (docs/noisy_case.md, with the
  figure). m_s² = 1 + φ² + w·n_d with w = θ̄²·Σ_j g_j² δ0^-(j−1) (g the impulse response of (N_U/Λp)(z⁻¹ − 1),
  θ̄ = 3.5, so w = 7.48·10⁻⁵) makes w·n_d ≥ η_delay² for every θ* ∈ Ω: it is the paper's dynamic normalisation with
  its weight sized by the assumed delay instead of 1, and it cuts the step's normalised gain about tenfold.
- **Switching on (14) in the noisy case** (robust file): the running maximum of (15) is fixed by the first transient,
  so the switching freezes on whichever estimator looked best then. With the derived normalisation the sum (14)
  and the forgetting cost λ = 0.99 give the same orderings and convergence times; (14) wins the pre-stated tie-break
  (noisy RMS ratio) by 0.03 %. Under persistent noise every J_i of (14) grows without bound, so assumption A2 of the
  HSL lemma (one bounded J), and with it the guarantee of finitely many switches, is lost; the hysteresis h still
  prevents chattering (about one switch per run was measured).

Not enough, or harmful: the delayed subsets with (15) still freeze; (14) or the forgetting cost with the printed
subsets diverges in 11–17 of the 280 noisy runs of two seeds (next to the band where C2 fails with the delay); a
warm-up of 50 samples before (15)'s maximum starts changes nothing; a fixed dead zone (Remark 2) either changes
nothing (at the noise floor) or makes AMC and APPC diverge (at the noise bound over Ω); the relative dead zone
(no update while |ζ − θ_i φ| ≤ 2/(2 − Γ) times the error bound) keeps Multi-AMC fast but freezes AMC's and APPC's
single estimator, whose bound must hold over all of Ω (θ̄ = 3.5), so they diverge at θ* = 0.05 and 0.1.
"""


def readme_tables(default: Result, chosen: Result, seed: int) -> list[str]:
    from multiamc_core.paper import paper_value
    out = []
    for case, title in (("ideal", "Table 2 (ideal case)"), ("noisy", "Table 3 (noisy case: input noise + 1-sample delay)")):
        out += [f"{title}: RMS of y − y_m over the first 50 s (convergence time in s), Multi-AMC / AMC / APPC", "",
                "| θ* | paper | two_cart.yaml | two_cart_robust.yaml |", "|---|---|---|---|"]
        for t in chosen.thetas:
            cells = []
            for r in (None, default, chosen):
                rms, conv = [], []
                for sc in ("multi-amc", "amc", "appc"):
                    if r is None:
                        v, c = paper_value(case, t, sc)
                    else:
                        row = r.rows[seed, case, t, sc]
                        v, c = row.rms, row.convergence_s
                    rms.append(_f(v))
                    if sc != "appc":
                        conv.append(_f(c, 1))
                cells.append(f"{' / '.join(rms)} ({' / '.join(conv)})")
            out.append(f"| {t:g} | " + " | ".join(cells) + " |")
        out.append("")
    return out


def all_variants_table(results, case: str, thetas) -> list[str]:
    """Every variant's mean RMS (Multi-AMC / AMC / APPC) and convergence (Multi-AMC / AMC) per θ*."""
    out = [f"## All variants, {case} case (mean RMS Multi-AMC / AMC / APPC; conv. s Multi-AMC / AMC)", "",
           "| variant | " + " | ".join(f"θ*={t:g}" for t in thetas) + " |",
           "|---|" + "---|" * len(thetas)]
    for r in results:
        cells = []
        for t in thetas:
            m, a, p = (r.mean(case, t, sc, "rms") for sc in ("multi-amc", "amc", "appc"))
            cm, ca = (r.mean(case, t, sc, "convergence_s") for sc in ("multi-amc", "amc"))
            cells.append(f"{_f(m)} / {_f(a)} / {_f(p)}; {_f(cm, 1)} / {_f(ca, 1)}")
        out.append(f"| {r.variant.name} | " + " | ".join(cells) + " |")
    return out + [""]


def write_report(path, results, winner, eligible, args, command, wall):
    by_name = {r.variant.name: r for r in results}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    out = [
        "# Ablation: making the noisy case work",
        "",
        f"Command: `{command}`  ",
        f"Date: {_dt.date.today().isoformat()}; commit {commit or '?'} (before this file); {wall:.0f} s wall; "
        f"{args.runs} runs per θ*, θ* = {', '.join(f'{t:g}' for t in args.thetas)}, seeds {', '.join(map(str, args.seeds))}; "
        "numbers are means over the seeds (each seed's mean is over its runs that did not diverge).",
        "",
        "## Choice criterion (fixed in scripts/ablation.py before the results were looked at)",
        "",
        CRITERION,
        "",
        "The five clauses and the tie rules are those of the first ablation; the variants of the excursion at the "
        "reference steps (`nd-delay`, `rdz` and their combinations, docs/noisy_case.md) were added later with their "
        "two departure knobs, and judged by the same rules.",
        "",
        "## Why the noisy case needed more (the mechanism)",
        "",
        "With the robust file of the first ablation (`delayed+forget-0.99`), Multi-AMC's convergence time in the noisy "
        "case was no better than AMC's for θ* ≤ 0.2: at every reference step the 1-sample delay's model error, about a "
        "fifth of θ*φ and in quadrature with it, is followed by the gradient law at nearly its full normalised gain "
        "(φ² ≫ 1 at small θ*), the estimate swings by up to ±40 % into the neighbouring subset's overlap, and the "
        "step at 90 s sets the convergence time of both schemes. The noise alone does nothing of the kind. Evidence, "
        "derivation of the remedies and the figures: `docs/noisy_case.md`, "
        "`docs/figures/drift_mechanism.png` (`.venv/bin/python scripts/drift_mechanism.py --previous`).",
        "",
        "![θσ, θ_i, ε_i m_s, m_s², n_d, φ and η around the steps: noisy, noise only, delay only]"
        "(../docs/figures/drift_mechanism.png)",
        "",
        "## Variants",
        "",
        "Orderings: (case, seed, θ*) cells meeting criteria 3 (θ* ≤ 1) and 4 (θ* = 2). Faster conv.: θ* ≤ 1 where "
        "Multi-AMC's convergence time is below AMC's, per seed. Noisy RMS M/A: the tie-break, mean over θ* ≤ 1 and the "
        "seeds of Multi-AMC's RMS / AMC's in the noisy case. Departures are listed per variant below.",
        "",
        *summary_table(results, winner),
        "",
        f"**Chosen: {winner.variant.name}** — " + (
            "meets every criterion; fewest departures among the eligible variants."
            if eligible else "NO variant meets every criterion; chosen by the fallback rule."),
        f"Eligible variants: {', '.join(r.variant.name for r in results if r.eligible()) or 'none'}.",
        "",
        "Departures per variant: " + "; ".join(f"{r.variant.name}: {', '.join(r.departures)}" for r in results) + ".",
        "",
    ]
    broken = [r for r in results if r.diverged()]
    if broken:
        out += ["Diverged runs by (case, scheme, θ*), both seeds together:", ""]
        for r in broken:
            counts = {}
            for (s, c, t, sc), row in r.rows.items():
                if row.diverged:
                    counts[c, sc, t] = counts.get((c, sc, t), 0) + row.diverged
            out.append(f"- {r.variant.name}: " + ", ".join(f"{c} {sc} θ*={t:g}: {n}" for (c, sc, t), n in sorted(counts.items())))
        out.append("")
    out += ["## Where the chosen configuration misses", ""]
    out += [f"- {m}" for m in misses(winner)] or ["- nowhere: every criterion holds"]
    if "default" in by_name and winner.variant.name != "default":
        base = by_name["default"]
        out += ["", "Price against the default (mean over the seeds and the θ* ≤ 1 of chosen / default RMS):", ""]
        for case in ("ideal", "noisy"):
            for sc in ("multi-amc", "amc", "appc"):
                ratio = [winner.mean(case, t, sc, "rms") / base.mean(case, t, sc, "rms") for t in winner.thetas
                         if t <= ORDER_THETA_MAX and winner.mean(case, t, sc, "rms") and base.mean(case, t, sc, "rms")]
                out.append(f"- {case}, {sc}: ×{np.mean(ratio):.3f}")
    out.append("")
    shown = [winner] + ([by_name["default"]] if "default" in by_name and winner.variant.name != "default" else [])
    for r in shown:
        for case in ("ideal", "noisy"):
            out += [f"### {r.variant.name}: {case} case", "", *detail_table(r, case), ""]
    for case in ("noisy", "ideal"):
        out += all_variants_table(results, case, args.thetas)
    if "default" in by_name:
        out += ["## README section (draft)", "", "### Reproducing the paper", "", README_TEXT, "",
                *readme_tables(by_name["default"], winner, args.seeds[0])]
    _cli.write_output_or_exit(path, "\n".join(out), "--output")


def main(argv=None) -> int:
    from multiamc_core.paper import PAPER_THETAS
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(_cli.DEFAULT_CONFIG), help="base scenario YAML (default: %(default)s)")
    parser.add_argument("--runs", type=int, default=20, help="runs per θ* (default 20)")
    parser.add_argument("--seeds", type=lambda s: [int(v) for v in s.split(",")], default=[0, 1],
                        help="comma-separated seeds (default 0,1)")
    parser.add_argument("--variants", default=None, help="comma-separated subset of the variant names (default: all)")
    parser.add_argument("--output", default=str(ROOT / "results" / "ablation.md"), help="report (default: %(default)s)")
    parser.add_argument("--list", action="store_true", help="list the variants and exit")
    args = parser.parse_args(argv)
    args.thetas = list(PAPER_THETAS)
    if args.list:
        for v in VARIANTS:
            print(f"{v.name:28} {v.what}")
        return 0
    if args.runs < 1 or any(s < 0 for s in args.seeds):
        _cli.fail("--runs must be >= 1 and seeds >= 0")
    variants = VARIANTS
    if args.variants:
        names = [n.strip() for n in args.variants.split(",")]
        unknown = [n for n in names if n not in {v.name for v in VARIANTS}]
        if unknown:
            _cli.fail(f"--variants: unknown {', '.join(unknown)} (see --list)")
        variants = [v for v in VARIANTS if v.name in names]
    from multiamc_core.config import ConfigError, read_parameter_file
    _cli.load_config_or_exit(args.config)  # a missing, unreadable or invalid file: one line, exit 2
    try:
        base_text = read_parameter_file(args.config)
    except ConfigError as exc:
        _cli.fail(str(exc))
    printed = _cli.load_config_or_exit(PRINTED_CONFIG)
    output = _cli.require_output_file(args.output, "--output")  # before the runs, so their results are never lost
    start = time.perf_counter()
    results = []
    for v in variants:
        r = run_variant(base_text, v, printed, args.runs, args.seeds, args.thetas)
        results.append(r)
        print(f"{v.name:28} {r.wall:6.1f} s  verify {'pass' if r.verified() else 'FAIL'}  diverged {r.diverged()}  "
              f"eligible {'yes' if r.eligible() else 'no'}", file=sys.stderr)
    winner, eligible = choose(results)
    command = " ".join([".venv/bin/python", "scripts/ablation.py", *(argv if argv is not None else sys.argv[1:])])
    write_report(output, results, winner, eligible, args, command, time.perf_counter() - start)
    print(f"chosen: {winner.variant.name} ({'meets the criterion' if eligible else 'criterion NOT met'}); "
          f"report written to {output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
