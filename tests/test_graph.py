"""The node graph as separate processes: equivalence with the in-process simulation, modes, stop."""

import numpy as np
import pytest

from multiamc_core.config import load_config
from domains import INSTALL, ROOT, next_domain_id
from multiamc_core.simulation import simulate
from multiamc_graph.scheduling import rtprio_limit
from multiamc_graph.testing import fifo_permitted, this_process_may_use_fifo



def _run(workspace, config_path, tmp_path, mode="lockstep", node_parameters=None, **scenario):
    from multiamc_bringup.graph import Graph
    overrides = {f"scenario.{k}": v for k, v in scenario.items()}
    config = load_config(config_path, overrides)
    graph = Graph(config, overrides, mode, "/equiv", tmp_path, INSTALL, domain_id=next_domain_id(),
                  node_parameters=node_parameters)
    return config, graph.run()


@pytest.mark.parametrize("scheme, theta, case, seed", [
    ("multi-amc", 0.05, "ideal", 0),
    ("amc", 0.5, "noisy", 3),
    ("appc", 0.2, "noisy", 5),
])
def test_lockstep_graph_equals_the_in_process_simulation(workspace, default_config_path, tmp_path,
                                                         scheme, theta, case, seed):
    config, result = _run(workspace, default_config_path, tmp_path, scheme=scheme, theta=theta, case=case, seed=seed)
    ref = simulate(config, scheme, [theta], [case], [seed])
    rec = result.recording.values
    steps = config.steps
    assert steps == 1000
    for topic, expected in (("y", ref.y[0]), ("u", ref.u[0]), ("theta_sigma", ref.theta_sigma[0]),
                            ("y_ref", ref.y_ref[0])):
        assert len(rec[topic]) == steps, topic
        np.testing.assert_allclose(rec[topic], expected, rtol=0, atol=1e-9, err_msg=topic)
    if scheme == "appc":
        assert "beta" not in rec
    else:
        np.testing.assert_allclose(np.array(rec["beta"]), ref.beta[0], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(np.array(rec["diagnostics"])[:, 1] - 1, ref.sigma[0])
    np.testing.assert_array_equal(np.array(rec["diagnostics"])[:, 0], np.arange(steps))
    np.testing.assert_array_equal(rec["/clock"], np.round(np.arange(steps) * 0.1 * 1e9).astype(int))
    assert result.exit_codes == {"supervisor": 0, "controller": 0, "plant": 0}
    assert result.plant_report["deadline_misses"] == 0


def test_run_graph_forks_its_nodes_and_the_run_equals_the_in_process_simulation(workspace, default_config_path,
                                                                               tmp_path):
    """run_graph.py runs one thread and has not loaded rclpy when it starts its nodes, so it forks them
    (multiamc_bringup.launcher); the run is still the in-process one."""
    import json
    import subprocess
    import sys
    from multiamc_bag import read_bag
    run = tmp_path / "run"
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--scheme", "amc", "--theta", "0.5",
                           "--case", "noisy", "--seed", "3", "--duration", "30", "--no-figures", "--out", str(run),
                           "--domain-id", str(next_domain_id())], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads((run / "summary.json").read_text())["node_start"] == {
        "supervisor": "fork", "controller": "fork", "plant": "fork"}
    config = load_config(default_config_path, {"scenario.duration": 30.0})
    ref = simulate(config, "amc", [0.5], ["noisy"], [3])
    bag = read_bag(run / "bag")
    for topic in ("y", "u", "theta_sigma", "beta"):
        np.testing.assert_allclose(getattr(bag, topic), getattr(ref, topic)[0], rtol=0, atol=1e-9, err_msg=topic)
    np.testing.assert_array_equal(bag.sigma, ref.sigma[0])


def test_the_single_threaded_executor_gives_the_same_run(workspace, default_config_path, tmp_path):
    """executor:=single (rclpy's SingleThreadedExecutor instead of the default EventsExecutor) on every node."""
    single = {name: {"executor": "single"} for name in ("plant", "supervisor", "controller")}
    config, result = _run(workspace, default_config_path, tmp_path, node_parameters=single, duration=30.0)
    ref = simulate(config, "multi-amc", [config.theta], [config.case], [config.seed])
    rec = result.recording.values
    for topic, expected in (("y", ref.y[0]), ("u", ref.u[0]), ("beta", ref.beta[0])):
        np.testing.assert_allclose(np.array(rec[topic]), expected, rtol=0, atol=1e-9, err_msg=topic)
    assert result.exit_codes == {"supervisor": 0, "controller": 0, "plant": 0}
    params = (tmp_path / "params" / "plant.yaml").read_text()
    assert "executor: single" in params


@pytest.mark.parametrize("scheme", ["multi-amc", "appc"])
def test_lockstep_graph_equals_the_in_process_simulation_for_two_parameters(workspace, tmp_path, scheme):
    """θ ∈ R² (config/two_cart_mass_grid.yaml: unknown stiffness and mass, 12 candidates): θσ has two components."""
    from domains import ROOT
    config, result = _run(workspace, ROOT / "config" / "two_cart_mass_grid.yaml", tmp_path, scheme=scheme,
                          theta=[0.6, 0.3], duration=30.0)
    ref = simulate(config, scheme, [config.theta], [config.case], [config.seed])
    rec = result.recording.values
    assert np.array(rec["theta_sigma"]).shape == (300, 2)
    for topic, expected in (("y", ref.y[0]), ("u", ref.u[0]), ("theta_sigma", ref.theta_sigma[0])):
        np.testing.assert_allclose(np.array(rec[topic]), expected, rtol=0, atol=1e-9, err_msg=topic)
    if scheme == "multi-amc":
        np.testing.assert_allclose(np.array(rec["beta"]), ref.beta[0], rtol=0, atol=1e-9)
        assert np.array(rec["diagnostics"]).shape == (300, 2 + 12 + 12 * 2)


@pytest.mark.parametrize("scheme", ["multi-amc", "appc"])
def test_lockstep_graph_equals_the_in_process_simulation_behind_the_integrator(workspace, tmp_path, scheme):
    """config/mass_spring.yaml: a plant without a pole at z = 1, the controller's integrator z/(z - 1) in the
    controller node as in process (Ts = 0.05 s)."""
    config, result = _run(workspace, ROOT / "config" / "mass_spring.yaml", tmp_path, scheme=scheme, duration=30.0)
    assert config.integrator
    ref = simulate(config, scheme, [config.theta], [config.case], [config.seed])
    rec = result.recording.values
    for topic, expected in (("y", ref.y[0]), ("u", ref.u[0]), ("theta_sigma", ref.theta_sigma[0])):
        assert len(rec[topic]) == 600, topic
        np.testing.assert_allclose(np.array(rec[topic]).reshape(expected.shape), expected, rtol=0, atol=1e-9,
                                   err_msg=topic)
    assert result.exit_codes == {"supervisor": 0, "controller": 0, "plant": 0}


def test_realtime_mode_steps_on_the_wall_clock(workspace, default_config_path, tmp_path):
    config, result = _run(workspace, default_config_path, tmp_path, mode="realtime", duration=3.0)
    report = result.plant_report
    assert report["mode"] == "realtime" and report["steps"] == 30
    assert report["wall_s"] >= 2.85  # 30 ticks of 0.1 s
    assert report["deadline_misses"] >= 0 and report["latency_ms"]["p50"] > 0
    # until u(k) was sent: a part of the way to the plant, one host's clock for both ends
    assert 0 < report["path_latency_ms"]["p50"] <= report["latency_ms"]["p50"]
    assert report["path_latency_ms"]["max"] <= report["latency_ms"]["max"]
    assert len(result.recording.values["y"]) == 30
    assert "/clock" not in result.recording.values  # sim time is lock-step only
    # a process's first log line costs 17-40 ms (rclpy's logger looks its caller up with inspect): each node
    # writes it before the loop, so that no line during the loop (the plant's "running", a warning) pays it
    # each node's threads run at SCHED_FIFO 50 (the default rt_priority) where the kernel permits it
    fifo = this_process_may_use_fifo(50)
    for role in ("plant", "supervisor", "controller"):
        lines = (tmp_path / "logs" / f"{role}.log").read_text().splitlines()
        scheduling = "SCHED_FIFO 50" if fifo else "normal scheduling"
        assert lines and lines[0].endswith(f"[equiv.{role}]: up: realtime, Ts = 0.1 s, {scheduling}"), (role, lines[:2])
        report = result.node_reports[role]["scheduling"]
        if fifo:
            assert report["policy"] == "SCHED_FIFO" and report["priority"] == 50
            assert report["fifo_threads"] == report["threads"] >= 4, report  # the middleware's threads too
        else:
            assert report["policy"] == "normal" and "not permitted" in report["reason"]


def test_a_realtime_run_without_permission_for_fifo_runs_at_normal_scheduling_and_says_so(workspace, tmp_path):
    """As a user without CAP_SYS_NICE or `ulimit -r` runs it: each node warns once, the summary names it."""
    import json
    import shutil
    import subprocess
    import sys
    if shutil.which("setpriv") is None:
        pytest.skip("setpriv (util-linux) is not installed: cannot drop CAP_SYS_NICE")
    denied = ["setpriv", "--bounding-set=-sys_nice"]
    probe = subprocess.run([*denied, "true"], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"setpriv cannot drop CAP_SYS_NICE here: {probe.stderr.strip()}")
    if fifo_permitted(60, 0, rtprio_limit()):
        pytest.skip("this user's RLIMIT_RTPRIO permits SCHED_FIFO 60 without CAP_SYS_NICE")
    run = tmp_path / "run"
    done = subprocess.run([*denied, sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--mode", "realtime",
                           "--duration", "1", "--rt-priority", "60", "--no-figures", "--out", str(run),
                           "--domain-id", str(next_domain_id())], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    summary = json.loads((run / "summary.json").read_text())
    assert {name: report["policy"] for name, report in summary["scheduling"].items()} == {
        "plant": "normal", "supervisor": "normal", "controller": "normal"}
    assert "scheduling                         : normal (SCHED_FIFO 60 not permitted" in done.stdout
    for role in ("plant", "supervisor", "controller"):
        log = (run / "logs" / f"{role}.log").read_text()
        assert "up: realtime, Ts = 0.1 s, normal scheduling" in log
        assert log.count("running without real-time priority: SCHED_FIFO 60 not permitted") == 1, log
    assert "Traceback" not in done.stderr


def test_the_demo_command_prints_a_summary(workspace, tmp_path):
    import subprocess
    import sys
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--duration", "5", "--out",
                          str(tmp_path / "run"), "--domain-id", str(next_domain_id())],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "RMS of y - y_m" in out.stdout and "deadline misses" in out.stdout
    assert (tmp_path / "run" / "summary.json").exists()
    # the figures come from the bag in a process of their own, after the command has returned
    assert f"figures: {tmp_path / 'run' / 'figures'} (being drawn from the bag in the background" in out.stdout
    from background import wait_for_figures
    assert {p.name.split("_", 2)[-1] for p in wait_for_figures(tmp_path / "run")} == {
        "output.png", "theta.png", "beta_1-4.png", "beta_5-7.png"}


def test_a_recorder_stalled_while_the_loop_runs_still_records_every_step(workspace, tmp_path):
    """The orchestrator (its recorder) stops for 1 s as the loop starts: the recorder's shared-memory port
    overflows and it loses samples, which its writers resend before their nodes go (fastdds.xml's heartbeat
    period, the nodes' wait for acknowledgements). Without one or the other, the bag ended at the stall (as it
    once did in CI, when another graph started beside a running one)."""
    import json
    import signal
    import subprocess
    import sys
    import time
    from multiamc_bag import read_bag
    run = tmp_path / "run"
    graph = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--duration", "40",
                              "--no-figures", "--out", str(run), "--domain-id", str(next_domain_id())],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    plant_log, deadline = run / "logs" / "plant.log", time.monotonic() + 60
    while time.monotonic() < deadline and graph.poll() is None and not (
            plant_log.exists() and "running 400 steps" in plant_log.read_text(errors="replace")):
        time.sleep(0.005)
    graph.send_signal(signal.SIGSTOP)
    time.sleep(1.0)
    graph.send_signal(signal.SIGCONT)
    out, err = graph.communicate(timeout=120)
    assert graph.returncode == 0, err
    assert json.loads((run / "summary.json").read_text())["steps_completed"] == 400
    recorded = read_bag(run / "bag")
    np.testing.assert_array_equal(recorded.clock, np.arange(400) * 100_000_000)
    assert len(recorded.y) == len(recorded.u) == 400


def test_a_bag_the_disk_refuses_to_finish_fails_the_run_in_its_own_words(workspace, default_config_path, tmp_path,
                                                                       monkeypatch):
    """The loop completed, then the bag's last write failed (a fast run under a file-size limit flushes most of
    it at the end): the error says so, instead of the bag reader's 'not closed (writer killed?)' later."""
    import errno
    from multiamc_bag import BagRecorder
    from multiamc_bringup.graph import GraphError

    def refused(self):
        raise OSError(errno.EFBIG, "File too large", str(self.file))
    monkeypatch.setattr(BagRecorder, "close", refused)
    with pytest.raises(GraphError) as failure:
        _run(workspace, default_config_path, tmp_path, duration=20.0)
    assert "writing the bag failed at step 200, as it was closed (" in str(failure.value)
    assert "bag.mcap: File too large); the run itself had ended" in str(failure.value)
