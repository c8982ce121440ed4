"""The bank designer and scripts/design_bank.py: certified banks, complete files, clear errors with nothing written."""
import json
import pathlib

import numpy as np
import pytest
import yaml

from multiamc_core.certificate import certify
from multiamc_core.config import load_config
from multiamc_core.designer import DesignError, design, round_sig
from multiamc_core.family import AffinePlantFamily
from script_loading import load_script

ROOT = pathlib.Path(__file__).resolve().parents[3]


def test_round_sig_rounds_in_the_direction_asked():
    assert round_sig([0.123456, 1234.56]).tolist() == [0.1235, 1235.0]
    assert round_sig([0.123456], direction="down").tolist() == [0.1234]
    assert round_sig([0.123411], direction="up").tolist() == [0.1235]


def test_the_scalar_family_gets_at_most_seven_candidates_certified_at_095():
    family = load_config(ROOT / "config/two_cart.yaml").family
    result = design(family, 0.95, candidates_max=7)
    assert result.size <= 7
    for i in range(result.size):  # re-proven here, independently of the designer's own bookkeeping
        cert = certify(family, result.bank.denominators[i], result.bank.numerators[i], result.lower[i],
                       result.upper[i], 0.95)
        assert cert.certified
    order = np.argsort(result.lower[:, 0])
    assert result.lower[order[0], 0] == 0.04 and result.upper[order[-1], 0] == 3.5
    assert np.all(result.lower[order[1:], 0] < result.upper[order[:-1], 0])  # neighbours overlap


def test_an_unreachable_margin_names_the_box_and_the_best_margin():
    family = load_config(ROOT / "config/two_cart.yaml").family
    with pytest.raises(DesignError, match=r"not reached within 2 candidates.*box \[.*\] failed, best max\|root\| there"):
        design(family, 0.9, candidates_max=2)


def _minimal(tmp_path, rows=None, omega=((0.15, 0.05), (3.0, 2.0))):
    """An INPUT with only the sample time and an affine_tf plant model (default: the two-parameter two carts)."""
    rows = rows or {"denominator": {"d0": [1.0, -4.0, 6.0, -4.0, 1.0], "d1": [0.01, -0.02, 0.01, 0.0], "d2": [0.0]},
                    "numerator": {"n0": [0.0], "n1": [0.0], "n2": [0.0001, 0.0, 0.0, 0.0]}}
    p = len(rows["denominator"]) - 1
    model = {"model": "affine_tf", "parameters": {"names": [f"t{j + 1}" for j in range(p)], "units": [""] * p},
             **rows, "omega": {"lower": list(omega[0]), "upper": list(omega[1])}}
    path = tmp_path / "input.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"sample_time": 0.1, "plant_model": model}}}))
    return path


def test_a_minimal_two_parameter_input_becomes_a_complete_verified_scenario(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "designed.yaml"
    assert load_script("design_bank").main([str(_minimal(tmp_path)), "--margin", "0.95", "--out", str(out)]) == 0
    text = out.read_text()
    assert text.startswith("# Made by: scripts/design_bank.py") and "Certified margins" in text
    config = load_config(out)
    assert config.bank.size <= 16 and len(config.monte_carlo_thetas) >= 4
    assert np.all(np.asarray(config.estimator.gain) > 0)
    report = tmp_path / "report.json"
    assert load_script("verify_bank").main([str(out), "--margin", "0.95", "--json", str(report)]) == 0
    document = json.loads(report.read_text())
    assert set(document) == {"family", "delay", "candidates", "cover", "c2"}
    assert document["cover"] and document["c2"]["holds"] and document["c2"]["overlap_cells"] > 0
    assert document["c2"]["certified"] == (document["c2"]["unproven_cells"] == [])
    assert all(c["certified_margin"] <= 0.95 and c["witness"] is None for c in document["candidates"])
    assert all(c["grid_worst"] <= c["certified_margin"] for c in document["candidates"])
    capsys.readouterr()
    assert load_script("simulate").main(["--config", str(out), "--duration", "5"]) == 0
    assert load_script("monte_carlo").main(["--config", str(out), "--runs", "1", "--no-progress",
                                        "--param", "scenario.duration:=5"]) == 0


def test_the_delay_is_certified_too(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "delayed.yaml"
    status = load_script("design_bank").main(["config/two_cart.yaml", "--margin", "0.98", "--delay", "1",
                                          "--candidates-max", "12", "--out", str(out)])
    assert status == 0
    for delay in ("0", "1"):
        assert load_script("verify_bank").main([str(out), "--margin", "0.98", "--delay", delay]) == 0


@pytest.mark.parametrize("arguments, message", [
    (["--margin", "0.9", "--candidates-max", "2"], "not reached within 2 candidates"),
    (["--margin", "1.5"], "--margin must be in (0, 1)"),
])
def test_errors_write_nothing(arguments, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "never.yaml"
    with pytest.raises(SystemExit) as exit_:
        load_script("design_bank").main(["config/two_cart.yaml", *arguments, "--out", str(out)])
    assert exit_.value.code in (1, 2)
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_a_family_with_a_shared_root_in_omega_is_refused(tmp_path, capsys, monkeypatch):
    # D0 = (z - 0.5)(z - θ), N0 = z - 0.3: they share the root z = 0.3 at θ = 0.3, inside Ω = [0.1, 0.9]
    rows = {"denominator": {"d0": [1.0, -0.5, 0.0], "d1": [-1.0, 0.5]}, "numerator": {"n0": [1.0, -0.3], "n1": [0.0]}}
    monkeypatch.chdir(ROOT)
    out = tmp_path / "never.yaml"
    with pytest.raises(SystemExit) as exit_:
        load_script("design_bank").main([str(_minimal(tmp_path, rows, ((0.1,), (0.9,)))), "--out", str(out)])
    assert exit_.value.code == 1
    assert "not stabilisable at θ = (0.3)" in capsys.readouterr().err
    assert not out.exists()


def test_the_singular_point_is_found_on_a_line_of_a_two_parameter_box():
    # D0 = (z - 0.5)(z - θ_1), N0 = z - θ_2 share a root on the diagonal θ_1 = θ_2
    family = AffinePlantFamily(np.array([1.0, -0.5, 0.0]), np.array([[0.0, -1.0, 0.5], [0.0, 0.0, 0.0]]),
                               np.array([0.0, 1.0, 0.0]), np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
                               np.array([0.1, 0.2]), np.array([0.9, 0.8]), ("a", "b"), ("", ""))
    with pytest.raises(DesignError, match="not stabilisable"):
        design(family, 0.95)


def test_verify_bank_exits_1_where_a_candidate_is_not_certified_at_the_margin(tmp_path, capsys, monkeypatch):
    # the paper's subsets (config/two_cart.yaml) are certified at 0.9650..0.9846: Schur, but not at 0.95
    monkeypatch.chdir(ROOT)
    script = load_script("verify_bank")
    report = tmp_path / "paper.json"
    assert script.main(["config/two_cart.yaml", "--margin", "0.95", "--json", str(report)]) == 1
    out = capsys.readouterr().out
    assert "not certified <= 0.95 over Ω_1" in out and "witness" in out
    document = json.loads(report.read_text())
    for c in document["candidates"]:
        assert 0.95 < c["certified_margin"] < 1
        assert c["witness"]["max_root"] >= 0.95  # the witness does exceed the requested margin
    assert script.main(["config/two_cart.yaml", "--margin", "0.99"]) == 0


def test_verify_bank_shows_progress_on_a_large_bank(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    doc = yaml.safe_load((ROOT / "config/two_cart_mass_grid.yaml").read_text())
    shared = doc["/**"]["ros__parameters"]
    edges = [np.geomspace(lo, hi, 9) for lo, hi in zip(shared["plant_model"]["omega"]["lower"],
                                                      shared["plant_model"]["omega"]["upper"])]
    boxes = [((edges[0][a], edges[1][b]), (edges[0][a + 1], edges[1][b + 1])) for a in range(8) for b in range(8)]
    key = {f"c{i + 1}": i for i in range(len(boxes))}
    shared["subsets"] = {"lower": {k: [float(v) for v in boxes[i][0]] for k, i in key.items()},
                         "upper": {k: [float(v) for v in boxes[i][1]] for k, i in key.items()}}
    shared["bank"]["nominal"] = {k: [float(np.sqrt(a * b)) for a, b in zip(*boxes[i])] for k, i in key.items()}
    shared["verification"]["grid_points"] = [5, 5]
    path = tmp_path / "large.yaml"
    path.write_text(yaml.safe_dump(doc))
    load_script("verify_bank").main([str(path)])
    err = capsys.readouterr().err
    assert "checked 64/64 candidates" in err
    assert err.count("checked ") >= 10  # every tenth of the bank


def test_the_shipped_scalar_design_is_what_its_command_makes(tmp_path, monkeypatch):
    """config/two_cart_designed.yaml opens with the command that made it: run again, it writes the same file."""
    monkeypatch.chdir(ROOT)
    shipped = (ROOT / "config/two_cart_designed.yaml").read_text()
    command = shipped.splitlines()[0].removeprefix("# Made by: scripts/design_bank.py ").split()
    out = tmp_path / "again.yaml"
    arguments = command[:command.index("--out")] + ["--out", str(out)]
    assert load_script("design_bank").main(arguments) == 0
    again = out.read_text().replace(str(out), "config/two_cart_designed.yaml")
    assert again == shipped
