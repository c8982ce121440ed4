"""Separate processes talking over the Cyclone DDS back end (loopback only)."""

import json
import math
import os
import time

import pytest

from multiamc_transport import CLOCK, FLOAT64, FLOAT64_ARRAY, create_node

from peer_process import source_values

DEPTH = 1000


@pytest.fixture(autouse=True)
def dds_env(monkeypatch, domain_id):
    monkeypatch.setenv("MULTIAMC_TRANSPORT", "dds")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    monkeypatch.delenv("CYCLONEDDS_URI", raising=False)
    monkeypatch.delenv("MULTIAMC_DDS_LOCALHOST_ONLY", raising=False)


def spin_until(node, predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        left = deadline - time.monotonic()
        if left <= 0:
            pytest.fail(f"timeout after {timeout_s} s waiting for {what}")
        node.spin_once(min(left, 0.05))


def release(node, peers, procs, n_done):
    """Tell the peers they may exit, and check they all succeeded."""
    done = node.create_publisher(FLOAT64, "done")
    deadline = time.monotonic() + 15.0
    while done.matched_count() < n_done and time.monotonic() < deadline:
        node.spin_once(0.05)
    if done.matched_count() < n_done:
        peers.kill_all()
        report = "\n".join(f"{p.args[2:]} rc={p.returncode}: {p.stdout.read()} {p.stderr.read()}" for p in procs)
        pytest.fail(f"only {done.matched_count()}/{n_done} peers ready to finish:\n{report}")
    done.publish(1.0)
    results = [peers.finish(p) for p in procs]
    for rc, out, err in results:
        assert rc == 0, f"peer failed (rc={rc}):\n{out}\n{err}"
    return results


def same(a, b):
    """Equality that treats NaN as equal to NaN."""
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def test_source_relay_sink_three_processes(peers, domain_id):
    n = 150
    ns = f"/t{os.getpid()}_chain"
    got = {k: [] for k in ("x", "v", "clock", "x2", "v2", "clock2")}
    with create_node("sink", ns) as node:
        subs = [
            node.create_subscription(FLOAT64, "x", got["x"].append, DEPTH),
            node.create_subscription(FLOAT64_ARRAY, "v", got["v"].append, DEPTH),
            node.create_subscription(CLOCK, "/clock", got["clock"].append, DEPTH),
            node.create_subscription(FLOAT64, "x2", got["x2"].append, DEPTH),
            node.create_subscription(FLOAT64_ARRAY, "v2", got["v2"].append, DEPTH),
            node.create_subscription(CLOCK, "clock2", got["clock2"].append, DEPTH),
        ]
        relay = peers.start(domain_id, "relay", ns, n)
        source = peers.start(domain_id, "source", ns, n, 2)
        spin_until(node, lambda: all(s.matched_count() >= 1 for s in subs), 15.0, "publishers")
        spin_until(node, lambda: all(len(v) >= n for v in got.values()), 15.0, "all samples")
        release(node, peers, [relay, source], 2)
        node.spin_once(0.0)

    expected = [source_values(k) for k in range(n)]
    assert all(len(v) == n for v in got.values()), {k: len(v) for k, v in got.items()}
    for k, (x, v, clock) in enumerate(expected):
        assert same(got["x"][k], x), k
        assert same(got["x2"][k], 2 * x), k
        assert got["v"][k] == tuple(float(e) for e in v), k
        assert got["v2"][k] == tuple(float(e) for e in reversed(v)), k
        assert got["clock"][k] == clock and isinstance(got["clock"][k], int), k
        assert got["clock2"][k] == clock + 1, k
    assert len(got["v"][1]) == 10000 and got["v"][0] == ()


def test_five_participants_find_each_other(peers, domain_id):
    n_peers = 5
    ns = f"/t{os.getpid()}_crowd"
    with create_node("observer", ns) as node:
        heard = []
        node.create_subscription(FLOAT64, "hello", heard.append, DEPTH)
        procs = [peers.start(domain_id, "crowd", ns, i, n_peers, n_peers + 1) for i in range(n_peers)]
        results = release(node, peers, procs, n_peers)
        spin_until(node, lambda: len(heard) >= n_peers, 5.0, "the observer to hear every peer")
    for rc, out, err in results:
        report = json.loads(out.strip().splitlines()[-1])
        assert report["heard"] == list(range(n_peers)), report
    assert sorted(int(x) for x in heard) == list(range(n_peers))


def test_domain_isolation(peers, domain_id, monkeypatch):
    other = domain_id + 1  # 101..200: still a valid domain id
    ns = f"/t{os.getpid()}_iso"
    same_domain, other_domain = [], []
    monkeypatch.setenv("ROS_DOMAIN_ID", str(other))
    far = create_node("far", ns)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    with far, create_node("near", ns) as near:
        assert (near.domain_id, far.domain_id) == (domain_id, other)
        sub_far = far.create_subscription(FLOAT64, "chatter", other_domain.append, DEPTH)
        near.create_subscription(FLOAT64, "chatter", same_domain.append, DEPTH)
        talker = peers.start(domain_id, "talker", ns, 50)
        spin_until(near, lambda: len(same_domain) >= 50, 15.0, "talker data")
        far.spin_once(0.2)
        assert sub_far.matched_count() == 0
        assert other_domain == []
        release(near, peers, [talker], 1)
        far.spin_once(0.0)
    assert same_domain == [float(k) for k in range(50)]
    assert other_domain == []
