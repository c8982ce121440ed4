"""An in-memory stand-in for a transport node, for unit tests of node logic.

Publications are recorded per topic; :meth:`FakeNode.deliver` calls the
subscription callbacks as the transport would; an optional ``responder`` is
called from :meth:`FakeNode.spin_once` to answer what was published.
"""
from __future__ import annotations

from collections import defaultdict
from typing import Callable


class FakePublisher:
    def __init__(self, node: "FakeNode", kind, topic: str):
        self.node, self.kind, self.topic = node, kind, topic

    def publish(self, value) -> None:
        self.node.published[self.topic].append(value)
        self.node.pending.append((self.topic, value))

    def matched_count(self) -> int:
        return self.node.matches.get(self.topic, 99)


class FakeNode:
    """Implements the parts of :class:`multiamc_transport.api.Node` the nodes use."""

    backend = "fake"

    def __init__(self, responder: Callable[["FakeNode", str, object], None] | None = None):
        self.published: dict[str, list] = defaultdict(list)
        self.callbacks: dict[str, Callable] = {}
        self.matches: dict[str, int] = {}
        self.pending: list = []
        self.responder = responder

    def create_publisher(self, kind, topic: str, depth: int = 10) -> FakePublisher:
        return FakePublisher(self, kind, topic)

    def create_subscription(self, kind, topic: str, callback: Callable, depth: int = 10):
        self.callbacks[topic] = callback
        return None

    def deliver(self, topic: str, value) -> None:
        """Hand one sample to the subscription of ``topic``."""
        self.callbacks[topic](value)

    def spin_once(self, timeout_s=0.0) -> int:
        pending, self.pending = self.pending, []
        if self.responder is not None:
            for topic, value in pending:
                self.responder(self, topic, value)
        return len(pending)

    def close(self) -> None:
        pass
