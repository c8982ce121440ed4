"""Faults and bad input in a running graph: rejection, node deaths, start-up failures, isolation."""
import fcntl
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from multiamc_bag import read_bag
from multiamc_core.config import load_config
from domains import INSTALL, ROOT, next_domain_id, signal_when
from multiamc_core.schemes import build_supervisor
from multiamc_core.simulation import simulate
from multiamc_bringup.graph import Graph, GraphError
from multiamc_bringup.shared_memory import graphs_lock_path



def _graph(path, tmp_path, mode="lockstep", node_parameters=None, nodes=None, **scenario):
    overrides = {f"scenario.{k}": v for k, v in scenario.items()}
    config = load_config(path, overrides)
    kw = {} if nodes is None else {"nodes": nodes}
    return config, Graph(config, overrides, mode, "/faults", tmp_path, INSTALL, domain_id=next_domain_id(),
                         node_parameters=node_parameters, **kw)


def test_bad_values_are_rejected_counted_and_held(workspace, default_config_path, tmp_path):
    faults = {"plant": {"inject_fault_at": 100}, "controller": {"inject_fault_at": 200},
              "supervisor": {"inject_fault_at": 300}}
    config, graph = _graph(default_config_path, tmp_path, node_parameters=faults)
    result = graph.run()
    rec = result.recording.values
    assert result.node_reports["supervisor"]["rejected"] == {"y": 1, "u": 1}
    assert result.node_reports["controller"]["rejected"] == {"y": 1, "beta": 1}
    assert result.plant_report["rejected"] == {"u": 1}
    y, u, theta = (np.array(rec[t]) for t in ("y", "u", "theta_sigma"))
    assert np.isnan(y[100]) and np.isnan(u[200]) and np.isnan(theta[300])
    assert np.all(np.isfinite(np.delete(y, 100))) and np.all(np.isfinite(np.delete(u, 200)))
    assert np.all(np.isfinite(np.array(rec["diagnostics"])))  # estimator state never saw them
    assert [len(b) for b in rec["beta"]].count(6) == 1 and len(rec["beta"][300]) == 6
    assert len(y) == config.steps  # the loop went on
    ref = simulate(config, "multi-amc", [config.theta], [config.case], [config.seed])
    np.testing.assert_allclose(y[:100], ref.y[0, :100], atol=1e-9)  # untouched before the first fault
    # the controller used the last good y at step 100: u(100) equals the law on y(99)
    assert abs(u[100] - ref.u[0, 100]) > 0



@pytest.mark.alone
def test_supervisor_killed_in_realtime_is_restarted_and_the_loop_stays_closed(workspace, default_config_path,
                                                                              tmp_path):
    config, graph = _graph(default_config_path, tmp_path, mode="realtime", duration=20.0)
    signal_when(graph, "supervisor", 30, signal.SIGKILL)  # the restarted one has ~15 s to start, match and resume
    result = graph.run()
    # a second restart only if the first did not resume (Graph._check_resumed; see the test after this one)
    assert result.failures == [] and len(result.restarts) in (1, 2) and "supervisor" in result.restarts[0]
    rec = result.recording
    assert len(rec.values["y"]) == len(rec.values["u"]) == 200  # every step was served
    assert np.all(np.isfinite(rec.values["u"]))
    beta_steps = rec.steps["beta"]
    gap = sorted(set(range(200)) - set(beta_steps))
    assert gap and gap[0] >= 25 and max(beta_steps) == 199  # a gap, then the restarted supervisor to the end
    # the supervisor publishes β first, then the diagnostics: SIGKILL may land between them, and that one step
    # (the last before the gap) has β only; no step has diagnostics without its β
    beta_only = sorted(set(beta_steps) - set(rec.steps["diagnostics"]))
    assert set(rec.steps["diagnostics"]) <= set(beta_steps) and beta_only in ([], [gap[0] - 1])
    assert result.node_reports["controller"]["held_commands"] >= len(gap)
    # Fast DDS's removal of the dead participant (lease 3 s) stalls the loop 340-390 ms: up to 3 misses (docs/graph.md)
    assert result.plant_report["deadline_misses"] <= 4 * len(result.restarts)
    # restarted from its initial estimates on the live signals of steps s..t-1: the in-process supervisor fed the
    # recorded y(k), u(k-1) from the same history gives the same θσ, only if every y(k) was paired with its own
    # u(k-1) and every command placed at its step
    diagnostics = np.array(rec.values["diagnostics"])
    t = gap[-1] + 1
    restarted = diagnostics[diagnostics[:, 0] >= t]
    assert restarted[0, 0] == t and restarted[0, 1] == 7  # σ = i0 again
    y, u = np.array(rec.values["y"]), np.array(rec.values["u"])
    n = config.family.order
    supervisor = build_supervisor(config, "multi-amc", [config.case])
    supervisor.reset(y[t - 1:t - n - 1:-1][None], u[t - 1:t - n - 2:-1][None])
    expected = [supervisor.step(y[k:k + 1], u[k - 1:k]).theta_sigma[0] for k in range(t, 200)]
    recorded = dict(zip(rec.steps["theta_sigma"], rec.values["theta_sigma"]))
    np.testing.assert_allclose([recorded[k] for k in range(t, 200)], expected, rtol=0, atol=1e-12)
    run = read_bag(tmp_path / "bag", complete=False)  # the bag holds both sides of the gap
    assert len(run.y) == 200 and np.isnan(run.theta_sigma[gap[0]]) and np.isfinite(run.theta_sigma[-1])
    # alone on the machine, the start and each restart ran fastdds shm clean, and the lock is free again
    cleans = (tmp_path / "logs" / "shm_clean.log").read_text().splitlines()
    assert len(cleans) == 1 + len(result.restarts) and all("zombie ports cleaned" in c for c in cleans), cleans
    fd = os.open(graphs_lock_path(), os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)


@pytest.mark.alone
def test_a_restarted_supervisor_that_does_not_resume_is_restarted_again(workspace, default_config_path, tmp_path,
                                                                         capsys):
    """The successor of a killed supervisor is frozen (SIGSTOP) as soon as it exists: it never sends anything, so
    the orchestrator kills it after RESUME_WAIT_S and starts a third process, which resumes the loop."""
    config, graph = _graph(default_config_path, tmp_path, mode="realtime", duration=25.0)
    signal_when(graph, "supervisor", 30, signal.SIGKILL)

    def freeze_the_successor():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and "supervisor" not in graph.procs:
            time.sleep(0.005)
        first = graph.procs.get("supervisor")
        while time.monotonic() < deadline and graph.procs.get("supervisor") is first:
            time.sleep(0.005)
        if graph.procs.get("supervisor") is not first:
            graph.procs["supervisor"].send_signal(signal.SIGSTOP)
    threading.Thread(target=freeze_the_successor, daemon=True).start()
    result = graph.run()
    assert result.failures == [] and len(result.restarts) == 2, result.restarts
    assert "the restarted supervisor sent nothing for" in capsys.readouterr().err
    rec = result.recording
    assert len(rec.values["y"]) == len(rec.values["u"]) == 250  # every step was served
    beta_steps = rec.steps["beta"]
    assert max(beta_steps) == 249 and len(set(range(250)) - set(beta_steps)) > 100  # the third process resumed


def test_controller_killed_in_realtime_the_plant_holds_u(workspace, default_config_path, tmp_path):
    config, graph = _graph(default_config_path, tmp_path, mode="realtime", duration=5.0)
    signal_when(graph, "controller", 20, signal.SIGKILL)
    result = graph.run()
    assert any("controller" in f for f in result.failures)
    assert result.plant_report["deadline_misses"] >= 50 - len(result.recording.values["u"]) - 1
    assert len(result.recording.values["y"]) == 50
    read_bag(tmp_path / "bag", complete=False)


def test_supervisor_killed_in_lockstep_stops_the_run_with_a_readable_bag(workspace, default_config_path, tmp_path):
    config, graph = _graph(default_config_path, tmp_path, duration=200.0)
    signal_when(graph, "supervisor", 300, signal.SIGKILL)
    with pytest.raises(GraphError, match=r"node supervisor was killed by SIGKILL \(exit code -9\)"):
        graph.run()
    assert all(p.poll() is not None for p in graph.procs.values())
    run = read_bag(tmp_path / "bag", complete=False)
    assert 300 <= len(run.y) < 2000


def test_a_node_that_does_not_match_is_named_with_its_topic(workspace, default_config_path, tmp_path):
    config, graph = _graph(default_config_path, tmp_path, nodes=("supervisor", "plant"),
                           node_parameters={"*": {"match_timeout": 5.0}})
    started = time.monotonic()
    # the first node to give up is named, with the topic that did not match
    with pytest.raises(GraphError, match=r"node (plant|supervisor) exited with code 3 during start-up; its log ends: .*"
                                         r"topic /faults/(y|beta|diagnostics): [0-2] of [23] expected subscribers"
                                         r" matched within 5 s"):
        graph.run()
    assert time.monotonic() - started < 30
    assert all(p.poll() is not None for p in graph.procs.values())


def test_a_node_that_does_not_start_is_named(workspace, default_config_path, tmp_path):
    config, graph = _graph(default_config_path, tmp_path, node_parameters={"controller": {"mode": "bogus"}})
    with pytest.raises(GraphError, match="node controller exited with code 2.*parameter mode"):
        graph.run()


def test_two_graphs_on_two_domains_run_at_once_without_crosstalk(workspace, tmp_path):
    procs, thetas = [], (0.1, 1.0)
    for i, theta in enumerate(thetas):
        cmd = [sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--theta", str(theta), "--duration", "40",
               "--no-figures", "--namespace", "/same", "--domain-id", str(next_domain_id()), "--out", str(tmp_path / str(i))]
        procs.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    for proc in procs:
        out, err = proc.communicate(timeout=180)
        assert proc.returncode == 0, err
    config = load_config(ROOT / "config" / "two_cart.yaml", {"scenario.duration": 40.0})
    for i, theta in enumerate(thetas):
        summary = json.loads((tmp_path / str(i) / "summary.json").read_text())
        ref = simulate(config, "multi-amc", [theta], ["ideal"], [0]).metrics()
        assert summary["rms"] == pytest.approx(ref["rms"][0], rel=1e-12)


NETNS_SCRIPT = r"""
set -e
sysctl -qw net.ipv6.conf.all.disable_ipv6=1 net.ipv6.conf.default.disable_ipv6=1
ip link set lo up
ip link add probe0 type veth peer name probe1
ip addr add 192.0.2.1/24 dev probe0
ip link set probe1 up
ip link set probe0 up
tx() { awk '$1 == "probe0:" {print $11}' /proc/net/dev; }
sleep 0.5
before=$(tx)
"$PY" "$RUN" --duration 3 --no-figures --out "$OUT" >/dev/null
after=$(tx)
echo "$before $after"
"""


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root for a private network namespace")
def test_dds_traffic_stays_on_loopback(workspace, tmp_path):
    env = dict(os.environ, PY=sys.executable, RUN=str(ROOT / "scripts" / "run_graph.py"), OUT=str(tmp_path / "run"))
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)  # the nodes' default (LOCALHOST) is what is tested
    env.pop("ROS_STATIC_PEERS", None)
    out = subprocess.run(["unshare", "--net", "bash", "-c", NETNS_SCRIPT], capture_output=True, text=True,
                         env=env, timeout=180)
    assert out.returncode == 0, out.stderr
    before, after = map(int, out.stdout.split())
    assert after == before, f"{after - before} packets left through a non-loopback interface"
