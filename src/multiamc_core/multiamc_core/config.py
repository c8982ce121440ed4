"""Scenario configuration: YAML in ROS 2 parameter-file layout, validated on load.

Layout: ``/**: ros__parameters:`` holds what every node shares (sample time,
plant model, subsets, bank, reference, cases, scenario); ``/**/plant``,
``/**/supervisor`` and ``/**/controller`` hold node-specific tuning (the
``/**/`` prefix makes ROS 2 hand a section to that node in any namespace).
Every error names the file, the field and the rule it breaks; unknown fields
are errors too. A node parses only the shared section and its own
(:func:`parse_sections` with ``node``), from its ROS parameters.

The plant model (``plant_model.model``) is the paper's two carts with unknown
stiffness (``two_cart``, p = 1, the default), the two carts with unknown
stiffness and mass of cart 2 (``two_cart_mass``, p = 2) or any θ-affine
transfer function given by its coefficient rows (``affine_tf``). For p ≥ 2
every point of R^p has its own key (``c1``..``cN``, ``t1``..``tK``), since
parameter files allow no nested lists; see docs/general_plant.md.
"""
from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from .design import ControllerBank, design_bank
from .estimators import EstimatorSettings
from .family import (AffinePlantFamily, AffineTransferFunction, TwoCart, TwoCartMass, box_vertices, format_box,
                     format_point, point_value, uncovered_point)
from .polynomials import pad_left, power_of_linear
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
PLANT_MODELS = ("two_cart", "two_cart_mass", "affine_tf")


_POSITIVE = dict(rule="> 0", check=lambda v: v > 0)


#: What each configuration field means (for the nodes' ROS parameter descriptions); ``*`` stands for an
#: index (c1, c2, ... for candidates, t1, ... for Monte Carlo points, d0/n0, ... for polynomial rows).
FIELD_DESCRIPTIONS = {
    "sample_time": "sample time Ts (s)",
    "plant_model.model": "plant family: two_cart (unknown stiffness), two_cart_mass (stiffness and mass), affine_tf",
    "plant_model.mass": "cart mass M (kg)", "plant_model.mass1": "first cart's mass m1 (kg)",
    "plant_model.mass2": "second cart's mass m2 (kg), nominal", "plant_model.stiffness": "spring stiffness k (N/m)",
    "plant_model.friction": "viscous friction b (N s/m)",
    "plant_model.omega": "Ω, the set of the unknown parameter: [lower, upper]",
    "plant_model.omega.lower": "Ω's lower corner (one value per parameter)",
    "plant_model.omega.upper": "Ω's upper corner (one value per parameter)",
    "plant_model.parameters.names": "names of the unknown parameters θ_1..θ_p",
    "plant_model.parameters.units": "units of the unknown parameters",
    "plant_model.output_unit": "unit of the output y, for reports and figures (optional; default none)",
    "plant_model.denominator.*": "a row of D0(z, θ) = D_0 + Σ θ_j D_j, descending powers of z",
    "plant_model.numerator.*": "a row of N0(z, θ) = N_0 + Σ θ_j N_j, descending powers of z",
    "subsets.lower": "lower ends of the subsets Ω_i, one per candidate",
    "subsets.upper": "upper ends of the subsets Ω_i, one per candidate",
    "subsets.lower.*": "lower corner of subset Ω_i", "subsets.upper.*": "upper corner of subset Ω_i",
    "bank.design": "pole_placement (designed at the nominal points) or coefficients (given)",
    "bank.nominal": "nominal θ_i of each candidate", "bank.nominal.*": "nominal θ_i of candidate i",
    "bank.pole": "design pole: closed loop (z - pole)^(2n - 1) at each nominal point",
    "bank.numerators.*": "S_i of candidate i (descending powers of z)",
    "bank.denominators.*": "R_i of candidate i, monic (descending powers of z)",
    "bank.accept_failed_checks": "run a bank that fails verification anyway",
    "bank.integrator": "the controller integrates the candidates' blend, u = z/(z - 1)·Σ β_i u_i (the internal model "
                       "of a constant y_m, for a plant without a pole at z = 1); the candidates are designed for "
                       "the plant behind it (optional; default false)",
    "bank.printed_intervals.lower": "the paper's printed stability intervals, lower ends (for comparison only)",
    "bank.printed_intervals.upper": "the paper's printed stability intervals, upper ends (for comparison only)",
    "reference.low": "square-wave reference y_m, low level", "reference.high": "square-wave reference y_m, high level",
    "reference.period": "square-wave reference y_m, period (s)",
    "cases.*.noise_variance": "variance of the white input noise d",
    "cases.*.noise_clip_sigma": "the noise is clipped to ± this many standard deviations",
    "cases.*.input_delay": "unmodeled input delay τ (samples)",
    "cases.*.signal": "switching signal: sum (14), max_average (15), max_average_warmup, forgetting",
    "cases.*.normalisation": "n_d weight in m_s²: fixed (estimator.nd_weight) or delay_bound (derived from the delay)",
    "cases.*.dead_zone": "dead zone: fixed (estimator.dead_zone) or relative (from the modelling-error bound)",
    "cases.*.error_bound_delay": "assumed bound on the unmodeled delay (samples), for the derived options",
    "cases.*.error_bound_noise": "assumed bound on the input noise, for the derived options",
    "scenario.scheme": "multi-amc, amc or appc", "scenario.theta": "the true parameter θ* (within Ω)",
    "scenario.case": "ideal or noisy", "scenario.seed": "seed of the initial state and the noise",
    "scenario.duration": "run length (s)",
    "monte_carlo.thetas": "the θ* of the Monte Carlo grid (p = 1: a list of numbers)",
    "monte_carlo.thetas.*": "a θ* of the Monte Carlo grid", "verification.grid_points": "grid points per axis of Ω",
    "initial_state_range": "initial cart positions (m) and velocities (m/s) drawn from U[-r, r]",
    "estimator.gain": "adaptation gain Γ (a number, or one per parameter)", "estimator.delta0": "δ0 of n_d",
    "estimator.nd_weight": "weight w of n_d in m_s² = 1 + φᵀφ + w n_d",
    "estimator.filter_pole": "root of Λp = filter_gain (z - filter_pole)^n", "estimator.filter_gain": "gain of Λp",
    "estimator.dead_zone": "no update while |ε m_s| is below this (0: none)",
    "switching.hysteresis": "hysteresis h of the switching logic", "switching.initial_index": "σ(0), 1-based",
    "switching.warmup": "samples before (15)'s maximum starts", "switching.forgetting": "λ of the forgetting signal",
    "switching.tie_band": "relative width within which performance signals count as tied (0: the printed rule)",
    "multi_amc.initial_estimates": "θ_i(0) of each estimator (default: the subsets' midpoints)",
    "amc.initial_estimate": "θ(0) of the single estimator (AMC, APPC)",
    "appc.target_candidate": "APPC's target closed loop is this candidate's nominal one (1-based)",
    "appc.target_theta": "... at this θ",
}


def describe_field(name: str) -> str:
    """What a configuration field means (FIELD_DESCRIPTIONS), or a plain pointer when it is not listed."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):  # exact, then with an index part replaced by '*'
        for candidate in (".".join(parts[:i]), ".".join(parts[:i - 1] + ["*"] + parts[i:])):
            if candidate in FIELD_DESCRIPTIONS:
                return FIELD_DESCRIPTIONS[candidate]
    return f"configuration field {name} (see the scenario file)"


class ConfigError(ValueError):
    """An invalid configuration: names the file, the field and the rule."""

    def __init__(self, source: str, field_name: str, rule: str):
        super().__init__(f"{source}: {field_name}: {rule}")
        self.source, self.field, self.rule = source, field_name, rule


@dataclass(frozen=True)
class CaseConfig:
    """One experimental case (docs/algorithm.md §9)."""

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
    """A validated scenario. Indices here are 0-based (the file's are 1-based).

    Parameter points are arrays with the p parameters on the last axis:
    ``lower``/``upper``/``initial_estimates`` (N, p), ``amc_initial_estimate``
    and ``appc_target_theta`` (p,), ``theta`` (θ* of the scenario) (p,).
    """

    source: str
    sample_time: float
    plant: TwoCart | TwoCartMass | AffineTransferFunction
    lower: np.ndarray
    upper: np.ndarray
    bank: ControllerBank
    bank_design: str
    integrator: bool  # the controller integrates the blend: u = z/(z - 1)·Σ β_i u_i (see loop_family)
    accept_failed_checks: bool
    printed_intervals: np.ndarray | None
    reference_low: float
    reference_high: float
    reference_period: float
    cases: dict[str, CaseConfig]
    scheme: str
    theta: float | np.ndarray
    case: str
    seed: int
    duration: float
    raw: dict = field(repr=False, compare=False, default_factory=dict)
    # A node's own fields (None where the Config was parsed for another node, see parse_sections):
    initial_state_range: float | None = None  # plant
    estimator: EstimatorSettings | None = None  # supervisor, and below
    hysteresis: float | None = None
    initial_index: int | None = None
    initial_estimates: np.ndarray | None = None  # (N, p)
    amc_initial_estimate: np.ndarray | None = None  # (p,)
    switching_warmup: int = DEFAULT_WARMUP  # W of the signal max_average_warmup (samples)
    switching_forgetting: float = DEFAULT_FORGETTING  # λ of the signal forgetting
    switching_tie_band: float = 0.0  # relative tie band of the switching logic (0: eq. 17 as printed)
    appc_target_candidate: int | None = None  # controller, and below
    appc_target_theta: np.ndarray | None = None  # (p,)
    grid_points: tuple[int, ...] = ()  # the file's verification grid points per coordinate (): the default grid
    monte_carlo_thetas: np.ndarray | None = None  # (K, p): the file's default θ* grid, if it names one

    @property
    def steps(self) -> int:
        """Number of samples of one run."""
        return int(round(self.duration / self.sample_time))

    @property
    def family(self) -> AffinePlantFamily:
        """The plant's family (the estimators' model)."""
        return self.plant.family()

    @property
    def loop_family(self) -> AffinePlantFamily:
        """The family the bank's candidates S_i/R_i close the loop around: the plant's, or with ``integrator``
        the plant behind the controller's integrator z/(z - 1) (D0·(z - 1), z·N0)."""
        family = self.plant.family()
        return family.with_integrator() if self.integrator else family

    @property
    def parameter_count(self) -> int:
        """Number p of unknown parameters."""
        return self.lower.shape[1]

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return self.family.names

    @property
    def parameter_units(self) -> tuple[str, ...]:
        return self.family.units

    @property
    def output_unit(self) -> str:
        """Unit of y ("" when the file gives none)."""
        return self.family.output_unit

    def points(self, thetas) -> np.ndarray:
        """Parameter points of a batch as (B, p), from any array of B·p numbers in that order (for p = 1 a flat
        list of B numbers)."""
        return np.asarray(thetas, dtype=float).reshape(-1, self.parameter_count)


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
        if not -INT64_MAX - 1 <= value <= INT64_MAX:
            self.fail(name, f"must fit a 64-bit integer (at most {INT64_MAX}, as a ROS 2 parameter), got {value}")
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

    def points(self, section, name, p: int, count=None, default=..., prefix: str = "c") -> np.ndarray:
        """Points of R^p, shape (count, p): for p = 1 a list of numbers, for p ≥ 2 a mapping
        ``<prefix>1..<prefix>K`` of p-vectors (ROS 2 parameter files allow no nested lists)."""
        if p == 1:
            return self.vector(section, name, default, length=count)[:, None]
        table = self.get(section, name, default)
        size = len(table) if isinstance(table, Mapping) else 0
        expected = {f"{prefix}{i + 1}" for i in range(size if count is None else count)}
        if not isinstance(table, Mapping) or not table or set(table) != expected:
            want = f"{prefix}1..{prefix}{count}" if count is not None else f"{prefix}1..{prefix}K"
            self.fail(name, f"must map {want} to lists of p = {p} numbers (one per point), got {table!r}")
        return np.array([self.vector(section, f"{name}.{prefix}{i + 1}", length=p) for i in range(len(expected))])

    def point(self, section, name, p: int, lower, upper, default=...) -> np.ndarray:
        """One point of the box [lower, upper] ⊂ R^p: a number for p = 1, a list of p numbers otherwise."""
        if p == 1:
            omega = [float(lower[0]), float(upper[0])]
            given = self.get(section, name, default)
            if isinstance(given, (list, tuple)):
                self.fail(name, f"must be a finite number (this file has one unknown parameter), got a list of "
                                f"{len(given)}: {given!r}")
            return np.array([self.number(section, name, default, rule=f"inside Ω = {omega}",
                                         check=lambda v: omega[0] <= v <= omega[1])])
        value = self.vector(section, name, default, length=p)
        if np.any(value < lower) or np.any(value > upper):
            self.fail(name, f"must be inside Ω = {format_box(lower, upper)}, got {value.tolist()}")
        return value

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


#: Largest integer a ROS 2 parameter holds (int64): larger whole numbers are refused by the nodes, so here too.
INT64_MAX = 2 ** 63 - 1


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader reading a file as rcl's parameter parser does: ``1e-9`` (no dot, no sign in the
    exponent) is a number, and anchors and aliases (``&a`` / ``*a``), which rcl refuses, are refused here too.
    A key given twice in one mapping is refused (YAML would keep the last one without a word)."""

    def construct_mapping(self, node, deep=False):
        first = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                earlier = first.setdefault(key, key_node)
            except TypeError:  # an unhashable key: the safe loader's own error says so
                continue
            if earlier is not key_node:
                raise yaml.MarkedYAMLError(None, None, f"{key!r} is given twice (first at line "
                                           f"{earlier.start_mark.line + 1}); write each key once", key_node.start_mark)
        return super().construct_mapping(node, deep)

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise yaml.MarkedYAMLError(None, None, "YAML aliases (*name) are not allowed: ROS 2 parameter files "
                                       "cannot hold them; write the value out", mark)
        return super().compose_node(parent, index)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789"))


def yaml_value(text: str):
    """One value in YAML syntax (a ``--param``/``-p`` value) as the configuration files read it."""
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.YAMLError:
        return text  # as rcl does: what is not YAML is a string, which the field's check then names


def read_parameter_file(path) -> str:
    """The text of a parameter file; ConfigError when it cannot be read or is not UTF-8."""
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(source, "(file)", f"cannot be read: {exc.strerror}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(source, "(file)", f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                          f"{exc.start})") from None


def check_parameter_file(path) -> None:
    """What a node checks of each ``--params-file`` before rcl reads it: readable, UTF-8 and YAML without
    aliases, as :func:`load_config` reads it (ConfigError, one line, otherwise)."""
    _yaml_document(str(path), read_parameter_file(path))


def _yaml_document(source: str, text: str):
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
        raise ConfigError(source, "(file)", f"not valid YAML{where}: {problem}") from None


def _parse(source: str, text: str) -> dict[str, dict]:
    document = _yaml_document(source, text)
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
    return parse_config(read_parameter_file(path), str(path), overrides)


def load_sections(path) -> dict[str, dict]:
    """The sections of a scenario file (section name -> nested fields), unvalidated: for tools that fill them in."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(str(path), "(file)", f"cannot be read: {exc.strerror}") from None
    return _parse(str(path), text)


def parse_plant(sections: dict[str, dict], source: str):
    """Only the sample time and the plant model of the sections (validated): (Ts, plant)."""
    r = _Reader(source, copy.deepcopy(sections))
    ts = r.number(SHARED, "sample_time", **_POSITIVE)
    return ts, _read_plant_model(r, SHARED, ts)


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


def _unknown_field(name: str, section: str, node: str | None) -> str:
    """Why ``name`` (found in ``section``) is not read: a field of another node's section, or none at all. A
    node's own parameters come flat (:func:`split_parameters`), so there the section is '/**' or the node's."""
    owner = next((n for n, fields in NODE_FIELDS.items() if name.split(".")[0] in fields), None)
    if owner is not None and owner != node and node is not None:
        return (f"a field of the {owner}'s section ('/**/{owner}'), which the {node} does not read: give it to the "
                f"{owner} only")
    if node is not None and section == SHARED:
        return f"unknown field (in section '/**' or '/**/{node}')"
    return f"unknown field in section '{section}'"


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
    plant = _read_plant_model(r, g, ts)
    family = plant.family()
    p = family.parameter_count
    box_low, box_high = family.lower, family.upper
    omega_text = format_box(box_low, box_high)

    lower = r.points(g, "subsets.lower", p)
    upper = r.points(g, "subsets.upper", p, count=len(lower))
    n = len(lower)
    _check_boxes(r, lower, upper, box_low, box_high)

    integrator = r.get(g, "bank.integrator", False)
    if not isinstance(integrator, bool):
        r.fail("bank.integrator", f"must be true or false, got {integrator!r}")
    loop_family = family.with_integrator() if integrator else family
    design = r.choice(g, "bank.design", ("pole_placement", "coefficients"))
    if design == "pole_placement":
        nominal = r.points(g, "bank.nominal", p, count=n)
        for i, th in enumerate(nominal):
            if np.any(th < box_low) or np.any(th > box_high):
                r.fail("bank.nominal", f"candidate {i + 1}: nominal θ = {point_value(th)} is outside Ω")
        pole = r.number(g, "bank.pole", rule="inside the unit circle (|pole| < 1)", check=lambda v: abs(v) < 1)
        bank = design_bank(loop_family, nominal, pole)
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
        c = f"cases.{name}."
        cases[name] = CaseConfig(
            noise_variance=r.number(g, c + "noise_variance", rule=">= 0", check=lambda v: v >= 0),
            noise_clip_sigma=r.number(g, c + "noise_clip_sigma", **positive),
            input_delay=r.integer(g, c + "input_delay", rule="a whole number of samples >= 0", check=lambda v: v >= 0),
            signal=r.choice(g, c + "signal", SIGNALS),
            **_read_case_robustness(r, g, c),
        )

    scheme = r.choice(g, "scenario.scheme", SCHEMES)
    theta = r.point(g, "scenario.theta", p, box_low, box_high)
    _check_physical(r, plant, "scenario.theta", theta[None])
    case = r.choice(g, "scenario.case", CASES)
    seed = r.integer(g, "scenario.seed", rule=">= 0", check=lambda v: v >= 0)
    duration = r.number(g, "scenario.duration", rule="at least one sample", check=lambda v: v >= ts)
    grid_points = ()
    if r.get(g, "verification", None) is not None:
        points = r.vector(g, "verification.grid_points", length=p)
        if np.any(points < 2) or np.any(points != np.round(points)):
            r.fail("verification.grid_points", f"must be whole numbers >= 2, got {points.tolist()}")
        grid_points = tuple(int(v) for v in points)
    mc_thetas = None
    if r.get(g, "monte_carlo", None) is not None:
        mc_thetas = r.points(g, "monte_carlo.thetas", p, prefix="t")
        for k, th in enumerate(mc_thetas):
            if np.any(th < box_low) or np.any(th > box_high):
                r.fail("monte_carlo.thetas", f"θ* {k + 1} = {th.tolist()} is outside Ω = {omega_text}")
        _check_physical(r, plant, "monte_carlo.thetas", mc_thetas)

    def wanted(section: str) -> bool:
        return node is None or node == section

    state_range = None
    if wanted("plant"):
        if isinstance(plant, AffineTransferFunction):
            state_range = 0.0  # no physical state: the plant starts at rest
        else:
            state_range = r.number("plant", "initial_state_range", rule=">= 0", check=lambda v: v >= 0)
    supervisor = _supervisor_fields(r, family, n, lower, upper, cases) if wanted("supervisor") else {}
    target_candidate = target_theta = None
    if wanted("controller"):
        c = "controller"
        target_candidate = r.integer(c, "appc.target_candidate", rule=f"a candidate index in 1..{n}",
                                     check=lambda v: 1 <= v <= n) - 1
        target_theta = r.point(c, "appc.target_theta", p, box_low, box_high)

    extra = r.unused()
    if extra:
        section, name = extra[0].split(": ", 1)
        r.fail(name, _unknown_field(name, section, node))

    return Config(
        source=source, sample_time=ts, plant=plant, lower=lower, upper=upper, bank=bank, bank_design=design,
        integrator=integrator, accept_failed_checks=accept_failed, printed_intervals=printed,
        appc_target_candidate=target_candidate, appc_target_theta=target_theta,
        reference_low=ref_low, reference_high=ref_high, reference_period=period, cases=cases,
        scheme=scheme, theta=theta, case=case, seed=seed, duration=duration,
        initial_state_range=state_range, raw=raw, grid_points=grid_points, monte_carlo_thetas=mc_thetas,
        **supervisor,
    )


def _supervisor_fields(r: _Reader, family: AffinePlantFamily, n: int, lower, upper, cases) -> dict:
    """The supervisor's own section: estimators, switching, initial estimates (Config fields)."""
    s, positive, p = "supervisor", _POSITIVE, family.parameter_count
    if p > 1 and isinstance(r.get(s, "estimator.gain"), list):
        gain = r.vector(s, "estimator.gain", length=p)  # the diagonal of Γ
        if np.any(gain <= 0):
            r.fail("estimator.gain", f"the diagonal of Γ must be > 0, got {gain.tolist()}")
    else:
        gain = r.number(s, "estimator.gain", rule="> 0 (for p >= 2 also a list: the diagonal of Γ)",
                        check=lambda v: v > 0)
    delta0 = r.number(s, "estimator.delta0", rule="in (0, 1]", check=lambda v: 0 < v <= 1)
    nd_weight = r.number(s, "estimator.nd_weight", rule=">= 0", check=lambda v: v >= 0)
    filter_pole = r.number(s, "estimator.filter_pole", rule="inside the unit circle (Λp Schur)", check=lambda v: abs(v) < 1)
    filter_gain = r.number(s, "estimator.filter_gain", **positive)
    dead_zone = r.number(s, "estimator.dead_zone", 0.0, rule=">= 0 (0: no dead zone)", check=lambda v: v >= 0)
    lam = power_of_linear(filter_pole, family.order, filter_gain)  # Λp, Schur: its n roots are filter_pole
    hysteresis = r.number(s, "switching.hysteresis", **positive)
    initial_index = r.integer(s, "switching.initial_index", rule=f"a candidate index in 1..{n}", check=lambda v: 1 <= v <= n)
    warmup = r.integer(s, "switching.warmup", DEFAULT_WARMUP, rule="a whole number of samples >= 0",
                       check=lambda v: v >= 0)
    tie_band = r.number(s, "switching.tie_band", 0.0, rule="in [0, 1) (0: the printed rule)",
                        check=lambda v: 0 <= v < 1)
    forgetting = r.number(s, "switching.forgetting", DEFAULT_FORGETTING, rule="in (0, 1]",
                          check=lambda v: 0 < v <= 1)
    if r.get(s, "multi_amc.initial_estimates", None) is not None:
        initial = r.points(s, "multi_amc.initial_estimates", p, count=n)
    else:
        initial = (lower + upper) / 2
    for i, th in enumerate(initial):
        if np.any(th < lower[i]) or np.any(th > upper[i]):
            r.fail("multi_amc.initial_estimates", f"estimate {i + 1} = {point_value(th)} is outside its subset "
                   f"{format_box(lower[i], upper[i])}")
    amc_initial = r.point(s, "amc.initial_estimate", p, family.lower, family.upper)
    _check_case_robustness(r, cases, gain, delta0, filter_pole)
    return dict(estimator=EstimatorSettings(gain=gain, delta0=delta0, nd_weight=nd_weight, filter_poly=lam,
                                            dead_zone=dead_zone),
                hysteresis=hysteresis, initial_index=initial_index - 1, initial_estimates=initial,
                amc_initial_estimate=amc_initial, switching_warmup=warmup, switching_forgetting=forgetting,
                switching_tie_band=tie_band)


def _read_plant_model(r: _Reader, g: str, ts: float):
    """The plant model: the physical two carts (p = 1 or 2) or a generic θ-affine transfer function."""
    if r.sections.get(g, {}).get("plant_model") is None:  # (not r.get: that would mark all of it used)
        r.fail("plant_model", f"missing: the plant family (plant_model.model: {', '.join(PLANT_MODELS)} and its "
                              f"fields; docs/general_plant.md §2)")
    model = r.choice(g, "plant_model.model", PLANT_MODELS, "two_cart")
    positive = dict(rule="> 0", check=lambda v: v > 0)
    if model == "two_cart":
        mass = r.number(g, "plant_model.mass", **positive)
        friction = r.number(g, "plant_model.friction", rule=">= 0", check=lambda v: v >= 0)
        omega = r.vector(g, "plant_model.omega", length=2)
        if not 0 < omega[0] < omega[1]:
            r.fail("plant_model.omega", f"must be [L, U] with 0 < L < U, got {omega.tolist()}")
        plant = TwoCart(mass, friction, ts, (float(omega[0]), float(omega[1])))
    elif model == "two_cart_mass":
        mass1 = r.number(g, "plant_model.mass1", **positive)
        ranges = {}
        for name in ("stiffness", "mass2"):
            value = r.vector(g, f"plant_model.{name}", length=2)
            if not 0 < value[0] <= value[1]:
                r.fail(f"plant_model.{name}", f"must be [low, high] with 0 < low <= high, got {value.tolist()}")
            ranges[name] = (float(value[0]), float(value[1]))
        low = r.vector(g, "plant_model.omega.lower", length=2)
        high = r.vector(g, "plant_model.omega.upper", length=2)
        plant = TwoCartMass(mass1, ts, ranges["stiffness"], ranges["mass2"], tuple(map(float, low)),
                            tuple(map(float, high)))
        image_low, image_high = plant.image_box()
        for bound, name, bad in ((low, "lower", low > image_low), (high, "upper", high < image_high)):
            if np.any(bad):
                r.fail(f"plant_model.omega.{name}", f"Ω must contain the image of the physical ranges, "
                       f"{format_box(image_low, image_high)}; got {name} {bound.tolist()}")
    else:
        plant = AffineTransferFunction(_read_affine_family(r, g))
    _check_family(r, plant.family(), model == "affine_tf")
    return plant


def _read_affine_family(r: _Reader, g: str) -> AffinePlantFamily:
    """``model: affine_tf``: names, units, coefficient rows d0..dp and n0..np, Ω = [lower, upper]."""
    m = "plant_model."
    names = r.get(g, m + "parameters.names")
    if not isinstance(names, list) or not names or not all(isinstance(v, str) and v for v in names):
        r.fail(m + "parameters.names", f"must be a non-empty list of parameter names, got {names!r}")
    p = len(names)
    units = r.get(g, m + "parameters.units")
    if not isinstance(units, list) or not all(isinstance(v, str) for v in units):
        r.fail(m + "parameters.units", f"must be a list of unit strings, got {units!r}")
    if len(units) != p:
        r.fail(m + "parameters.units", f"must have p = {p} entries (one per name), got {len(units)}")
    rows = {}
    for kind, letter in (("denominator", "d"), ("numerator", "n")):
        table = r.get(g, m + kind)
        expected = {f"{letter}{j}" for j in range(p + 1)}
        if not isinstance(table, Mapping) or set(table) != expected:
            got = sorted(table) if isinstance(table, Mapping) else table
            r.fail(m + kind, f"must map {letter}0..{letter}{p} (p = {p} parameters) to coefficient lists, got {got!r}")
        rows[kind] = [r.vector(g, f"{m}{kind}.{letter}{j}") for j in range(p + 1)]
    n = max(len(v) for v in rows["denominator"]) - 1
    if n < 1:
        r.fail(m + "denominator", "D0 must have degree >= 1")
    if len(rows["denominator"][0]) != n + 1:
        r.fail(m + "denominator.d0", f"must have the full degree n = {n} of the family ({n + 1} coefficients), "
               f"got {len(rows['denominator'][0])}")
    for j, row in enumerate(rows["numerator"]):
        if len(np.trim_zeros(row, "f")) > n:
            r.fail(f"{m}numerator.n{j}", f"degree must be < n = {n} (the plant must be strictly proper), "
                   f"got {len(np.trim_zeros(row, 'f')) - 1}")
    lower = r.vector(g, m + "omega.lower", length=p)
    upper = r.vector(g, m + "omega.upper", length=p)
    if np.any(lower >= upper):
        r.fail(m + "omega", f"needs lower < upper in every coordinate, got {lower.tolist()} and {upper.tolist()}")
    dens = [pad_left(v, n + 1) for v in rows["denominator"]]
    nums = [pad_left(np.trim_zeros(v, "f"), n + 1) for v in rows["numerator"]]
    output_unit = r.get(g, m + "output_unit", "")
    if not isinstance(output_unit, str):
        r.fail(m + "output_unit", f"must be a unit string (e.g. m, rad, V), got {output_unit!r}")
    return AffinePlantFamily(dens[0], np.array(dens[1:]), nums[0], np.array(nums[1:]), lower, upper,
                             tuple(names), tuple(units), output_unit)


def _check_family(r: _Reader, family: AffinePlantFamily, generic: bool) -> None:
    """Lead(D0) keeps its sign on Ω; N0(θ) is not identically zero anywhere on Ω. ``generic``: the coefficients
    come from the file."""
    corners = box_vertices(family.lower, family.upper)
    lead = family.leading_coefficient(corners)
    if not (np.all(lead > 0) or np.all(lead < 0)):
        corner = corners[np.argmin(np.abs(lead))]
        r.fail("plant_model.denominator" if generic else "plant_model.omega",
               f"the leading coefficient of D0(z, θ) vanishes on Ω (it is {lead.min():.4g}..{lead.max():.4g} at the "
               f"vertices; e.g. {lead[np.argmin(np.abs(lead))]:.4g} at θ = {format_point(corner)})")
    zero = family.zero_numerator_point()
    if zero is not None:
        r.fail("plant_model.numerator" if generic else "plant_model.omega",
               f"N0(z, θ) is identically zero at θ = {format_point(zero)} in Ω (no input reaches the output)")


def _check_physical(r: _Reader, plant, name: str, thetas) -> None:
    """For the two-cart mass model every θ* must be a physical (k > 0, m2 > 0)."""
    if isinstance(plant, TwoCartMass):
        k, _ = plant.to_physical(thetas)
        if np.any(np.isnan(k)):
            bad = thetas[np.flatnonzero(np.isnan(k))[0]]
            r.fail(name, f"θ* = {bad.tolist()} is no physical plant: needs θ_1/θ_2 > m1 = {plant.mass1:g} "
                   "(m2 = θ_1/θ_2 - m1 > 0)")


def _check_boxes(r: _Reader, lower, upper, omega_low, omega_high) -> None:
    """Each box Ω_i (N, p) inside Ω with L_i < U_i, and the Ω_i cover Ω (see :func:`uncovered_point`)."""
    for i in range(len(lower)):
        if np.any(lower[i] >= upper[i]):
            r.fail("subsets", f"subset {i + 1}: L < U is violated in some coordinate "
                   f"({lower[i].tolist()}, {upper[i].tolist()})")
        if np.any(lower[i] < omega_low) or np.any(upper[i] > omega_high):
            r.fail("subsets", f"subset {i + 1} {format_box(lower[i], upper[i])} is not inside "
                   f"Ω = {format_box(omega_low, omega_high)}")
    gap = uncovered_point(lower, upper, omega_low, omega_high)
    if gap is not None:
        r.fail("subsets", f"the subsets do not cover Ω: a gap at θ = {format_point(gap)}, in none of them")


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


def _check_case_robustness(r: _Reader, cases: dict, gain, delta0: float, filter_pole: float) -> None:
    """Each robust option needs the bound it is derived from (errors name the field).

    ``gain``: Γ = γI (a float) or its diagonal (p,); the relative dead zone needs its largest entry < 2.
    The delay bound needs δ0 > ρ², ρ the largest root modulus of Λp = filter_gain (z - filter_pole)^n: |filter_pole|.
    """
    for name, case in cases.items():
        p = f"cases.{name}."
        if case.normalisation == "delay_bound" and case.error_bound_delay < 1:
            r.fail(p + "normalisation", f"'delay_bound' needs {p}error_bound_delay >= 1, got {case.error_bound_delay}")
        if case.dead_zone == "relative":
            if case.error_bound_delay < 1 and case.error_bound_noise <= 0:
                r.fail(p + "dead_zone", f"'relative' needs {p}error_bound_delay >= 1 or {p}error_bound_noise > 0")
            if not np.max(gain) < 2:
                shown = gain.tolist() if isinstance(gain, np.ndarray) else gain
                r.fail(p + "dead_zone", f"'relative' needs estimator.gain < 2 (every entry of Γ; its threshold is "
                       f"2/(2 - Γ)), got {shown}")
        if case.error_bound_delay > 0 and not delta0 > filter_pole ** 2:
            r.fail("estimator.delta0", f"must exceed the squared largest root of Λp ({filter_pole ** 2:.4g}) "
                   f"for the delay bound of {p}error_bound_delay, got {delta0}")
