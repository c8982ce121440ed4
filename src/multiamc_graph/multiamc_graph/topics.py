"""The graph's topics, defined once: name, message type, who publishes, who subscribes; the loop's QoS.

Imports nothing from ROS at module level, so offline tools (bags, analysis) can use the table.

Names are relative (the graph runs in a namespace, ``/multiamc`` by default)
except ``/clock``. Which topics exist depends on the scheme (APPC has no
``beta``; its controller reads ``theta_sigma``) and on the mode (``/clock``
and the nodes' sim time only in lock-step).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass

FLOAT64 = "std_msgs/msg/Float64"
FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
CLOCK = "rosgraph_msgs/msg/Clock"
NODES = ("plant", "supervisor", "controller")
MIXING = ("multi-amc", "amc")
ALL_SCHEMES = ("multi-amc", "amc", "appc")
#: Keep-last depth of every loop topic: deep enough that no step is ever dropped, even for a reader (the
#: recorder, outside the loop) that falls thousands of samples behind on a loaded machine. 5,000 is also what a
#: keep-all Fast DDS reader holds at most (its default resource limit), so the recorder's lag may reach it.
DEPTH = 5_000


@dataclass(frozen=True)
class Topic:
    """One topic of the graph.

    Attributes
    ----------
    name : str
        Relative name ('y'), or absolute ('/clock').
    type : str
        ROS 2 message type, e.g. 'std_msgs/msg/Float64'.
    publisher : str
        The node that publishes it.
    subscribers : dict
        Subscribing node -> the schemes in which it subscribes.
    schemes : tuple of str
        The schemes in which the topic exists.
    lockstep_only : bool
        Published only in lock-step mode.
    meaning : str
        What a sample holds.
    """

    name: str
    type: str
    publisher: str
    subscribers: dict
    schemes: tuple = ALL_SCHEMES
    lockstep_only: bool = False
    meaning: str = ""


TOPICS = {t.name: t for t in (
    Topic("y", FLOAT64, "plant", {"supervisor": ALL_SCHEMES, "controller": ALL_SCHEMES},
          meaning="plant output y(k); the plant's n-th sample is step n - 1"),
    Topic("y_history", FLOAT64_ARRAY, "plant", {"supervisor": ALL_SCHEMES},
          meaning="y(-1), ..., y(-n), once before step 0 (the estimators' filter history)"),
    Topic("/clock", CLOCK, "plant", {"supervisor": ALL_SCHEMES, "controller": ALL_SCHEMES}, lockstep_only=True,
          meaning="sim time k·Ts, just after y(k)"),
    Topic("diagnostics", FLOAT64_ARRAY, "supervisor", {"controller": ALL_SCHEMES},
          meaning="[k, σ (1-based), J_1..J_M, θ_1..θ_M] of step k (each θ_i its p values), after its commands"),
    Topic("beta", FLOAT64_ARRAY, "supervisor", {"controller": MIXING}, schemes=MIXING,
          meaning="mixing weights β(k), N values"),
    Topic("theta_sigma", FLOAT64_ARRAY, "supervisor", {"controller": ("appc",)},
          meaning="selected estimate θσ(k), p values (one per unknown parameter; p = 1 for the two carts)"),
    Topic("u", FLOAT64, "controller", {"plant": ALL_SCHEMES, "supervisor": ALL_SCHEMES},
          meaning="control input u(k)"),
    Topic("y_ref", FLOAT64, "controller", {}, meaning="reference y_m(k)"),
)}


def graph_topics(scheme: str, mode: str) -> list[Topic]:
    """The topics of a run of ``scheme`` in ``mode`` ('lockstep' or 'realtime')."""
    return [t for t in TOPICS.values() if scheme in t.schemes and (mode == "lockstep" or not t.lockstep_only)]


def subscriber_count(topic: str, scheme: str, mode: str, with_recorder: bool) -> int:
    """How many subscriptions ``topic`` has in a complete graph (the recorder subscribes to every topic)."""
    t = TOPICS[topic]
    return sum(scheme in schemes for schemes in t.subscribers.values()) + int(with_recorder)


def subscribes(node: str, topic: str, scheme: str) -> bool:
    """Whether ``node`` subscribes to ``topic`` in ``scheme``."""
    return scheme in TOPICS[topic].subscribers.get(node, ())


def message_class(type_name: str):
    """The Python class of a ROS 2 message type, e.g. 'std_msgs/msg/Float64'."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def recorder_qos():
    """Reliable, volatile, keep-all: a recorder, outside the loop, may fall behind under load but must lose
    nothing (with keep-last it would drop its oldest samples and then take the rest as a stranger's)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def quiet_events(kind: str):
    """Event callbacks without rclpy's default handlers, for a ``kind`` ('publisher' or 'subscription').

    By default rclpy gives every publisher and subscription two event handlers (incompatible QoS, incompatible
    type) that only log; each is one more waitable that the executor adds to, and checks in, every wait set it
    builds, so a node of the graph had 14 of them and its empty ``spin_once`` cost about 3x a bare node's
    (results/profile.md). The graph's own QoS is fixed, and a foreign node that offers another QoS still hears
    of it from its own rclpy handlers (and ``run_graph.py --plant external`` names the mismatch).
    """
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
    kinds = {"publisher": PublisherEventCallbacks, "subscription": SubscriptionEventCallbacks}
    return kinds[kind](use_default_callbacks=False)


def loop_qos(depth: int = DEPTH):
    """Reliable, volatile, keep-last(``depth``): the rclpy QoS profile of every topic of the graph."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
