"""Configuration errors name the file, the field and the rule."""
import pathlib

import pytest
import yaml

from multiamc_core.config import ConfigError, load_config, parse_config

CONFIG = pathlib.Path(__file__).resolve().parents[3] / "config" / "two_cart.yaml"


def _mutated(edit) -> str:
    doc = yaml.safe_load(CONFIG.read_text())
    edit(doc)
    return yaml.safe_dump(doc)


@pytest.mark.parametrize("field, edit, rule", [
    ("sample_time", lambda d: d["/**"]["ros__parameters"].__setitem__("sample_time", -0.1), "> 0"),
    ("subsets", lambda d: d["/**"]["ros__parameters"]["subsets"]["lower"].__setitem__(3, 0.3), "cover"),
    ("subsets.upper", lambda d: d["/**"]["ros__parameters"]["subsets"]["upper"].pop(), "entries"),
    ("bank.pole", lambda d: d["/**"]["ros__parameters"]["bank"].__setitem__("pole", 1.2), "unit circle"),
    ("estimator.delta0", lambda d: d["/**/supervisor"]["ros__parameters"]["estimator"].__setitem__("delta0", 0.0), "(0, 1]"),
    ("estimator.gain", lambda d: d["/**/supervisor"]["ros__parameters"]["estimator"].__setitem__("gain", "fast"), "number"),
    ("switching.hysteresis", lambda d: d["/**/supervisor"]["ros__parameters"]["switching"].__setitem__("hysteresis", 0), "> 0"),
    ("switching.initial_index", lambda d: d["/**/supervisor"]["ros__parameters"]["switching"].__setitem__("initial_index", 8), "1..7"),
    ("cases.noisy.input_delay", lambda d: d["/**"]["ros__parameters"]["cases"]["noisy"].__setitem__("input_delay", 0.5), "whole"),
    ("cases.noisy.noise_variance", lambda d: d["/**"]["ros__parameters"]["cases"]["noisy"].__setitem__("noise_variance", -1), ">= 0"),
    ("scenario.theta", lambda d: d["/**"]["ros__parameters"]["scenario"].__setitem__("theta", 5.0), "inside"),
    ("scenario.scheme", lambda d: d["/**"]["ros__parameters"]["scenario"].__setitem__("scheme", "mpc"), "one of"),
    ("estimator.gian", lambda d: d["/**/supervisor"]["ros__parameters"]["estimator"].__setitem__("gian", 1.0), "unknown"),
    ("plant_model.omega", lambda d: d["/**"]["ros__parameters"]["plant_model"].__setitem__("omega", [3.5, 0.04]), "0 < L < U"),
])
def test_invalid_fields_are_named(field, edit, rule):
    with pytest.raises(ConfigError) as err:
        parse_config(_mutated(edit), "scenario.yaml")
    message = str(err.value)
    assert message.startswith("scenario.yaml: ")
    assert err.value.field == field
    assert rule in message


def test_coefficient_bank_must_be_monic(tmp_path):
    text = (CONFIG.parent / "paper_as_printed.yaml").read_text().replace("c3: [1.0, -2.446", "c3: [2.0, -2.446")
    with pytest.raises(ConfigError, match="bank.denominators.c3: R_i must be monic"):
        parse_config(text, "x.yaml")


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="cannot be read"):
        load_config(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)


def test_overrides_apply_and_are_validated():
    cfg = load_config(CONFIG, {"scenario.theta": 0.5, "scenario.case": "noisy"})
    assert cfg.theta.tolist() == [0.5] and cfg.case == "noisy"
    with pytest.raises(ConfigError, match="scenario.thета|override of an unknown field"):
        load_config(CONFIG, {"scenario.thета": 0.5})


def test_shipped_files_load(config, printed_config):
    assert config.bank.size == 7 and config.steps == 1000
    assert printed_config.bank_design == "coefficients" and printed_config.accept_failed_checks


@pytest.mark.parametrize("name", ["two_cart", "two_cart_robust", "two_cart_mass", "two_cart_mass_grid", "two_cart_designed", "paper_as_printed"])
def test_every_shipped_field_has_a_description(name):
    """The nodes declare each field as a ROS parameter with this description."""
    import yaml
    from multiamc_core.config import _leaf_names, describe_field
    doc = yaml.safe_load((CONFIG.parent / f"{name}.yaml").read_text())
    fields = [f for body in doc.values() for f in _leaf_names(body["ros__parameters"])]
    undescribed = [f for f in fields if describe_field(f).startswith("configuration field")]
    assert fields and not undescribed


def test_a_key_given_twice_is_refused_naming_it_and_both_lines():
    text = CONFIG.read_text()
    lines = text.splitlines()
    at = next(i for i, line in enumerate(lines) if line.strip().startswith("pole:"))
    indent = lines[at][:len(lines[at]) - len(lines[at].lstrip())]
    doubled = "\n".join(lines[:at + 1] + [f"{indent}pole: 0.7"] + lines[at + 1:]) + "\n"
    with pytest.raises(ConfigError, match=rf"not valid YAML at line {at + 2}, column {len(indent) + 1}: 'pole' is "
                                          rf"given twice \(first at line {at + 1}\); write each key once"):
        parse_config(doubled, "x.yaml")
    section = text + "/**/supervisor:\n  ros__parameters:\n    estimator:\n      gain: 5.0\n"
    with pytest.raises(ConfigError, match=r"'/\*\*/supervisor' is given twice \(first at line \d+\)"):
        parse_config(section, "x.yaml")
    with pytest.raises(ConfigError, match=r"'a' is given twice \(first at line 1\)"):
        parse_config("{a: 1, a: 2}", "x.yaml")


def test_a_point_of_p_components_in_a_one_parameter_file_is_named_as_such():
    with pytest.raises(ConfigError, match=r"scenario.theta: must be a finite number \(this file has one unknown "
                                          r"parameter\), got a list of 2: \[0.05, 0.1\]"):
        load_config(CONFIG, {"scenario.theta": [0.05, 0.1]})


def test_a_file_without_a_plant_model_says_that_is_what_is_missing():
    with pytest.raises(ConfigError, match=r"x.yaml: plant_model: missing: the plant family \(plant_model.model: "
                                          r"two_cart, two_cart_mass, affine_tf"):
        parse_config("/**:\n  ros__parameters:\n    sample_time: 0.1\n", "x.yaml")
