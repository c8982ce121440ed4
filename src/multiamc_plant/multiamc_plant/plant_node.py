"""The plant node: the scenario's simulated plant, stepping the loop.

Publishes ``y`` (one sample per step), ``y_history`` (once, before step 0:
y(-1..-n)) and, in lock-step, ``/clock`` (sim time k·Ts, just after y(k): nothing in
the loop waits for it);
subscribes to ``u``. Lock-step: step k+1 starts when u(k) has arrived.
Real-time: a wall-clock tick every Ts applies u(k-1) if it has arrived, else
holds the last input and counts a deadline miss. Before step 0 it checks
that nobody outside the graph publishes on the graph's topics. A non-finite
u is rejected and the last input held.
"""
from __future__ import annotations

import time

import numpy as np
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray

from multiamc_core.simulation import make_plant
from multiamc_graph.node import GraphNode, RunFailure, main as graph_main
from multiamc_graph.latency import LatencyStats
from multiamc_graph.steps import SequenceSteps
from multiamc_graph.strangers import StrangerCheck, StrangerFound

LATE_WINDOW = 1_000  # steps: a u(k) later than this is neither applied nor measured (memory stays bounded)


class PlantNode(GraphNode):
    """Adapter between a one-run :class:`~multiamc_core.plant.SimulatedPlant` and the topics."""

    ROLE = "plant"

    def __init__(self, argv=()):
        super().__init__(argv)
        self.created = time.monotonic()  # with the node, its DDS participant: the stranger check waits from here
        cfg = self.config
        self.plant = make_plant(cfg, [cfg.theta], [cfg.case], [cfg.seed])
        self.ts_ns = round(cfg.sample_time * 1e9)
        pubs = {"y": self.publisher("y"), "y_history": self.publisher("y_history")}
        if self.lockstep:
            pubs["/clock"] = self.publisher("/clock")
        self.pubs = pubs
        self.u_steps = SequenceSteps("u")
        self.subscription("u", self._on_u)
        self.inputs: dict[int, float] = {}  # step -> u(k), until it is applied
        # step -> when y(k) was published (perf_counter, time_ns), until its u(k) comes
        self.sent_at: dict[int, tuple[float, int]] = {}
        self.latency = LatencyStats()  # y(k) published -> u(k) here: three deliveries (y, β, u)
        self.path_latency = LatencyStats()  # y(k) published -> u(k) published (its source timestamp): y, β
        self.applied = 0.0  # the input last applied (held when u is late or rejected)
        self.next_step = 0  # the step whose y is published next
        self.misses = 0
        self.started = self.ended = None
        self.step_timer = None
        self.when_matched(self.expected_subscribers(pubs), self._check_strangers, self.runtime["settle_time"])

    # -- start-up -------------------------------------------------------------------------------------
    def _check_strangers(self) -> None:
        """Every reader has matched the writers (:mod:`multiamc_graph.settle`): check that no stranger publishes
        on the graph's topics (:mod:`multiamc_graph.strangers`); then start."""
        check = StrangerCheck(self, self.get_namespace(), self.config.scheme, self.runtime["mode"],
                              self.resolve_topic_name, self.created, self.runtime["discovery_wait"])

        def start() -> bool:
            try:
                if not check.passed():
                    return False
            except StrangerFound as exc:
                raise RunFailure(str(exc)) from None
            self._start()
            return True
        if not start():
            self.poll_until(0.01, start)

    def _start(self) -> None:
        """y_history, then y(0) at once; the log line after them (a process's first one took 30-40 ms here)."""
        self.pubs["y_history"].publish(Float64MultiArray(data=self.plant.past_outputs[0].tolist()))
        self.started = time.perf_counter()
        if self.lockstep:
            self._publish_step()
            self.step_timer = self.wall_timer(self.runtime["step_timeout"], self._timed_out)
        else:
            self._tick()
            self.wall_timer(self.config.sample_time, self._tick)
        self.get_logger().info(f"running {self.config.steps} steps ({self.runtime['mode']})")

    # -- the loop -------------------------------------------------------------------------------------
    def _publish_step(self) -> None:
        """Publish y(k) for k = next_step, then (lock-step) /clock = k·Ts: the supervisor and the controller take
        y(k) first, and the time's three deliveries are off the loop's path (with the clock first, lock-step
        ran about a fifth slower)."""
        k = self.next_step
        y = float(self.plant.measure()[0])
        self.sent_at[k] = (time.perf_counter(), time.time_ns())
        self.sent_at.pop(k - LATE_WINDOW, None)  # a u that never came (a dead controller) is forgotten
        self.inputs.pop(k - LATE_WINDOW, None)  # a u that came after its tick (real-time) too
        self.pubs["y"].publish(Float64(data=float("nan") if k == self.runtime["inject_fault_at"] else y))
        if self.lockstep:
            sec, nanosec = divmod(k * self.ts_ns, 1_000_000_000)
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = sec, nanosec
            self.pubs["/clock"].publish(clock)
        self.next_step += 1

    def _apply(self, k: int) -> None:
        """Apply u(k) if it is usable, else hold the last input."""
        value = self.inputs.pop(k)
        if self.guard.accept("u", k, value):
            self.applied = value
        self.plant.actuate(np.array([self.applied]))

    def _on_u(self, msg, info) -> None:
        k = self.step_of(self.u_steps, info)
        if k is None:
            return
        sent = self.sent_at.pop(k, None)
        if sent is not None:
            self.latency.add(time.perf_counter() - sent[0])
            self.path_latency.add((info["source_timestamp"] - sent[1]) * 1e-9)
        self.inputs[k] = msg.data
        if self.lockstep and k == self.next_step - 1:
            self._apply(k)
            if self.next_step == self.config.steps:
                self._end()
                return
            self._publish_step()
            self.step_timer.reset()

    def _timed_out(self) -> None:
        raise RunFailure(f"no u for step {self.next_step - 1} within {self.runtime['step_timeout']:g} s")

    def _tick(self) -> None:
        """Real-time: apply u(k-1) (or hold and count a miss), publish y(k); after the last step, wait one Ts for u."""
        k = self.next_step
        if k > 0:
            if k - 1 in self.inputs:
                self._apply(k - 1)
            else:
                self.misses += 1
                self.plant.actuate(np.array([self.applied]))
        if k == self.config.steps:
            self._end()
            return
        self._publish_step()

    def _end(self) -> None:
        self.ended = time.perf_counter()
        self.get_logger().info(f"{self.config.steps} steps, {self.misses} deadline misses, "
                               f"{self.ended - self.started:.2f} s")
        self.finish()

    def report(self) -> dict:
        """The run report: counts, wall time, y(k)→u(k) latency percentiles (ms, within 0.5 %): ``latency_ms``
        until u(k) is here (three deliveries: y, β, u), ``path_latency_ms`` until u(k) was published (its DDS
        source timestamp, the controller's wall clock: two deliveries, y and β; one host's clock assumed)."""
        steps = self.next_step
        wall = (self.ended or time.perf_counter()) - self.started if self.started else 0.0
        return {"mode": self.runtime["mode"], "steps": steps, "deadline_misses": self.misses, "wall_s": wall,
                "steps_per_s": steps / wall if wall > 0 else None, "latency_ms": self.latency.summary(),
                "latency_count": self.latency.count, "path_latency_ms": self.path_latency.summary(),
                "rejected": dict(self.guard.rejected), "foreign": {"u": self.u_steps.foreign}}


def main(args=None) -> int:
    """Console entry point ``plant_node``."""
    return graph_main(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
