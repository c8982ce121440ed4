"""What every node process shares: ROS 2 command-line arguments, shutdown, match waiting.

A node is started as ``<exe> --ros-args --params-file FILE [-p name:=value]...
[-r __ns:=/ns] [-r __node:=name]``, exactly as ``ros2 run`` passes them.
Parameters named in :data:`RUNTIME_PARAMETERS` tune the process; every other
``-p`` overrides a field of the scenario file (e.g. ``scenario.theta:=0.5``).
"""
from __future__ import annotations

import math
import signal
import sys
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Callable

import yaml

#: Process parameters (not scenario fields), with their defaults.
RUNTIME_PARAMETERS = {
    "mode": "lockstep",          # lockstep | realtime
    "with_recorder": False,      # one more subscriber to wait for on every topic
    "report_path": "",           # plant: where to write its run report (JSON)
    "match_timeout": 15.0,       # s to wait for the expected subscribers
    "step_timeout": 10.0,        # s the lock-step plant waits for u(k)
    "depth": 1000,               # keep-last depth of every loop topic
    "settle_time": 0.3,          # s the plant waits after matching, so readers have matched it too
    "command_wait": 0.5,         # fraction of Ts the real-time controller waits for β(k) after y(k), then holds β
    "inject_fault_at": -1,       # test facility: step at which the node publishes a bad value (-1: never)
    "resume": False,             # supervisor restarted mid-run: start from the live signals, steps from /clock
}
MODES = ("lockstep", "realtime")


class UsageError(ValueError):
    """Bad command-line arguments."""


class RunFailure(RuntimeError):
    """The run cannot go on (e.g. an input stopped arriving)."""


class MatchTimeout(RuntimeError):
    """A publisher did not match its expected subscribers in time."""

    def __init__(self, topic: str, matched: int, expected: int, timeout: float):
        super().__init__(f"topic {topic}: {matched} of {expected} expected subscribers matched within {timeout:g} s")
        self.topic = topic


@dataclass
class NodeArguments:
    """Parsed ROS 2 arguments of one node process."""

    params_file: str
    namespace: str = ""
    name: str | None = None
    runtime: dict = field(default_factory=lambda: dict(RUNTIME_PARAMETERS))
    overrides: dict = field(default_factory=dict)


def parse_ros_args(argv: list[str]) -> NodeArguments:
    """Parse ``--ros-args`` (``--params-file``, ``-p name:=value``, ``-r __ns:=``/``__node:=``)."""
    if "--ros-args" not in argv:
        raise UsageError("usage: <node> --ros-args --params-file FILE [-p name:=value ...] [-r __ns:=/ns]")
    args = argv[argv.index("--ros-args") + 1:]
    params_file, namespace, name = None, "", None
    runtime, overrides = dict(RUNTIME_PARAMETERS), {}
    i = 0
    while i < len(args):
        flag = args[i]
        if flag == "--ros-args":
            i += 1
            continue
        if flag == "--" or i + 1 >= len(args):
            raise UsageError(f"unexpected argument {flag!r}")
        value = args[i + 1]
        if flag == "--params-file":
            params_file = value
        elif flag in ("-p", "--param"):
            key, sep, text = value.partition(":=")
            if not sep or not key:
                raise UsageError(f"-p expects name:=value, got {value!r}")
            parsed = yaml.safe_load(text) if text else ""
            if key in runtime:
                expected = type(RUNTIME_PARAMETERS[key])
                if expected is float and isinstance(parsed, int) and not isinstance(parsed, bool):
                    parsed = float(parsed)
                if not isinstance(parsed, expected) or (expected is int and isinstance(parsed, bool)):
                    raise UsageError(f"parameter {key}: expected {expected.__name__}, got {text!r}")
                runtime[key] = parsed
            else:
                overrides[key] = parsed
        elif flag in ("-r", "--remap"):
            key, sep, target = value.partition(":=")
            if key == "__ns":
                namespace = target
            elif key == "__node":
                name = target
            else:
                raise UsageError(f"only __ns and __node remappings are supported, got {value!r}")
        else:
            raise UsageError(f"unexpected argument {flag!r}")
        i += 2
    if params_file is None:
        raise UsageError("--params-file FILE is required (the scenario YAML)")
    if runtime["mode"] not in MODES:
        raise UsageError(f"parameter mode: must be one of {', '.join(MODES)}, got {runtime['mode']!r}")
    return NodeArguments(params_file, namespace, name, runtime, overrides)


class Shutdown:
    """Set by SIGINT or SIGTERM; nodes poll it between samples."""

    def __init__(self):
        self.requested = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        self.requested = True


def wait_for_subscribers(node, expected: list, timeout: float, shutdown: Shutdown) -> None:
    """Spin until each (publisher, count) has at least ``count`` matched subscriptions.

    Incoming samples are delivered to their callbacks meanwhile (and queued
    there), so nothing is lost while waiting.
    """
    deadline = time.monotonic() + timeout
    for publisher, count in expected:
        while publisher.matched_count() < count:
            if shutdown.requested:
                raise KeyboardInterrupt
            if time.monotonic() > deadline:
                raise MatchTimeout(publisher.topic, publisher.matched_count(), count, timeout)
            node.spin_once(0.01)


def run_node(name: str, body: Callable[[NodeArguments, Shutdown], int], argv: list[str] | None = None) -> int:
    """Run a node's ``body`` with its parsed arguments; turn known failures into messages and exit codes.

    Exit codes: 0 done, 1 run failure, 2 bad arguments or configuration, 3 a
    topic did not match, 130 interrupted before it started.
    """
    from multiamc_core.config import ConfigError
    argv = sys.argv if argv is None else argv
    try:
        args = parse_ros_args(argv)
        return body(args, Shutdown())
    except (UsageError, ConfigError) as exc:
        print(f"[{name}] error: {exc}", file=sys.stderr)
        return 2
    except MatchTimeout as exc:
        print(f"[{name}] error: {exc}", file=sys.stderr)
        return 3
    except RunFailure as exc:
        print(f"[{name}] error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


class InputGuard:
    """Rejects non-finite or wrong-length inputs before they reach any state.

    Each rejection is counted per topic; the first of a burst (consecutive
    rejections on one topic) is logged with the topic and step, and the end of
    a burst says how many were rejected. The node then goes on with its last
    good value.
    """

    def __init__(self, node_name: str, log: Callable[[str], None] | None = None):
        self.node_name = node_name
        self.rejected: Counter = Counter()
        self._burst: dict[str, int] = {}
        self._log = log or (lambda text: print(text, file=sys.stderr, flush=True))

    def accept(self, topic: str, step: int, value, length: int | None = None) -> bool:
        """True if ``value`` (a float or a sequence of ``length`` floats) is usable."""
        values = [value] if length is None else list(value)
        reason = None
        if length is not None and len(values) != length:
            reason = f"{len(values)} values, expected {length}"
        elif not all(isinstance(v, float) and math.isfinite(v) for v in values):
            reason = "non-finite value"
        if reason is None:
            count = self._burst.pop(topic, 0)
            if count:
                self._log(f"[{self.node_name}] {topic}: good again at step {step} after {count} rejected")
            return True
        self.rejected[topic] += 1
        if topic not in self._burst:
            self._log(f"[{self.node_name}] rejected {topic} at step {step}: {reason}; using the last good value")
        self._burst[topic] = self._burst.get(topic, 0) + 1
        return False


class CommandSteps:
    """Places the supervisor's commands (β or θσ) at their steps, using its ``diagnostics``.

    The supervisor publishes diagnostics(k) = [k, ...] before the commands of
    step k, so the n-th command after a diagnostics message belongs to it; a
    command that overtakes its diagnostics waits for it. A step that does not
    follow the previous one announces a new supervisor (a restart): what the
    old one left unpaired is dropped.
    """

    def __init__(self):
        self._steps: deque = deque()     # diagnostics steps still waiting for their command
        self._unplaced: deque = deque()  # commands that came before their diagnostics
        self._last: int | None = None

    def on_diagnostics(self, k: int) -> list[tuple[int, object]]:
        """Note diagnostics(k); return the commands it places, as (step, command)."""
        if self._last is not None and k != self._last + 1:
            self._steps.clear()
            self._unplaced.clear()
        self._last = k
        if self._unplaced:
            return [(k, self._unplaced.popleft())]
        self._steps.append(k)
        return []

    def on_command(self, command) -> list[tuple[int, object]]:
        """Note a command; return it with its step once that is known."""
        if self._steps:
            return [(self._steps.popleft(), command)]
        self._unplaced.append(command)
        return []


def write_report(path: str, report: dict) -> None:
    """Write a node's run report (JSON) if a path was given."""
    if path:
        import json
        with open(path, "w") as f:
            json.dump(report, f)


def graph_subscribers(topic: str, scheme: str, with_recorder: bool) -> int:
    """How many subscriptions a topic of the multiamc graph has (SPEC §2.1)."""
    readers = {
        "y": 2,                                   # supervisor, controller
        "y_history": 1,                           # supervisor
        "u": 2,                                   # plant, supervisor
        "beta": 1 if scheme != "appc" else 0,     # controller (mixing schemes)
        "theta_sigma": 1 if scheme == "appc" else 0,  # controller (APPC)
        "diagnostics": 1,                         # controller (places the commands at their steps)
        "/clock": 1,                              # supervisor (a restarted one takes its steps from it)
        "y_ref": 0,
    }[topic]
    return readers + int(with_recorder)
