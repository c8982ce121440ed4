"""Ping-pong round-trip latency between two processes (a measurement, not a test).

Run ``python -m multiamc_transport.bench [--rounds 2000]``; it starts the echo
process itself (same python, same environment) and prints median / p99 / max.
"""

import argparse
import os
import statistics
import subprocess
import sys
import time

from . import FLOAT64, create_node

_NS = f"/bench{os.getpid()}"


def _wait_matched(node, pubs, timeout_s=15.0):
    deadline = time.monotonic() + timeout_s
    while not all(p.matched_count() >= 1 for p in pubs):
        if time.monotonic() > deadline:
            raise TimeoutError("no match")
        node.spin_once(0.05)


def echo(ns: str, rounds: int) -> None:
    """Publish every value received on ``ping`` back on ``pong``."""
    with create_node("echo", ns) as node:
        pong = node.create_publisher(FLOAT64, "pong", 1000)
        count = [0]

        def on_ping(x):
            pong.publish(x)
            count[0] += 1

        node.create_subscription(FLOAT64, "ping", on_ping, 1000)
        _wait_matched(node, [pong])
        deadline = time.monotonic() + 120.0
        while count[0] < rounds + 1 and time.monotonic() < deadline:
            node.spin_once(1.0)
        node.spin_once(0.5)  # let the last pong be acknowledged


def ping(rounds: int) -> list:
    """Round-trip times in microseconds, one per round."""
    env = dict(os.environ)
    pkg_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = pkg_root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    child = subprocess.Popen([sys.executable, "-m", "multiamc_transport.bench", "--echo", _NS, str(rounds)], env=env)
    try:
        with create_node("ping", _NS) as node:
            last = [None]
            node.create_subscription(FLOAT64, "pong", lambda x: last.__setitem__(0, x), 1000)
            pub = node.create_publisher(FLOAT64, "ping", 1000)
            _wait_matched(node, [pub])
            rtts = []
            for k in range(rounds + 1):  # round 0 is a warm-up
                t0 = time.perf_counter_ns()
                pub.publish(float(k))
                deadline = time.monotonic() + 5.0
                while last[0] != float(k):
                    if time.monotonic() > deadline:
                        raise TimeoutError(f"no pong for round {k}")
                    node.spin_once(1.0)
                if k:
                    rtts.append((time.perf_counter_ns() - t0) / 1000.0)
            return rtts
    finally:
        child.wait(timeout=30)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2000)
    parser.add_argument("--echo", nargs=2, metavar=("NS", "ROUNDS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.echo:
        echo(args.echo[0], int(args.echo[1]))
        return
    t0 = time.perf_counter()
    rtts = sorted(ping(args.rounds))
    wall = time.perf_counter() - t0
    p99 = rtts[min(len(rtts) - 1, int(0.99 * len(rtts)))]
    print(
        f"{len(rtts)} rounds: median {statistics.median(rtts):.0f} us, p99 {p99:.0f} us, "
        f"max {rtts[-1]:.0f} us, mean {statistics.fmean(rtts):.0f} us ({wall:.1f} s wall incl. start-up)"
    )


if __name__ == "__main__":
    main()
