"""The controller node: the mixing multicontroller (Multi-AMC, AMC) or APPC.

Subscribes to ``y`` and to the supervisor's command — ``beta`` for the mixing
schemes, ``theta_sigma`` for APPC; pairs y(k) with the command of step k
(the k-th message of each topic) and publishes ``u`` = u(k) and
``y_ref`` = y_m(k).
"""
from __future__ import annotations

from collections import deque

import numpy as np

from multiamc_core.config import load_config
from multiamc_core.reference import square_wave
from multiamc_core.schemes import build_controller
from multiamc_transport import FLOAT64, FLOAT64_ARRAY, create_node
from multiamc_transport.runtime import graph_subscribers, run_node, wait_for_subscribers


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
        self.outputs: deque = deque()
        self.commands: deque = deque()
        self.step = 0
        self.reference = square_wave(config.steps, config.sample_time, config.reference_low,
                                     config.reference_high, config.reference_period)
        node.create_subscription(FLOAT64, "y", self.outputs.append, depth)
        kind = FLOAT64_ARRAY if self.controller.command == "beta" else FLOAT64
        node.create_subscription(kind, self.controller.command, self.commands.append, depth)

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

    def process_ready_steps(self) -> None:
        """Compute u(k) for every step whose y(k) and command(k) have both arrived."""
        while self.outputs and self.commands:
            y, command = self.outputs.popleft(), self.commands.popleft()
            ref = self.y_ref(self.step)
            u = self.controller.step(np.array([y - ref]), np.asarray(command, dtype=float)[None])
            self.pub_u.publish(float(u[0]))
            self.pub_ref.publish(ref)
            self.step += 1

    def run(self, shutdown) -> None:
        wait_for_subscribers(self.node, self.expected_subscribers(), self.runtime["match_timeout"], shutdown)
        while not shutdown.requested:
            self.process_ready_steps()
            self.node.spin_once(0.1)


def _main(args, shutdown) -> int:
    config = load_config(args.params_file, args.overrides)
    with create_node(args.name or "controller", args.namespace) as node:
        ControllerNode(config, node, args.runtime).run(shutdown)
    return 0


def main(argv=None) -> int:
    """Console entry point ``controller_node``."""
    return run_node("controller", _main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
