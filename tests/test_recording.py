"""Every orchestrated run leaves a complete MCAP bag; stops and crashes leave a readable one."""
import os
import signal
import subprocess
import sys
import time

import pytest
from rosbags.highlevel import AnyReader

from multiamc_bag import read_bag, recover, run_metrics
from multiamc_core.config import load_config
from domains import next_domain_id
from multiamc_core.simulation import simulate
from orchestrator import ROOT



def test_bag_is_complete_and_its_metrics_equal_the_simulation(workspace, default_config_path, tmp_path):
    from orchestrator import Graph
    overrides = {"scenario.theta": 0.2, "scenario.case": "noisy", "scenario.seed": 2}
    config = load_config(default_config_path, overrides)
    Graph(config, overrides, "lockstep", "/rec", tmp_path, domain_id=next_domain_id()).run()
    run = read_bag(tmp_path / "bag")  # raises unless every topic has exactly one sample per step
    for topic in ("y", "u", "y_ref", "theta_sigma", "beta", "diagnostics", "/clock"):
        assert len(run.sample_steps[topic]) == config.steps, topic
    ours = run_metrics(run)
    ref = simulate(config, "multi-amc", [0.2], ["noisy"], [2]).metrics()
    assert ours["rms"] == pytest.approx(ref["rms"][0], rel=1e-12)
    assert ours["convergence_s"] == pytest.approx(ref["convergence_s"][0], abs=1e-9)
    assert ours["switches"] == ref["switches"][0]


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


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_stopping_the_orchestrator_closes_the_bag(workspace, tmp_path, signum):
    proc = _start_run_graph(tmp_path)
    try:
        _wait_for_bag_growth(tmp_path, 2.5)
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=30)
    finally:
        os.killpg(proc.pid, signal.SIGKILL) if proc.poll() is None else None
    assert proc.returncode == 130, err
    assert "bag closed" in err
    bag = tmp_path / "run" / "bag"
    run = read_bag(bag, complete=False)
    assert 5 <= len(run.y) < 300
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) > 5 * len(run.y)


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
    assert len(run.y) >= 10  # at least the chunks flushed each second
    assert list(run.sample_steps["y"]) == list(range(len(run.y)))
    with AnyReader([fixed]) as reader:
        assert sum(1 for _ in reader.messages()) > 0
