"""The plant node: the simulated two-cart plant of the scenario, stepping the loop.

Publishes ``/clock`` (sim time k·Ts, just before y(k)), ``y`` (one per step)
and ``y_history`` (once, before step 0: the sensor's record y(-1..-n));
subscribes to ``u``.
Lock-step: step k+1 starts only when u(k) has arrived. Real-time: a wall-clock
tick every Ts applies u(k-1) if it has arrived, else holds the last input and
counts a deadline miss. The run report (misses, y(k)→u(k) latency) is written
to ``report_path``. A non-finite u is rejected and the last input held.
"""
from __future__ import annotations

import time

import numpy as np

from multiamc_core.config import load_config
from multiamc_core.simulation import make_plant
from multiamc_transport import CLOCK, FLOAT64, FLOAT64_ARRAY, create_node
from multiamc_transport.runtime import (InputGuard, RunFailure, graph_subscribers, run_node, wait_for_subscribers,
                                        write_report)


class PlantNode:
    """Adapter between a one-run :class:`~multiamc_core.plant.SimulatedPlant` and the topics."""

    def __init__(self, config, node, runtime: dict):
        self.config = config
        self.node = node
        self.runtime = runtime
        self.plant = make_plant(config, [config.theta], [config.case], [config.seed])
        depth = runtime["depth"]
        self.pub_y = node.create_publisher(FLOAT64, "y", depth)
        self.pub_history = node.create_publisher(FLOAT64_ARRAY, "y_history", depth)
        self.pub_clock = node.create_publisher(CLOCK, "/clock", depth)
        self.inputs: list[tuple[float, float]] = []  # (u(k), arrival time), k = index
        node.create_subscription(FLOAT64, "u", self._on_u, depth)
        self.sent_at: list[float] = []
        self.guard = InputGuard("plant")
        self.applied = 0.0  # the input last applied (held when u is late or rejected)

    def _apply(self, k: int) -> None:
        """Apply u(k) if it is usable, else hold the last input."""
        value = self.inputs[k][0]
        if self.guard.accept("u", k, value):
            self.applied = value
        self.plant.actuate(np.array([self.applied]))

    def _on_u(self, value: float) -> None:
        self.inputs.append((value, time.perf_counter()))

    def expected_subscribers(self) -> list:
        rec, scheme = self.runtime["with_recorder"], self.config.scheme
        return [(self.pub_y, graph_subscribers("y", scheme, rec)),
                (self.pub_history, graph_subscribers("y_history", scheme, rec)),
                (self.pub_clock, graph_subscribers("/clock", scheme, rec))]

    def _publish_step(self, k: int) -> None:
        self.pub_clock.publish(int(round(k * self.config.sample_time * 1e9)))
        y = float(self.plant.measure()[0])
        self.sent_at.append(time.perf_counter())
        self.pub_y.publish(float("nan") if k == self.runtime["inject_fault_at"] else y)  # test facility

    def run(self, shutdown) -> dict:
        """Run the scenario's steps; return the run report."""
        cfg, rt = self.config, self.runtime
        wait_for_subscribers(self.node, self.expected_subscribers(), rt["match_timeout"], shutdown)
        # Matching is seen by the writer first; data sent before a reader has matched the writer
        # would only arrive with the next reliable heartbeat (~100 ms later).
        settle = time.monotonic() + rt["settle_time"]
        while (left := settle - time.monotonic()) > 0:
            self.node.spin_once(left)
        self.pub_history.publish(self.plant.past_outputs[0])
        steps, misses = cfg.steps, 0
        started = time.perf_counter()
        if rt["mode"] == "lockstep":
            for k in range(steps):
                self._publish_step(k)
                deadline = time.monotonic() + rt["step_timeout"]
                while len(self.inputs) <= k:
                    if shutdown.requested:
                        raise KeyboardInterrupt
                    if time.monotonic() > deadline:
                        raise RunFailure(f"no u for step {k} within {rt['step_timeout']:g} s")
                    self.node.spin_once(rt["step_timeout"])
                self._apply(k)
        else:
            ts = cfg.sample_time
            for k in range(steps):
                tick = started + k * ts
                while (now := time.perf_counter()) < tick:
                    self.node.spin_once(tick - now)
                    if shutdown.requested:
                        raise KeyboardInterrupt
                self.node.spin_once(0.0)
                if k > 0:
                    if len(self.inputs) >= k:
                        self._apply(k - 1)
                    else:
                        misses += 1  # u(k-1) is late: hold the last input
                        self.plant.actuate(np.array([self.applied]))
                self._publish_step(k)
            final = time.perf_counter() + ts
            while len(self.inputs) < steps and time.perf_counter() < final:
                self.node.spin_once(max(0.0, final - time.perf_counter()))
        wall = time.perf_counter() - started
        latencies = [self.inputs[k][1] - self.sent_at[k] for k in range(min(len(self.inputs), steps))]
        return dict(report(rt["mode"], steps, misses, wall, latencies), rejected=dict(self.guard.rejected))


def report(mode: str, steps: int, misses: int, wall: float, latencies: list[float]) -> dict:
    """The plant's run report: counts, wall time, y(k)→u(k) latency percentiles (ms)."""
    lat = np.array(latencies) * 1e3
    pct = {f"p{q}": float(np.percentile(lat, q)) for q in (50, 90, 99)} if lat.size else {}
    return {"mode": mode, "steps": steps, "deadline_misses": misses, "wall_s": wall,
            "steps_per_s": steps / wall if wall > 0 else None,
            "latency_ms": {**pct, "max": float(lat.max()) if lat.size else None}, "latencies_ms": lat.tolist()}


def _main(args, shutdown) -> int:
    config = load_config(args.params_file, args.overrides)
    with create_node(args.name or "plant", args.namespace) as node:
        result = PlantNode(config, node, args.runtime).run(shutdown)
    write_report(args.runtime["report_path"], result)
    print(f"[plant] {result['steps']} steps, {result['deadline_misses']} deadline misses, "
          f"{result['wall_s']:.2f} s", flush=True)
    return 0


def main(argv=None) -> int:
    """Console entry point ``plant_node``."""
    return run_node("plant", _main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
