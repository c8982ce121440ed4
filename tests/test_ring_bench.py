"""The 3-process rclpy ring of scripts/ring_bench.py: it runs, measures, and leaves no process behind."""
import math
import os
import signal
import subprocess
import sys
import time

import pytest

from domains import next_domain_id

ring_bench = pytest.importorskip("ring_bench")
pytest.importorskip("rclpy")

SCRIPT = os.path.join(os.path.dirname(__file__), "..", "scripts", "ring_bench.py")


def _gone(pid: int, within_s: float = 2.0) -> bool:
    end = time.monotonic() + within_s
    while time.monotonic() < end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("executor", ["single", "events"])
def test_short_ring_gives_a_rate_and_leaves_no_process(executor):
    result = ring_bench.run_ring(200, next_domain_id(), executor=executor, timeout_s=30)
    assert result.rounds == 200
    assert math.isfinite(result.rounds_per_s) and result.rounds_per_s > 0
    assert len(result.pids) == 3
    assert all(_gone(pid) for pid in result.pids), "a ring process is still there"


@pytest.mark.parametrize("executor", ["single", "events"])
def test_paced_ring_sends_one_round_per_period_and_times_its_two_hops(executor):
    rounds, period = 60, 0.02
    result = ring_bench.run_ring(rounds, next_domain_id(), executor=executor, timeout_s=30, period=period)
    assert result.timed + result.late == rounds
    assert result.timed >= rounds // 2
    q = result.two_hops_ms
    assert all(math.isfinite(q[k]) and q[k] > 0 for k in ("p50", "p99", "max"))
    assert q["p50"] <= q["p99"] <= q["max"]
    # paced: the first timed token left at a tick after the warm-up, the last one rounds - 1 periods later
    assert result.seconds >= (rounds - 1) * period * 0.9, "the rounds were not paced"
    assert all(_gone(pid) for pid in result.pids), "a ring process is still there"


def test_unpaced_ring_reports_no_two_hops():
    result = ring_bench.run_ring(100, next_domain_id(), timeout_s=30)
    assert result.two_hops_ms is None and result.timed == 0 and result.late == 0 and result.period_s is None


@pytest.mark.parametrize("period", ["0", "-0.01", "nan"])
def test_a_bad_period_is_refused_in_one_line(period):
    out = subprocess.run([sys.executable, SCRIPT, "--period", period, "--rounds", "10"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2 and "--period must be a positive number of seconds" in out.stderr
    assert "Traceback" not in out.stderr


def test_ring_rounds_per_s_is_a_positive_float():
    rate = ring_bench.ring_rounds_per_s(200, next_domain_id())
    assert isinstance(rate, float) and math.isfinite(rate) and rate > 0


def _children(pid: int) -> set[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return {int(p) for p in out.stdout.split()}


@pytest.mark.parametrize("sig, inherited", [(signal.SIGINT, signal.SIG_DFL), (signal.SIGTERM, signal.SIG_DFL),
                                             (signal.SIGINT, signal.SIG_IGN)])  # as started with `&` by a script
def test_signal_to_the_command_stops_every_process(sig, inherited):
    proc = subprocess.Popen([sys.executable, SCRIPT, "--rounds", "1000000", "--domain-id", str(next_domain_id())],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, inherited))
    end = time.monotonic() + 20
    while len(_children(proc.pid)) < 3 and time.monotonic() < end:
        time.sleep(0.05)
    children = _children(proc.pid)
    assert len(children) == 3, "the three ring processes did not start"
    time.sleep(0.5)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=15)
    assert proc.returncode == 128 + sig
    assert "Traceback" not in out + err
    assert all(_gone(pid) for pid in children), "a ring process survived the signal"


def test_help():
    out = subprocess.run([sys.executable, SCRIPT, "--help"], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0 and "--rounds" in out.stdout and "--executor" in out.stdout and "--period" in out.stdout
