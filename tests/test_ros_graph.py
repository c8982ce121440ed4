"""The graph as a ROS graph: other rclpy processes on its topics, an outside observer, clean logs and exits."""
import contextlib
import json
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import yaml

from background import wait_for_figures
from domains import INSTALL, ROOT, next_domain_id, signal_when
from multiamc_core.config import load_config
from multiamc_core.simulation import simulate

CONFIG = ROOT / "config" / "two_cart.yaml"
FOREIGN_VALUE = 1234.5

# A stranger on the graph's topics, in its own process: 'during' waits until the graph runs (it sees y), then
# publishes COUNT samples on y and on u; 'before' publishes on TOPIC from the start and stays.
STRANGER = textwrap.dedent("""
    import sys, time
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import Float64
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    ns, how, arg = sys.argv[1], sys.argv[2], sys.argv[3]
    rclpy.init()
    node = rclpy.create_node("intruder")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    try:
        if how == "before":
            pub = node.create_publisher(Float64, f"{ns}/{arg}", qos)
            print("ready", flush=True)
            while rclpy.ok():
                rclpy.spin_once(node, timeout_sec=0.1)
        else:
            seen = []
            node.create_subscription(Float64, f"{ns}/y", lambda m: seen.append(m.data), qos)
            while len(seen) < 20:
                rclpy.spin_once(node, timeout_sec=0.1)
            pubs = [node.create_publisher(Float64, f"{ns}/{t}", qos) for t in ("y", "u")]
            end = time.monotonic() + 10
            while any(p.get_subscription_count() < 3 for p in pubs) and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.02)
            time.sleep(0.3)
            for _ in range(int(arg)):
                for p in pubs:
                    p.publish(Float64(data=%r))
            end = time.monotonic() + 1.5
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
            print("sent at y sample", len(seen), [p.get_subscription_count() for p in pubs], flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
""" % FOREIGN_VALUE)

# An rclpy node outside the graph: what it sees of the nodes, their parameters, topics and samples.
OBSERVER = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
    from std_msgs.msg import Float64, Float64MultiArray
    ns = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node("observer")
    out = {}
    end = time.monotonic() + 30

    def spin_until(cond):
        while not cond() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        return cond()

    def graph_nodes():
        return sorted(f"{n_ns.rstrip('/')}/{n}" for n, n_ns in node.get_node_names_and_namespaces())
    spin_until(lambda: all(f"{ns}/{n}" in graph_nodes() for n in ("plant", "supervisor", "controller")))
    out["nodes"] = graph_nodes()
    samples = {"y": [], "u": [], "theta_sigma": [], "beta": []}
    for topic, kind in (("y", Float64), ("u", Float64), ("theta_sigma", Float64MultiArray), ("beta", Float64MultiArray)):
        node.create_subscription(kind, f"{ns}/{topic}", lambda m, t=topic: samples[t].append(
            m.data if isinstance(m.data, float) else list(m.data)), 100)

    def call(srv, name, request):
        client = node.create_client(srv, name)
        if not client.wait_for_service(timeout_sec=max(0.1, end - time.monotonic())):
            return None
        future = client.call_async(request)
        spin_until(future.done)
        return future.result()
    out["parameters"] = {}
    for n in ("plant", "supervisor", "controller"):
        listed = call(ListParameters, f"{ns}/{n}/list_parameters", ListParameters.Request())
        out["parameters"][n] = sorted(listed.result.names) if listed else None
    got = call(GetParameters, f"{ns}/supervisor/get_parameters",
               GetParameters.Request(names=["estimator.gain", "scenario.scheme", "mode"]))
    out["get"] = [[v.type, v.double_value, v.string_value] for v in got.values]
    described = call(DescribeParameters, f"{ns}/supervisor/describe_parameters",
                     DescribeParameters.Request(names=["estimator.gain"]))
    out["read_only"] = described.descriptors[0].read_only
    out["description"] = described.descriptors[0].description
    refused = call(SetParameters, f"{ns}/supervisor/set_parameters", SetParameters.Request(parameters=[
        Parameter(name="estimator.gain", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.1))]))
    out["set"] = [r.successful for r in refused.results]
    spin_until(lambda: all(len(s) >= 3 for s in samples.values()))
    out["samples"] = {t: len(s) for t, s in samples.items()}
    out["beta_length"] = len(samples["beta"][0]) if samples["beta"] else None
    out["topics"] = {name: types for name, types in node.get_topic_names_and_types() if name.startswith(ns + "/")}
    print(json.dumps(out), flush=True)
""")


def _env(domain):
    from multiamc_graph.environment import middleware_defaults
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    middleware_defaults(env)
    return env


def _graph(tmp_path, mode="lockstep", namespace="/rg", node_parameters=None, **scenario):
    from multiamc_bringup.graph import Graph
    overrides = {f"scenario.{k}": v for k, v in scenario.items()}
    config = load_config(CONFIG, overrides)
    domain = next_domain_id()
    return config, Graph(config, overrides, mode, namespace, tmp_path, INSTALL, domain_id=domain,
                         node_parameters=node_parameters), domain


def _start(tmp_path, script, domain, *args):
    path = tmp_path / "helper.py"
    path.write_text(script)
    return subprocess.Popen([sys.executable, str(path), *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env(domain))


def _logs_are_clean(folder):
    for log in sorted((folder / "logs").glob("*.log")):
        text = log.read_text()
        assert "Traceback" not in text and "Exception" not in text, f"{log.name}: {text[-2000:]}"


# -- foreign publishers ---------------------------------------------------------------------------------------

def test_foreign_samples_on_y_and_u_in_lockstep_change_nothing_and_are_counted(workspace, tmp_path):
    # 1000 steps at most: a longer lock-step run can lose samples in the recorder under load (test below)
    config, graph, domain = _graph(tmp_path, duration=100.0, theta=0.5, case="noisy", seed=3)
    stranger = _start(tmp_path, STRANGER, domain, "/rg", "during", 5)
    try:
        try:
            result = graph.run()
        except Exception:
            rec = graph.recorder.recording
            print("recorder at the failure (foreign, counts, last y_ref steps):", dict(rec.foreign), {t: len(v) for t, v in rec.data.items()}, rec.steps.get("y_ref", [])[-5:])
            raise
    finally:
        out, err = stranger.communicate(timeout=30)
    assert stranger.returncode == 0 and "sent" in out, err
    assert result.exit_codes == {"supervisor": 0, "controller": 0, "plant": 0}
    assert result.foreign() == {"plant": {"u": 5}, "supervisor": {"y": 5, "u": 5}, "controller": {"y": 5},
                                "recorder": {"y": 5, "u": 5}}, out
    ref = simulate(config, "multi-amc", [0.5], ["noisy"], [3])
    rec = result.recording.values
    for topic, expected in (("y", ref.y[0]), ("u", ref.u[0]), ("theta_sigma", ref.theta_sigma[0])):
        assert len(rec[topic]) == config.steps
        np.testing.assert_allclose(rec[topic], expected, rtol=0, atol=1e-9, err_msg=topic)
    np.testing.assert_allclose(np.array(rec["beta"]), ref.beta[0], rtol=0, atol=1e-9)
    assert result.recording.steps["y"] == list(range(config.steps))
    _logs_are_clean(tmp_path)


def test_foreign_samples_on_y_and_u_in_realtime_are_counted_and_none_is_misplaced(workspace, tmp_path):
    config, graph, domain = _graph(tmp_path, mode="realtime", duration=6.0)
    stranger = _start(tmp_path, STRANGER, domain, "/rg", "during", 3)
    try:
        result = graph.run()
    finally:
        out, err = stranger.communicate(timeout=30)
    assert stranger.returncode == 0 and "sent" in out, err
    foreign = result.foreign()
    assert foreign["plant"]["u"] > 0 and foreign["supervisor"]["y"] > 0 and foreign["supervisor"]["u"] > 0
    assert foreign["controller"]["y"] > 0 and foreign["recorder"]["y"] > 0 and foreign["recorder"]["u"] > 0
    rec = result.recording
    for topic in ("y", "u"):
        assert rec.count(topic) == config.steps, topic
        assert rec.steps[topic] == list(range(config.steps)), topic
        assert FOREIGN_VALUE not in rec.values[topic], topic
    assert result.failures == [] and result.restarts == []
    _logs_are_clean(tmp_path)


@pytest.mark.parametrize("topic", ["y", "u"])
def test_a_foreign_publisher_before_the_start_is_refused_naming_it_and_the_plant_never_starts(workspace, tmp_path,
                                                                                              topic):
    """The orchestrator's recorder looks (its participant is older than the nodes'), and holds the plant back
    until it has; the plant's own wait is then 0 (its params file)."""
    from multiamc_bringup.graph import GraphError
    config, graph, domain = _graph(tmp_path, duration=5.0)
    stranger = _start(tmp_path, STRANGER, domain, "/rg", "before", topic)
    try:
        assert stranger.stdout.readline().strip() == "ready"
        with pytest.raises(GraphError, match=rf"^before step 0: /rg/{topic}: /intruder: not part of this graph"):
            graph.run()
    finally:
        stranger.send_signal(signal.SIGINT)
        stranger.communicate(timeout=30)
    assert all(p.poll() is not None for p in graph.procs.values())
    assert graph.recorder.recording.count("y") == 0
    assert yaml.safe_load((tmp_path / "params" / "plant.yaml").read_text())["/**/plant"]["ros__parameters"][
        "discovery_wait"] == 0.0
    _logs_are_clean(tmp_path)


# -- an observer outside the graph ----------------------------------------------------------------------------

def test_an_rclpy_node_outside_the_graph_sees_nodes_parameters_topics_and_samples(workspace, tmp_path):
    config, graph, domain = _graph(tmp_path, mode="realtime", namespace="/seen", duration=10.0)
    observer = _start(tmp_path, OBSERVER, domain, "/seen")
    try:
        result = graph.run()
    finally:
        out, err = observer.communicate(timeout=60)
    assert observer.returncode == 0, err
    seen = json.loads(out)
    assert {"/seen/plant", "/seen/supervisor", "/seen/controller"} <= set(seen["nodes"])
    params = seen["parameters"]
    assert {"estimator.gain", "switching.hysteresis", "scenario.theta", "mode"} <= set(params["supervisor"])
    assert {"initial_state_range", "scenario.theta", "step_timeout"} <= set(params["plant"])
    assert {"appc.target_theta", "command_wait"} <= set(params["controller"])
    assert seen["get"] == [[3, 0.5, ""], [4, 0.0, "multi-amc"], [4, 0.0, "realtime"]]  # 3 double, 4 string
    assert seen["read_only"] is True and seen["description"]
    assert seen["set"] == [False]
    assert all(n >= 3 for n in seen["samples"].values()), seen["samples"]
    assert seen["beta_length"] == 7
    topics = seen["topics"]
    for topic, kind in (("y", "std_msgs/msg/Float64"), ("u", "std_msgs/msg/Float64"),
                        ("theta_sigma", "std_msgs/msg/Float64MultiArray"), ("beta", "std_msgs/msg/Float64MultiArray"),
                        ("diagnostics", "std_msgs/msg/Float64MultiArray"), ("y_ref", "std_msgs/msg/Float64")):
        assert topics.get(f"/seen/{topic}") == [kind], topic
    assert result.exit_codes == {"supervisor": 0, "controller": 0, "plant": 0}
    assert result.foreign() == {}  # an observer is no stranger


# -- no traceback, clean exits -------------------------------------------------------------------------------

def _no_traceback(text, where):
    assert "Traceback" not in text and "Exception" not in text, f"{where}: {text[-3000:]}"


def test_a_normal_run_has_no_traceback_anywhere(workspace, tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--duration", "10",
                          "--out", str(tmp_path / "run"), "--domain-id", str(next_domain_id())],
                         capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    _no_traceback(out.stdout + out.stderr, "run_graph.py")
    wait_for_figures(tmp_path / "run")
    logs = sorted((tmp_path / "run" / "logs").glob("*.log"))
    assert [p.name for p in logs] == ["controller.log", "figures.log", "plant.log", "shm_clean.log",
                                      "supervisor.log"]
    _logs_are_clean(tmp_path / "run")



@pytest.mark.parametrize("name", ["plant", "supervisor", "controller"])
def test_sigint_to_a_node_mid_run_exits_0_with_its_report_and_no_traceback(workspace, tmp_path, name):
    from multiamc_bringup.graph import GraphError
    config, graph, domain = _graph(tmp_path, duration=100.0)
    signal_when(graph, name, 200, signal.SIGINT)
    with pytest.raises(GraphError, match=rf"node {name} exited with code 0 during the run|recording incomplete"):
        graph.run()
    assert graph.procs[name].returncode == 0
    report = json.loads(graph.report_path(name).read_text())
    assert 150 <= report["steps"] < config.steps, report  # signalled once the recorder had 200 y
    for other, proc in graph.procs.items():  # the rest were stopped by the orchestrator's SIGINT
        assert proc.returncode == 0, (other, graph.log_tail(other))
    _logs_are_clean(tmp_path)


def test_ctrl_c_to_the_whole_process_group_leaves_no_traceback(workspace, tmp_path):
    run = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--mode", "realtime",
                             "--duration", "20", "--no-figures", "--out", str(run), "--namespace", "/ctrlc",
                             "--domain-id", str(next_domain_id())],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    plant_log = run / "logs" / "plant.log"
    while time.monotonic() < deadline and not (plant_log.exists() and "running" in plant_log.read_text()):
        time.sleep(0.1)
    time.sleep(1.0)
    os.killpg(proc.pid, signal.SIGINT)  # what the terminal does on Ctrl-C
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    _no_traceback(out + err, "run_graph.py")
    assert len(err.strip().splitlines()) <= 3, err
    for name in ("plant", "supervisor", "controller"):
        report = json.loads((run / f"{name}_report.json").read_text())
        assert 0 < report["steps"] < 200, (name, report)
    _logs_are_clean(run)


def _node_children(pid: int) -> list[str]:
    """The orchestrator's child processes but its background ``fastdds shm clean`` (which also counted as one of
    'the three node processes' once, and the plant was not started yet when the signal came)."""
    children = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    nodes = []
    for child in children:
        try:
            command = pathlib.Path(f"/proc/{child}/cmdline").read_bytes()
        except OSError:  # gone meanwhile
            continue
        if b"fastdds.py" not in command:
            nodes.append(child)
    return nodes


@pytest.mark.alone  # the nodes must reach their main within the stop ladder's 2 × 5 s
@pytest.mark.parametrize("to_group", [False, True], ids=["orchestrator", "process-group"])
def test_ctrl_c_while_the_nodes_import_their_modules_leaves_no_traceback(workspace, tmp_path, to_group):
    """The signal comes as soon as the three node processes exist, long before their handlers are in: they
    were started with SIGINT and SIGTERM blocked, and handle it once their main has begun (or, forked and not
    yet released, exit without starting: multiamc_bringup.launcher)."""
    run = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--duration", "20",
                             "--no-figures", "--out", str(run), "--namespace", "/early",
                             "--domain-id", str(next_domain_id())],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(_node_children(proc.pid)) < 3:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT) if to_group else proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    _no_traceback(out + err, "run_graph.py")
    logs = {log.name: log.read_text() for log in (run / "logs").glob("*.log")}
    assert {"plant.log", "supervisor.log", "controller.log"} <= set(logs)
    for name in ("plant", "supervisor", "controller"):  # a forked node still waiting for its release never starts
        log = logs[f"{name}.log"]
        assert "stopped by SIGINT" in log or "stopped before it started" in log, log
    _logs_are_clean(run)


# -- scenario overrides reach the node that reads them --------------------------------------------------------

def test_an_override_of_a_nodes_own_field_reaches_that_node(workspace, tmp_path):
    # estimator.gain lives in the params file's /**/supervisor section, which beats a plain `-p` override
    from multiamc_bringup.graph import Graph
    overrides = {"estimator.gain": 0.2, "switching.hysteresis": 0.1, "scenario.duration": 20.0}
    config = load_config(CONFIG, overrides)
    result = Graph(config, overrides, "lockstep", "/own", tmp_path, INSTALL, domain_id=next_domain_id()).run()
    ref = simulate(config, "multi-amc", [config.theta], [config.case], [config.seed])
    np.testing.assert_allclose(result.recording.values["theta_sigma"], ref.theta_sigma[0], rtol=0, atol=1e-9)
    default = simulate(load_config(CONFIG, {"scenario.duration": 20.0}), "multi-amc", [config.theta],
                       [config.case], [config.seed])
    assert np.abs(ref.theta_sigma[0] - default.theta_sigma[0]).max() > 1e-3  # the override matters


# -- a receiver more than DEPTH samples behind -----------------------------------------------------------------

# The recorder subscribes keep-all and the writers keep the last DEPTH = 5,000 samples: with keep-last(1000) on
# both sides, as first written, a recorder lagging more than 1000 samples (seen: y_ref in a 1500-step lock-step
# run, two runs at once on 2 cores) lost the oldest and then counted every later sample of the graph's own writer
# as a stranger's.
def test_a_signal_while_the_recorder_decodes_a_sample_is_raised_after_the_sample_is_stored(workspace, monkeypatch):
    """An interruption that lands while the recorder decodes a sample must not cut it (rclpy's deserialization,
    which the recorder once used, ran the message class's Python __init__ from C++ and turned the interruption
    into a TypeError: a traceback and exit 1 under Ctrl-C). The recorder takes each sample as a protected
    section, so the interruption comes after the sample."""
    import rclpy
    from rclpy.context import Context
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    import multiamc_bringup.recorder as recorder_module
    from multiamc_bag.signals import Interrupted, Interrupts
    interrupts = Interrupts("test")  # not installed: its handler is called where the signal would land
    real = recorder_module._decode

    def signal_arrives_inside(data, message_type):
        interrupts._handle(signal.SIGINT, None)
        return real(data, message_type)
    monkeypatch.setattr(recorder_module, "_decode", signal_arrives_inside)
    context = Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    try:
        recorder = recorder_module.Recorder("/sig", "multi-amc", "lockstep", 0.1, None, context, interrupts.protected)
        info = {"publication_sequence_number": 1, "reception_sequence_number": 1, "source_timestamp": 0,
                "received_timestamp": 0}
        with pytest.raises(Interrupted):
            recorder._on_sample("diagnostics", serialize_message(Float64MultiArray(data=[0.0, 1.0])), info)
        assert recorder.recording.count("diagnostics") == 1
        recorder.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_a_recorder_that_falls_thousands_of_samples_behind_loses_nothing(workspace):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64

    from multiamc_bringup.recorder import Recorder
    from multiamc_graph.topics import DEPTH, loop_qos
    context = Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    try:
        recorder = Recorder("/lag", "multi-amc", "lockstep", 0.1, None, context, contextlib.nullcontext)
        controller = rclpy.create_node("controller", namespace="/lag", context=context)
        pub = controller.create_publisher(Float64, "y_ref", loop_qos())
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(recorder)
        executor.add_node(controller)
        end = time.monotonic() + 10
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        steps = DEPTH - 100
        for k in range(steps):  # the recorder does not get to run meanwhile: it lags by `steps`
            pub.publish(Float64(data=float(k)))
        end = time.monotonic() + 10
        rec = recorder.recording
        while rec.count("y_ref") + rec.foreign["y_ref"] < steps and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        assert rec.foreign["y_ref"] == 0 and rec.steps["y_ref"] == list(range(steps)), (
            rec.count("y_ref"), rec.foreign["y_ref"])
    finally:
        executor.shutdown(timeout_sec=0)
        rclpy.try_shutdown(context=context)
