"""The offline scripts as a user runs them: bad outputs refused first, bad bags reported, signals, recovery.

Every case checks the exit status, that the message is one clear line, and
that no Python traceback reaches the user.
"""
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = ROOT / "scripts"
BAG_TESTS = ROOT / "src" / "multiamc_bag" / "test"
sys.path.insert(0, str(BAG_TESTS))
from bag_recording import CONFIG, CONFIG_P2, short_trajectories, write_run  # noqa: E402

PYTHON = sys.executable
UNSOURCED = {k: v for k, v in os.environ.items()
             if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH")}


def script(name: str, *args, timeout=300, **kw):
    return subprocess.run([PYTHON, str(SCRIPTS / name), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=kw.pop("cwd", ROOT), env=kw.pop("env", UNSOURCED), **kw)


def no_traceback(done):
    assert "Traceback" not in done.stderr and "Traceback" not in done.stdout, done.stderr


def strict_json(path: Path):
    def refuse(constant):
        raise AssertionError(f"{path}: {constant} is not strict JSON")
    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.fixture(scope="module")
def config():
    from multiamc_core.config import load_config
    return load_config(CONFIG)


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory, config):
    bag = tmp_path_factory.mktemp("good") / "bag"
    write_run(bag, config, short_trajectories(config, steps=120))
    return bag


@pytest.fixture(scope="module")
def killed_bag(tmp_path_factory):
    """A bag whose recorder was SIGKILLed mid-run (no metadata.yaml, no footer)."""
    bag = tmp_path_factory.mktemp("killed") / "bag"
    proc = subprocess.Popen([PYTHON, str(BAG_TESTS / "writer_child.py"), str(bag), "100000", "0.001", "none"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
    time.sleep(0.8)
    proc.kill()
    proc.wait()
    assert not (bag / "metadata.yaml").exists()
    return bag


def unwritable(tmp_path: Path, kind: str) -> Path:
    if kind == "proc":
        return Path("/proc/x/out")
    (tmp_path / "regular").write_text("x")
    return tmp_path / "regular" / "out"


# --- outputs are checked before any work ---------------------------------------------------------

@pytest.mark.parametrize("kind", ["proc", "under_file"])
def test_simulate_csv_unwritable(tmp_path, kind):
    path = unwritable(tmp_path, kind).with_suffix(".csv")
    done = script("simulate.py", "--duration", "1", "--csv", path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [done.stderr.strip()] and f"--csv {path}: " in done.stderr
    assert done.stdout == ""  # refused before the run
    no_traceback(done)


@pytest.mark.parametrize("kind", ["proc", "under_file"])
def test_monte_carlo_json_unwritable_is_refused_before_the_runs(tmp_path, kind):
    path = unwritable(tmp_path, kind).with_suffix(".json")
    start = time.monotonic()
    done = script("monte_carlo.py", "--runs", "200", "--no-progress", "--json", path)
    assert done.returncode == 2
    assert f"--json {path}: " in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert "Monte Carlo" not in done.stdout and done.stdout == ""  # no run started, so no result is lost
    assert time.monotonic() - start < 60
    no_traceback(done)


@pytest.mark.parametrize("kind", ["proc", "under_file"])
def test_analyze_bag_json_unwritable(tmp_path, good_bag, kind):
    path = unwritable(tmp_path, kind).with_suffix(".json")
    done = script("analyze_bag.py", good_bag, "--no-figures", "--json", path)
    assert done.returncode == 2 and f"--json {path}: " in done.stderr and done.stdout == ""
    no_traceback(done)


@pytest.mark.parametrize("kind", ["proc", "under_file", "is_file"])
def test_analyze_bag_out_unwritable(tmp_path, good_bag, kind):
    if kind == "is_file":
        path = tmp_path / "figs"
        path.write_text("x")
    else:
        path = unwritable(tmp_path, kind)
    done = script("analyze_bag.py", good_bag, "--out", path)
    assert done.returncode == 2 and f"--out {path}: " in done.stderr and done.stdout == ""
    no_traceback(done)


def test_recover_bag_out_unwritable(tmp_path, killed_bag):
    done = script("recover_bag.py", killed_bag, "--out", unwritable(tmp_path, "under_file"))
    assert done.returncode == 2 and "--out " in done.stderr and "is a file, not a folder" in done.stderr
    no_traceback(done)


# --- bad bags --------------------------------------------------------------------------------------

def test_mixed_good_and_bad_bags(tmp_path, good_bag):
    empty = tmp_path / "empty"
    empty.mkdir()
    latin = tmp_path / "latin"
    latin.mkdir()
    for f in good_bag.iterdir():
        (latin / f.name).write_bytes(f.read_bytes())
    (latin / "metadata.yaml").write_bytes((latin / "metadata.yaml").read_bytes().replace(b"version", b"v\xe9rsion", 1))
    bad = {tmp_path / "missing": ": no such file or directory",
           good_bag / "bag.mcap": ": a bare .mcap file, not a bag directory",
           empty: ": not a bag directory",
           latin: "/metadata.yaml: not UTF-8 text"}
    done = script("analyze_bag.py", good_bag, *bad, "--no-figures", "--json", tmp_path / "a.json")
    assert done.returncode == 1
    no_traceback(done)
    assert f"{good_bag}\n  scheme multi-amc" in done.stdout and re.search(r"\n  RMS of y - y_m over all 12 s +: ", done.stdout)  # a 12 s run
    for path, message in bad.items():
        assert f"error: {path}{message}" in done.stderr
    assert "recover" not in done.stderr.split(f"error: {empty}: ")[1].splitlines()[0]  # no hint that cannot work
    assert "1 of 5 bags analysed" in done.stderr
    report = strict_json(tmp_path / "a.json")
    assert report[0]["complete"] is True and report[0]["metrics"]["rms"] > 0
    assert [r["bag"] for r in report[1:]] == [str(p) for p in bad] and all("error" in r for r in report[1:])


def test_only_good_bags_exit_0(good_bag, tmp_path):
    done = script("analyze_bag.py", good_bag, "--out", tmp_path / "figs")
    assert done.returncode == 0, done.stderr
    assert len(list((tmp_path / "figs").glob("*.png"))) == 4
    assert "  final σ, θσ                        : " in done.stdout and " N/m\n" in done.stdout
    assert "parameters θ" not in done.stdout  # p = 1: as before θ ∈ R^p


class _WithUnits:
    """A configuration as ``config`` but with θ's units ``units`` (a user's one-parameter plant)."""

    def __init__(self, config, units):
        self._config, self.parameter_units = config, units

    def __getattr__(self, name):
        return getattr(self._config, name)


@pytest.mark.parametrize("units, theta, final", [(("kg",), "θ* = 0.05 kg,", r" kg\n"), (("",), "θ* = 0.05,", r"\d\n")])
def test_a_single_parameter_is_printed_in_its_own_unit(config, tmp_path, units, theta, final):
    """p = 1 of a user's plant: θ* and the final θσ in the scenario's unit or none, never the two carts' N/m."""
    bag = tmp_path / "bag"
    write_run(bag, _WithUnits(config, units), short_trajectories(config, steps=120))
    done = script("analyze_bag.py", bag, "--no-figures")
    assert done.returncode == 0, done.stderr
    assert f"  scheme multi-amc, {theta} case ideal" in done.stdout and "N/m" not in done.stdout
    assert re.search(r"  final σ, θσ +: \d+, [-\d.e]+" + final, done.stdout), done.stdout


def test_two_parameter_bags(tmp_path):
    """config/two_cart_mass_grid.yaml (p = 2, N = 12): θ* and θσ as tuples, lists in the JSON, a β heat map."""
    from multiamc_core.config import load_config
    config = load_config(CONFIG_P2)
    bags = []
    for scheme in ("multi-amc", "appc"):
        bags.append(tmp_path / scheme)
        write_run(bags[-1], config, short_trajectories(config, scheme, steps=120))
    done = script("analyze_bag.py", *bags, "--out", tmp_path / "figs", "--json", tmp_path / "a.json")
    assert done.returncode == 0, done.stderr
    no_traceback(done)
    assert done.stdout.count("θ* = (0.375, 0.125), case ideal") == 2
    assert done.stdout.count("  parameters θ = (k(1/m1+1/m2) in 1/s², k/(m1 m2) in 1/(kg s²))\n") == 2
    finals = [line.split(": ", 1)[1] for line in done.stdout.splitlines() if line.startswith("  final σ, θσ")]
    assert len(finals) == 2 and all(f.split(", ", 1)[1].startswith("(") and "N/m" not in f for f in finals)
    report = strict_json(tmp_path / "a.json")
    for entry in report:
        assert entry["scenario"]["theta"] == [0.375, 0.125]
        assert entry["scenario"]["parameters"] == list(config.parameter_names)
        theta = entry["metrics"]["final_theta_sigma"]
        assert isinstance(theta, list) and len(theta) == 2 and all(isinstance(v, float) for v in theta)
    assert sorted(p.name for p in (tmp_path / "figs").glob("*.png")) == [
        "theta0.375_0.125_ideal_beta_map.png", "theta0.375_0.125_ideal_output.png", "theta0.375_0.125_ideal_theta.png"]


def test_format_metrics_p1_unchanged_and_p2_tuples():
    sys.path.insert(0, str(SCRIPTS))
    from simulate import format_metrics

    from multiamc_core.config import load_config
    metrics = {"rms": 0.60553, "convergence_s": 1.3, "switches": 1, "final_sigma": 1, "diverged": False}
    one = format_metrics(load_config(CONFIG), {**metrics, "final_theta_sigma": 0.049999})
    assert one == ("scheme multi-amc, θ* = 0.05 N/m, case ideal, seed 0, 1000 steps of 0.1 s\n"
                   "  RMS of y - y_m over the first 50 s : 0.6055 m\n"
                   "  convergence to final controller    : 1.3 s\n"
                   "  switches of σ                      : 1\n"
                   "  final σ, θσ                        : 1, 0.05 N/m\n"
                   "  diverged                           : no")
    two = format_metrics(load_config(CONFIG_P2), {**metrics, "final_theta_sigma": [0.37501, None]})
    assert two.splitlines()[0] == "scheme multi-amc, θ* = (0.375, 0.125), case ideal, seed 0, 1000 steps of 0.1 s"
    assert two.splitlines()[1] == "  parameters θ = (k(1/m1+1/m2) in 1/s², k/(m1 m2) in 1/(kg s²))"
    assert two.splitlines()[5] == "  final σ, θσ                        : 1, (0.375, n/a)"


# --- recovery that works ---------------------------------------------------------------------------

def test_killed_bag_hint_is_a_command_that_works(tmp_path, killed_bag):
    import shlex
    bag = tmp_path / "bag"
    bag.mkdir()
    for f in killed_bag.iterdir():
        (bag / f.name).write_bytes(f.read_bytes())
    done = script("analyze_bag.py", bag, "--no-figures")
    assert done.returncode == 1
    no_traceback(done)
    command = done.stderr.split("rebuild it with: ", 1)[1].splitlines()[0]
    fixed = subprocess.run(shlex.split(command), capture_output=True, text=True, timeout=120, env=UNSOURCED,
                           cwd=tmp_path)
    assert fixed.returncode == 0, fixed.stderr
    assert (tmp_path / "bag.recovered" / "metadata.yaml").is_file()


def test_recovered_partial_bag_is_analysed_and_called_incomplete(tmp_path, killed_bag):
    out = tmp_path / "rec"
    done = script("recover_bag.py", killed_bag, "--out", out)
    assert done.returncode == 0, done.stderr
    assert f"into {out}" in done.stdout
    done = script("analyze_bag.py", out, "--json", tmp_path / "a.json", "--out", tmp_path / "figs")
    no_traceback(done)
    assert done.returncode == 1  # analysed, but the run is incomplete
    assert "INCOMPLETE run: the bag holds every topic at steps 0.." in done.stdout
    assert "of the scenario's 100000 steps" in done.stdout
    assert "convergence to final controller    : n/a (needs β to the end of the run)" in done.stdout
    assert f"warning: {out}: incomplete run: " in done.stderr
    (entry,) = strict_json(tmp_path / "a.json")
    m = entry["metrics"]
    assert entry["complete"] is False and m["complete"] is False and m["steps_held"] > 10
    assert m["convergence_s"] is None and m["final_sigma"] is None and m["final_theta_sigma"] is None
    if m["rms_held_s"] >= 50:
        assert m["rms"] is not None and "(y and y_m held for all of it)" in done.stdout
    else:
        assert m["rms"] is None and "RMS of y - y_m over the first 50 s : n/a (y and y_m held for only" in done.stdout
        assert m["rms_held"] is not None and f"over the {m['rms_held_s']:g} s held" in done.stdout
    assert len(list((tmp_path / "figs").glob("*.png"))) >= 2  # drawn over the steps held


def test_recover_bag_console_script_by_full_path_without_sourcing(workspace, tmp_path, killed_bag):
    exe = workspace / "multiamc_bag" / "lib" / "multiamc_bag" / "recover_bag"
    done = subprocess.run([str(exe), str(killed_bag), "--out", str(tmp_path / "r")], capture_output=True, text=True,
                          timeout=120, env=UNSOURCED, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    no_traceback(done)
    assert "PackageNotFoundError" not in done.stderr
    from multiamc_bag import read_bag
    assert read_bag(tmp_path / "r", complete=False).sample_steps["y"].size > 10
    again = subprocess.run([str(exe), str(killed_bag), "--out", str(tmp_path / "r")], capture_output=True,
                           text=True, timeout=120, env=UNSOURCED)
    assert again.returncode == 2 and "already exists; not overwriting" in again.stderr
    no_traceback(again)


@pytest.mark.parametrize("args, message, status", [
    (["{tmp}/missing"], "no such file or directory", 2),  # usage: the argument names nothing
    (["{tmp}"], "not a bag directory (no .mcap file in it)", 1),
])
def test_recover_bag_bad_input(tmp_path, args, message, status):
    done = script("recover_bag.py", *[a.format(tmp=tmp_path) for a in args])
    assert done.returncode == status and message in done.stderr
    no_traceback(done)


# --- signals ---------------------------------------------------------------------------------------

def handlers_installed(pid: int) -> bool:
    """Python catches SIGINT from start-up, but SIGTERM only once exit_on_signals ran."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = int(next(line for line in status.splitlines() if line.startswith("SigCgt:")).split()[1], 16)
    return bool(caught & (1 << (signal.SIGTERM - 1)))


def interrupt(args, signum, after_s, cwd=ROOT):
    """Start a script, wait until its handlers are in, then ``after_s`` more, then send ``signum``."""
    proc = subprocess.Popen([PYTHON, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=cwd, env=UNSOURCED,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # as from a terminal
    deadline = time.monotonic() + 30
    while not handlers_installed(proc.pid) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.005)
    time.sleep(after_s)
    assert proc.poll() is None, "finished before the signal: make the run longer"
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, err


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("after_s", [0.0, 1.5])
def test_signal_during_monte_carlo(signum, status, after_s):
    rc, out, err = interrupt([SCRIPTS / "monte_carlo.py", "--runs", "200", "--no-progress"], signum, after_s)
    assert rc == status, err
    assert "Traceback" not in err and "Traceback" not in out
    name = signal.Signals(signum).name
    assert err.strip() == f"monte_carlo.py: interrupted by {name}; exiting"


@pytest.mark.parametrize("name, args", [
    ("simulate.py", []),
    ("verify_bank.py", []),
    ("analyze_bag.py", ["{good}", "--out", "{tmp}/figs"]),
    ("recover_bag.py", ["{killed}", "--out", "{tmp}/rec"]),
])
@pytest.mark.parametrize("after_s", [0.0, 0.15])
def test_sigint_during_the_other_scripts(tmp_path, good_bag, killed_bag, name, args, after_s):
    args = [a.format(good=good_bag, killed=killed_bag, tmp=tmp_path) for a in args]
    rc, out, err = interrupt([SCRIPTS / name, *args], signal.SIGINT, after_s)
    assert rc == 130, err
    assert err.strip() == f"{name}: interrupted by SIGINT; exiting"
    assert "Traceback" not in out
    if name == "recover_bag.py":
        assert not (tmp_path / "rec").exists()  # no half-written bag left behind


def test_output_into_a_closed_pipe_is_no_traceback(good_bag):
    """`analyze_bag.py BAG | head -1`: the reader goes away; the script ends quietly (SIGPIPE), as Unix tools do."""
    for args in ([SCRIPTS / "verify_bank.py"], [SCRIPTS / "analyze_bag.py", good_bag, "--no-figures"]):
        proc = subprocess.Popen([PYTHON, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=UNSOURCED)
        proc.stdout.close()
        err = proc.stderr.read().decode()
        assert proc.wait(timeout=120) in (0, -signal.SIGPIPE), err
        assert "Traceback" not in err and "BrokenPipeError" not in err


def test_bags_of_several_runs_draw_their_overlay_beside_the_run_folders_not_into_one(tmp_path, config):
    """run_graph.py --compare's layout, OUT/<scheme>/bag: the overlay goes to OUT/figures, and no run's own
    figures/ (whose single-run figures have the overlay's file names) is written over."""
    for scheme in ("multi-amc", "amc"):
        write_run(tmp_path / "fig5" / scheme / "bag", config, short_trajectories(config, scheme, steps=120))
    (tmp_path / "fig5" / "amc" / "figures").mkdir()
    done = script("analyze_bag.py", tmp_path / "fig5" / "multi-amc" / "bag", tmp_path / "fig5" / "amc" / "bag")
    assert done.returncode == 0, done.stderr
    assert len(list((tmp_path / "fig5" / "figures").glob("*.png"))) == 4
    assert not any((tmp_path / "fig5" / "amc" / "figures").iterdir())
    assert not (tmp_path / "fig5" / "multi-amc" / "figures").exists()
    done = script("analyze_bag.py", tmp_path / "fig5" / "amc" / "bag")  # one run: its own figures/
    assert done.returncode == 0 and len(list((tmp_path / "fig5" / "amc" / "figures").glob("*.png"))) == 4


@pytest.mark.parametrize("args, said", [
    (["--schemes", "amc,amc"], "--schemes amc,amc: a scheme named twice"),
    (["--schemes", "pid"], "--schemes: unknown scheme(s) pid"),
])
def test_monte_carlo_bad_schemes_are_named(args, said):
    done = script("monte_carlo.py", "--runs", "2", "--no-progress", *args)
    assert done.returncode == 2 and said in done.stderr
    no_traceback(done)


@pytest.mark.parametrize("args, said", [
    (["config/two_cart_mass.yaml", "--tradeoff", "0.7,0.8"],
     "--tradeoff: the pole trade-off is for a one-parameter file; config/two_cart_mass.yaml has p = 2"),
    (["config/two_cart_designed.yaml", "--long", "0", "--factors", ""],
     "nothing to do: --long 0, no --factors, no --tradeoff and no --transient"),
])
def test_design_results_refuses_what_it_cannot_do_before_it_writes(tmp_path, args, said):
    done = script("design_results.py", *args, "--out", tmp_path / "r")
    assert done.returncode == 2 and said in done.stderr
    no_traceback(done)
    assert not list(tmp_path.iterdir())
