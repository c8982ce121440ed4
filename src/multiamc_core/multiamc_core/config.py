"""Scenario configuration: YAML in ROS 2 parameter-file layout, validated on load.

Layout: ``/**: ros__parameters:`` holds what every node shares (sample time,
plant model, subsets, bank, reference, cases, scenario); ``/**/plant``,
``/**/supervisor`` and ``/**/controller`` hold node-specific tuning (the
``/**/`` prefix makes ROS 2 hand a section to that node in any namespace).
Every error names the file, the field and the rule it breaks; unknown fields
are errors too. A node parses only the shared section and its own
(:func:`parse_sections` with ``node``), from its ROS parameters.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from .design import ControllerBank, design_bank
from .estimators import ErrorBounds, EstimatorSettings, delay_error_gain, noise_error_gain
from .family import TwoCart
from .polynomials import max_root_modulus, power_of_linear
from .switching import DEFAULT_FORGETTING, DEFAULT_WARMUP, SIGNALS

SCHEMES = ("multi-amc", "amc", "appc")
NODES = ("plant", "supervisor", "controller")
SHARED = "/**"
#: File key of each section -> the section's name in errors and in :func:`parse_sections`.
SECTIONS = {SHARED: SHARED, **{f"/**/{n}": n for n in NODES}}
#: Top-level fields of each node's own section (the rest are shared).
NODE_FIELDS = {"plant": ("initial_state_range",),
               "supervisor": ("estimator", "switching", "multi_amc", "amc"),
               "controller": ("appc",)}
CASES = ("ideal", "noisy")


_POSITIVE = dict(rule="> 0", check=lambda v: v > 0)


class ConfigError(ValueError):
    """An invalid configuration: names the file, the field and the rule."""

    def __init__(self, source: str, field_name: str, rule: str):
        super().__init__(f"{source}: {field_name}: {rule}")
        self.source, self.field, self.rule = source, field_name, rule


@dataclass(frozen=True)
class CaseConfig:
    """One experimental case (SPEC §1.7)."""

    noise_variance: float
    noise_clip_sigma: float
    input_delay: int
    signal: str
    # Robust options of the estimators in this case (defaults: the printed law, as before).
    error_bound_delay: int = 0  # assumed bound on the unmodeled input delay (samples)
    error_bound_noise: float = 0.0  # assumed bound d0 on |d| (N)
    normalisation: str = "fixed"  # fixed: w = estimator.nd_weight | delay_bound: w = θ̄² G (ErrorBounds)
    dead_zone: str = "fixed"  # fixed: estimator.dead_zone only | relative: also the relative dead zone


@dataclass(frozen=True)
class Config:
    """A validated scenario. Indices here are 0-based (the file's are 1-based)."""

    source: str
    sample_time: float
    plant: TwoCart
    lower: np.ndarray
    upper: np.ndarray
    bank: ControllerBank
    bank_design: str
    accept_failed_checks: bool
    printed_intervals: np.ndarray | None
    reference_low: float
    reference_high: float
    reference_period: float
    cases: dict[str, CaseConfig]
    scheme: str
    theta: float
    case: str
    seed: int
    duration: float
    raw: dict = field(repr=False, compare=False, default_factory=dict)
    # A node's own fields (None where the Config was parsed for another node, see parse_sections):
    initial_state_range: float | None = None  # plant
    estimator: EstimatorSettings | None = None  # supervisor, and below
    hysteresis: float | None = None
    initial_index: int | None = None
    initial_estimates: np.ndarray | None = None
    amc_initial_estimate: float | None = None
    switching_warmup: int = DEFAULT_WARMUP  # W of the signal max_average_warmup (samples)
    switching_forgetting: float = DEFAULT_FORGETTING  # λ of the signal forgetting
    appc_target_candidate: int | None = None  # controller, and below
    appc_target_theta: float | None = None

    @property
    def steps(self) -> int:
        """Number of samples of one run."""
        return int(round(self.duration / self.sample_time))

    @property
    def family(self):
        return self.plant.family()


class _Reader:
    """Reads fields from the parsed sections, recording which were used."""

    def __init__(self, source: str, sections: dict[str, dict]):
        self.source = source
        self.sections = sections
        self.used: set[tuple[str, str]] = set()

    def fail(self, name: str, rule: str):
        raise ConfigError(self.source, name, rule)

    def get(self, section: str, name: str, default: Any = ...):
        node: Any = self.sections.get(section, {})
        for part in name.split("."):
            if not isinstance(node, Mapping) or part not in node:
                if default is ...:
                    self.fail(name, f"missing (expected in section '{section}')")
                return default
            node = node[part]
        self.used.add((section, name))
        return node

    def number(self, section, name, default=..., *, rule=None, check=None) -> float:
        value = self.get(section, name, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(name, f"must be a finite number, got {value!r}")
        if check is not None and not check(value):
            self.fail(name, f"must be {rule}, got {value!r}")
        return float(value)

    def integer(self, section, name, default=..., *, rule=None, check=None) -> int:
        value = self.get(section, name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(name, f"must be a whole number, got {value!r}")
        if check is not None and not check(value):
            self.fail(name, f"must be {rule}, got {value!r}")
        return int(value)

    def choice(self, section, name, options, default=...) -> str:
        value = self.get(section, name, default)
        if value not in options:
            self.fail(name, f"must be one of {', '.join(options)}, got {value!r}")
        return value

    def vector(self, section, name, default=..., *, length=None) -> np.ndarray:
        value = self.get(section, name, default)
        if not isinstance(value, list) or not value:
            self.fail(name, f"must be a non-empty list of numbers, got {value!r}")
        for v in value:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                self.fail(name, f"must hold finite numbers only, got {v!r}")
        if length is not None and len(value) != length:
            self.fail(name, f"must have {length} entries, got {len(value)}")
        return np.asarray(value, dtype=float)

    def unused(self) -> list[str]:
        names = []
        for section, params in self.sections.items():
            for name in _leaf_names(params):
                if not any(s == section and (name == u or name.startswith(u + ".")) for s, u in self.used):
                    names.append(f"{section}: {name}")
        return names


def _leaf_names(node: Mapping, prefix: str = "") -> list[str]:
    names = []
    for key, value in node.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            names.extend(_leaf_names(value, name + "."))
        else:
            names.append(name)
    return names


def _parse(source: str, text: str) -> dict[str, dict]:
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(source, "(file)", f"not valid YAML: {exc}") from None
    if not isinstance(document, Mapping):
        raise ConfigError(source, "(file)", "must be a mapping of node names to {ros__parameters: ...}")
    sections = {}
    for key, body in document.items():
        if key not in SECTIONS:
            hint = f" (write '/**/{key}' so that ROS 2 hands it to the node in any namespace)" if key in NODES else ""
            raise ConfigError(source, str(key), f"unknown node section (expected {', '.join(SECTIONS)}){hint}")
        if not isinstance(body, Mapping) or set(body) != {"ros__parameters"} or not isinstance(body["ros__parameters"], Mapping):
            raise ConfigError(source, str(key), "must contain exactly one mapping 'ros__parameters'")
        sections[SECTIONS[key]] = dict(body["ros__parameters"])
    return sections


def _apply_overrides(reader: _Reader, overrides: Mapping[str, Any]) -> None:
    """Set dotted fields; an optional field absent from the file may be added under an existing parent
    (a name that is no field at all is then reported by the unknown-field check)."""
    for name, value in overrides.items():
        top = name.split(".")[0]
        owners = [s for s, params in reader.sections.items() if top in params]
        if not owners:
            reader.fail(name, "override of an unknown field")
        node = reader.sections[owners[0]]
        *parents, leaf = name.split(".")
        for part in parents:
            if not isinstance(node.get(part), Mapping):
                reader.fail(name, "override of an unknown field")
            node[part] = dict(node[part])
            node = node[part]
        if not parents and leaf not in node:
            reader.fail(name, "override of an unknown field")
        node[leaf] = value


def load_config(path, overrides: Mapping[str, Any] | None = None) -> Config:
    """Load and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        YAML file in ROS 2 parameter-file layout.
    overrides : mapping, optional
        Dotted field names to replace before validation, e.g.
        ``{"scenario.theta": 0.5, "scenario.case": "noisy"}``.

    Raises
    ------
    ConfigError
        Naming the file, the field and the rule broken.
    """
    source = str(path)
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(source, "(file)", f"cannot be read: {exc.strerror}") from None
    return parse_config(text, source, overrides)


def parse_config(text: str, source: str = "<string>", overrides: Mapping[str, Any] | None = None) -> Config:
    """Validate configuration text (see :func:`load_config`)."""
    return parse_sections(_parse(source, text), source, overrides)


def split_parameters(parameters: Mapping[str, Any], node: str) -> dict[str, dict]:
    """Sections from one node's flat ROS parameters (dotted names): its own fields and the shared ones."""
    sections: dict[str, dict] = {SHARED: {}, node: {}}
    for name, value in parameters.items():
        *parents, leaf = name.split(".")
        target = sections[node if (parents or [leaf])[0] in NODE_FIELDS[node] else SHARED]
        for part in parents:
            target = target.setdefault(part, {})
        target[leaf] = value
    return sections


def parse_sections(sections: dict[str, dict], source: str, overrides: Mapping[str, Any] | None = None,
                   node: str | None = None) -> Config:
    """Validate parsed sections (section name -> nested fields).

    Parameters
    ----------
    sections : dict
        ``{"/**": {...}, "plant": {...}, "supervisor": {...}, "controller": {...}}``.
    source : str
        What the errors name as the origin (a file, or a node's parameters).
    overrides : mapping, optional
        Dotted field names to replace before validation.
    node : {'plant', 'supervisor', 'controller'}, optional
        Validate only the shared section and this node's; the fields of the
        other nodes' sections are then None in the returned Config.
    """
    raw = copy.deepcopy(sections)
    sections = copy.deepcopy(sections)
    r = _Reader(source, sections)
    _apply_overrides(r, overrides or {})
    g = "/**"
    positive = _POSITIVE
    ts = r.number(g, "sample_time", **positive)
    mass = r.number(g, "plant_model.mass", **positive)
    friction = r.number(g, "plant_model.friction", rule=">= 0", check=lambda v: v >= 0)
    omega = r.vector(g, "plant_model.omega", length=2)
    if not 0 < omega[0] < omega[1]:
        r.fail("plant_model.omega", f"must be [L, U] with 0 < L < U, got {omega.tolist()}")
    plant = TwoCart(mass, friction, ts, (float(omega[0]), float(omega[1])))
    family = plant.family()

    lower = r.vector(g, "subsets.lower")
    upper = r.vector(g, "subsets.upper", length=len(lower))
    n = len(lower)
    for i in range(n):
        if not lower[i] < upper[i]:
            r.fail("subsets", f"subset {i + 1}: L < U is violated ([{lower[i]}, {upper[i]}])")
        if lower[i] < omega[0] or upper[i] > omega[1]:
            r.fail("subsets", f"subset {i + 1} [{lower[i]}, {upper[i]}] is not inside Ω = {omega.tolist()}")
    order = np.argsort(lower)
    reach = omega[0]
    for i in order:
        if lower[i] > reach:
            r.fail("subsets", f"the subsets do not cover Ω: gap between {reach} and {lower[i]}")
        reach = max(reach, upper[i])
    if reach < omega[1]:
        r.fail("subsets", f"the subsets do not cover Ω: gap between {reach} and {omega[1]}")

    design = r.choice(g, "bank.design", ("pole_placement", "coefficients"))
    if design == "pole_placement":
        nominal = r.vector(g, "bank.nominal", length=n)
        for i, th in enumerate(nominal):
            if not omega[0] <= th <= omega[1]:
                r.fail("bank.nominal", f"candidate {i + 1}: nominal θ = {th} is outside Ω")
        pole = r.number(g, "bank.pole", rule="inside the unit circle (|pole| < 1)", check=lambda v: abs(v) < 1)
        bank = design_bank(family, nominal, pole)
    else:
        bank = _read_coefficient_bank(r, g, n)
    accept_failed = r.get(g, "bank.accept_failed_checks", False)
    if not isinstance(accept_failed, bool):
        r.fail("bank.accept_failed_checks", f"must be true or false, got {accept_failed!r}")
    printed = None
    if r.get(g, "bank.printed_intervals", None) is not None:
        lo = r.vector(g, "bank.printed_intervals.lower", length=n)
        hi = r.vector(g, "bank.printed_intervals.upper", length=n)
        printed = np.stack([lo, hi], axis=-1)

    ref_low = r.number(g, "reference.low")
    ref_high = r.number(g, "reference.high")
    period = r.number(g, "reference.period", **positive)
    half = period / 2 / ts
    if abs(half - round(half)) > 1e-9 or round(half) < 1:
        r.fail("reference.period", f"half a period must be a whole number of samples (Ts = {ts}), got {period}")

    cases = {}
    for name in CASES:
        p = f"cases.{name}."
        cases[name] = CaseConfig(
            noise_variance=r.number(g, p + "noise_variance", rule=">= 0", check=lambda v: v >= 0),
            noise_clip_sigma=r.number(g, p + "noise_clip_sigma", **positive),
            input_delay=r.integer(g, p + "input_delay", rule="a whole number of samples >= 0", check=lambda v: v >= 0),
            signal=r.choice(g, p + "signal", SIGNALS),
            **_read_case_robustness(r, g, p),
        )

    scheme = r.choice(g, "scenario.scheme", SCHEMES)
    theta = r.number(g, "scenario.theta", rule=f"inside Ω = {omega.tolist()}",
                     check=lambda v: omega[0] <= v <= omega[1])
    case = r.choice(g, "scenario.case", CASES)
    seed = r.integer(g, "scenario.seed", rule=">= 0", check=lambda v: v >= 0)
    duration = r.number(g, "scenario.duration", rule="at least one sample", check=lambda v: v >= ts)
    def wanted(section: str) -> bool:
        return node is None or node == section

    state_range = None
    if wanted("plant"):
        state_range = r.number("plant", "initial_state_range", rule=">= 0", check=lambda v: v >= 0)
    supervisor = _supervisor_fields(r, family, n, lower, upper, omega, cases) if wanted("supervisor") else {}
    target_candidate = target_theta = None
    if wanted("controller"):
        c = "controller"
        target_candidate = r.integer(c, "appc.target_candidate", rule=f"a candidate index in 1..{n}",
                                     check=lambda v: 1 <= v <= n) - 1
        target_theta = r.number(c, "appc.target_theta", rule=f"inside Ω = {omega.tolist()}",
                                check=lambda v: omega[0] <= v <= omega[1])

    extra = r.unused()
    if extra:
        section, name = extra[0].split(": ", 1)
        r.fail(name, f"unknown field in section '{section}'")

    return Config(
        source=source, sample_time=ts, plant=plant, lower=lower, upper=upper, bank=bank, bank_design=design,
        accept_failed_checks=accept_failed, printed_intervals=printed,
        appc_target_candidate=target_candidate, appc_target_theta=target_theta,
        reference_low=ref_low, reference_high=ref_high, reference_period=period, cases=cases,
        scheme=scheme, theta=theta, case=case, seed=seed, duration=duration, initial_state_range=state_range,
        raw=raw, **supervisor,
    )


def _supervisor_fields(r: _Reader, family, n: int, lower, upper, omega, cases) -> dict:
    """The supervisor's own section: estimators, switching, initial estimates (Config fields)."""
    s, positive = "supervisor", _POSITIVE
    gain = r.number(s, "estimator.gain", **positive)
    delta0 = r.number(s, "estimator.delta0", rule="in (0, 1]", check=lambda v: 0 < v <= 1)
    nd_weight = r.number(s, "estimator.nd_weight", rule=">= 0", check=lambda v: v >= 0)
    filter_pole = r.number(s, "estimator.filter_pole", rule="inside the unit circle (Λp Schur)", check=lambda v: abs(v) < 1)
    filter_gain = r.number(s, "estimator.filter_gain", **positive)
    dead_zone = r.number(s, "estimator.dead_zone", 0.0, rule=">= 0 (0: no dead zone)", check=lambda v: v >= 0)
    lam = power_of_linear(filter_pole, family.order, filter_gain)
    if not max_root_modulus(lam) < 1:
        r.fail("estimator.filter_pole", "Λp must be Schur")
    hysteresis = r.number(s, "switching.hysteresis", **positive)
    initial_index = r.integer(s, "switching.initial_index", rule=f"a candidate index in 1..{n}", check=lambda v: 1 <= v <= n)
    warmup = r.integer(s, "switching.warmup", DEFAULT_WARMUP, rule="a whole number of samples >= 0",
                       check=lambda v: v >= 0)
    forgetting = r.number(s, "switching.forgetting", DEFAULT_FORGETTING, rule="in (0, 1]",
                          check=lambda v: 0 < v <= 1)
    initial = r.vector(s, "multi_amc.initial_estimates", None, length=n) if r.get(s, "multi_amc.initial_estimates", None) is not None else (lower + upper) / 2
    for i, th in enumerate(initial):
        if not lower[i] <= th <= upper[i]:
            r.fail("multi_amc.initial_estimates", f"estimate {i + 1} = {th} is outside its subset [{lower[i]}, {upper[i]}]")
    amc_initial = r.number(s, "amc.initial_estimate", rule=f"inside Ω = {omega.tolist()}", check=lambda v: omega[0] <= v <= omega[1])
    _check_case_robustness(r, cases, gain, delta0, lam)
    return dict(estimator=EstimatorSettings(gain=gain, delta0=delta0, nd_weight=nd_weight, filter_poly=lam,
                                            dead_zone=dead_zone),
                hysteresis=hysteresis, initial_index=initial_index - 1, initial_estimates=initial,
                amc_initial_estimate=amc_initial, switching_warmup=warmup, switching_forgetting=forgetting)


def _read_coefficient_bank(r: _Reader, g: str, n: int) -> ControllerBank:
    nums, dens = [], []
    for kind, store in (("numerators", nums), ("denominators", dens)):
        table = r.get(g, f"bank.{kind}")
        expected = {f"c{i + 1}" for i in range(n)}
        if not isinstance(table, Mapping) or set(table) != expected:
            r.fail(f"bank.{kind}", f"must map c1..c{n} (one per subset) to coefficient lists")
        for i in range(n):
            store.append(r.vector(g, f"bank.{kind}.c{i + 1}"))
    den_len, num_len = len(dens[0]), len(nums[0])
    for i in range(n):
        name = f"c{i + 1}"
        if len(dens[i]) != den_len:
            r.fail(f"bank.denominators.{name}", f"must have {den_len} coefficients like c1, got {len(dens[i])}")
        if len(nums[i]) != num_len:
            r.fail(f"bank.numerators.{name}", f"must have {num_len} coefficients like c1, got {len(nums[i])}")
        if dens[i][0] != 1.0:
            r.fail(f"bank.denominators.{name}", f"R_i must be monic (leading coefficient 1), got {dens[i][0]}")
    if num_len > den_len:
        r.fail("bank.numerators", "each candidate must be proper (deg S_i <= deg R_i)")
    return ControllerBank(numerators=np.array(nums), denominators=np.array(dens))


NORMALISATIONS = ("fixed", "delay_bound")
DEAD_ZONES = ("fixed", "relative")


def _read_case_robustness(r: _Reader, g: str, p: str) -> dict:
    """The optional robust fields of one case (see CaseConfig); absent fields keep the printed law."""
    return dict(
        error_bound_delay=r.integer(g, p + "error_bound_delay", 0, rule="a whole number of samples >= 0",
                                    check=lambda v: v >= 0),
        error_bound_noise=r.number(g, p + "error_bound_noise", 0.0, rule=">= 0", check=lambda v: v >= 0),
        normalisation=r.choice(g, p + "normalisation", NORMALISATIONS, "fixed"),
        dead_zone=r.choice(g, p + "dead_zone", DEAD_ZONES, "fixed"),
    )


def _check_case_robustness(r: _Reader, cases: dict, gain: float, delta0: float, lam) -> None:
    """Each robust option needs the bound it is derived from (errors name the field)."""
    for name, case in cases.items():
        p = f"cases.{name}."
        if case.normalisation == "delay_bound" and case.error_bound_delay < 1:
            r.fail(p + "normalisation", f"'delay_bound' needs {p}error_bound_delay >= 1, got {case.error_bound_delay}")
        if case.dead_zone == "relative":
            if case.error_bound_delay < 1 and case.error_bound_noise <= 0:
                r.fail(p + "dead_zone", f"'relative' needs {p}error_bound_delay >= 1 or {p}error_bound_noise > 0")
            if not gain < 2:
                r.fail(p + "dead_zone", f"'relative' needs estimator.gain < 2 (its threshold is 2/(2 - Γ)), got {gain}")
        if case.error_bound_delay > 0 and not delta0 > max_root_modulus(lam) ** 2:
            r.fail("estimator.delta0", f"must exceed the squared largest root of Λp ({max_root_modulus(lam) ** 2:.4g}) "
                   f"for the delay bound of {p}error_bound_delay, got {delta0}")


def case_error_bounds(config: Config, cases, upper) -> ErrorBounds | None:
    """Per-run :class:`ErrorBounds` of a batch whose runs have the given cases; None where no case uses them.

    ``upper`` holds the estimators' upper bounds U_i (θ̄ = max |U_i| for the derived normalisation).
    """
    chosen = [config.cases[c] for c in cases]
    if all(c.normalisation == "fixed" and c.dead_zone == "fixed" for c in chosen):
        return None
    est = config.estimator
    lam = est.filter_poly
    theta_max = float(np.max(np.abs(upper)))
    delay = np.array([delay_error_gain(config.family, lam, c.error_bound_delay, est.delta0) for c in chosen])
    noise = noise_error_gain(config.family, lam) * np.array([c.error_bound_noise for c in chosen])
    derived = np.array([c.normalisation == "delay_bound" for c in chosen])
    return ErrorBounds(nd_weight=np.where(derived, theta_max**2 * delay**2, est.nd_weight), derived_nd=derived,
                       delay_gain=delay, noise_gain=noise, relative=np.array([c.dead_zone == "relative" for c in chosen]))
