"""Every orchestrated run leaves a complete MCAP bag; stops and crashes leave a readable one."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from rosbags.highlevel import AnyReader

from multiamc_bag import read_bag, recover, run_metrics
from multiamc_core.config import load_config
from domains import INSTALL, ROOT, next_domain_id
from multiamc_core.simulation import simulate



def test_bag_is_complete_and_its_metrics_equal_the_simulation(workspace, default_config_path, tmp_path):
    from multiamc_bringup.graph import Graph
    overrides = {"scenario.theta": 0.2, "scenario.case": "noisy", "scenario.seed": 2}
    config = load_config(default_config_path, overrides)
    Graph(config, overrides, "lockstep", "/rec", tmp_path, INSTALL, domain_id=next_domain_id()).run()
    run = read_bag(tmp_path / "bag")  # raises unless every topic has exactly one sample per step
    for topic in ("y", "u", "y_ref", "theta_sigma", "beta", "diagnostics", "/clock"):
        assert len(run.sample_steps[topic]) == config.steps, topic
    ours = run_metrics(run)
    ref = simulate(config, "multi-amc", [0.2], ["noisy"], [2]).metrics()
    assert ours["rms"] == pytest.approx(ref["rms"][0], rel=1e-12)
    assert ours["convergence_s"] == pytest.approx(ref["convergence_s"][0], abs=1e-9)
    assert ours["switches"] == ref["switches"][0]
    # the offline analysis reads the same numbers and draws the figures
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), str(tmp_path / "bag"),
                          "--json", str(tmp_path / "analysis.json"), "--out", str(tmp_path / "fig")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    (analysed,) = json.loads((tmp_path / "analysis.json").read_text())
    assert analysed["metrics"]["rms"] == ours["rms"] and analysed["scenario"]["theta"] == 0.2
    assert analysed["scenario"]["deadline_misses"] == 0 and analysed["scenario"]["restarts"] == []
    assert "deadline misses                    : 0" in out.stdout
    assert len(list((tmp_path / "fig").glob("*.png"))) == 4


def test_analysis_names_the_topic_and_step_of_an_incomplete_bag(workspace, default_config_path, tmp_path):
    from multiamc_bag import BagRecorder
    with BagRecorder(tmp_path / "bag", "/rec", 0.1, {"scheme": "amc", "theta": 0.5, "case": "ideal", "seed": 0,
                                                     "steps": 3}) as rec:
        for k in range(3):
            for topic in ("y", "u", "y_ref", "theta_sigma"):
                if (topic, k) != ("u", 1):
                    rec.write(topic, k, 0.5)
            rec.write("beta", k, [0, 0, 0, 0, 0, 1.0, 0])
            rec.write("diagnostics", k, [k, 1, 0.0, 0.5])
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), str(tmp_path / "bag"),
                          "--no-figures"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 1
    assert "/rec/u" in out.stderr and "step 1" in out.stderr


def _start_run_graph(tmp_path, *extra):
    cmd = [sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--mode", "realtime", "--duration", "30",
           "--no-figures", "--out", str(tmp_path / "run"), "--domain-id", str(next_domain_id()), *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for_bag_growth(tmp_path, seconds):
    deadline = time.monotonic() + 60
    bag = tmp_path / "run" / "bag" / "bag.mcap"
    while not (bag.exists() and bag.stat().st_size > 0) and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(seconds)


@pytest.mark.parametrize("signals", [[signal.SIGINT], [signal.SIGTERM], [signal.SIGINT, signal.SIGINT],
                                     [signal.SIGTERM, signal.SIGINT]])
def test_stopping_the_orchestrator_closes_the_bag(workspace, tmp_path, signals):
    proc = _start_run_graph(tmp_path)
    try:
        _wait_for_bag_growth(tmp_path, 2.5)
        for signum in signals:  # a second one 0.2 s later may skip the figures, never the bag
            proc.send_signal(signum)
            time.sleep(0.2)
        out, err = proc.communicate(timeout=30)
    finally:
        os.killpg(proc.pid, signal.SIGKILL) if proc.poll() is None else None
    assert proc.returncode == 128 + signals[0], err
    assert "the bag is closed and readable" in err and "Traceback" not in err + out
    bag = tmp_path / "run" / "bag"
    run = read_bag(bag, complete=False)
    assert 5 <= len(run.y) < 300
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) > 5 * len(run.y)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["interrupted"] is True and 5 <= summary["steps_completed"] <= len(run.y)
    assert run.scenario["interrupted"] is True and run.scenario["steps_completed"] == summary["steps_completed"]
    held = summary["held"]  # the whole run's metrics are n/a; these are over the steps the bag holds
    assert summary["rms"] is None and 5 <= held["steps_held"] <= len(run.y) and held["rms_held"] > 0
    assert held["last_sigma"] is not None and held["diverged_held"] is False
    logs = "".join(p.read_text() for p in (tmp_path / "run" / "logs").glob("*.log"))
    assert "Traceback" not in logs and "stopped by SIGINT" in logs


def test_a_killed_recording_is_recovered(workspace, tmp_path):
    proc = _start_run_graph(tmp_path)
    try:
        _wait_for_bag_growth(tmp_path, 3.5)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        os.killpg(proc.pid, signal.SIGTERM)  # the orphaned nodes
    bag = tmp_path / "run" / "bag"
    with pytest.raises(Exception):
        with AnyReader([bag]) as reader:
            list(reader.messages())
    fixed = recover(bag)
    run = read_bag(fixed, complete=False)
    steps = [int(k) for k in run.sample_steps["y"]]
    assert len(steps) >= 10 and steps == list(range(len(steps)))  # every flushed chunk, in order, no gap
    with AnyReader([fixed]) as reader:
        assert sum(1 for _ in reader.messages()) > 0
