"""The controller node: the mixing multicontroller (Multi-AMC, AMC) or APPC.

Subscribes to ``y`` and to the supervisor's command — ``beta`` for the mixing
schemes, ``theta_sigma`` for APPC — and its ``diagnostics``, which place each
command at its step k (see :class:`~multiamc_transport.runtime.CommandSteps`);
pairs y(k) (the k-th message of ``y``) with the command of step k and
publishes ``u`` = u(k) and ``y_ref`` = y_m(k). A non-finite y or a non-finite or wrong-length command is
rejected and the last good one used. In real-time mode a command that has not
come ``command_wait``·Ts after y(k) is replaced by the last one (and dropped
when it comes late), so the loop stays closed without the supervisor.
"""
from __future__ import annotations

import math
import time
from collections import deque

import numpy as np

from multiamc_core.config import load_config
from multiamc_core.reference import square_wave
from multiamc_core.schemes import build_controller, initial_command
from multiamc_transport import FLOAT64, FLOAT64_ARRAY, create_node
from multiamc_transport.runtime import (CommandSteps, InputGuard, graph_subscribers, run_node, wait_for_subscribers,
                                        write_report)


class ControllerNode:
    """Adapter between a one-run controller of :mod:`multiamc_core.multicontroller` and the topics."""

    def __init__(self, config, node, runtime: dict):
        self.config = config
        self.node = node
        self.runtime = runtime
        self.controller = build_controller(config, config.scheme, 1)
        self.controller.reset()
        depth = runtime["depth"]
        self.pub_u = node.create_publisher(FLOAT64, "u", depth)
        self.pub_ref = node.create_publisher(FLOAT64, "y_ref", depth)
        self.outputs: deque = deque()  # (y, arrival time)
        self.commands: deque = deque()  # (step, command), in step order
        self.placement = CommandSteps()
        self.step = 0
        self.guard = InputGuard("controller")
        self.last_y = None
        self.last_command = initial_command(config, config.scheme)
        self.command_length = None if self.controller.command == "theta_sigma" else config.bank.size
        self.held_commands = 0
        self.command_timeout = runtime["command_wait"] * config.sample_time  # s
        self.reference = square_wave(config.steps, config.sample_time, config.reference_low,
                                     config.reference_high, config.reference_period)
        node.create_subscription(FLOAT64, "y", lambda y: self.outputs.append((y, time.monotonic())), depth)
        kind = FLOAT64_ARRAY if self.controller.command == "beta" else FLOAT64
        node.create_subscription(kind, self.controller.command,
                                 lambda c: self.commands.extend(self.placement.on_command(c)), depth)
        node.create_subscription(FLOAT64_ARRAY, "diagnostics", self._on_diagnostics, depth)

    def _on_diagnostics(self, diagnostics) -> None:
        if diagnostics and math.isfinite(diagnostics[0]):
            self.commands.extend(self.placement.on_diagnostics(int(diagnostics[0])))

    def expected_subscribers(self) -> list:
        rec, scheme = self.runtime["with_recorder"], self.config.scheme
        return [(self.pub_u, graph_subscribers("u", scheme, rec)),
                (self.pub_ref, graph_subscribers("y_ref", scheme, rec))]

    def y_ref(self, k: int) -> float:
        """y_m(k), also past the scenario's duration."""
        if k >= self.reference.size:
            cfg = self.config
            self.reference = square_wave(2 * k + 1, cfg.sample_time, cfg.reference_low, cfg.reference_high,
                                         cfg.reference_period)
        return float(self.reference[k])

    def _command_for_step(self, arrived: float):
        """The command of this step, the last good one if it is rejected or (real-time) late; None: wait."""
        while self.commands and self.commands[0][0] < self.step:
            self.commands.popleft()  # came after its step was already served
        if self.commands and self.commands[0][0] == self.step:
            _, command = self.commands.popleft()
            if self.guard.accept(self.controller.command, self.step, command, self.command_length):
                self.last_command = command
            return self.last_command
        if self.runtime["mode"] == "realtime" and time.monotonic() - arrived > self.command_timeout:
            self.held_commands += 1
            return self.last_command
        return None

    def process_ready_steps(self) -> None:
        """Compute u(k) for every step whose y(k) and command(k) are there."""
        while self.outputs:
            y, arrived = self.outputs[0]
            command = self._command_for_step(arrived)
            if command is None:
                return
            self.outputs.popleft()
            if self.guard.accept("y", self.step, y):
                self.last_y = y
            ref = self.y_ref(self.step)
            y_used = ref if self.last_y is None else self.last_y
            u = self.controller.step(np.array([y_used - ref]), np.asarray(command, dtype=float)[None])
            fault = self.step == self.runtime["inject_fault_at"]  # test facility: a NaN u
            self.pub_u.publish(float("nan") if fault else float(u[0]))
            self.pub_ref.publish(ref)
            self.step += 1

    def run(self, shutdown) -> None:
        wait_for_subscribers(self.node, self.expected_subscribers(), self.runtime["match_timeout"], shutdown)
        timeout = self.command_timeout / 2 if self.runtime["mode"] == "realtime" else 0.1
        while not shutdown.requested:
            self.process_ready_steps()
            self.node.spin_once(timeout)


def _main(args, shutdown) -> int:
    config = load_config(args.params_file, args.overrides)
    with create_node(args.name or "controller", args.namespace) as node:
        ctrl = ControllerNode(config, node, args.runtime)
        try:
            ctrl.run(shutdown)
        finally:
            write_report(args.runtime["report_path"], {"steps": ctrl.step, "rejected": dict(ctrl.guard.rejected),
                                                       "held_commands": ctrl.held_commands})
    return 0


def main(argv=None) -> int:
    """Console entry point ``controller_node``."""
    return run_node("controller", _main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
