"""Nodes on two hosts (issue 11 item 8): the plant in one network namespace, the rest in another, a veth between.

Each namespace has only its loopback and its end of the veth pair, so the plant's samples can reach the
supervisor and controller only through that link. Discovery: ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (multicast,
routed onto the veth).
"""
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from domains import INSTALL, ROOT, next_domain_id
from multiamc_core.config import load_config
from multiamc_core.simulation import simulate

pytestmark = pytest.mark.skipif(os.geteuid() != 0, reason="needs root for network namespaces")

CONFIG = ROOT / "config" / "two_cart.yaml"
DURATION = 20.0

# Host B: supervisor, controller and the recorder (the Graph without its plant); the recording as JSON.
HOST_B = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    from multiamc_bringup.graph import Graph
    from multiamc_core.config import load_config
    config_path, out, install, domain, duration = sys.argv[1:6]
    overrides = {"scenario.duration": float(duration)}
    config = load_config(config_path, overrides)
    graph = Graph(config, overrides, "lockstep", "/x", Path(out), Path(install), domain_id=int(domain),
                  nodes=("supervisor", "controller"))
    result = graph.run(timeout_s=120)
    values = result.recording.values
    print(json.dumps({"values": {t: values[t] for t in ("y", "u", "theta_sigma", "beta")},
                      "exit_codes": result.exit_codes}))
""")


def _sh(*cmd, check=True):
    return subprocess.run(cmd, capture_output=True, text=True, check=check, timeout=30)


def _packets(ns, dev):
    """rx + tx packets of ``dev`` in namespace ``ns``."""
    text = _sh("ip", "netns", "exec", ns, "cat", "/proc/net/dev").stdout
    for line in text.splitlines():
        name, _, fields = line.partition(":")
        if name.strip() == dev:
            f = fields.split()
            return int(f[1]) + int(f[9])
    raise AssertionError(f"{dev} not in {ns}: {text}")


@pytest.fixture
def two_hosts():
    """Namespaces A (10.199.<n>.1) and B (.2) joined by a veth pair, multicast routed onto it; removed after."""
    n = os.getpid() % 250
    a, b = f"mamcA{os.getpid()}", f"mamcB{os.getpid()}"
    va, vb = f"mva{n}", f"mvb{n}"
    try:
        _sh("ip", "netns", "add", a)
        _sh("ip", "netns", "add", b)
        _sh("ip", "link", "add", va, "netns", a, "type", "veth", "peer", "name", vb, "netns", b)
        for ns, dev, addr in ((a, va, f"10.199.{n}.1/24"), (b, vb, f"10.199.{n}.2/24")):
            _sh("ip", "-n", ns, "link", "set", "lo", "up")
            _sh("ip", "-n", ns, "addr", "add", addr, "dev", dev)
            _sh("ip", "-n", ns, "link", "set", dev, "up")
            _sh("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)
        yield a, b, va
    finally:
        _sh("ip", "netns", "del", a, check=False)
        _sh("ip", "netns", "del", b, check=False)


@pytest.mark.parametrize("transports", ["default", "UDPv4"])
def test_plant_on_one_host_the_rest_on_another_equals_the_in_process_run(workspace, tmp_path, two_hosts,
                                                                          transports):
    from multiamc_bringup.graph import workspace_environment
    from multiamc_graph.environment import middleware_defaults
    a, b, veth = two_hosts
    domain = next_domain_id()
    env = dict(workspace_environment(INSTALL), ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", ROS_DOMAIN_ID=str(domain),
               PYTHONUNBUFFERED="1")
    env.pop("MULTIAMC_PARENT_PID", None)
    if transports == "UDPv4":
        env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    else:
        env.pop("FASTDDS_BUILTIN_TRANSPORTS", None)
    middleware_defaults(env)
    out = tmp_path / "run"
    out.mkdir()
    script = tmp_path / "host_b.py"
    script.write_text(HOST_B)
    before = _packets(a, veth)
    host_b = subprocess.Popen(["ip", "netns", "exec", b, sys.executable, str(script), str(CONFIG), str(out),
                               str(INSTALL), str(domain), str(DURATION)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    plant = INSTALL / "multiamc_plant" / "lib" / "multiamc_plant" / "plant_node"
    host_a = subprocess.Popen(["ip", "netns", "exec", a, str(plant), "--ros-args", "--params-file", str(CONFIG),
                               "-r", "__ns:=/x", "-r", "/clock:=/x/clock", "-p", "with_recorder:=true",
                               "-p", f"scenario.duration:={DURATION}",
                               "-p", f"report_path:={out / 'plant_report.json'}", "-p", "match_timeout:=30.0"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        plant_out, _ = host_a.communicate(timeout=150)
        b_out, b_err = host_b.communicate(timeout=150)
    finally:
        for proc in (host_a, host_b):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    crossed = _packets(a, veth) - before
    assert host_a.returncode == 0, plant_out
    assert host_b.returncode == 0, b_err[-3000:]
    result = json.loads(b_out)
    assert result["exit_codes"] == {"supervisor": 0, "controller": 0}
    config = load_config(CONFIG, {"scenario.duration": DURATION})
    steps = config.steps
    # the plant's own report, read once its process has ended (host B's run may end before host A writes it)
    assert json.loads((out / "plant_report.json").read_text())["steps"] == steps
    ref = simulate(config, "multi-amc", [config.theta], [config.case], [config.seed])
    values = result["values"]
    for topic, expected in (("y", ref.y[0]), ("u", ref.u[0]), ("theta_sigma", ref.theta_sigma[0])):
        assert len(values[topic]) == steps, topic
        np.testing.assert_allclose(values[topic], expected, rtol=0, atol=1e-9, err_msg=topic)
    np.testing.assert_allclose(np.array(values["beta"]), ref.beta[0], rtol=0, atol=1e-9)
    # y(k) and /clock went A → B and u(k) B → A, every step: only possible over the veth if UDP carried them
    print(f"{transports}: {crossed} packets over the veth for {steps} steps")
    assert crossed >= 2 * steps, f"only {crossed} packets crossed the veth for {steps} steps"
