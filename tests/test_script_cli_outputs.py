"""monte_carlo.py, ablation.py and drift_mechanism.py as a user runs them: figure paths, suffixes and units, θ*
lists, configs and outputs refused before any work, with one line, exit 2 and no traceback."""
import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = ROOT / "scripts"
PYTHON = sys.executable
UNSOURCED = {k: v for k, v in os.environ.items()
             if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH")}
FAST = ("--runs", "2", "--thetas", "0.1", "--schemes", "multi-amc", "--no-progress")  # about 2 s


def script(name: str, *args, timeout=120, scripts=SCRIPTS, **kw):
    return subprocess.run([PYTHON, str(scripts / name), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=kw.pop("cwd", ROOT), env=kw.pop("env", UNSOURCED), **kw)


def no_traceback(done):
    assert "Traceback" not in done.stderr and "Traceback" not in done.stdout, done.stderr


def refused(done, *said):
    """Exit 2 with one line on stderr holding each of ``said``, nothing on stdout (no work done), no traceback."""
    no_traceback(done)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and done.stderr.startswith("error: "), done.stderr
    assert all(s in done.stderr for s in said), done.stderr
    assert done.stdout == ""


# --- 1. monte_carlo --figure: the suffix is the file name's; no suffix is .png, checked and named as written ----

def test_monte_carlo_figure_dot_in_a_folder_name(tmp_path):
    folder = tmp_path / "h.d"
    done = script("monte_carlo.py", *FAST, "--case", "both", "--figure", folder / "fig")
    no_traceback(done)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.d"]  # no h_ideal.d, h_noisy.d
    assert sorted(p.name for p in folder.iterdir()) == ["fig_ideal.png", "fig_noisy.png"]
    for case in ("ideal", "noisy"):
        assert f"figure written to {folder / f'fig_{case}.png'}\n" in done.stderr


def test_monte_carlo_figure_without_suffix_is_the_png_it_writes(tmp_path):
    done = script("monte_carlo.py", *FAST, "--case", "ideal", "--figure", tmp_path / "fig")
    no_traceback(done)
    assert done.returncode == 0 and (tmp_path / "fig.png").is_file() and not (tmp_path / "fig").exists()
    assert f"figure written to {tmp_path / 'fig.png'}\n" in done.stderr
    (tmp_path / "in_the_way.png").mkdir()  # the file it would write is a folder: refused before the runs
    refused(script("monte_carlo.py", *FAST, "--case", "ideal", "--figure", tmp_path / "in_the_way"),
            f"--figure {tmp_path / 'in_the_way.png'}: is a folder")


# --- 2. monte_carlo --figure: an unsupported suffix is refused before the runs ---------------------------------

def test_monte_carlo_figure_unsupported_suffix_is_refused_first(tmp_path):
    done = script("monte_carlo.py", *FAST, "--case", "ideal", "--figure", tmp_path / "x.txt")
    refused(done, f"--figure {tmp_path / 'x.txt'}", ".txt", ".png", ".svg", ".pdf")
    assert not (tmp_path / "x.txt").exists()


# --- 3. monte_carlo --figure: the axes in the config's units ---------------------------------------------------

def _affine_config(path: Path, units, output_unit=None) -> Path:
    """config/two_cart.yaml's family written as coefficients (p = 1), with the given units."""
    from multiamc_core.config import load_config
    family = load_config(ROOT / "config" / "two_cart.yaml").family
    doc = yaml.safe_load((ROOT / "config" / "two_cart.yaml").read_text())
    model = {"model": "affine_tf", "parameters": {"names": ["k"], "units": units},
             "denominator": {"d0": family.den_base.tolist(), "d1": family.den_slopes[0].tolist()},
             "numerator": {"n0": [0.0], "n1": family.num_slopes[0].tolist()},
             "omega": {"lower": [0.04], "upper": [3.5]}}
    if output_unit is not None:
        model["output_unit"] = output_unit
    doc["/**"]["ros__parameters"]["plant_model"] = model
    doc["/**/plant"]["ros__parameters"].pop("initial_state_range", None)
    path.write_text(yaml.safe_dump(doc, allow_unicode=True))
    return path


def test_monte_carlo_figure_axes_carry_the_units(tmp_path):
    (tmp_path / "matplotlibrc").write_text("svg.fonttype: none\n")  # the SVG keeps its text as text
    env = {**UNSOURCED, "MATPLOTLIBRC": str(tmp_path / "matplotlibrc")}
    cases = [(_affine_config(tmp_path / "volts.yaml", ["kg"], "V"), "θ* (kg)", "RMS of y - y_m (V), first 50 s"),
             (_affine_config(tmp_path / "none.yaml", [""]), "θ*<", "RMS of y - y_m, first 50 s")]
    for config, theta_label, rms_label in cases:
        svg = tmp_path / f"{config.stem}.svg"
        done = script("monte_carlo.py", *FAST, "--case", "ideal", "--config", config, "--figure", svg, env=env)
        no_traceback(done)
        assert done.returncode == 0, done.stderr
        text = svg.read_text()
        assert theta_label in text and rms_label in text, (config.name, [line for line in text.splitlines()
                                                                         if "θ" in line or "RMS" in line])


# --- 4. monte_carlo --thetas: an empty item or a θ* given twice is refused -------------------------------------

@pytest.mark.parametrize("thetas, said", [("0.1,,0.2", "an empty item"), ("0.1,0.2,", "an empty item"),
                                          ("0.1,0.1", "θ* = 0.1 is given twice")])
def test_monte_carlo_thetas_empty_or_repeated_are_refused(thetas, said):
    refused(script("monte_carlo.py", "--runs", "2", "--no-progress", "--case", "ideal", "--thetas", thetas),
            f"--thetas {thetas}: {said}")


# --- 5. ablation: --config through the config loader, --output checked before the runs -------------------------

ABLATION_FAST = ("--variants", "default", "--runs", "1", "--seeds", "0")


def test_ablation_config_missing_or_broken_is_one_line(tmp_path):
    missing = tmp_path / "nonexistent.yaml"
    refused(script("ablation.py", *ABLATION_FAST, "--config", missing, "--output", tmp_path / "a.md"),
            f"{missing}: ", "cannot be read")
    broken = tmp_path / "broken.yaml"
    broken.write_text("a: [\n")
    refused(script("ablation.py", *ABLATION_FAST, "--config", broken, "--output", tmp_path / "a.md"),
            f"{broken}: ", "YAML")
    assert not (tmp_path / "a.md").exists()


def test_ablation_output_unwritable_is_refused_before_the_runs():
    refused(script("ablation.py", *ABLATION_FAST, "--output", "/proc/x.md"), "--output /proc/x.md: ")


# --- 6. drift_mechanism: --output checked first, --theta inside Ω, the tracked default kept for its run -------

def test_drift_mechanism_output_unwritable_is_refused_before_the_runs():
    refused(script("drift_mechanism.py", "--output", "/proc/x.png"), "--output /proc/x.png: ")


def test_drift_mechanism_theta_outside_omega_is_refused(tmp_path):
    refused(script("drift_mechanism.py", "--theta", "9", "--output", tmp_path / "d.png"),
            "--theta 9: must be inside Ω = [0.04, 3.5], got 9.0")
    assert not (tmp_path / "d.png").exists()


def test_drift_mechanism_another_run_needs_output(tmp_path):
    """The default --output is the documented run's tracked figure; run from a copy, so a regression overwrites
    the copy's figure, never the repository's."""
    copy = tmp_path / "repo"
    shutil.copytree(SCRIPTS, copy / "scripts", ignore=lambda folder, names: [n for n in names if not n.endswith(".py")])
    shutil.copytree(ROOT / "config", copy / "config")
    figure = copy / "docs" / "figures" / "drift_remedy.png"
    figure.parent.mkdir(parents=True)
    figure.write_bytes(b"tracked")
    before = hashlib.sha256(figure.read_bytes()).hexdigest()
    for args, flags in ((["--theta", "0.2"], "--theta"), (["--param", "estimator.gain:=0.5"], "--param")):
        refused(script("drift_mechanism.py", *args, scripts=copy / "scripts"),
                f"{flags} given without --output", "docs/figures/drift_remedy.png", "--output PATH")
    assert hashlib.sha256(figure.read_bytes()).hexdigest() == before
    help_text = script("drift_mechanism.py", "--help", scripts=copy / "scripts").stdout
    assert "any other run needs --output" in " ".join(help_text.split())


# --- monte_carlo: a case whose runs are all one run says why its intervals have no width --------------------------

def test_a_case_without_randomness_is_named_below_the_table():
    """config/mass_spring.yaml starts at rest: its ideal case's runs are identical. The two carts' are not."""
    at_rest = script("monte_carlo.py", "--config", ROOT / "config" / "mass_spring.yaml", "--runs", "2", "--thetas",
                     "7", "--schemes", "multi-amc", "--no-progress")
    assert at_rest.returncode == 0, at_rest.stderr
    assert "the ideal case: every run of a row is the same run" in at_rest.stdout
    assert "noisy case: every run" not in at_rest.stdout and "cases:" not in at_rest.stdout
    random = script("monte_carlo.py", *FAST)
    assert random.returncode == 0, random.stderr
    assert "every run of a row is the same run" not in random.stdout


def test_rows_whose_runs_all_diverged_do_not_make_a_case_look_deterministic():
    from types import SimpleNamespace as Row
    sys.path.insert(0, str(SCRIPTS))
    from monte_carlo import identical_cases
    diverged, spread, same = [None, None, None], [1.0, 2.0, 3.0], [1.5, 1.5, 1.5]
    assert identical_cases([Row(case="noisy", rms_runs=diverged), Row(case="noisy", rms_runs=spread)], 3) == []
    assert identical_cases([Row(case="noisy", rms_runs=diverged)], 3) == []  # nothing to judge by
    assert identical_cases([Row(case="ideal", rms_runs=same), Row(case="ideal", rms_runs=diverged)], 3) == ["ideal"]
