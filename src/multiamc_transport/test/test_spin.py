"""spin_once: one call delivers everything available, in write order."""

import time

import pytest

from multiamc_transport import CLOCK, FLOAT64, FLOAT64_ARRAY, create_node


@pytest.fixture
def node(monkeypatch, domain_id):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id + 2))
    with create_node("spinner", f"/t{domain_id}_spin", backend="dds") as n:
        yield n


def matched(node, *pubs):
    for _ in range(200):
        if all(p.matched_count() >= 1 for p in pubs):
            return
        node.spin_once(0.01)
    pytest.fail("local subscription did not match")


def test_one_spin_takes_all_in_write_order(node):
    got = []
    a = node.create_publisher(FLOAT64, "a", depth=1000)
    b = node.create_publisher(FLOAT64_ARRAY, "b", depth=1000)
    c = node.create_publisher(CLOCK, "c", depth=1000)
    node.create_subscription(FLOAT64, "a", lambda v: got.append(("a", v)), depth=1000)
    node.create_subscription(FLOAT64_ARRAY, "b", lambda v: got.append(("b", v)), depth=1000)
    node.create_subscription(CLOCK, "c", lambda v: got.append(("c", v)), depth=1000)
    matched(node, a, b, c)
    expected = []
    for k in range(900):  # 300 per reader: more than one take batch
        pub, topic, value = [(a, "a", float(k)), (b, "b", (float(k),)), (c, "c", k)][k * 7 % 3]
        pub.publish(value)
        expected.append((topic, value))
    # local delivery is synchronous: everything is queued already
    assert node.spin_once(1.0) == 900
    assert got == expected
    assert node.spin_once(0.0) == 0


def test_spin_waits_at_most_timeout(node):
    node.create_subscription(FLOAT64, "quiet", lambda v: None)
    t0 = time.monotonic()
    assert node.spin_once(0.2) == 0
    assert 0.15 <= time.monotonic() - t0 < 2.0


def test_callback_error_keeps_the_rest(node):
    got = []

    def cb(v):
        if v == 1.0 and 1.0 not in got:
            got.append(v)
            raise RuntimeError("boom")
        got.append(v)

    pub = node.create_publisher(FLOAT64, "e", depth=100)
    node.create_subscription(FLOAT64, "e", cb, depth=100)
    matched(node, pub)
    for k in range(4):
        pub.publish(float(k))
    with pytest.raises(RuntimeError, match="boom"):
        node.spin_once(1.0)
    assert got == [0.0, 1.0]
    assert node.spin_once(0.0) == 2
    assert got == [0.0, 1.0, 2.0, 3.0]


def test_spin_without_subscriptions_still_waits(node):
    t0 = time.monotonic()
    assert node.spin_once(0.1) == 0
    assert time.monotonic() - t0 >= 0.08
