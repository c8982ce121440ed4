"""What a user does, and what must then happen: one clear line, the right exit status, nothing of another run's.

Each case is named after what the user does. The graph runs are the slow part: one module fixture runs three
graphs at once (two in one namespace and domain, one in another namespace of that domain) and the cases that
need a finished run use its outputs.
"""
import io
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from domains import INSTALL, ROOT, next_domain_id

RUN_GRAPH = [sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--no-figures"]
PLANT = INSTALL / "multiamc_plant" / "lib" / "multiamc_plant" / "plant_node"
CONFIG = ROOT / "config" / "two_cart.yaml"
WEIRD = "a17 #b: y 'q\" é"  # a folder name with what rcl's -p parser would re-read: '#', ': ', quotes, non-ASCII


def no_traceback(*texts):
    for text in texts:
        assert "Traceback" not in text, text


def env_with(domain, **extra):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1", **extra)


def summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


# -- three graphs at once ------------------------------------------------------------------------------------

# Once the graph in namespace NS runs (it has seen 20 y), publishes COUNT /clock samples of its own on NS/clock
# and as many on the global /clock, then waits.
#: Graph C's steps (Ts = 0.1 s): enough that the stranger, which starts publishing once C's y has come 20 times
#: and its new publishers have matched, sends all 40 before C's lock-step run ends (300 steps, about 1 s, lost
#: that race now and then)
C_STEPS = 3000  # 300 s of sim time: the stranger must join while C runs (at 1,000 steps/s idle, 3 s)
CLOCK_STRANGER = textwrap.dedent("""
    import sys
    import rclpy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    ns, count = sys.argv[1], int(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("clock_stranger")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    seen = []
    node.create_subscription(Float64, f"{ns}/y", lambda m: seen.append(m.data), qos)
    while len(seen) < 20:
        rclpy.spin_once(node, timeout_sec=0.1)
    pubs = [node.create_publisher(Clock, name, qos) for name in (f"{ns}/clock", "/clock")]
    while pubs[0].get_subscription_count() < 3:
        rclpy.spin_once(node, timeout_sec=0.02)
    for k in range(count):
        for pub in pubs:
            msg = Clock()
            msg.clock.sec = 5 + k
            pub.publish(msg)
    print("sent", flush=True)
    while rclpy.ok() and len(seen) < 150:
        rclpy.spin_once(node, timeout_sec=0.1)
""")


@pytest.fixture(scope="module")
def three_graphs(tmp_path_factory, workspace):
    """Graph A (lock-step, 400 steps, an --out full of odd characters); once A runs, graph B with A's namespace
    and domain, and graph C in another namespace of that domain, lock-step too, whose stdout is read for one
    line only (``| head -1``), with a stranger publishing 40 samples on C's /clock and 40 on the global one."""
    root = tmp_path_factory.mktemp("three")
    domain = next_domain_id()
    env = env_with(domain)
    outs = {name: root / name for name in ("B", "C")}
    outs["A"] = root / WEIRD
    a = subprocess.Popen(RUN_GRAPH + ["--duration", "40", "--seed", "0", "--out", str(outs["A"])], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    from multiamc_bringup.claim import claim_path
    deadline = time.monotonic() + 60
    while not (outs["A"] / "bag").exists() and time.monotonic() < deadline:  # A holds its claim by now
        time.sleep(0.1)
    b = subprocess.run(RUN_GRAPH + ["--duration", "40", "--seed", "5", "--out", str(outs["B"])], env=env,
                       capture_output=True, text=True, timeout=120)
    c = subprocess.Popen(RUN_GRAPH + ["--duration", str(C_STEPS / 10), "--namespace", "/other",
                                      "--out", str(outs["C"])],
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    (root / "stranger.py").write_text(CLOCK_STRANGER)
    stranger = subprocess.Popen(["bash", "-c", f'source "{INSTALL}/setup.bash" && exec "$0" "$@"', sys.executable,
                                 str(root / "stranger.py"), "/other", "40"], stdout=subprocess.DEVNULL, env=env)
    first_line = c.stdout.readline()
    c.stdout.close()  # the reader goes away, as `head -1` does
    c_err = c.stderr.read()
    c.wait(timeout=240)
    stranger.kill()
    stranger.wait(timeout=30)
    a_out, a_err = a.communicate(timeout=240)
    return {"domain": domain, "outs": outs, "a": (a.returncode, a_out, a_err), "b": b,
            "c": (c.returncode, first_line, c_err), "claim": claim_path(domain, "/multiamc")}


def test_a_second_graph_in_the_same_namespace_and_domain_is_refused_naming_the_first(three_graphs):
    b, outs = three_graphs["b"], three_graphs["outs"]
    assert b.returncode == 1, b.stderr
    assert "namespace /multiamc on ROS_DOMAIN_ID" in b.stderr and "in use by another graph" in b.stderr
    assert str(outs["A"]) in b.stderr  # it names the running graph
    no_traceback(b.stderr)
    s = summary(outs["B"])
    assert s["steps_completed"] == 0 and "in use by another graph" in s["error"]
    assert not (outs["B"] / "bag").exists()  # it took nothing of A's
    assert [p.name for p in outs["B"].iterdir()] == ["summary.json"]  # what it did not make, it does not name
    assert f"logs in {outs['B'] / 'logs'}" not in b.stderr


def test_the_first_graph_completes_untouched_and_states_only_what_its_own_nodes_did(three_graphs):
    rc, out, err = three_graphs["a"]
    assert rc == 0, err
    no_traceback(out, err)
    s = summary(three_graphs["outs"]["A"])
    assert s["seed"] == 0 and s["steps_completed"] == s["steps"] == 400 and s["error"] is None
    assert s["foreign"] == {} and s["rejected"] == {"plant": {}, "supervisor": {}, "controller": {}}


def test_an_out_folder_with_hash_colon_quotes_and_accents_holds_every_output(three_graphs):
    out = three_graphs["outs"]["A"]
    s = summary(out)
    assert s["deadline_misses"] == 0 and s["latency_ms"]["p50"] > 0  # the plant's report was found
    assert 0 < s["path_latency_ms"]["p50"] <= s["latency_ms"]["p50"]
    for name in ("plant", "supervisor", "controller"):
        assert json.loads((out / f"{name}_report.json").read_text())["steps"] == 400
    assert not list(out.parent.glob("a17*_report.json")) and not (out.parent / "a17").exists()


def test_two_lockstep_graphs_in_different_namespaces_of_one_domain_coexist(three_graphs):
    rc, first_line, err = three_graphs["c"]
    s = summary(three_graphs["outs"]["C"])
    assert s["namespace"] == "/other" and s["steps_completed"] == s["steps"] == C_STEPS and s["error"] is None
    # neither graph saw the other's /clock, nor the global one; the stranger's on C's own is set aside, counted
    assert s["foreign"] == {"recorder": {"/clock": 40}}
    assert summary(three_graphs["outs"]["A"])["foreign"] == {}
    assert first_line.startswith("scheme multi-amc")
    assert rc in (0, -signal.SIGPIPE)  # `| head -1`: the summary is written, then the closed pipe ends it
    no_traceback(err)


def test_a_strangers_clock_samples_leave_the_bag_whole(three_graphs):
    from multiamc_bag import read_bag
    run = read_bag(three_graphs["outs"]["C"] / "bag")  # complete: every step's /clock is the plant's
    assert (run.clock == [k * 100_000_000 for k in range(C_STEPS)]).all()


def test_the_claim_goes_with_the_graph(three_graphs):
    assert not three_graphs["claim"].exists()  # A has ended: its lock file is gone with it


def test_analyze_bag_json_on_a_full_disk_is_one_line_and_the_metrics_were_printed(three_graphs):
    bag = three_graphs["outs"]["A"] / "bag"
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), str(bag), "--no-figures",
                           "--json", "/dev/full"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and "error: --json /dev/full: cannot be written (No space left on device)" in done.stderr
    assert "RMS of y - y_m" in done.stdout
    no_traceback(done.stderr)


def test_analyze_bag_on_a_run_shorter_than_50_s_says_what_its_rms_covers(three_graphs):
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"),
                           str(three_graphs["outs"]["A"] / "bag"), "--no-figures"], capture_output=True, text=True,
                          timeout=120)  # graph A: 400 steps of 0.1 s
    assert done.returncode == 0, done.stderr
    assert re.search(r"\n  RMS of y - y_m over all 40 s +: \d", done.stdout) and "first 50 s" not in done.stdout


def test_recover_bag_skips_a_corrupt_chunk_and_says_which_steps_and_topics_were_lost(three_graphs, tmp_path):
    source = three_graphs["outs"]["A"] / "bag"
    bag = tmp_path / "bag"
    bag.mkdir()
    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk
    from mcap.writer import Writer
    from multiamc_bag.recover import salvage
    # Graph A's records in chunks of 4 KiB: the recorder ends a chunk each second, so how many its own bag has
    # depends on how fast the run went (two, on a fast day)
    with open(source / "bag.mcap", "rb") as f, open(bag / "bag.mcap", "wb") as out:
        writer = Writer(out, chunk_size=4096)
        writer.start(profile="ros2", library="test")
        schemas, channels = {}, {}
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding,
                                                               schemas[schema.id], channel.metadata)
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time,
                               message.sequence)
        writer.finish()
    data = bytearray((bag / "bag.mcap").read_bytes())
    whole = len(salvage(bag / "bag.mcap").messages)
    assert whole == len(salvage(source / "bag.mcap").messages)
    chunks, pos = [], 8  # the top-level records: opcode (1 byte), length (8), content; 0x06 is a chunk
    while pos + 9 <= len(data):
        if data[pos] == 0x06:
            chunks.append(pos)
        pos += 9 + int.from_bytes(data[pos + 1:pos + 9], "little")
    assert len(chunks) >= 3
    bad = chunks[len(chunks) // 3]  # a chunk a third in
    length = int.from_bytes(data[bad + 1:bad + 9], "little")
    chunk = Chunk.read(ReadDataStream(io.BytesIO(bytes(data[bad + 9:bad + 9 + length]))))
    lost = sum(isinstance(record, Message) for record in breakup_chunk(chunk))
    assert 0 < lost < whole
    at = bad + 100  # 64 flipped bytes inside its compressed records
    data[at:at + 64] = bytes(b ^ 0xFF for b in data[at:at + 64])
    (bag / "bag.mcap").write_bytes(bytes(data))
    (bag / "scenario.json").write_text((source / "scenario.json").read_text())
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "recover_bag.py"), str(bag)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "damaged part(s) of bag.mcap skipped" in done.stderr and "lost: steps " in done.stderr
    assert "/multiamc/y" in done.stderr.split("lost:")[1]
    recovered = int(done.stdout.split()[1])
    assert recovered == whole - lost  # only the damaged chunk's messages are lost: the chunks after it are kept
    no_traceback(done.stderr)


# -- a full disk in the middle of a run ----------------------------------------------------------------------

def test_a_run_that_hits_a_file_size_limit_stops_in_one_line_and_keeps_what_it_has(workspace, tmp_path):
    out = tmp_path / "run"
    command = " ".join(f"'{a}'" for a in RUN_GRAPH + ["--duration", "100", "--out", str(out)])
    done = subprocess.run(["bash", "-c", f"ulimit -f 120; exec {command}"], env=env_with(next_domain_id()),
                          capture_output=True, text=True, timeout=240)
    assert done.returncode == 1, done.stderr
    assert "writing the bag failed at step" in done.stderr and "File too large" in done.stderr
    no_traceback(done.stderr)
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1
    s = summary(out)
    # the limit stops the loop; on a loaded machine the recorder lags, the loop ends first and the close fails
    assert "writing the bag failed" in s["error"] and 0 < s["steps_completed"] <= 1000
    assert (out / "bag" / "metadata.yaml").exists() or "recover_bag.py" in errors[0]


# -- the environment and the command line --------------------------------------------------------------------

@pytest.mark.parametrize("value", ["xyz", "1e2", "-3", "500"])
def test_a_bad_ros_domain_id_in_the_environment_is_refused_before_anything_is_created(tmp_path, value):
    done = subprocess.run(RUN_GRAPH + ["--out", str(tmp_path / "run")], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ, ROS_DOMAIN_ID=value))
    assert done.returncode == 2 and f"ROS_DOMAIN_ID={value!r}" in done.stderr
    no_traceback(done.stderr)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("args, message", [
    (["--namespace", "/" + "a" * 300], "--namespace: 301 characters"),
    (["--param", "sample_time:=100"], "the controller bank cannot be designed"),
    (["--duration", "1e9"], "need about"),
])
def test_what_cannot_run_is_refused_up_front_in_one_line(tmp_path, args, message):
    done = subprocess.run(RUN_GRAPH + args + ["--out", str(tmp_path / "run")], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and message in done.stderr
    no_traceback(done.stderr)
    assert not (tmp_path / "run").exists()


def test_a_dangling_link_as_out_is_called_a_link(tmp_path):
    (tmp_path / "link").symlink_to(tmp_path / "nowhere")
    done = subprocess.run(RUN_GRAPH + ["--out", str(tmp_path / "link")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "a dangling symbolic link" in done.stderr


def test_ablation_stopped_by_sigterm_says_so_and_exits_143(tmp_path):
    proc = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "ablation.py"), "--runs", "1",
                             "--output", str(tmp_path / "a.md")], stderr=subprocess.PIPE, text=True)
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143 and "interrupted by SIGTERM" in err
    no_traceback(err)


# -- configuration files: the in-process tools and the nodes give one verdict -------------------------------

def _plant(*args, domain=None, timeout=60):
    env = env_with(next_domain_id() if domain is None else domain)
    return subprocess.run(["bash", "-c", f'source "{INSTALL}/setup.bash" && exec "$0" "$@"', str(PLANT), *args],
                          capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("files")
    text = CONFIG.read_text(encoding="utf-8")
    files = {"latin1": text.replace("# true stiffness", "# raideur réelle").encode("latin-1", errors="replace"),
             "alias": text.replace("      theta: 0.05", "      theta: &t 0.05\n      # again: *t").replace(
                 "      case: ideal", "      case: ideal\n      seed_copy: *t").encode()}
    paths = {}
    for name, data in files.items():
        paths[name] = folder / f"{name}.yaml"
        paths[name].write_bytes(data)
    return paths


@pytest.mark.parametrize("name, message", [("latin1", "is not UTF-8 text"), ("alias", "YAML aliases")])
def test_a_bad_config_file_gets_the_same_verdict_from_simulate_and_from_a_node(workspace, bad_files, name, message):
    sim = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--config", str(bad_files[name]),
                          "--duration", "1"], capture_output=True, text=True, timeout=60)
    node = _plant("--ros-args", "--params-file", str(bad_files[name]))
    for done in (sim, node):
        assert done.returncode == 2 and message in done.stderr and str(bad_files[name]) in done.stderr, done.stderr
        no_traceback(done.stderr)


def test_an_exponent_without_a_dot_is_a_number_and_a_seed_beyond_int64_is_refused():
    from multiamc_core.config import ConfigError, parse_config
    text = CONFIG.read_text(encoding="utf-8")
    assert parse_config(text.replace("theta: 0.05 ", "theta: 5e-2 "), "f").theta.tolist() == [0.05]
    with pytest.raises(ConfigError, match=r"scenario.seed: must fit a 64-bit integer"):
        parse_config(text.replace("seed: 0", f"seed: {2 ** 63}"), "f")


# -- nodes started by hand -----------------------------------------------------------------------------------

@pytest.mark.parametrize("item, name", [
    ("scenario.theta:=abc", "scenario.theta"), ("scenario.theta:='0.5'", "scenario.theta"),
    ("scenario.theta:=[0.5]", "scenario.theta"), ("initial_state_range:=abc", "initial_state_range"),
    ("match_timeout:=abc", "match_timeout"),
])
def test_a_hand_started_node_refuses_a_parameter_of_the_wrong_type_naming_it(workspace, item, name):
    done = _plant("--ros-args", "--params-file", str(CONFIG), "-p", item)
    assert done.returncode == 2, done.stderr
    line = [entry for entry in done.stderr.splitlines() if "ERROR" in entry][-1]
    assert f"{name}: " in line and ("must be a finite number" in line or "expected float" in line)
    no_traceback(done.stderr)


@pytest.mark.parametrize("args, env, message", [
    (["--params-file", "/nonexistent.yaml"], {}, "/nonexistent.yaml: (file): cannot be read"),
    (["--params-file", str(CONFIG)], {"ROS_DOMAIN_ID": "xyz"}, "ROS_DOMAIN_ID='xyz'"),
])
def test_a_hand_started_node_with_a_missing_file_or_a_bad_domain_says_so_in_one_line(workspace, args, env, message):
    base = dict(os.environ, **env) if env else dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()))
    done = subprocess.run(["bash", "-c", f'source "{INSTALL}/setup.bash" && exec "$0" "$@"', str(PLANT),
                           "--ros-args", *args], capture_output=True, text=True, timeout=60, env=base)
    assert done.returncode == 2 and message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    no_traceback(done.stderr)


USE_SIM_TIME = textwrap.dedent("""
    import sys
    import rclpy
    from rclpy.parameter import Parameter
    from multiamc_controller.controller_node import ControllerNode
    argv = ["--ros-args", "--params-file", sys.argv[1], "-p", "mode:=" + sys.argv[2]]
    rclpy.init(args=argv)
    node = ControllerNode(argv)
    result = node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, sys.argv[2] != "lockstep")])[0]
    print(result.successful, node.get_parameter("use_sim_time").value, result.reason)
    node.destroy_node()
    rclpy.shutdown()
""")


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_setting_use_sim_time_on_a_running_node_is_refused_saying_why(workspace, tmp_path, mode):
    script = tmp_path / "set.py"
    script.write_text(USE_SIM_TIME)
    done = subprocess.run(["bash", "-c", f'source "{INSTALL}/setup.bash" && exec "$0" "$@"', sys.executable,
                           str(script), str(CONFIG), mode], capture_output=True, text=True, timeout=60,
                          env=env_with(next_domain_id()))
    assert done.returncode == 0, done.stderr
    ok, value, reason = done.stdout.strip().split(" ", 2)
    assert ok == "False" and value == str(mode == "lockstep") and "cannot change while the node runs" in reason


# -- bounded memory ------------------------------------------------------------------------------------------

def test_a_long_recording_keeps_counts_not_samples():
    from multiamc_bringup.recorder import Recording
    from multiamc_graph.topics import graph_topics
    rec = Recording(graph_topics("multi-amc", "lockstep"), 0.1, keep=3)
    for k in range(10):
        rec.add("y", k, b"x")
    assert rec.count("y") == 10 and len(rec.data["y"]) == 3
    with pytest.raises(ValueError, match="read them from the bag"):
        rec.values


def test_latency_percentiles_stay_within_half_a_percent_in_fixed_memory():
    import numpy as np
    from multiamc_graph.latency import BINS, LatencyStats
    rng = np.random.default_rng(1)
    samples = rng.lognormal(np.log(5e-3), 0.8, 20_000)
    stats = LatencyStats()
    for s in samples:
        stats.add(float(s))
    assert len(stats.counts) == BINS and stats.count == samples.size
    for q in (50, 90, 99):
        exact = np.percentile(samples * 1e3, q, method="inverted_cdf")
        assert abs(stats.percentile_ms(q) / exact - 1) < 0.006, q
    assert stats.summary()["max"] == samples.max() * 1e3


@pytest.mark.parametrize("package, executable", [("multiamc_controller", "controller_node"),
                                                 ("multiamc_plant", "plant_node")])
def test_a_node_started_for_a_billion_steps_stays_small(workspace, package, executable):
    exe = INSTALL / package / "lib" / package / executable
    proc = subprocess.Popen(["bash", "-c", f'source "{INSTALL}/setup.bash" && exec "$0" "$@"', str(exe),
                             "--ros-args", "--params-file", str(CONFIG), "-p", "scenario.duration:=1e8",
                             "-p", "match_timeout:=60.0"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env_with(next_domain_id()))
    try:
        time.sleep(6)  # built and waiting for its peers
        assert proc.poll() is None, proc.stdout.read()
        rss_kb = int(next(line for line in Path(f"/proc/{proc.pid}/status").read_text().splitlines()
                          if line.startswith("VmRSS")).split()[1])
        assert rss_kb < 400_000, rss_kb
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)


# -- Ctrl-C at any moment, and a stranger on the graph's /clock ---------------------------------------------

@pytest.mark.parametrize("delay", [0.6, 0.9, 1.2])
def test_ctrl_c_while_rclpy_loads_is_one_line_and_130(tmp_path, delay):
    proc = subprocess.Popen(RUN_GRAPH + ["--duration", "5", "--out", str(tmp_path / "run")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env_with(next_domain_id()))
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "ImportError" not in err and "isn't present" not in err
    no_traceback(out, err)
