"""What the three nodes share: the rclpy node base class and the stock ``main``.

A node is one class around :class:`rclpy.node.Node`; ``main`` is rclpy's
init / spin / shutdown with SIGINT and SIGTERM handled: the callback in
progress completes, the node writes its report and exits 0, no traceback.
Exit codes: 0 done or stopped, 1 run failure, 2 bad parameters, 3 a topic
did not match in time.
"""
from __future__ import annotations

import contextlib
import ctypes
import json
import os
import signal
import sys
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from multiamc_core.config import ConfigError, check_parameter_file
from multiamc_core.design import SingularDesignError

from .executors import MessageAndInfo, make_executor
from .guard import InputGuard
from .environment import PARENT_ENV, STOP_SIGNALS, EnvironmentProblem, environment_domain_id, middleware_defaults
from .parameters import UsageError, command_line_parameters, process_parameters, scenario_configuration, use_sim_time
from .scheduling import Scheduling, run_at_fifo
from .settle import UNLISTED, ReaderSettle, participant_of
from .strangers import node_names
from .topics import TOPICS, loop_qos, message_class, quiet_events, subscriber_count

_PR_SET_PDEATHSIG = 1
#: After the last step, the longest a node stays for its readers to acknowledge every sample it published: a
#: reader that lost some (the recorder, stalled on a loaded machine, overflows its shared-memory port) has them
#: resent from the writer's history, which goes with the node (fastdds.xml's heartbeat period paces the repair).
ACK_WAIT_S = 2.0
TEARDOWN_S = 2.0  # longest wait for rclpy's teardown after the report is written (then SIGALRM ends the node)
MATCH_NOTICE_S = 2.0  # a node still waiting for its subscribers after this long says which
TYPE_DESCRIPTION_PARAMETER = "start_type_description_service"  # rclpy's switch for ~/get_type_description
MODE_CHECK_STEP = 20  # y's step at which the supervisor and the controller check that the plant runs in their mode


class RunFailure(RuntimeError):
    """The run cannot go on (an input stopped arriving, a stranger on the graph)."""

    exit_code = 1


class MatchTimeout(RuntimeError):
    """A publisher did not match its expected subscribers in time."""

    exit_code = 3

    def __init__(self, topic: str, matched: int, expected: int, timeout: float):
        super().__init__(f"topic {topic}: {matched} of {expected} expected subscribers matched within {timeout:g} s")


class GraphNode(Node):
    """A node of the multiamc graph: its scenario, process parameters, guard and report.

    Subclasses set ``ROLE`` ('plant', 'supervisor' or 'controller'): the
    node's default name and the section of the scenario it reads.
    """

    ROLE = ""  # set by each node class

    def __init__(self, argv=()):
        role = self.ROLE
        super().__init__(role, automatically_declare_parameters_from_overrides=True)
        self.role = role
        given = command_line_parameters(argv, role)
        self.runtime = process_parameters(self, given)
        self.config = scenario_configuration(self, role, given)
        self.lockstep = self.runtime["mode"] == "lockstep"
        use_sim_time(self, self.lockstep and role != "plant")  # the plant is the clock's source
        self.guard = InputGuard(self.get_logger().warning)
        self.qos = loop_qos()
        self.wall_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self.outcome: BaseException | None = None
        self.done = False
        self.loop_publishers = []
        self.scheduling: Scheduling | None = None  # set by main before the loop (real-time mode)

    def declare_parameter(self, name, value=None, descriptor=None, ignore_override=False):
        """rclpy's, except that the type-description service defaults to off (``-p
        start_type_description_service:=true`` turns it on): one entity less in every wait set."""
        if name == TYPE_DESCRIPTION_PARAMETER:
            value = False
        return super().declare_parameter(name, value, descriptor, ignore_override)

    def create_publisher(self, *args, event_callbacks=None, **kwargs):
        """rclpy's, without its default QoS-event handlers unless some are given (``quiet_events``); also for
        the publishers rclpy makes itself (/parameter_events)."""
        return super().create_publisher(*args, event_callbacks=event_callbacks or quiet_events("publisher"),
                                        **kwargs)

    def create_subscription(self, *args, event_callbacks=None, **kwargs):
        """rclpy's, without its default QoS-event handlers unless some are given; also for the time source's
        /clock subscription."""
        return super().create_subscription(*args, event_callbacks=event_callbacks or quiet_events("subscription"),
                                           **kwargs)

    # -- topics -------------------------------------------------------------------------------------
    def publisher(self, topic: str):
        """A publisher of one of the graph's topics (type from the topic table)."""
        publisher = self.create_publisher(message_class(TOPICS[topic].type), topic, self.qos)
        self.loop_publishers.append(publisher)
        return publisher

    def all_acknowledged(self) -> bool:
        """Whether every reliable reader has acknowledged every sample of the graph's topics this node wrote."""
        return all(p.wait_for_all_acked(Duration(nanoseconds=0)) for p in self.loop_publishers)

    def subscription(self, topic: str, callback):
        """A subscription to one of the graph's topics; ``callback(msg, info)`` (a RunFailure ends the run)."""
        return self.create_subscription(message_class(TOPICS[topic].type), topic,
                                        MessageAndInfo(self._guarded(callback)), self.qos)

    def wall_timer(self, period_s: float, callback, autostart: bool = True):
        """A timer on the steady wall clock (also in lock-step, where the node's own clock is sim time);
        ``autostart=False``: created cancelled, ``reset()`` starts it."""
        guarded = self._guarded(callback)
        return self.create_timer(period_s, lambda: guarded(), clock=self.wall_clock, autostart=autostart)

    def poll_until(self, period_s: float, check) -> None:
        """Call ``check()`` every ``period_s`` on the wall clock until it returns True; then the timer is
        destroyed (a cancelled timer would stay in every wait set)."""
        timer = None

        def poll():
            try:
                finished = check()
            except BaseException:
                self.destroy_timer(timer)
                raise
            if finished:
                self.destroy_timer(timer)
        timer = self.wall_timer(period_s, poll)

    def expected_subscribers(self, publishers: dict) -> list:
        """(publisher, count) for each of this node's publishers (topic name -> publisher)."""
        scheme, mode, rec = self.config.scheme, self.runtime["mode"], self.runtime["with_recorder"]
        return [(pub, subscriber_count(topic, scheme, mode, rec)) for topic, pub in publishers.items()]

    def when_matched(self, expected: list, then, settle_s: float = 0.0) -> None:
        """Call ``then()`` once every (publisher, count) has matched and, with ``settle_s`` > 0, every reader the
        graph API lists on those topics has settled (:mod:`.settle`; the readers' participants are noted from
        this call on); fail with MatchTimeout after match_timeout."""
        timeout = self.runtime["match_timeout"]
        started = time.monotonic()
        deadline = started + timeout
        settle = ReaderSettle(settle_s)
        told = False

        def settled(matched: bool) -> bool:
            listed = [self.get_subscriptions_info_by_topic(p.topic_name) for p, _ in expected]
            readers = [participant_of(info) for infos in listed for info in infos]
            if matched and any(len(infos) < c for infos, (_, c) in zip(listed, expected)):
                readers.append(UNLISTED)  # matched, not in the graph API yet: the whole wait, from now
            return settle.settled(time.monotonic(), readers)

        def check() -> bool:
            nonlocal told
            missing = [(p, c) for p, c in expected if p.get_subscription_count() < c]
            ready = settle_s <= 0 or settled(not missing)  # noted at every poll, matched or not
            if not missing:
                if ready:
                    then()
                return ready
            if not told and time.monotonic() > started + MATCH_NOTICE_S:
                told = True
                self.get_logger().info("waiting for subscribers: " + ", ".join(
                    f"{p.topic_name} {p.get_subscription_count()} of {c}" for p, c in missing))
            if time.monotonic() > deadline:
                pub, count = missing[0]
                self.fail(MatchTimeout(pub.topic_name, pub.get_subscription_count(), count, timeout))
                return True
            return False

        self.poll_until(0.01, check)

    def publishers_of(self, topic: str) -> list[str]:
        """Fully qualified names of the nodes publishing on ``topic`` (the graph API)."""
        name = self.resolve_topic_name(topic)
        return node_names(self.get_publishers_info_by_topic(name))

    def step_of(self, placement, info) -> int | None:
        """The step of a sample on a single-writer topic (a SequenceSteps), or None for a stranger's sample,
        whose first one is logged with the topic's publishers."""
        k = placement.step(info)
        if k is None and placement.foreign == 1:
            topic = placement.topic
            self.get_logger().warning(
                f"ignoring samples on {self.resolve_topic_name(topic)} that are not from the graph's publisher "
                f"(publishers now: {', '.join(self.publishers_of(topic)) or 'none'})")
        return k

    def check_plant_mode(self, k: int) -> None:
        """At y's step MODE_CHECK_STEP, warn once if the plant seems to run in the other mode (nodes started by
        hand with different ``mode`` values): in lock-step no clock has come, so this node's time stands at 0;
        in real time a node publishes the graph's clock, and this node's waits on the wall clock make the run
        depend on timing."""
        if k != MODE_CHECK_STEP:
            return
        clock = self.resolve_topic_name("/clock")
        if self.lockstep and self.get_clock().now().nanoseconds == 0:
            self.get_logger().warning(
                f"lock-step, but no clock has come on {clock} by y's step {k}: is the plant running with "
                f"mode:=realtime? Every node of a graph needs the same mode; this node's time stands at 0")
        elif not self.lockstep and self.count_publishers(clock):
            self.get_logger().warning(
                f"real time, but {', '.join(node_names(self.get_publishers_info_by_topic(clock)))} publishes "
                f"{clock}: if that is the plant in lock-step, start every node with the same mode; in real time "
                f"this node waits on the wall clock, so the run depends on timing")

    # -- ending -------------------------------------------------------------------------------------
    def fail(self, error: BaseException) -> None:
        """End the run with ``error`` (reported by ``main``)."""
        if self.outcome is None:
            self.outcome = error
        self.done = True

    def finish(self) -> None:
        """End the run normally."""
        self.done = True

    def _guarded(self, callback):
        """``callback`` with RunFailure and MatchTimeout turned into the end of the run."""
        def run(*args):
            if self.done:
                return
            try:
                callback(*args)
            except (RunFailure, MatchTimeout) as exc:
                self.fail(exc)
        return run

    def report(self) -> dict:
        """What the node writes to ``report_path`` at exit (overridden by each node)."""
        return {"rejected": dict(self.guard.rejected)}


class _StopRequest:
    """SIGINT / SIGTERM: set a flag the spin loop reads between callbacks (the running one completes).

    An orchestrator starts its nodes with both signals blocked (``Graph._start``), so that one sent while
    the node still imports its modules waits, instead of a KeyboardInterrupt traceback in its log; they are
    unblocked here, once the handlers are in, and one that came meanwhile is handled now."""

    def __init__(self):
        self.signal = None
        for signum in STOP_SIGNALS:  # also if inherited ignored: the orchestrator stops us with it
            signal.signal(signum, self._handle)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)

    def _handle(self, signum, frame):
        self.signal = signum


def exit_with_parent() -> None:
    """If an orchestrator started this process, die with it (Linux parent-death signal).

    The signal is SIGKILL, not SIGTERM: a dead orchestrator reads no report, and a node's own stop path can be
    held up in the middleware (a lock-step supervisor and controller once took 1.9 s to reach theirs after their
    orchestrator was killed), whereas the kernel ends the process at once. The next graph's start cleans the
    shared-memory files it leaves."""
    parent = os.environ.get(PARENT_ENV)
    if not parent or not sys.platform.startswith("linux"):
        return
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != int(parent):  # the orchestrator died before prctl
        os.kill(os.getpid(), signal.SIGKILL)


def params_files(argv) -> list[str]:
    """The ``--params-file`` paths of the ROS arguments in ``argv``."""
    files, ros, tokens = [], False, iter(argv)
    for token in tokens:
        if token in ("--ros-args", "--"):
            ros = token == "--ros-args"
        elif ros and token == "--params-file":
            files.append(next(tokens, ""))
    return files


def check_start(argv) -> str | None:
    """What rcl would choke on, said in one line before rclpy starts (None: nothing): ROS_DOMAIN_ID, and each
    params file (readable, UTF-8, YAML without aliases; the verdict of the in-process tools on the same file)."""
    try:
        environment_domain_id()
        for path in params_files(argv):
            check_parameter_file(path)
    except (EnvironmentProblem, ConfigError) as exc:
        return str(exc)
    return None


def _rcl_message(exc: Exception) -> str:
    """rcl's error text without the C source locations it appends (', at /project/src/...')."""
    return str(exc).split(", at /")[0]


def main(node_class, args=None) -> int:
    """rclpy's stock main for one :class:`GraphNode` class; returns the exit code."""
    stop = _StopRequest()
    exit_with_parent()
    middleware_defaults()
    argv = sys.argv if args is None else args
    problem = check_start(argv)
    if problem is None:
        try:
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # rclpy's RCLError: a bad --ros-args item, a params file rcl cannot read
            problem = f"cannot start: {_rcl_message(exc)}"
    if problem is not None:
        print(f"[ERROR] [{node_class.ROLE}]: {problem}", file=sys.stderr)
        return 2
    node = executor = None
    try:
        node = node_class(argv)
        executor = make_executor(node.runtime["executor"], warn=node.get_logger().warning)
        executor.add_node(node)
        up = f"up: {node.runtime['mode']}, Ts = {node.config.sample_time:g} s"
        if not node.lockstep:  # every thread there is now: the executor's and the middleware's
            node.scheduling = run_at_fifo(node.runtime["rt_priority"])
            up += f", {node.scheduling}"
        # the process's first log line costs 17-40 ms here (rclpy's logger finds its caller with inspect, which
        # scans every loaded module the first time): paid now, not by a line or a warning during the loop
        node.get_logger().info(up)
        if node.scheduling is not None and node.scheduling.priority and not node.scheduling.applied:
            node.get_logger().warning(f"running without real-time priority: {node.scheduling.reason}; a busy "
                                      f"machine delays this node's callbacks (deadline misses)")
        while not node.done and stop.signal is None and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        if node.outcome is None and stop.signal is None:  # done: serve the repairs of what a reader lost
            deadline = time.monotonic() + ACK_WAIT_S
            while not node.all_acknowledged() and time.monotonic() < deadline and stop.signal is None:
                executor.spin_once(timeout_sec=0.01)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ConfigError, UsageError, SingularDesignError) as exc:
        rclpy.logging.get_logger(node_class.ROLE).error(str(exc))
        return _shutdown(node, executor, code=2)
    if stop.signal is not None and node is not None:
        node.get_logger().info(f"stopped by {signal.Signals(stop.signal).name}")
    return _shutdown(node, executor)


def _shutdown(node: GraphNode | None, executor=None, code: int = 0) -> int:
    """Write the report, log how the run ended, destroy the node, shut rclpy down."""
    if executor is not None:  # before the context goes: else its __del__ raises InvalidHandle at exit
        executor.shutdown(timeout_sec=0)
    if node is not None:
        error = node.outcome
        if error is not None:
            node.get_logger().error(str(error))
            code = getattr(error, "exit_code", 1)
        path = node.runtime["report_path"] if hasattr(node, "runtime") else ""
        if path:
            tmp = f"{path}.tmp"
            try:
                with open(tmp, "w", encoding="utf-8") as f:
                    # cpu_s: all threads, DDS's too; exit_code: for an orchestrator, should the alarm below end us
                    json.dump({**node.report(), "scheduling": node.scheduling.report() if node.scheduling else None,
                               "cpu_s": time.process_time(), "exit_code": code}, f)
                os.replace(tmp, path)  # a reader (on another host too) sees the whole report or none
            except OSError as exc:
                with contextlib.suppress(OSError):
                    os.remove(tmp)
                node.get_logger().error(f"cannot write the run report {path}: {exc.strerror or exc}")
                code = code or 1
        # The middleware's teardown was seen to hang now and then when peers leave at the same moment; once,
        # under the EventsExecutor, for a minute, and a watchdog thread that would have ended it never ran (the
        # GIL stayed taken). The report is written, so the kernel ends the process (SIGALRM's default action) if
        # the teardown, or the interpreter's exit after it, takes longer than TEARDOWN_S.
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        signal.setitimer(signal.ITIMER_REAL, TEARDOWN_S)
        node.destroy_node()
    rclpy.try_shutdown()
    return code
