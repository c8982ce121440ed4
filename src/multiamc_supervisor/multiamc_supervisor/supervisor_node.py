"""The supervisor node: estimators, switching logic and mixer of the scheme.

Subscribes to ``y_history`` (once), ``y`` and ``u``; at step k it pairs y(k)
with u(k-1) (u(-1) = 0), runs :class:`~multiamc_core.supervisor.Supervisor`
and publishes ``theta_sigma``, ``beta`` (mixing schemes) and ``diagnostics``
= [k, σ (1-based), J_1..J_M, θ_1..θ_M]. Messages of one topic arrive in order
(reliable QoS), so the k-th message of a topic is step k; diagnostics go
first, so that the controller can place the commands at their steps. A
non-finite y(k) or u(k-1) is rejected: the update of step k is skipped and
the current estimates are published again.

Restarted mid-run (``resume:=true``), it starts from its initial estimates:
it places the first y it gets by the ``/clock`` that came before it, takes
the next n + 1 steps of y and u as the filters' history (publishing nothing,
so the controller holds its last β meanwhile) and then runs as usual.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from multiamc_core.config import load_config
from multiamc_core.schemes import build_supervisor
from multiamc_transport import CLOCK, FLOAT64, FLOAT64_ARRAY, create_node
from multiamc_transport.runtime import InputGuard, graph_subscribers, run_node, wait_for_subscribers, write_report


class SupervisorNode:
    """Adapter between a one-run :class:`~multiamc_core.supervisor.Supervisor` and the topics."""

    def __init__(self, config, node, runtime: dict):
        self.config = config
        self.node = node
        self.runtime = runtime
        self.supervisor = build_supervisor(config, config.scheme, [config.case])
        depth = runtime["depth"]
        self.pub_theta = node.create_publisher(FLOAT64, "theta_sigma", depth)
        self.pub_beta = node.create_publisher(FLOAT64_ARRAY, "beta", depth) if self.supervisor.mixer else None
        self.pub_diag = node.create_publisher(FLOAT64_ARRAY, "diagnostics", depth)
        self.history = None
        self.outputs: deque = deque()  # (y, the step of the last /clock before it)
        self.inputs: deque = deque()
        self.resuming = runtime["resume"]
        self.step = 0
        self.clock_step = None
        self.resume_y: list = []
        self.guard = InputGuard("supervisor")
        self.order = config.family.order
        self.ts_ns = round(config.sample_time * 1e9)
        node.create_subscription(FLOAT64_ARRAY, "y_history", self._on_history, depth)
        node.create_subscription(FLOAT64, "y", lambda y: self.outputs.append((y, self.clock_step)), depth)
        node.create_subscription(FLOAT64, "u", self.inputs.append, depth)
        node.create_subscription(CLOCK, "/clock", self._on_clock, depth)

    def _on_clock(self, ns: int) -> None:
        self.clock_step = round(ns / self.ts_ns)

    def _on_history(self, past) -> None:
        if not self.resuming and self.history is None and self.guard.accept("y_history", 0, past, self.order):
            self.supervisor.reset(np.asarray(past, dtype=float)[None, :])
            self.history = past

    def expected_subscribers(self) -> list:
        rec, scheme = self.runtime["with_recorder"], self.config.scheme
        pubs = [(self.pub_theta, graph_subscribers("theta_sigma", scheme, rec)),
                (self.pub_diag, graph_subscribers("diagnostics", scheme, rec))]
        if self.pub_beta is not None:
            pubs.append((self.pub_beta, graph_subscribers("beta", scheme, rec)))
        return pubs

    def _resume_from_signals(self) -> None:
        """A restarted supervisor: place the first y by /clock, then take n + 1 steps of y and u as history."""
        n = self.order
        while self.outputs and len(self.resume_y) <= n:
            y, clock_step = self.outputs.popleft()
            if not self.resume_y:
                if clock_step is None:
                    continue  # no /clock before it: it cannot be placed
                self.step = clock_step
                self.inputs.clear()  # inputs of earlier steps
            self.resume_y.append(y)
        if len(self.resume_y) <= n or len(self.inputs) <= n:
            return
        past_u = [self.inputs[i] for i in range(n, -1, -1)]  # u(t-1), ..., u(t-n-1), t = first step + n + 1
        past_y = self.resume_y[:0:-1]  # y(t-1), ..., y(t-n)
        if not all(self.guard.accept("history", self.step, v) for v in past_u + past_y):
            self.resume_y.clear()
            return
        for _ in range(n):
            self.inputs.popleft()  # u(t-1) stays queued for step t
        self.supervisor.reset(np.array([past_y]), np.array([past_u]))
        self.step += n + 1
        self.history = past_y
        print(f"[supervisor] resumed at step {self.step} from the signals of steps {self.step - n - 1}.."
              f"{self.step - 1}", flush=True)

    def process_ready_steps(self) -> None:
        """Run every step whose y(k) and u(k-1) have both arrived."""
        if self.resuming and self.history is None:
            self._resume_from_signals()
        while self.history is not None and self.outputs and (self.step == 0 or self.inputs):
            y, _ = self.outputs.popleft()
            u_prev = 0.0 if self.step == 0 else self.inputs.popleft()
            good_y = self.guard.accept("y", self.step, y)
            good_u = self.step == 0 or self.guard.accept("u", self.step - 1, u_prev)
            if good_y and good_u:
                out = self.supervisor.step(np.array([y]), np.array([u_prev]))
            else:
                out = self.supervisor.held()
            self._publish(out)

    def _publish(self, out) -> None:
        self.pub_diag.publish(np.concatenate([[self.step, out.sigma[0] + 1], out.performance[0], out.estimates[0]]))
        if self.step == self.runtime["inject_fault_at"]:  # test facility: a wrong-length β and a NaN θσ
            self.pub_theta.publish(float("nan"))
            if self.pub_beta is not None:
                self.pub_beta.publish(out.beta[0][:-1])
        else:
            self.pub_theta.publish(float(out.theta_sigma[0]))
            if self.pub_beta is not None:
                self.pub_beta.publish(out.beta[0])
        self.step += 1

    def run(self, shutdown) -> None:
        wait_for_subscribers(self.node, self.expected_subscribers(), self.runtime["match_timeout"], shutdown)
        while not shutdown.requested:
            self.process_ready_steps()
            self.node.spin_once(0.1)


def _main(args, shutdown) -> int:
    config = load_config(args.params_file, args.overrides)
    with create_node(args.name or "supervisor", args.namespace) as node:
        sup = SupervisorNode(config, node, args.runtime)
        try:
            sup.run(shutdown)
        finally:
            write_report(args.runtime["report_path"], {"steps": sup.step, "rejected": dict(sup.guard.rejected)})
    return 0


def main(argv=None) -> int:
    """Console entry point ``supervisor_node``."""
    return run_node("supervisor", _main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
