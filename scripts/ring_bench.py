#!/usr/bin/env python3
"""A minimal 3-process rclpy ring: the floor for the node graph's lock-step speed.

plant → supervisor → controller → plant, one std_msgs/msg/Float64 per hop,
nothing but subscription callbacks (each forwards what it got), QoS reliable,
volatile, keep-last. Each process is this file started with a role; the three
run in their own ROS_DOMAIN_ID and namespace with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. After matching and a short warm-up the
plant times ROUNDS round trips and reports rounds/s.

  ring_bench.py [--rounds N] [--executor single|events|both] [--domain-id D] [--period S]

With ``--period S`` the ring is paced as the graph runs in real time: after the
warm-up the plant sends one token every S seconds (a timer on the steady
clock), so every process sleeps between rounds, and it reports the two hops
of each round, token sent → the controller's write of it (that sample's DDS
source timestamp, on the host's CLOCK_REALTIME as the plant's send time),
the path the graph's plant reports as ``path_latency_ms``.

``--executor both`` runs the SingleThreadedExecutor ring and the
EventsExecutor ring alternately (three of each) in one run and prints their
ratio: on a shared machine only numbers from the same run compare.

Every process spins with ``executor.spin_once(timeout_sec=0.1)`` in its own
loop and has its own SIGINT/SIGTERM handlers (rclpy's are switched off), so it
exits within a tenth of a second when told to, when the parent dies, or at its
deadline; the parent always stops and reaps all three.

rclpy.experimental.EventsExecutor (rclpy 7.1.6, the Jazzy wheels) works here
only because every spin has a finite timeout. Measured with those wheels:
``spin_once()`` without a timeout never returns and runs no callback at all
(neither a subscription's nor a timer's), and ``spin()`` returns neither on
SIGINT nor on SIGTERM, with rclpy's signal handlers or with Python's (the
process needs SIGKILL). ``spin_once(timeout_sec=t)`` behaves like the
SingleThreadedExecutor's: it returns after one callback or after t.
"""
from __future__ import annotations

import _venv  # first of all: rclpy comes from the project's virtualenv

_venv.use_project_python()

import argparse  # noqa: E402
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROLES = ("plant", "supervisor", "controller")
# role: (topic it subscribes to, topic it publishes)
HOPS = {"plant": ("c", "a"), "supervisor": ("a", "b"), "controller": ("b", "c")}
EXECUTORS = ("single", "events")
STOP = -1.0  # the token that ends the ring: every node forwards it, then exits
SPIN_TIMEOUT_S = 0.1
RESEND_S = 1.0  # warm-up: a token not back after this long is replaced by a new one
DEPTH = 10


class RingBenchError(RuntimeError):
    """The ring did not complete: names the role and what it said."""


@dataclass
class RingResult:
    """One timed ring."""

    rounds: int
    seconds: float
    executor: str
    domain_id: int
    pids: list[int] = field(default_factory=list)
    match_s: float = 0.0  # plant: from its start to the whole chain being matched
    warmup_s: float = 0.0
    replaced_tokens: int = 0
    period_s: float | None = None  # paced: one token every period_s; None: the next as the last comes back
    # paced: token sent → the controller's write, p50 / p90 / p99 / max in ms (multiamc_graph.latency, as the
    # graph's plant reports its path), over ``timed`` rounds; ``late``: tokens not back by the next tick (not timed)
    two_hops_ms: dict | None = None
    timed: int = 0
    late: int = 0

    @property
    def rounds_per_s(self) -> float:
        return self.rounds / self.seconds


# --- the three processes -----------------------------------------------------------------------

class _Stop(Exception):
    """Raised in a node's loop when it must end (signal, parent gone, deadline)."""


def _node_main(role: str, namespace: str, rounds: int, warmup: int, executor_kind: str, deadline: float,
               period: float | None = None) -> int:
    stop = {"signal": None}

    def on_signal(signum, _frame):
        stop["signal"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    parent = os.getppid()

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    try:
        node = rclpy.create_node(f"ring_{role}", namespace=namespace)
        if executor_kind == "events":
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
        else:
            from rclpy.executors import SingleThreadedExecutor
            executor = SingleThreadedExecutor()
        executor.add_node(node)
        return _run_node(role, node, executor, rounds, warmup, spin_guard(stop, parent, deadline), period)
    except _Stop as why:
        print(f"ring {role}: stopped ({why})", file=sys.stderr)
        return 0 if stop["signal"] is not None else 3
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def spin_guard(stop: dict, parent: int, deadline: float):
    """The checks after every spin_once: a signal, the parent gone, the deadline passed."""
    def check():
        if stop["signal"] is not None:
            raise _Stop(f"signal {stop['signal']}")
        if os.getppid() != parent:
            raise _Stop("parent gone")
        if time.time() > deadline:
            raise _Stop("deadline")
    return check


def _run_node(role: str, node, executor, rounds: int, warmup: int, check, period: float | None) -> int:
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    listen, speak = HOPS[role]
    state = {"done": False}

    def spin():
        executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)  # never without a timeout: see the module doc
        check()

    # Matching, chained so that the plant's publisher matches last: the plant listens from the
    # start; the controller listens once its publisher reaches the plant, the supervisor once
    # its publisher reaches the controller. So when the plant's publisher has matched, every hop has.
    if role == "plant":
        result = _plant(node, qos, Float64, spin, rounds, warmup, period)
        print(json.dumps(result), flush=True)
        return 0
    publisher = node.create_publisher(Float64, speak, qos)
    while publisher.get_subscription_count() < 1:
        spin()

    def forward(msg):
        publisher.publish(msg)
        if msg.data == STOP:
            state["done"] = True

    node.create_subscription(Float64, listen, forward, qos)
    while not state["done"]:
        spin()
    # let the STOP token leave before the participant goes away
    end = time.monotonic() + 1.0
    while time.monotonic() < end and not publisher.wait_for_all_acked(timeout=Duration(seconds=0.1)):
        pass
    return 0


def _plant(node, qos, Float64, spin, rounds: int, warmup: int, period: float | None) -> dict:
    """The ring's plant: a warm-up, then ``rounds`` timed rounds, each sent as the last comes back or, paced, one
    every ``period`` s; then the STOP token."""
    from rclpy.clock import Clock, ClockType

    from multiamc_graph.executors import MessageAndInfo  # (msg, info) under either executor
    from multiamc_graph.latency import LatencyStats
    start = time.perf_counter()
    listen, speak = HOPS["plant"]
    two_hops = LatencyStats()
    ring = {"expect": None, "back": 0, "stale": 0, "t_back": 0.0, "sent_ns": 0, "late": 0}

    def send(value: float) -> None:
        ring["expect"] = value
        ring["sent_ns"] = time.time_ns()
        publisher.publish(Float64(data=value))

    def on_token(msg, info):
        if msg.data == STOP:
            ring["stopped"] = True
        elif msg.data == ring["expect"]:
            ring["expect"] = None
            ring["back"] += 1
            ring["t_back"] = time.perf_counter()
            if ring["back"] > warmup and period is not None:
                two_hops.add((info["source_timestamp"] - ring["sent_ns"]) * 1e-9)
            if ring["back"] == warmup:
                ring["t0"] = time.perf_counter()
            if ring["back"] < warmup + rounds and (period is None or ring["back"] < warmup):
                send(msg.data + 1.0)
        else:
            ring["stale"] += 1

    def tick():  # paced: the next token, after the warm-up; one not back by now is counted late and dropped
        if ring["back"] < warmup or ring["back"] + ring["late"] >= warmup + rounds:
            return
        if ring["expect"] is not None:
            ring["late"] += 1
            ring["t_back"] = time.perf_counter()  # the round's end, for the ring's duration
            ring["expect"] = None  # it will come back stale
            if ring["back"] + ring["late"] >= warmup + rounds:
                return
        send(float(warmup + ring["back"] + ring["late"]) + 0.5)  # never a value of the warm-up's tokens

    node.create_subscription(Float64, listen, MessageAndInfo(on_token), qos)
    publisher = node.create_publisher(Float64, speak, qos)
    if period is not None:
        node.create_timer(period, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    while publisher.get_subscription_count() < 1:
        spin()
    matched = time.perf_counter()
    # warm-up: one token at a time; one that has not come back in RESEND_S is replaced by a new
    # one (a sample sent while a reader had not yet matched its writer can take a while to arrive)
    replaced = 0
    token = 0.0
    send(token)
    sent = time.perf_counter()
    while ring["back"] + ring["late"] < warmup + rounds:
        spin()
        if ring["back"] == 0 and time.perf_counter() - sent > RESEND_S:
            token -= 1e6  # a fresh value that no stale token can carry
            replaced += 1
            sent = time.perf_counter()
            send(token)
    seconds = ring["t_back"] - ring["t0"]
    publisher.publish(Float64(data=STOP))
    end = time.monotonic() + 2.0
    while not ring.get("stopped") and time.monotonic() < end:  # STOP comes back once both others forwarded it
        spin()
    return {"rounds": rounds, "seconds": seconds, "match_s": matched - start,
            "warmup_s": ring["t0"] - matched, "replaced_tokens": replaced,
            "two_hops_ms": two_hops.summary(), "timed": two_hops.count, "late": ring["late"]}


# --- the parent ---------------------------------------------------------------------------------

def _pick_domain() -> int:
    return random.SystemRandom().randint(1, 200)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _stop_all(procs: list[subprocess.Popen], grace_s: float = 3.0) -> None:
    """SIGTERM whatever still runs, wait, then SIGKILL; reap every process."""
    for p in procs:
        if p.poll() is None:
            try:
                p.send_signal(signal.SIGTERM)
            except ProcessLookupError:
                pass
    end = time.monotonic() + grace_s
    for p in procs:
        try:
            p.wait(timeout=max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _tail(path: Path, lines: int = 5) -> str:
    try:
        text = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return " | ".join(text[-lines:])


def run_ring(rounds: int = 2000, domain_id: int | None = None, *, executor: str = "single",
             warmup: int | None = None, timeout_s: float = 60.0, period: float | None = None) -> RingResult:
    """Start the three processes, time ``rounds`` round trips after a warm-up, stop and reap them.

    With ``period`` (seconds) the rounds are paced, one every ``period``, and the result has each round's two
    hops (``two_hops_ms``); ``timeout_s`` is then allowed on top of the rounds' own ``rounds × period``.

    Raises
    ------
    RingBenchError
        A process failed or the ring did not finish within ``timeout_s``.
    """
    if rounds < 1:
        raise ValueError("rounds must be >= 1")
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}")
    if period is not None and not (math.isfinite(period) and period > 0):
        raise ValueError(f"period must be a positive number of seconds, got {period!r}")
    warmup = max(50, rounds // 10) if warmup is None else warmup
    if warmup < 1:
        raise ValueError("warm-up must be at least one round")
    domain = _pick_domain() if domain_id is None else int(domain_id)
    namespace = f"/ring_{os.getpid()}_{random.SystemRandom().randrange(16**6):06x}"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_STATIC_PEERS", None)
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    deadline = time.time() + timeout_s + (rounds * period if period else 0.0)
    procs: list[subprocess.Popen] = []
    with tempfile.TemporaryDirectory(prefix="ring-bench-") as tmp:
        logs = {role: Path(tmp) / f"{role}.err" for role in ROLES}
        out = Path(tmp) / "plant.out"
        try:
            for role in ("controller", "supervisor", "plant"):
                with open(logs[role], "wb") as err, open(out if role == "plant" else os.devnull, "wb") as so:
                    procs.append(subprocess.Popen(
                        [sys.executable, str(Path(__file__).resolve()), "--role", role, "--namespace", namespace,
                         "--rounds", str(rounds), "--warmup", str(warmup), "--executor", executor,
                         "--deadline", repr(deadline)] + (["--period", repr(period)] if period else []),
                        stdin=subprocess.DEVNULL, stdout=so, stderr=err, env=env, start_new_session=True))
            by_role = dict(zip(("controller", "supervisor", "plant"), procs))
            pids = [p.pid for p in procs]
            while True:
                for role, p in by_role.items():
                    rc = p.poll()
                    if rc not in (None, 0):
                        raise RingBenchError(f"ring {role} (executor {executor}) exited with status {rc}: "
                                             f"{_tail(logs[role]) or 'no output'}")
                if by_role["plant"].poll() == 0:
                    break
                if time.time() > deadline + 2.0:
                    raise RingBenchError(f"ring (executor {executor}) did not finish {rounds} rounds within "
                                         f"{timeout_s:g} s; plant says: {_tail(logs['plant']) or 'nothing'}")
                time.sleep(0.02)
            try:
                report = json.loads(out.read_text().strip().splitlines()[-1])
            except (OSError, ValueError, IndexError):
                raise RingBenchError(f"ring plant (executor {executor}) printed no result: "
                                     f"{_tail(logs['plant']) or 'no output'}") from None
            for p in procs:  # the others end by themselves after forwarding the STOP token
                try:
                    p.wait(timeout=3.0)
                except subprocess.TimeoutExpired:
                    pass
        finally:  # a second Ctrl-C must not cut the cleanup short: it is delivered once all are reaped
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
            try:
                _stop_all(procs)
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    if not (report["seconds"] > 0 and math.isfinite(report["seconds"])):
        raise RingBenchError(f"ring timing is not positive: {report['seconds']!r}")
    return RingResult(rounds, report["seconds"], executor, domain, pids, report["match_s"], report["warmup_s"],
                      report["replaced_tokens"], period, report["two_hops_ms"] if period else None, report["timed"],
                      report["late"])


def ring_rounds_per_s(rounds: int = 2000, domain_id: int | None = None, *, executor: str = "single",
                      timeout_s: float = 60.0) -> float:
    """Round trips per second of the 3-process rclpy ring (see :func:`run_ring`)."""
    return run_ring(rounds, domain_id, executor=executor, timeout_s=timeout_s).rounds_per_s


def describe(r: RingResult) -> str:
    """One line on a ring's result."""
    where = f"matched after {r.match_s:.2f} s, warm-up {r.warmup_s:.2f} s, domain {r.domain_id}"
    if r.period_s is None:
        return f"{r.rounds_per_s:8,.0f} rounds/s  ({r.rounds} rounds in {r.seconds:.3f} s; {where})"
    q = {k: math.nan if v is None else v for k, v in r.two_hops_ms.items()}
    return (f"two hops p50 / p99 / max {q['p50']:.3f} / {q['p99']:.3f} / {q['max']:.3f} ms over "
            f"{r.timed} rounds paced at {r.period_s * 1e3:g} ms, {r.late} late ({where})")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=2000, help="timed round trips (default %(default)s)")
    parser.add_argument("--executor", choices=EXECUTORS + ("both",), default="single",
                        help="rclpy executor in every process (default %(default)s); 'both' alternates the two, "
                             "three rings each, and prints the ratio")
    parser.add_argument("--repeats", type=int, default=None,
                        help="rings per executor (default 1, or 3 with --executor both)")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: a random one in 1..200)")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per ring before giving up (default 60)")
    parser.add_argument("--period", type=float, default=None, metavar="S",
                        help="pace the ring: one round every S seconds after the warm-up, and report each round's "
                             "two hops (default: unpaced, the next round as the last comes back)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    # internal: the three processes
    parser.add_argument("--role", choices=ROLES, help=argparse.SUPPRESS)
    parser.add_argument("--namespace", help=argparse.SUPPRESS)
    parser.add_argument("--warmup", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--deadline", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role is not None:
        try:
            return _node_main(args.role, args.namespace, args.rounds, args.warmup, args.executor, args.deadline,
                              args.period)
        except Exception as exc:  # one line, no traceback
            print(f"ring {args.role}: {type(exc).__name__}: {exc}", file=sys.stderr)
            return 1
    if args.rounds < 1:
        parser.error("--rounds must be >= 1")
    if args.period is not None and not (math.isfinite(args.period) and args.period > 0):
        parser.error(f"--period must be a positive number of seconds, got {args.period!r}")
    kinds = list(EXECUTORS) if args.executor == "both" else [args.executor]
    repeats = args.repeats if args.repeats is not None else (3 if args.executor == "both" else 1)
    if repeats < 1:
        parser.error("--repeats must be >= 1")

    def on_signal(signum, _frame):
        raise KeyboardInterrupt(signum)

    for signum in (signal.SIGINT, signal.SIGTERM):  # SIGINT too: one inherited ignored (`cmd &`) must still stop it
        signal.signal(signum, on_signal)
    results: dict[str, list[RingResult]] = {k: [] for k in kinds}
    if args.period is not None and not args.json:
        print(f"ring_bench: {repeats * len(kinds)} ring(s) of {args.rounds:,} rounds paced at {args.period * 1e3:g} ms: "
              f"about {repeats * len(kinds) * args.rounds * args.period:.0f} s", file=sys.stderr, flush=True)
    try:
        for _ in range(repeats):
            for kind in kinds:
                r = run_ring(args.rounds, args.domain_id, executor=kind, timeout_s=args.timeout, period=args.period)
                results[kind].append(r)
                if not args.json:
                    print(f"{kind:>6}: {describe(r)}", flush=True)
    except KeyboardInterrupt as exc:
        signum = exc.args[0] if exc.args else signal.SIGINT
        print("ring_bench: interrupted; processes stopped", file=sys.stderr)
        return 128 + int(signum)
    except RingBenchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    summary = {k: [r.rounds_per_s for r in v] for k, v in results.items()}
    if args.json:
        paced = {"period_s": args.period,
                 "two_hops_ms": {k: [r.two_hops_ms for r in v] for k, v in results.items()},
                 "late": {k: [r.late for r in v] for k, v in results.items()}} if args.period else {}
        print(json.dumps({"rounds": args.rounds, "rounds_per_s": summary} | paced))
    elif len(kinds) == 2:
        med = {k: sorted(v)[len(v) // 2] for k, v in summary.items()}
        print(f"median: single {med['single']:,.0f}, events {med['events']:,.0f} rounds/s; "
              f"events / single = {med['events'] / med['single']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
