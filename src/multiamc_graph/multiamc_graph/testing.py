"""What the nodes' tests share: graph nodes in-process on real rclpy, a domain of its own per test, every node
destroyed after (a node left over would still match the next test's); whether the kernel lets a process use
SCHED_FIFO."""
from __future__ import annotations

import itertools
import os
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from .environment import middleware_defaults

DOMAIN_IDS = 230  # ROS_DOMAIN_IDs 1..230 (Fast DDS' ports stay in range up to 232)


def domain_ids(environ=os.environ):
    """A test process's ROS_DOMAIN_IDs, in the order they are handed out (an endless generator).

    Under pytest-xdist each worker takes a slice of its own (gw0 the first of PYTEST_XDIST_WORKER_COUNT),
    so graphs of two workers never share a domain; MULTIAMC_TEST_DOMAIN_BASE (else the process id) picks
    where in its slice a session starts, so that test sessions side by side seldom meet either.
    """
    workers = int(environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    worker = int(environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw"))
    size = DOMAIN_IDS // workers
    base = int(environ.get("MULTIAMC_TEST_DOMAIN_BASE", os.getpid()))
    return (1 + worker * size + (base + i) % size for i in itertools.count())


_DOMAINS = domain_ids()


def next_domain() -> int:
    """A ROS_DOMAIN_ID not handed out before in this process (until its slice wraps around), and never one
    another pytest-xdist worker of this session hands out."""
    return next(_DOMAINS)


def clock_message(k: int, sample_time: float):
    """The rosgraph_msgs/Clock a lock-step plant publishes after y(k): k·Ts."""
    from rosgraph_msgs.msg import Clock
    tick = Clock()
    tick.clock.sec, tick.clock.nanosec = divmod(round(k * sample_time * 1e9), 10**9)
    return tick


class RclpyHarness:
    """rclpy.init with a node's command line, spinning until a condition holds, and the cleanup.

    Parameters
    ----------
    config : path-like
        The params file.
    namespace : str
        The graph's namespace.
    extra : str
        ``-p`` parameters given on every init (e.g. ``settle_time:=0.0``).
    """

    def __init__(self, config, namespace: str, *extra: str):
        self.config, self.namespace, self.extra = config, namespace, extra
        self.domain = None
        self._spun = []
        self._contexts = []  # further contexts (participants) since init

    def init(self, *params: str) -> None:
        """rclpy.init as ``<node> --ros-args --params-file CONFIG -r __ns:=NS -p ...`` on a fresh domain."""
        middleware_defaults()
        args = ["--ros-args", "--params-file", str(self.config), "-r", f"__ns:={self.namespace}"]
        for p in self.extra + params:
            args += ["-p", p]
        self.domain = next_domain()
        rclpy.init(args=args, domain_id=self.domain, signal_handler_options=SignalHandlerOptions.NO)

    def context(self):
        """A further rclpy context on this init's domain and namespace: a DDS participant of its own, shut down
        by :meth:`close` after its nodes."""
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=self.domain, args=["--ros-args", "-r", f"__ns:={self.namespace}"],
                   signal_handler_options=SignalHandlerOptions.NO)
        self._contexts.append(context)
        return context

    def spin_until(self, nodes, condition, timeout: float = 20.0) -> bool:
        """Spin ``nodes`` (one executor per context) until ``condition()`` holds or ``timeout`` s pass; return
        ``condition()``."""
        executors = {}
        for n in nodes:
            executors.setdefault(n.context, SingleThreadedExecutor(context=n.context)).add_node(n)
            if n not in self._spun:
                self._spun.append(n)
        end = time.monotonic() + timeout
        while not condition() and time.monotonic() < end:
            for executor in executors.values():
                executor.spin_once(timeout_sec=0.01 / len(executors))
        for executor in executors.values():
            executor.shutdown(timeout_sec=0)
        return condition()

    def close(self) -> None:
        """Destroy every node spun since init and shut rclpy down, the further contexts too."""
        while self._spun:
            self._spun.pop().destroy_node()
        while self._contexts:
            rclpy.try_shutdown(context=self._contexts.pop())
        rclpy.try_shutdown()


CAP_SYS_NICE = 23  # its bit in /proc/<pid>/status's CapEff


def fifo_permitted(priority: int, cap_effective: int, rtprio_limit: int | None) -> bool:
    """The kernel's rule (sched(7)) for a thread's move to SCHED_FIFO at ``priority``: CAP_SYS_NICE in the
    effective capabilities, or a soft RLIMIT_RTPRIO (None: unlimited) of at least the priority."""
    return bool(cap_effective >> CAP_SYS_NICE & 1) or rtprio_limit is None or rtprio_limit >= priority


def this_process_may_use_fifo(priority: int) -> bool:
    """:func:`fifo_permitted` for this process (and the children it starts as it is)."""
    from .scheduling import rtprio_limit
    status = dict(line.split(":\t", 1) for line in open("/proc/self/status").read().splitlines() if ":\t" in line)
    return fifo_permitted(priority, int(status["CapEff"], 16), rtprio_limit())
