"""Property-based: every invalid mutation of a valid scenario is rejected with its field named; valid ones load."""
import copy
import math
import pathlib

import pytest
import yaml
from hypothesis import given, settings, strategies as st

from multiamc_core.config import ConfigError, parse_config

BASE = yaml.safe_load((pathlib.Path(__file__).resolve().parents[3] / "config" / "two_cart.yaml").read_text())
G, SUP, CTRL, PLANT = "/**", "/**/supervisor", "/**/controller", "/**/plant"

not_a_number = st.sampled_from(["fast", None, True, [1.0], {"a": 1}, math.nan, math.inf])
non_positive = st.one_of(st.floats(-1e6, 0.0), not_a_number)
negative = st.one_of(st.floats(-1e6, -1e-9), not_a_number)
outside_unit = st.one_of(st.floats(1.0, 1e3), st.floats(-1e3, -1.0), not_a_number)
outside_omega = st.one_of(st.floats(-10, 0.0399), st.floats(3.5001, 100), not_a_number)
not_whole = st.one_of(st.floats(0.1, 5).filter(lambda v: v != int(v)), st.integers(-10, -1), not_a_number)

# (section, dotted path, invalid-value strategy, the field the error must name)
INVALID = [
    (G, "sample_time", non_positive, "sample_time"),
    (G, "plant_model.mass", non_positive, "plant_model.mass"),
    (G, "plant_model.friction", negative, "plant_model.friction"),
    (G, "plant_model.omega", st.sampled_from([[3.5, 0.04], [0.0, 3.5], [0.04], [0.04, 3.5, 4.0], "wide"]), "plant_model.omega"),
    (G, "bank.pole", outside_unit, "bank.pole"),
    (G, "bank.design", st.sampled_from(["hinf", "", None]), "bank.design"),
    (G, "bank.nominal", st.sampled_from([[0.05, 0.1], [0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 9.0]]), "bank.nominal"),
    (G, "reference.period", st.one_of(non_positive, st.sampled_from([0.15, 60.05])), "reference.period"),
    (G, "cases.noisy.noise_variance", negative, "cases.noisy.noise_variance"),
    (G, "cases.ideal.noise_clip_sigma", non_positive, "cases.ideal.noise_clip_sigma"),
    (G, "cases.noisy.input_delay", not_whole, "cases.noisy.input_delay"),
    (G, "cases.ideal.signal", st.sampled_from(["mean", "", 14]), "cases.ideal.signal"),
    (G, "scenario.theta", outside_omega, "scenario.theta"),
    (G, "scenario.seed", st.one_of(st.integers(-100, -1), st.just(1.5)), "scenario.seed"),
    (G, "scenario.duration", st.one_of(st.floats(-5, 0.099), not_a_number), "scenario.duration"),
    (G, "scenario.scheme", st.sampled_from(["mpc", "AMC", ""]), "scenario.scheme"),
    (G, "scenario.case", st.sampled_from(["windy", None]), "scenario.case"),
    (PLANT, "initial_state_range", negative, "initial_state_range"),
    (SUP, "estimator.gain", non_positive, "estimator.gain"),
    (SUP, "estimator.delta0", st.one_of(st.floats(-1, 0.0), st.floats(1.0001, 5), not_a_number), "estimator.delta0"),
    (SUP, "estimator.nd_weight", negative, "estimator.nd_weight"),
    (SUP, "estimator.filter_pole", outside_unit, "estimator.filter_pole"),
    (SUP, "estimator.filter_gain", non_positive, "estimator.filter_gain"),
    (SUP, "switching.hysteresis", non_positive, "switching.hysteresis"),
    (SUP, "switching.initial_index", st.one_of(st.integers(-5, 0), st.integers(8, 20), st.just(2.0)), "switching.initial_index"),
    (SUP, "amc.initial_estimate", outside_omega, "amc.initial_estimate"),
    (CTRL, "appc.target_candidate", st.one_of(st.integers(-3, 0), st.integers(8, 30)), "appc.target_candidate"),
    (CTRL, "appc.target_theta", outside_omega, "appc.target_theta"),
]


def _set(doc, section, path, value):
    node = doc[section]["ros__parameters"]
    *parents, leaf = path.split(".")
    for p in parents:
        node = node[p]
    node[leaf] = value


def _load(doc):
    return parse_config(yaml.safe_dump(doc), "mutated.yaml")


@settings(max_examples=400, deadline=None)
@given(data=st.data())
def test_each_invalid_mutation_is_rejected_naming_its_field(data):
    section, path, values, field = data.draw(st.sampled_from(INVALID))
    doc = copy.deepcopy(BASE)
    _set(doc, section, path, data.draw(values))
    with pytest.raises(ConfigError) as err:
        _load(doc)
    assert err.value.field == field
    assert str(err.value).startswith(f"mutated.yaml: {field}: ")


SUBSET_BREAKERS = [
    ("lower", 3, 0.30, "gap"),      # Ω_3 ends at 0.29: nothing covers (0.29, 0.30)
    ("upper", 0, 0.03, "L < U"),
    ("lower", 0, 0.01, "inside"),
    ("upper", 6, 4.0, "inside"),
]


@pytest.mark.parametrize("bound, index, value, rule", SUBSET_BREAKERS)
def test_subsets_must_be_ordered_inside_and_covering(bound, index, value, rule):
    doc = copy.deepcopy(BASE)
    doc[G]["ros__parameters"]["subsets"][bound][index] = value
    with pytest.raises(ConfigError, match=rule) as err:
        _load(doc)
    assert err.value.field == "subsets"


# Optional fields the base file leaves out (Hypothesis also draws the code's string constants, so it finds them)
OPTIONAL_FIELDS = {"plant_model": ("model",), "estimator": ("dead_zone",)}


@settings(max_examples=80, deadline=None)
@given(section_path=st.sampled_from([(G, "plant_model"), (SUP, "estimator"), (CTRL, "appc"), (G, "scenario")]),
       name=st.text("abcdefghijklmnopqrstuvwxyz_", min_size=3, max_size=12))
def test_unknown_fields_are_named(section_path, name):
    section, parent = section_path
    doc = copy.deepcopy(BASE)
    node = doc[section]["ros__parameters"][parent]
    if name in node or name in OPTIONAL_FIELDS.get(parent, ()):
        return
    node[name] = 1.0
    with pytest.raises(ConfigError, match="unknown field") as err:
        _load(doc)
    assert err.value.field == f"{parent}.{name}"


@settings(max_examples=60, deadline=None)
@given(gain=st.floats(1e-3, 10), delta0=st.floats(0.01, 1.0), h=st.floats(1e-4, 1.0),
       theta=st.floats(0.04, 3.5), pole=st.floats(0.5, 0.95), i0=st.integers(1, 7), seed=st.integers(0, 2**31),
       delay=st.integers(0, 3), variance=st.floats(0, 1))
def test_valid_mutations_load(gain, delta0, h, theta, pole, i0, seed, delay, variance):
    doc = copy.deepcopy(BASE)
    for section, path, value in [(SUP, "estimator.gain", gain), (SUP, "estimator.delta0", delta0),
                                 (SUP, "switching.hysteresis", h), (G, "scenario.theta", theta),
                                 (G, "bank.pole", pole), (SUP, "switching.initial_index", i0),
                                 (G, "scenario.seed", seed), (G, "cases.noisy.input_delay", delay),
                                 (G, "cases.noisy.noise_variance", variance)]:
        _set(doc, section, path, value)
    config = _load(doc)
    assert config.theta.tolist() == [theta] and config.initial_index == i0 - 1 and config.cases["noisy"].input_delay == delay
