"""A node's ROS parameters: the scenario's fields (from the params file) and the process parameters.

Every field of the shared section ``/**`` and of the node's own section
``/**/<node>`` of the scenario file reaches the node as a ROS parameter
(``--params-file``, ``-p name:=value``). They are declared read-only, with a
description, and validated by the core's configuration rules, so an invalid
value gives the same error, naming the field, as the in-process tools.

A ``-p`` value always wins, as a user expects: rcl lets a params file's node
section beat it and drops a ``-p`` value whose type differs from the file's,
so the node reads its command line's ``-p`` items itself
(:func:`command_line_parameters`) and validates those values; a wrong type is
refused, naming the parameter, never silently replaced by the file's value.
"""
from __future__ import annotations

import array

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter

from multiamc_core.config import Config, ConfigError, describe_field, parse_sections, split_parameters, yaml_value

from .executors import EXECUTORS
from .scheduling import valid_priority
from .strangers import DISCOVERY_S

#: Process parameters (not scenario fields): default and description.
PROCESS_PARAMETERS = {
    "mode": ("lockstep", "lockstep: the plant steps once u(k) has arrived, the nodes run on sim time from "
                         "/clock; realtime: the plant steps on a wall-clock timer every Ts"),
    "with_recorder": (False, "a recorder subscribes to every topic: wait for it too before the first step"),
    "report_path": ("", "file the node writes its run report to (JSON) when it exits; empty: none"),
    "match_timeout": (15.0, "seconds to wait for every publisher's expected subscribers"),
    "step_timeout": (10.0, "seconds the lock-step plant waits for u(k) before it gives up"),
    "settle_time": (0.3, "seconds a participant's reader must have been there before the plant's first sample, "
                        "so that its readers have matched the plant's writers too (counted from the first of "
                        "each participant's readers)"),
    "discovery_wait": (DISCOVERY_S, "seconds after its start before the plant looks for strangers on the "
                                    "graph's topics, so that peers already running are discovered (0: an "
                                    "orchestrator has looked)"),
    "command_wait": (0.5, "real-time controller: fraction of Ts (0 < it < 1) to wait for β(k) after y(k), then "
                          "hold the last β"),
    "rt_priority": (50, "real-time mode: SCHED_FIFO priority (1-99) of every thread of the node where the system "
                        "permits it (root, or `ulimit -r` at least this), else normal scheduling and a warning; "
                        "0: normal scheduling. Lock-step ignores it"),
    "executor": ("events", "what spins the node: events (rclpy's EventsExecutor, about 3x less CPU per "
                           "callback) or single (the SingleThreadedExecutor)"),
    "inject_fault_at": (-1, "test facility: the step at which the node publishes a bad value (-1: never)"),
    "resume": (False, "supervisor restarted mid-run: take its steps and filter history from the live signals"),
}
MODES = ("lockstep", "realtime")
#: Declared by rclpy itself.
_RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")


class UsageError(ValueError):
    """A process parameter with a wrong type or value."""


def command_line_parameters(argv, node_name: str) -> dict:
    """The ``-p NAME:=VALUE`` items of the ROS arguments in ``argv`` meant for ``node_name`` (plain or
    ``node:NAME``), the last of each name, each VALUE read as YAML (rcl's syntax, as the files are read)."""
    values, ros, tokens = {}, False, iter(argv)
    for token in tokens:
        if token in ("--ros-args", "--"):
            ros = token == "--ros-args"
        elif ros and token in ("-p", "--param"):
            name, sep, text = next(tokens, "").partition(":=")
            target, colon, field = name.rpartition(":")
            if sep and (not colon or target.strip("/").split("/")[-1] == node_name):
                values[field] = yaml_value(text)
    return values


def process_parameters(node, given: dict) -> dict:
    """Declare (or describe, if given) the process parameters and return their values (``given``: the
    command line's ``-p`` values, which win)."""
    values = {}
    for name, (default, description) in PROCESS_PARAMETERS.items():
        if node.has_parameter(name):
            value = _plain(given.get(name, node.get_parameter(name).value))
            kind = type(default)
            if kind is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
                raise UsageError(f"parameter {name}: expected {kind.__name__}, got {value!r}")
            _describe(node, name, description)
        else:
            node.declare_parameter(name, default, ParameterDescriptor(description=description, read_only=True))
            value = default
        values[name] = value
    if values["mode"] not in MODES:
        raise UsageError(f"parameter mode: must be one of {', '.join(MODES)}, got {values['mode']!r}")
    if values["executor"] not in EXECUTORS:
        raise UsageError(f"parameter executor: must be one of {', '.join(EXECUTORS)}, got {values['executor']!r}")
    if not valid_priority(values["rt_priority"]):
        raise UsageError(f"parameter rt_priority: must be 0 (normal scheduling) or a SCHED_FIFO priority 1-99, "
                         f"got {values['rt_priority']!r}")
    for name in ("match_timeout", "step_timeout", "command_wait"):
        if not values[name] > 0:
            raise UsageError(f"parameter {name}: must be > 0, got {values[name]!r}")
    if not values["command_wait"] < 1:
        raise UsageError(f"parameter command_wait: must be a fraction of Ts below 1 (the controller's u(k) is due "
                         f"before the plant's next sample), got {values['command_wait']!r}")
    for name in ("settle_time", "discovery_wait"):
        if not values[name] >= 0:
            raise UsageError(f"parameter {name}: must be >= 0, got {values[name]!r}")
    return values


def scenario_configuration(node, role: str, given: dict) -> Config:
    """Validate the node's scenario parameters (the shared ones and ``role``'s own; ``given``: the command
    line's ``-p`` values, which win) into a Config.

    Raises
    ------
    ConfigError
        Naming the parameter and the rule it breaks.
    """
    fields = {}
    for name, parameter in node.get_parameters_by_prefix("").items():
        if name in PROCESS_PARAMETERS or name in _RCLPY_PARAMETERS:
            continue
        fields[name] = _plain(given.get(name, parameter.value))
        _describe(node, name, describe_field(name))
    fields.update({n: v for n, v in given.items() if n not in PROCESS_PARAMETERS and n not in _RCLPY_PARAMETERS})
    source = f"parameters of {node.get_fully_qualified_name()}"
    if not fields:
        raise ConfigError(source, "(all)", "no scenario parameters: start the node with --params-file FILE")
    return parse_sections(split_parameters(fields, role), source, node=role)


def use_sim_time(node, enabled: bool) -> None:
    """Run the node's clock on /clock (lock-step) or on the system clock, for the whole run: a later change
    (``ros2 param set ... use_sim_time``) is refused, saying why."""
    node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, enabled)])
    mode = "lock-step" if enabled else "real-time"

    def refuse(parameters):
        from rcl_interfaces.msg import SetParametersResult
        if any(p.name == "use_sim_time" for p in parameters):
            return SetParametersResult(successful=False, reason=f"use_sim_time is {str(enabled).lower()} for the "
                                       f"whole of this {mode} run; it cannot change while the node runs")
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(refuse)


def _describe(node, name: str, description: str) -> None:
    """Make a parameter declared from the overrides read-only, with its description."""
    node.set_descriptor(name, ParameterDescriptor(name=name, type=node.get_parameter(name).type_.value,
                                                  description=description, read_only=True))


def _plain(value):
    """A parameter value as the configuration reads it (arrays as lists)."""
    return list(value) if isinstance(value, (array.array, tuple, list)) else value
