"""What every node process shares: ROS 2 command-line arguments, shutdown, match waiting.

A node is started as ``<exe> --ros-args --params-file FILE [-p name:=value]...
[-r __ns:=/ns] [-r __node:=name]``, exactly as ``ros2 run`` passes them.
Parameters named in :data:`RUNTIME_PARAMETERS` tune the process; every other
``-p`` overrides a field of the scenario file (e.g. ``scenario.theta:=0.5``).
"""
from __future__ import annotations

import signal
import sys
import time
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


def graph_subscribers(topic: str, scheme: str, with_recorder: bool) -> int:
    """How many subscriptions a topic of the multiamc graph has (SPEC §2.1)."""
    readers = {
        "y": 2,                                   # supervisor, controller
        "y_history": 1,                           # supervisor
        "u": 2,                                   # plant, supervisor
        "beta": 1 if scheme != "appc" else 0,     # controller (mixing schemes)
        "theta_sigma": 1 if scheme == "appc" else 0,  # controller (APPC)
        "y_ref": 0, "diagnostics": 0, "/clock": 0,
    }[topic]
    return readers + int(with_recorder)
