"""Peer processes for the multi-process tests (run with the test's python).

Usage: ``peer_process.py MODE NAMESPACE ARGS...``; ROS_DOMAIN_ID comes from the
environment. Every wait is bounded; exit status 0 means success, 2 a timeout.
"""

import json
import math
import sys
import time

from multiamc_transport import CLOCK, FLOAT64, FLOAT64_ARRAY, create_node

DEPTH = 1000


def wait_until(node, predicate, timeout_s, what):
    """Spin until ``predicate()`` holds, or exit 2 after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        left = deadline - time.monotonic()
        if left <= 0:
            print(f"timeout waiting for {what}", file=sys.stderr)
            sys.exit(2)
        node.spin_once(min(left, 0.05))


def source_values(k):
    """The k-th values the source publishes (x, v, clock_ns)."""
    x = [0.0, -1.5, math.nan, math.inf, -math.inf, 1e-300, -1e300][k % 7] if k < 7 else (k - 100) * 0.25
    v = [] if k == 0 else ([float(i) - k for i in range(10000)] if k == 1 else [k, -k, k / 3.0])
    clock = k * 100_000_000 + k
    return x, v, clock


def wait_done(node, timeout_s=20.0):
    """Stay alive (so reliable data get acknowledged) until the test says done."""
    done = []
    node.create_subscription(FLOAT64, "done", done.append)
    wait_until(node, lambda: done, timeout_s, "done")


def source(ns, n, n_subscribers):
    with create_node("source", ns) as node:
        pubs = [
            node.create_publisher(FLOAT64, "x", DEPTH),
            node.create_publisher(FLOAT64_ARRAY, "v", DEPTH),
            node.create_publisher(CLOCK, "/clock", DEPTH),
        ]
        wait_until(node, lambda: all(p.matched_count() >= n_subscribers for p in pubs), 10.0, "matches")
        for k in range(n):
            for pub, value in zip(pubs, source_values(k)):
                pub.publish(value)
        wait_done(node)


def relay(ns, n):
    """x -> x2 = 2x, v -> v2 = reversed v, /clock -> clock2 = clock + 1."""
    with create_node("relay", ns) as node:
        x2 = node.create_publisher(FLOAT64, "x2", DEPTH)
        v2 = node.create_publisher(FLOAT64_ARRAY, "v2", DEPTH)
        c2 = node.create_publisher(CLOCK, "clock2", DEPTH)
        counts = [0]

        def relay_to(pub, f):
            def cb(value):
                counts[0] += 1
                pub.publish(f(value))

            return cb

        node.create_subscription(FLOAT64, "x", relay_to(x2, lambda x: 2 * x), DEPTH)
        node.create_subscription(FLOAT64_ARRAY, "v", relay_to(v2, lambda v: v[::-1]), DEPTH)
        node.create_subscription(CLOCK, "/clock", relay_to(c2, lambda c: c + 1), DEPTH)
        wait_until(node, lambda: all(p.matched_count() >= 1 for p in (x2, v2, c2)), 10.0, "matches")
        wait_until(node, lambda: counts[0] >= 3 * n, 15.0, "source data")
        wait_done(node)


def crowd(ns, index, n_peers, n_readers):
    """Every peer publishes its index; succeed when all indices were heard.

    A writer may publish only once *it* has matched every reader
    (``n_readers``: the peers' and the observer's); a reader seeing all
    writers is not enough, the writers may not have seen it yet.
    """
    with create_node(f"peer{index}", ns) as node:
        heard = set()
        pub = node.create_publisher(FLOAT64, "hello", DEPTH)
        sub = node.create_subscription(FLOAT64, "hello", lambda x: heard.add(int(x)), DEPTH)
        # each writer matches every reader, its own included
        wait_until(
            node,
            lambda: pub.matched_count() >= n_readers and sub.matched_count() >= n_peers,
            15.0,
            "all peers",
        )
        pub.publish(float(index))
        wait_until(node, lambda: len(heard) >= n_peers, 10.0, "all indices")
        print(json.dumps({"index": index, "heard": sorted(heard), "matched": pub.matched_count()}))
        sys.stdout.flush()
        wait_done(node)


def talker(ns, n):
    """Publish 0..n-1 on ``chatter`` once a subscriber matched."""
    with create_node("talker", ns) as node:
        pub = node.create_publisher(FLOAT64, "chatter", DEPTH)
        wait_until(node, lambda: pub.matched_count() >= 1, 10.0, "a subscriber")
        for k in range(n):
            pub.publish(float(k))
        wait_done(node)


def main(argv):
    mode, ns, *args = argv
    args = [int(a) for a in args]
    {"source": source, "relay": relay, "crowd": crowd, "talker": talker}[mode](ns, *args)


if __name__ == "__main__":
    main(sys.argv[1:])
