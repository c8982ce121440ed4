"""What users can pass to the offline tools: every bad bag is a BagError with one clear line.

Also: recovery on mcap's StreamReader at any cut of the file, metrics of a
partial run only over the steps held (finite or None), the output-path checks,
and that the signal helper imports nothing heavy.
"""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from bag_recording import short_trajectories, write_run
from rosbags.highlevel import AnyReader

from multiamc_bag import BagError, read_bag, recover
from multiamc_bag.outputs import OutputPathError, check_output_dir, check_output_file
from multiamc_bag.reader import completeness, load_scenario
from multiamc_bag.recover import salvage
from multiamc_bag.storage import SCENARIO_FILE, SCENARIO_KEY

SRC = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory, config):
    bag = tmp_path_factory.mktemp("good") / "bag"
    write_run(bag, config, short_trajectories(config, steps=600))
    return bag


def copy_bag(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for f in src.iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    return dst


def set_scenario(bag: Path, text: str) -> None:
    meta = bag / "metadata.yaml"
    info = yaml.safe_load(meta.read_text())
    info["rosbag2_bagfile_information"]["custom_data"][SCENARIO_KEY] = text
    meta.write_text(yaml.safe_dump(info, sort_keys=False))


# --- what is not a bag -------------------------------------------------------------------------------

def test_missing_path(tmp_path):
    with pytest.raises(BagError, match=r"nothere: no such file or directory$"):
        read_bag(tmp_path / "nothere")


def test_bare_mcap_is_not_a_bag_directory(good_bag):
    with pytest.raises(BagError, match=r"bag\.mcap: a bare \.mcap file, not a bag directory"):
        read_bag(good_bag / "bag.mcap")
    with pytest.raises(BagError, match=r"bare \.mcap file, not a bag directory"):
        recover(good_bag / "bag.mcap")


@pytest.mark.parametrize("content", [[], ["notes.txt"]])
def test_a_directory_that_is_not_a_bag(tmp_path, content):
    for name in content:
        (tmp_path / name).write_text("x")
    with pytest.raises(BagError) as err:
        read_bag(tmp_path)
    assert "not a bag directory (no metadata.yaml, no .mcap file)" in str(err.value)
    assert "recover" not in str(err.value)  # recover_bag cannot help there: no hint that does not work
    with pytest.raises(BagError, match=r"not a bag directory \(no \.mcap file in it\)"):
        recover(tmp_path)


def test_a_run_folder_given_for_its_bag_is_named_with_the_bag(tmp_path, good_bag):
    import shutil
    shutil.copytree(good_bag, tmp_path / "bag")
    with pytest.raises(BagError, match=rf"{tmp_path}: not a bag directory \(no metadata.yaml, no .mcap file\); "
                                       rf"a run folder\? its bag is {tmp_path / 'bag'}"):
        read_bag(tmp_path)


def test_a_regular_file(tmp_path):
    (tmp_path / "f.txt").write_text("x")
    with pytest.raises(BagError, match=r"f\.txt: not a bag directory \(a file\)"):
        read_bag(tmp_path / "f.txt")


def test_no_metadata_points_at_a_recovery_that_works(tmp_path, good_bag):
    bag = copy_bag(good_bag, tmp_path / "bag")
    (bag / "metadata.yaml").unlink()
    with pytest.raises(BagError, match=r"no metadata\.yaml: its recording was not closed") as err:
        read_bag(bag)
    command = str(err.value).split("rebuild it with: ", 1)[1]
    assert "scripts/recover_bag.py" in command
    import shlex
    done = subprocess.run(shlex.split(command), capture_output=True, text=True, timeout=120,
                          env={k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")})
    assert done.returncode == 0, done.stderr
    assert read_bag(tmp_path / "bag.recovered").steps == 600
    with pytest.raises(BagError, match=r"a recovered copy exists: analyse .*bag\.recovered"):
        read_bag(bag)


# --- corrupt contents ----------------------------------------------------------------------------

def test_metadata_not_utf8(tmp_path, good_bag):
    bag = copy_bag(good_bag, tmp_path / "bag")
    meta = bag / "metadata.yaml"
    meta.write_bytes(meta.read_bytes().replace(b"rosbag2_bagfile_information", b"rosbag2_bagfile_informati\xff\xfe", 1))
    with pytest.raises(BagError, match=r"metadata\.yaml: not UTF-8 text \(byte 0xff at offset \d+\)"):
        read_bag(bag)


@pytest.mark.parametrize("text, message", [
    ("{not json", r"is not JSON"),
    ("[1, 2]", r"the scenario is list, expected a JSON object"),
    (json.dumps({"namespace": "/multiamc", "scheme": "amc"}), r"the scenario lacks 'sample_time'"),
    (json.dumps({"sample_time": "0.1", "namespace": "/multiamc", "scheme": "amc"}),
     r"scenario field 'sample_time' must be a positive number of seconds, got '0.1'"),
    (json.dumps({"sample_time": -0.1, "namespace": "/multiamc", "scheme": "amc"}), r"'sample_time' must be a positive"),
    ('{"sample_time": NaN, "namespace": "/multiamc", "scheme": "amc"}', r"'sample_time' must be a positive"),
    (json.dumps({"sample_time": 1e-12, "namespace": "/multiamc", "scheme": "amc"}), r"whole number of nanoseconds"),
    (json.dumps({"sample_time": 0.1, "namespace": 5, "scheme": "amc"}), r"'namespace' must be an absolute ROS namespace"),
    (json.dumps({"sample_time": 0.1, "namespace": "/multiamc", "scheme": "pid"}), r"'scheme' must be one of"),
    (json.dumps({"sample_time": 0.1, "namespace": "/multiamc", "scheme": "amc", "steps": -3}), r"'steps' must be"),
    (json.dumps({"sample_time": 0.1, "namespace": "/multiamc", "scheme": "amc", "steps": 1.5}), r"'steps' must be"),
    (json.dumps({"sample_time": 0.1, "namespace": "/multiamc", "scheme": "amc", "theta": "big"}),
     r"'theta' must be a finite number"),
    (json.dumps({"sample_time": 0.1, "namespace": "/multiamc", "scheme": "amc", "theta": [0.1, "x"]}),
     r"'theta' must be a finite number or a non-empty list of finite numbers, got \[0.1, 'x'\]"),
    (json.dumps({"sample_time": 0.1, "namespace": "/multiamc", "scheme": "amc", "theta": []}),
     r"'theta' must be a finite number or a non-empty list"),
    (json.dumps({"sample_time": 0.1, "namespace": "/multiamc", "scheme": "amc", "parameters": "k"}),
     r"'parameters' must be a non-empty list of strings"),
    (json.dumps({"sample_time": 0.1, "namespace": "/multiamc", "scheme": "amc", "theta": [0.1, 0.2],
                 "parameters": ["k"]}), r"'theta' must have one value per parameter \(1: k\)"),
    (json.dumps({"sample_time": 0.1, "namespace": "/multiamc", "scheme": "amc", "theta": 0.1,
                 "parameters": ["a", "b"]}), r"'theta' must be a list of 2 values"),
    (json.dumps({"sample_time": 0.1, "namespace": "/multiamc", "scheme": "amc", "parameters": ["a", "b"],
                 "parameter_units": ["m"]}), r"'parameter_units' must have one unit per parameter \(2\)"),
    (json.dumps({"sample_time": 0.1, "namespace": "/multiamc", "scheme": "amc", "restarts": "x"}),
     r"'restarts' must be a list of strings"),
])
def test_bad_scenario_in_custom_data(tmp_path, good_bag, text, message):
    bag = copy_bag(good_bag, tmp_path / "bag")
    set_scenario(bag, text)
    with pytest.raises(BagError, match=message) as err:
        read_bag(bag)
    assert "metadata.yaml" in str(err.value) and "\n" not in str(err.value)


def test_theta_sigma_of_another_length_than_the_parameters(tmp_path, good_bag):
    """A p = 1 recording whose scenario claims two parameters: θσ has 1 value, not p = 2."""
    bag = copy_bag(good_bag, tmp_path / "bag")
    scenario = {**load_scenario(good_bag), "theta": [0.05, 1.0], "parameters": ["a", "b"], "parameter_units": ["", ""]}
    set_scenario(bag, json.dumps(scenario))
    with pytest.raises(BagError, match=r"/multiamc/theta_sigma: 1 values; expected p = 2 \(the scenario's parameters\)"):
        read_bag(bag, complete=False)


def test_diagnostics_not_laid_out_for_p(tmp_path):
    """p = 2 but diagnostics of 2 + M + M values (a p = 1 layout, M = 7): not [k, σ, J_1..J_M, θ_1..θ_M]."""
    from multiamc_bag import BagRecorder
    with BagRecorder(tmp_path / "bag", "/m", 0.1, {"scheme": "amc", "steps": 1, "theta": [1.0, 2.0],
                                                   "parameters": ["a", "b"]}) as rec:
        rec.write("theta_sigma", 0, [1.0, 2.0])
        rec.write("diagnostics", 0, [0, 1] + [0.0] * 14)
    with pytest.raises(BagError, match=r"/m/diagnostics: 16 values; expected \[k, σ, J_1..J_M, θ_1..θ_M\] with "
                                       r"p = 2 values per θ_i \(2 \+ M \+ M·p\)"):
        read_bag(tmp_path / "bag", complete=False)


@pytest.mark.parametrize("text", ["- a list\n", "rosbag2_bagfile_information: 5\n", "a: [unclosed\n"])
def test_metadata_that_is_not_rosbag2(tmp_path, good_bag, text):
    bag = copy_bag(good_bag, tmp_path / "bag")
    (bag / "metadata.yaml").write_text(text)
    with pytest.raises(BagError, match=r"metadata\.yaml: not a rosbag2 metadata file"):
        load_scenario(bag)


def test_garbage_mcap(tmp_path, good_bag):
    bag = copy_bag(good_bag, tmp_path / "bag")
    (bag / "bag.mcap").write_bytes(b"not an mcap file at all" * 10)
    with pytest.raises(BagError, match=r"cannot be read"):
        read_bag(bag)
    with pytest.raises(BagError, match=r"not an MCAP file"):
        recover(bag, tmp_path / "out")
    assert not (tmp_path / "out").exists()


# --- recovery on StreamReader ---------------------------------------------------------------------

def test_recovery_at_any_cut_of_the_file(tmp_path, good_bag):
    """Cut the file anywhere: every complete chunk comes back, byte for byte, or a clear BagError (inside the magic)."""
    data = (good_bag / "bag.mcap").read_bytes()
    with AnyReader([good_bag]) as reader:
        full = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
    previous = 0
    for i, cut in enumerate(sorted({3, 8, 9, 20, 200, len(data) // 3, len(data) // 2, len(data) - 100,
                                    len(data) - 9, len(data) - 1, len(data)})):
        bag = tmp_path / f"cut{i}"
        bag.mkdir()
        (bag / "bag.mcap").write_bytes(data[:cut])
        (bag / SCENARIO_FILE).write_text((good_bag / SCENARIO_FILE).read_text())
        if cut < 8:
            with pytest.raises(BagError, match="not an MCAP file"):
                recover(bag)
            continue
        found = salvage(bag / "bag.mcap")
        assert (found.truncated_at is None) == (cut == len(data))
        out = recover(bag)
        with AnyReader([out]) as reader:
            got = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
        assert got == full[:len(got)]  # a prefix, byte for byte, in order
        assert len(got) >= previous
        previous = len(got)
        if cut >= len(data) - 100:  # the data section is whole: everything is back
            assert len(got) == len(full)
        run = read_bag(out, complete=False)
        assert run.scenario["scheme"] == "multi-amc"


def test_recovery_takes_the_scenario_from_scenario_json_when_metadata_is_unreadable(tmp_path, good_bag):
    bag = copy_bag(good_bag, tmp_path / "bag")
    (bag / "metadata.yaml").write_bytes(b"\xff\xfe garbage")
    warnings = []
    out = recover(bag, warn=warnings.append)
    assert warnings and "unreadable" in warnings[0]
    assert read_bag(out).scenario == read_bag(good_bag).scenario


def test_interrupted_recovery_leaves_nothing(tmp_path, good_bag, monkeypatch):
    from multiamc_bag.storage import BagStorage
    calls = []

    def interrupted_write(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 100:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    original = BagStorage.write
    monkeypatch.setattr(BagStorage, "write", interrupted_write)
    with pytest.raises(KeyboardInterrupt):
        recover(good_bag, tmp_path / "out")
    assert not (tmp_path / "out").exists()


# --- partial runs: metrics only over steps held ----------------------------------------------------

@pytest.mark.parametrize("steps_held, rms_given", [(300, False), (550, True)])
def test_metrics_of_a_truncated_run(tmp_path, config, steps_held, rms_given):
    from multiamc_bag import run_metrics
    from multiamc_core.metrics import rms_error
    tr = short_trajectories(config, steps=700)
    bag = tmp_path / "bag"
    from multiamc_bag.writer import BagRecorder
    from bag_recording import NAMESPACE, diagnostics_row, scenario
    with BagRecorder(bag, NAMESPACE, config.sample_time, scenario(config, tr.scheme, 700)) as rec:
        rec.write("y_history", 0, [0.1, 0.2, 0.3, 0.4])
        for k in range(steps_held):
            rec.write("/clock", k, round(k * config.sample_time * 1e9))
            for topic, arr in (("y", tr.y), ("theta_sigma", tr.theta_sigma), ("u", tr.u), ("y_ref", tr.y_ref)):
                rec.write(topic, k, arr[0, k])
            rec.write("beta", k, tr.beta[0, k])
            rec.write("diagnostics", k, diagnostics_row(tr, k))
        rec.write("y", steps_held, tr.y[0, steps_held])  # a half-written last step
    run = read_bag(bag, complete=False)
    held = completeness(run)
    assert not held.complete and held.held_steps == steps_held and held.expected_steps == 700
    assert held.last_step == steps_held and "missing" in held.problem
    m = run_metrics(run, held)
    assert m["complete"] is False and m["steps_held"] == steps_held
    assert m["convergence_s"] is None and m["switches"] is None and m["final_sigma"] is None
    assert m["final_theta_sigma"] is None
    if rms_given:
        assert m["rms"] == pytest.approx(float(rms_error(tr.y[0], tr.y_ref[0], config.sample_time)), rel=1e-12)
    else:
        assert m["rms"] is None
    n = min(steps_held, 500)
    assert m["rms_held"] == pytest.approx(float(rms_error(tr.y[0, :n], tr.y_ref[0, :n], config.sample_time)))
    assert m["last_sigma"] == int(tr.sigma[0, steps_held - 1]) + 1
    assert m["held_s"] == pytest.approx(steps_held * config.sample_time)
    assert m["rms_held_s"] == pytest.approx(n * config.sample_time)
    assert m["diverged"] is None and m["diverged_held"] is False
    json.dumps(m, allow_nan=False)
    for value in m.values():
        assert not (isinstance(value, float) and not math.isfinite(value))


def test_a_supervisor_gap_keeps_the_metrics_of_the_loop_signals(tmp_path, config):
    """A gap on β, diagnostics and θσ only (a restarted supervisor): RMS and divergence are still computed
    (y and y_m are whole), convergence, switches and the final σ and θσ are not (the gap is in what they use)."""
    from bag_recording import write_run
    from multiamc_bag import run_metrics
    from multiamc_core.metrics import rms_error
    tr = short_trajectories(config, steps=300)
    bag = tmp_path / "bag"
    write_run(bag, config, tr, skip=("beta", 200))
    run = read_bag(bag, complete=False)
    held = completeness(run)
    assert not held.complete and held.held_steps == 200 and "/multiamc/beta: step 200 missing" in held.problem
    m = run_metrics(run, held)
    assert m["rms"] == pytest.approx(float(rms_error(tr.y[0], tr.y_ref[0], config.sample_time)), rel=1e-12)
    assert m["diverged"] is False
    assert m["convergence_s"] is None
    assert m["switches"] == int((tr.sigma[0, 1:] != tr.sigma[0, :-1]).sum())  # the diagnostics are whole
    assert m["final_sigma"] == int(tr.sigma[0, -1]) + 1


def test_final_sigma_is_never_zero(tmp_path):
    """σ is 1-based: a diagnostics σ of 0 or NaN is reported as None (n/a), not 0."""
    from multiamc_bag import BagRecorder, run_metrics
    with BagRecorder(tmp_path / "bag", "/m", 0.1, {"scheme": "amc", "steps": 3}) as rec:
        rec.write("y_history", 0, [0.0])
        for k in range(3):
            for topic in ("y", "u", "y_ref"):
                rec.write(topic, k, 0.5)
            rec.write("theta_sigma", k, float("nan"))
            rec.write("beta", k, [1.0])
            rec.write("diagnostics", k, [k, float("nan"), 0.0, 0.5])
    m = run_metrics(read_bag(tmp_path / "bag"))
    assert m["final_sigma"] is None and m["final_theta_sigma"] is None
    json.dumps(m, allow_nan=False)


# --- output paths --------------------------------------------------------------------------------

def under_a_file(t: Path, *parts) -> Path:
    (t / "file").write_text("x")
    return t.joinpath("file", *parts)


@pytest.mark.parametrize("make, message", [
    (lambda t: "/proc/x/out.csv", r"^--flag /proc/x/out\.csv: cannot create folder /proc/x \("),
    (lambda t: under_a_file(t, "out.csv"), r"file/out\.csv: .*file is a file, not a folder$"),
    (lambda t: under_a_file(t, "a", "out.csv"), r"file/a/out\.csv: .*file is a file, not a folder$"),
    (lambda t: t, r"is a folder, expected a file$"),
    (lambda t: "/proc/out.csv", r"^--flag /proc/out\.csv: cannot be created \("),
])
def test_unwritable_output_file(tmp_path, make, message):
    with pytest.raises(OutputPathError, match=message):
        check_output_file(make(tmp_path), "--flag")


def test_writable_output_file_leaves_no_trace(tmp_path):
    assert check_output_file(tmp_path / "a" / "b" / "out.json", "--json") == tmp_path / "a" / "b" / "out.json"
    assert list((tmp_path / "a" / "b").iterdir()) == []  # the probe is gone; the parents stay for the writer
    (tmp_path / "keep.txt").write_text("content")
    check_output_file(tmp_path / "keep.txt", "--json")
    assert (tmp_path / "keep.txt").read_text() == "content"


@pytest.mark.parametrize("new", [False, True])
def test_output_dir(tmp_path, new):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputPathError, match=r"^--out .*file: is a file, expected a folder$"):
        check_output_dir(tmp_path / "file", "--out", new=new)
    with pytest.raises(OutputPathError, match=r"file is a file, not a folder$"):
        check_output_dir(tmp_path / "file" / "figs", "--out", new=new)
    with pytest.raises(OutputPathError, match=r"^--out /proc/x/figs: cannot create folder"):
        check_output_dir("/proc/x/figs", "--out", new=new)
    target = tmp_path / "a" / "figs"
    assert check_output_dir(target, "--out", new=new) == target
    assert target.is_dir() != new and list((tmp_path / "a").iterdir()) == ([] if new else [target])
    if not new:
        assert list(target.iterdir()) == []
    (tmp_path / "exists").mkdir()
    if new:
        with pytest.raises(OutputPathError, match=r"already exists; not overwriting"):
            check_output_dir(tmp_path / "exists", "--out", new=True)
    else:
        check_output_dir(tmp_path / "exists", "--out")


def test_signal_helper_imports_nothing_heavy():
    code = ("import sys, multiamc_bag.signals, multiamc_bag.outputs, multiamc_bag.recover; "
            "heavy = [m for m in ('numpy', 'rosbags', 'mcap', 'yaml', 'matplotlib', 'scipy', 'multiamc_core') "
            "if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "[]", out.stderr


def test_p_from_theta_sigma_when_the_scenario_does_not_say(tmp_path):
    """No 'parameters' and no θ* list: p is the length of θσ (old p = 1 bags: 1)."""
    from multiamc_bag import BagRecorder
    with BagRecorder(tmp_path / "bag", "/m", 0.1, {"scheme": "appc", "steps": 2}) as rec:
        rec.write("y_history", 0, [0.0])
        for k in range(2):
            for topic in ("y", "u", "y_ref"):
                rec.write(topic, k, 0.5)
            rec.write("theta_sigma", k, [k, 2.0 * k, 3.0])
            rec.write("diagnostics", k, [k, 1, 0.0, 0.1, 0.2, 0.3])
    run = read_bag(tmp_path / "bag", complete=False)
    assert run.parameter_count == 3 and run.theta_sigma.tolist() == [[0, 0, 3], [1, 2, 3]]
    assert run.estimates.tolist() == [[[0.1, 0.2, 0.3]]] * 2
