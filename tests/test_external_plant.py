"""The plant contract (docs/graph.md): `run_graph.py --plant external` with a stand-in plant written here.

The stand-in is what someone else's plant node would be: plain rclpy, its own node name, none of the
project's modules, the two carts in its own code. Here: the difference equation of the printed discrete
model (eq. 20: N = θ Ts⁴ z³, D = (z − 1)⁴ + 2θ Ts² z (z − 1)², M = 1, b = 0), or (``zoh``) the continuous
carts discretised by zero-order hold, the model error a real device brings (results/external_plant.md).
In real time it applies the newest u at each tick (holding the last one when u(k − 1) is late); in
lock-step it publishes <namespace>/clock = k·Ts before y(k) and steps once u(k) has come. It starts its loop once y
has its three subscribers (supervisor, controller, recorder).
"""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from domains import ROOT, next_domain_id

# The stand-in: argv = namespace theta Ts steps model history stop_after mode subscribers breaks; prints JSON at the
# end. breaks: comma-separated contract breaches, "no-u" (no subscription of u), "no-clock" (lock-step without one).
STAND_IN = r'''
import json, sys, time
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray

namespace, theta, ts, steps, model, history, stop_after, mode, subscribers, breaks = sys.argv[1:11]
breaks = set(breaks.split(","))
theta, ts, steps, stop_after, subscribers = float(theta), float(ts), int(steps), int(stop_after), int(subscribers)
REST = 0.2  # both carts at rest 0.2 m from the origin, the spring relaxed: y(-1..-4) = 0.2, u = 0

if model == "euler":  # eq. (20), M = 1, b = 0
    num = np.array([0.0, theta * ts ** 4, 0.0, 0.0, 0.0])  # descending powers of z
    den = np.polyadd(np.poly([1, 1, 1, 1]), 2 * theta * ts ** 2 * np.poly([0, 1, 1]))
else:  # zero-order hold of x1'' = u - θ(x1 - x2), x2'' = θ(x1 - x2), y = x2
    from scipy.linalg import expm
    from scipy.signal import ss2tf
    A = np.array([[0, 1, 0, 0], [-theta, 0, theta, 0], [0, 0, 0, 1], [theta, 0, -theta, 0]], float)
    B = np.array([[0], [1], [0], [0]], float)
    M = expm(np.block([[A, B], [np.zeros((1, 5))]]) * ts)
    num, den = ss2tf(M[:4, :4], M[:4, 4:], np.array([[0, 0, 1, 0]], float), np.zeros((1, 1)))
    num = num[0]
num, den = num / den[0], den / den[0]
past_y, past_u = [REST] * 4, [0.0] * 4  # newest first

rclpy.init()
node = Node("cart_rig", namespace=namespace)
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
pub_y = node.create_publisher(Float64, "y", qos)
pub_history = node.create_publisher(Float64MultiArray, "y_history", qos) if history == "yes" else None
pub_clock = node.create_publisher(Clock, "clock", qos) if mode == "lockstep" and "no-clock" not in breaks else None
received = []  # pub_clock: <namespace>/clock
if "no-u" not in breaks:
    node.create_subscription(Float64, "u", lambda msg: received.append(msg.data), qos)
executor = SingleThreadedExecutor()
executor.add_node(node)

def spin_until(t):
    while (left := t - time.monotonic()) > 0:
        executor.spin_once(timeout_sec=min(left, 0.01))

# start once y has its subscribers (supervisor, controller, recorder) and y_history its own (supervisor, recorder)
while (pub_y.get_subscription_count() < subscribers or (pub_history and pub_history.get_subscription_count() < 2)
       or (pub_clock and pub_clock.get_subscription_count() < 3)):
    executor.spin_once(timeout_sec=0.05)
spin_until(time.monotonic() + 0.5)  # the readers match the writer a little after the writer sees them
if pub_history:
    pub_history.publish(Float64MultiArray(data=past_y))
start, misses, u = time.monotonic(), 0, 0.0
for k in range(min(steps, stop_after)):
    if mode == "lockstep":  # wait for u(k-1), the k-th u
        while len(received) < k:
            executor.spin_once(timeout_sec=0.1)
        u = received[k - 1] if k else u
        if pub_clock:
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(round(k * ts * 1e9), 10**9)
            pub_clock.publish(clock)
    else:  # real time: apply the newest input at the tick; hold the last one if u(k-1) has not come
        spin_until(start + k * ts)
        if len(received) >= k:
            u = received[-1] if k else u
        else:
            misses += 1
    if k > 0:
        past_u = [u] + past_u[:3]
    y = float(np.dot(num[1:], past_u) - np.dot(den[1:], past_y))
    past_y = [y] + past_y[:3]
    pub_y.publish(Float64(data=y))
spin_until(time.monotonic() + 0.5)
print(json.dumps({"misses": misses, "inputs": len(received)}), flush=True)
node.destroy_node()
rclpy.shutdown()
'''

DT = 0.1


def _env(domain: int) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "FASTRTPS_DEFAULT_PROFILES_FILE"}  # Fast DDS's defaults
    return dict(env, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")


def stand_in(domain: int, namespace: str, theta: float, duration: float, model: str = "euler",
             history: bool = False, stop_after: int = 10**9, mode: str = "realtime",
             subscribers: int = 3, breaks: str = "") -> subprocess.Popen:
    args = [sys.executable, "-c", STAND_IN, namespace, str(theta), str(DT), str(round(duration / DT)), model,
            "yes" if history else "no", str(stop_after), mode, str(subscribers), breaks]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(domain))


def run_graph(domain: int, namespace: str, out, duration: float, *extra: str) -> subprocess.Popen:
    args = [sys.executable, str(ROOT / "scripts" / "run_graph.py"), "--mode", "realtime", "--plant", "external",
            "--namespace", namespace, "--domain-id", str(domain), "--duration", str(duration), "--out", str(out),
            "--no-figures", *extra]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(domain))


def finish(proc: subprocess.Popen, timeout: float) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        raise AssertionError(f"still running after {timeout} s: {err[-2000:]}")
    return proc.returncode, out, err


def tracking_rms(bag, last_s: float) -> float:
    from multiamc_bag import read_bag
    run = read_bag(bag)  # complete: one sample of every loop topic at every step
    tail = run.time >= run.time[-1] - last_s + 1e-9
    return float(np.sqrt(np.mean((run.y[tail] - run.y_ref[tail]) ** 2)))


def test_stand_in_plant_started_first_is_stabilised_and_tracked_in_real_time(workspace, tmp_path):
    """60 s at Ts = 0.1 s without y_history: the supervisor takes its first steps as the filters' history."""
    domain, ns = next_domain_id(), "/rig"
    plant = stand_in(domain, ns, theta=0.3, duration=60.0)
    time.sleep(1.0)  # the plant is up and waiting before the supervisor and controller exist
    code, out, err = finish(run_graph(domain, ns, tmp_path / "run", 60.0, "--theta", "0.3"), timeout=150)
    plant_code, plant_out, plant_err = finish(plant, timeout=30)
    assert code == 0, err[-3000:]
    assert plant_code == 0, plant_err[-2000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["plant"] == "external" and summary["external_plant"]["node"] == f"{ns}/cart_rig"
    assert summary["steps_completed"] == 600 and summary["mode"] == "realtime"
    assert 0 < summary["external_plant"]["y_to_u_ms"]["p50"] < 100  # u(k) comes within the step, here in ms
    assert f"plant                              : external, {ns}/cart_rig" in out
    rms = tracking_rms(tmp_path / "run" / "bag", 15.0)
    assert rms < 0.05 * 1.0, rms  # the reference's amplitude is 1 (config/two_cart.yaml)
    assert json.loads(plant_out)["inputs"] == 600


def test_stand_in_plant_started_after_the_graph_with_y_history(workspace, tmp_path):
    domain, ns = next_domain_id(), "/late"
    graph = run_graph(domain, ns, tmp_path / "run", 6.0)
    deadline = time.monotonic() + 30
    waiting = b""
    while b"waiting up to" not in waiting and time.monotonic() < deadline:
        waiting += os.read(graph.stderr.fileno(), 4096)
    assert b"waiting up to 60 s for the plant" in waiting
    time.sleep(2.0)  # the supervisor and controller have long been up
    plant = stand_in(domain, ns, theta=1.0, duration=6.0, history=True)
    code, out, err = finish(graph, timeout=90)
    finish(plant, timeout=30)
    assert code == 0, err[-3000:]
    from multiamc_bag import read_bag
    run = read_bag(tmp_path / "run" / "bag")
    assert run.y_history.tolist() == [0.2] * 4 and run.steps == 60


def test_stand_in_plant_in_lock_step_drives_the_graph_by_its_clock(workspace, tmp_path):
    domain, ns = next_domain_id(), "/step"
    plant = stand_in(domain, ns, theta=0.5, duration=30.0, mode="lockstep")
    code, out, err = finish(run_graph(domain, ns, tmp_path / "run", 30.0, "--mode", "lockstep"), timeout=90)
    finish(plant, timeout=30)
    assert code == 0, err[-3000:]
    from multiamc_bag import read_bag
    run = read_bag(tmp_path / "run" / "bag")  # complete: also /clock = k·Ts at every step
    assert run.clock is not None and run.steps == 300
    assert tracking_rms(tmp_path / "run" / "bag", 10.0) < 0.05


def test_stand_in_plant_that_stops_mid_run_ends_the_run_with_a_clear_error(workspace, tmp_path):
    domain, ns = next_domain_id(), "/stop"
    plant = stand_in(domain, ns, theta=0.5, duration=20.0, stop_after=50)
    code, out, err = finish(run_graph(domain, ns, tmp_path / "run", 20.0), timeout=90)
    finish(plant, timeout=30)
    assert code == 1
    error = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(error) == 1 and "the plant stopped: no y for 3 s after step 49 (50 of 200 steps)" in error[0], err
    from multiamc_bag import read_bag
    run = read_bag(tmp_path / "run" / "bag", complete=False)  # closed and readable
    assert run.sample_steps["y"].size == 50 and run.scenario["plant"] == "external"
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["steps_completed"] == 50 and summary["external_plant"] == {"node": f"{ns}/cart_rig"}


def test_a_plant_that_starts_before_the_controller_has_matched_is_told_the_loop_does_not_close(workspace, tmp_path):
    domain, ns = next_domain_id(), "/hasty"
    plant = stand_in(domain, ns, theta=0.5, duration=10.0, subscribers=1)  # goes as soon as the recorder is there
    code, out, err = finish(run_graph(domain, ns, tmp_path / "run", 10.0), timeout=90)
    finish(plant, timeout=30)
    # A race by construction, with three outcomes. The controller matched before y(0) anyway: the loop closes and
    # the run is whole. The controller missed y(0): the loop does not close. The recorder's reader missed y(0):
    # the plant is told it published too early. Each failure is one clear error line.
    if code == 0:
        from multiamc_bag import read_bag
        assert read_bag(tmp_path / "run" / "bag").steps == 100
    else:
        assert code == 1
        error = [line for line in err.splitlines() if line.startswith("error:")]
        assert len(error) == 1, err
        assert (error[0].startswith("error: the loop does not close: y has come up to step")
                or error[0].startswith("error: the plant published /hasty/y before the loop's subscribers had "
                                       "matched")), err


def test_a_plant_that_does_not_subscribe_u_is_told_so(workspace, tmp_path):
    domain, ns = next_domain_id(), "/deaf"
    plant = stand_in(domain, ns, theta=0.5, duration=10.0, breaks="no-u")
    code, out, err = finish(run_graph(domain, ns, tmp_path / "run", 10.0), timeout=90)
    finish(plant, timeout=30)
    assert code == 1
    error = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(error) == 1 and "no u at all" in error[0], err
    assert f"the plant does not subscribe {ns}/u" in error[0], err


def test_a_lock_step_plant_without_a_clock_is_told_so_early(workspace, tmp_path):
    domain, ns = next_domain_id(), "/noclk"
    plant = stand_in(domain, ns, theta=0.5, duration=30.0, mode="lockstep", breaks="no-clock")
    try:
        started = time.monotonic()
        code, out, err = finish(run_graph(domain, ns, tmp_path / "run", 30.0, "--mode", "lockstep"), timeout=90)
    finally:
        plant.kill()
        plant.wait(timeout=30)
    assert code == 1 and time.monotonic() - started < 30, err[-2000:]
    error = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(error) == 1 and f"lock-step: the plant publishes no clock on {ns}/clock" in error[0], err


# A plant that gets the QoS wrong: y best-effort, which the graph's reliable readers do not match.
BEST_EFFORT = r"""
import sys, rclpy
from rclpy.qos import qos_profile_sensor_data
from std_msgs.msg import Float64
rclpy.init()
node = rclpy.create_node("sloppy_rig", namespace=sys.argv[1])
node.create_publisher(Float64, "y", qos_profile_sensor_data)
node.create_timer(0.1, lambda: None)
rclpy.spin(node)
"""


@pytest.mark.parametrize("plant", ["none", "best-effort"])
def test_no_plant_gives_up_after_the_timeout_naming_what_is_missing(workspace, tmp_path, plant):
    domain, ns = next_domain_id(), "/none"
    sloppy = None
    if plant == "best-effort":
        sloppy = subprocess.Popen([sys.executable, "-c", BEST_EFFORT, ns], env=_env(domain))
    try:
        code, out, err = finish(run_graph(domain, ns, tmp_path / "run", 5.0, "--plant-timeout", "4"), timeout=60)
    finally:
        if sloppy is not None:
            sloppy.send_signal(signal.SIGINT)
            sloppy.wait(10)
    assert code == 1
    expected = {"none": "nobody publishes /none/y",
                "best-effort": "/none/sloppy_rig publishes /none/y best-effort; the loop needs reliable"}[plant]
    assert f"error: no plant within 4 s: {expected}" in err, err


if __name__ == "__main__":  # the stand-in alone, beside `run_graph.py --plant external` (results/external_plant.md)
    import argparse
    parser = argparse.ArgumentParser(description="the test's stand-in plant, in real time")
    parser.add_argument("--namespace", default="/multiamc")
    parser.add_argument("--theta", type=float, default=0.3)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--model", choices=("euler", "zoh"), default="euler")
    parser.add_argument("--history", action="store_true", help="publish y_history")
    cli = parser.parse_args()
    sys.argv[1:] = [cli.namespace, str(cli.theta), str(DT), str(round(cli.duration / DT)), cli.model,
                    "yes" if cli.history else "no", str(10**9), "realtime", "3"]
    exec(STAND_IN)
