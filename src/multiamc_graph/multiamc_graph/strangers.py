"""Strangers: publishers on the graph's topics that are not the graph's own nodes.

Before step 0 the graph refuses to start while one is there. The check reads
the graph API of one participant, which lists a participant that was already
running only once it has discovered it: with the project's Fast DDS profile,
within 0.6 s of the new participant's start in 55 runs measured here; with
Fast DDS's default profile (a ``ros2 topic pub`` in a shell that does not use
the project's profile) within 1.1 s or, about one time in three, only at the
stranger's next announcement, up to 3.3 s (results/profile.md, start-up). So
the check waits DISCOVERY_S after its participant was created. The plant
checks with its own participant; the orchestrator checks with its recorder's,
which exists before the nodes are started, and the plant then skips its own
wait (``discovery_wait:=0``). A stranger missed here is still set aside and
counted during the run (:mod:`.steps`).
"""
from __future__ import annotations

import time

from .topics import graph_topics

UNKNOWN = "_NODE_NAME_UNKNOWN_"  # the graph API's name for a publisher whose node is not discovered yet
#: How long after its participant was created a check waits: above the 0.6 s measured with the project's profile.
DISCOVERY_S = 1.2
GRACE_S = 2.0  # how long a publisher whose node is not named yet may stay so before it counts as a stranger


class StrangerFound(RuntimeError):
    """Somebody outside the graph publishes on its topics; the message names the topics and the nodes."""


def node_names(infos) -> list[str]:
    """The fully qualified node name of each endpoint info of the graph API (``/ns/plant``)."""
    return [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos]


def _publishers(node, namespace: str, scheme: str, mode: str, resolve):
    """(topic's full name, its own publisher's node name, the node names publishing on it) per graph topic."""
    ns = namespace.rstrip("/")
    for topic in graph_topics(scheme, mode):
        full = resolve(topic.name)
        yield full, f"{ns}/{topic.publisher}", node_names(node.get_publishers_info_by_topic(full))


def strangers(node, namespace: str, scheme: str, mode: str, resolve) -> list[str]:
    """'topic: node' for each publisher on one of the graph's topics that is not the graph's own, as ``node``'s
    graph API lists them. ``resolve(name)`` gives a topic's full name (remappings included)."""
    found = []
    for full, expected, publishers in _publishers(node, namespace, scheme, mode, resolve):
        found += [f"{full}: {p}" for p in publishers if p != expected]
        if publishers.count(expected) > 1:  # same names: a second graph in this namespace and domain
            found.append(f"{full}: {publishers.count(expected)} nodes named {expected} (another graph with this "
                         f"namespace on this ROS_DOMAIN_ID)")
    return found


def own_publishers_seen(node, namespace: str, scheme: str, mode: str, resolve) -> bool:
    """Whether ``node`` lists the graph's own publisher on every graph topic (so that a second node of the
    same name, another graph's, would show as two)."""
    listed = _publishers(node, namespace, scheme, mode, resolve)
    return all(expected in publishers for _, expected, publishers in listed)


class StrangerCheck:
    """The check before step 0, polled: :meth:`passed` is False until it can tell, True once nobody outside
    the graph publishes on its topics; it raises :class:`StrangerFound` when somebody does.

    Parameters
    ----------
    node : rclpy.node.Node
        Whose graph API is read.
    namespace, scheme, mode : str
        Which graph: its namespace and the topics its scheme and mode have.
    resolve : callable
        ``resolve(topic name) -> full name`` as the graph's nodes see it.
    participant_at : float
        ``time.monotonic()`` when ``node``'s participant was created.
    discovery_s : float
        Seconds after ``participant_at`` before the first look (DISCOVERY_S; 0: look at once).
    own_first : bool
        Decide only once the graph's own publishers are listed too: for a checker outside the nodes, which may
        look before they exist (a second graph's nodes of the same names then show as two, not as one; and a
        refusal stops nodes that are up).
    """

    def __init__(self, node, namespace: str, scheme: str, mode: str, resolve, participant_at: float,
                 discovery_s: float = DISCOVERY_S, own_first: bool = False):
        self.node, self.namespace, self.scheme, self.mode, self.resolve = node, namespace, scheme, mode, resolve
        self.ready_at = participant_at + discovery_s
        self.own_first = own_first
        self.deadline: float | None = None

    def passed(self) -> bool:
        now = time.monotonic()
        if now < self.ready_at:
            return False
        graph = (self.node, self.namespace, self.scheme, self.mode, self.resolve)
        if self.own_first and not own_publishers_seen(*graph):
            return False  # nor refuse yet: a node stopped while it still imports its modules would not stop cleanly
        if self.deadline is None:
            self.deadline = now + GRACE_S
        found = strangers(*graph)
        if not found:
            return True
        known = [s for s in found if UNKNOWN not in s]  # the graph's own nodes may not be named yet
        if not known and now < self.deadline:
            return False
        raise StrangerFound(f"{'; '.join(known or found)}: not part of this graph, yet publishing on its topics; "
                            f"stop it, or run the graph in another namespace or ROS_DOMAIN_ID")
