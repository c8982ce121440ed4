"""run_graph.py refuses bad arguments before it creates anything: one line naming the flag, exit 2, no traceback."""
import json
import subprocess
import sys

import pytest

from domains import ROOT

RUN = [sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--duration", "1", "--no-figures"]


def _run(*args, timeout=60):
    return subprocess.run(RUN + list(args), capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("args, flag", [
    (["--domain-id", "500"], "--domain-id 500"),
    (["--domain-id", "-1"], "--domain-id -1"),
    (["--namespace", "bad ns"], "--namespace 'bad ns'"),
    (["--namespace", "multiamc"], "--namespace 'multiamc'"),
    (["--namespace", "/1abc"], "--namespace '/1abc'"),
    (["--mode", "realtime", "--rt-priority", "100"], "--rt-priority 100: 0 (normal scheduling) or a SCHED_FIFO"),
    (["--mode", "realtime", "--rt-priority", "-1"], "--rt-priority -1"),
    (["--rt-priority", "50"], "--rt-priority 50: real-time scheduling is for --mode realtime"),
])
def test_bad_graph_arguments_are_named_and_nothing_is_created(tmp_path, args, flag):
    out = tmp_path / "run"
    result = _run(*args, "--out", str(out))
    assert result.returncode == 2, result.stderr
    assert flag in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()


def test_out_that_is_a_file_is_refused(tmp_path):
    target = tmp_path / "file"
    target.write_text("x")
    result = _run("--out", str(target))
    assert result.returncode == 2 and "--out" in result.stderr and "Traceback" not in result.stderr
    assert target.read_text() == "x"


def test_out_holding_a_previous_run_is_refused(tmp_path):
    out = tmp_path / "run"
    (out / "bag").mkdir(parents=True)
    (out / "summary.json").write_text("{}")
    result = _run("--out", str(out))
    assert result.returncode == 2 and f"--out {out}" in result.stderr and "previous run" in result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["bag", "summary.json"]


def test_out_that_cannot_be_created_is_refused(tmp_path):
    result = _run("--out", "/proc/multiamc/run")
    assert result.returncode == 2 and "--out /proc/multiamc/run: cannot create folder" in result.stderr
    assert "GB are free" not in result.stderr and "Traceback" not in result.stderr


def test_out_holding_only_a_refused_runs_summary_may_be_given_again(tmp_path):
    """A run refused before its start (another graph held the namespace) leaves only its summary.json, with the
    error: the same --out works once the namespace is free, and the summary is the new run's."""
    from domains import next_domain_id
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text(json.dumps({"steps_completed": 0, "error": "namespace /multiamc on "
                                                  "ROS_DOMAIN_ID 5 is in use by another graph", "interrupted": False}))
    result = _run("--out", str(out), "--domain-id", str(next_domain_id()), timeout=120)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"] is None and summary["steps_completed"] == 10


def test_out_holding_a_finished_runs_summary_is_refused(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text(json.dumps({"steps_completed": 10, "error": None}))
    result = _run("--out", str(out))
    assert result.returncode == 2 and "previous run" in result.stderr


def test_a_bad_scenario_field_names_the_file_and_field(tmp_path):
    result = _run("--theta", "7", "--out", str(tmp_path / "run"))
    assert result.returncode == 2 and "scenario.theta" in result.stderr and "two_cart.yaml" in result.stderr
    assert not (tmp_path / "run").exists()
