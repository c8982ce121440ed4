"""The supervisor node: estimators, switching logic and mixer of the scheme.

Subscribes to ``y_history`` (once), ``y`` and ``u``; at step k it pairs y(k)
with u(k-1) (u(-1) = 0), runs :class:`~multiamc_core.supervisor.OneRunSupervisor`
and publishes the controller's command first (``beta`` for the mixing schemes,
``theta_sigma`` for APPC), then ``diagnostics`` = [k, σ (1-based), J_1..J_M,
θ_1..θ_M] (each θ_i its p values), then ``theta_sigma`` (p values) if it was
not the command. Samples are placed at their
steps by their sequence numbers (:mod:`multiamc_graph.steps`). A non-finite
y(k) or u(k-1) is rejected: the update of step k is skipped and the current
estimates are published again.

Restarted mid-run (``resume:=true``), it starts from its initial estimates:
the first y it gets tells its step, it takes the next n + 1 steps of y and u
as the filters' history (publishing nothing, so the controller holds its
last β meanwhile) and then runs as usual. A plant that publishes no
``y_history`` (the graph API lists no publisher of it when y(0) comes) is
handled the same way from step 0: steps 0..n publish the initial estimates
and y(1..n), u(0..n) become the history of step n + 1.
"""
from __future__ import annotations

from std_msgs.msg import Float64MultiArray

from multiamc_core.schemes import build_supervisor
from multiamc_core.supervisor import OneRunSupervisor
from multiamc_graph.node import GraphNode, main as graph_main
from multiamc_graph.steps import SequenceSteps


class SupervisorNode(GraphNode):
    """Adapter between a :class:`~multiamc_core.supervisor.OneRunSupervisor` and the topics."""

    ROLE = "supervisor"

    def __init__(self, argv=()):
        super().__init__(argv)
        cfg = self.config
        self.supervisor = OneRunSupervisor(build_supervisor(cfg, cfg.scheme, [cfg.case]))
        self.order = cfg.family.order
        self.resuming = self.runtime["resume"]
        pubs = {"diagnostics": self.publisher("diagnostics"), "theta_sigma": self.publisher("theta_sigma")}
        if self.supervisor.mixer is not None:
            pubs["beta"] = self.publisher("beta")
        self.pubs = pubs
        self.y_steps = SequenceSteps("y", join_late=self.resuming)
        self.u_steps = SequenceSteps("u", join_late=self.resuming)
        self.outputs: dict[int, float] = {}  # step -> y(k)
        self.inputs: dict[int, float] = {}  # step -> u(k)
        self.step = None if self.resuming else 0  # the next step to run
        self.history = None  # the filters' history, once known
        self.warm_up = False  # no (usable) y_history: steps 0..n hold the initial estimates
        self.history_refused = False  # the y_history that came was unusable
        self.ready = False
        self.later = None  # real time: (k, output, θσ) whose diagnostics (and θσ beside β) wait for u(k)
        self.published = False  # this process has published a step
        if not self.resuming:
            self.subscription("y_history", self._on_history)
        self.subscription("y", self._on_y)
        self.subscription("u", self._on_u)
        self.when_matched(self.expected_subscribers(pubs), self._on_matched)

    def _warm_up_note(self) -> str:
        """What the node does without a usable y_history (for its log)."""
        return f"steps 0..{self.order} hold the initial estimates and their y and u become the filters' history"

    def _on_matched(self) -> None:
        self.ready = True
        self._run_ready_steps()

    def _on_history(self, msg, info) -> None:
        past = tuple(msg.data)
        if self.history is not None or self.history_refused:
            return
        if self.guard.accept("y_history", 0, past, self.order, instead=self._warm_up_note()):
            self.supervisor.reset(past)
            self.history = past
        else:
            self.history_refused = True
        self._run_ready_steps()

    def _on_y(self, msg, info) -> None:
        self._publish_later()
        k = self.step_of(self.y_steps, info)
        if k is None:
            return
        self.outputs[k] = msg.data
        if self.step is None:
            self.step = k  # resuming: the first y places this supervisor in the run
            self.get_logger().info(f"resuming: the first y is step {k}")
        self._run_ready_steps()
        self.check_plant_mode(k)  # after the step's work: off the loop's path

    def _on_u(self, msg, info) -> None:
        self._publish_later()  # u(k) has come: step k's loop is closed
        k = self.step_of(self.u_steps, info)
        if k is None:
            return
        self.inputs[k] = msg.data
        self._run_ready_steps()

    def _resume_from_signals(self) -> None:
        """A restarted supervisor: the first s (from its first y on) with y(s+1..s+n) and u(s..s+n) all
        received gives the history; it runs from t = s + n + 1. (Its y and u subscriptions match at
        different moments, so the first u it gets may be of a later step than its first y.)"""
        n = self.order
        last = max(self.outputs, default=self.step)
        for s in range(self.step, last - n + 1):
            found = self._history_from_signals(s)
            if found is False:
                self.step = s + n + 1  # try again on the next steps
            if found is not None:
                return

    def _history_from_signals(self, s: int) -> bool | None:
        """Reset on y(s+1..s+n), u(s..s+n) and go on from t = s + n + 1: True; None while one of them has
        not arrived; False if one is unusable (nothing changes)."""
        n = self.order
        t = s + n + 1
        if not (all(k in self.outputs for k in range(s + 1, t)) and all(k in self.inputs for k in range(s, t))):
            return None
        past_y = [self.outputs[k] for k in range(t - 1, s, -1)]  # y(t-1), ..., y(t-n)
        past_u = [self.inputs[k] for k in range(t - 1, s - 1, -1)]  # u(t-1), ..., u(t-n-1)
        if not all(self.guard.accept("history", s, v) for v in past_y + past_u):
            return False
        self.supervisor.reset(past_y, past_u)
        self.history = past_y
        self.step = t
        for k in [k for k in self.outputs if k < t]:
            del self.outputs[k]
        for k in [k for k in self.inputs if k < t - 1]:
            del self.inputs[k]
        self.get_logger().info(f"{'resumed' if self.resuming else 'started'} at step {t} "
                               f"from the signals of steps {s}..{t - 1}")
        return True

    def _warm_up_steps(self) -> None:
        """No y_history: publish the initial estimates at each step k as y(k) comes, until the n + 1 steps
        before k give the history (from k = n + 1 on; an unusable value there moves it on one step)."""
        while self.step in self.outputs and self.history is None and not self.done:
            if self.step > self.order:
                found = self._history_from_signals(self.step - self.order - 1)
                if found is None:
                    return  # u(k-1) still on its way
                if found:
                    return  # step k runs on the history
            self._publish(self.step, self.supervisor.held())
            self.step += 1
            if self.step == self.config.steps:
                self.finish()

    def _run_ready_steps(self) -> None:
        """Run every step whose y(k) and u(k-1) have both arrived."""
        if not self.ready or self.step is None:
            return
        if (self.history is None and not self.resuming and not self.warm_up and self.step in self.outputs
                and (self.history_refused or self.count_publishers("y_history") == 0)):
            self.warm_up = True
            if not self.history_refused:  # a refused one has said so
                self.get_logger().info(f"no y_history publisher: {self._warm_up_note()}")
        if self.warm_up and self.history is None:
            self._warm_up_steps()
        if self.resuming and self.history is None:
            self._resume_from_signals()
        while (self.history is not None and self.step in self.outputs
               and (self.step == 0 or self.step - 1 in self.inputs) and not self.done):
            k = self.step
            y = self.outputs.pop(k)
            u_prev = 0.0 if k == 0 else self.inputs.pop(k - 1)
            good_y = self.guard.accept("y", k, y)
            good_u = k == 0 or self.guard.accept("u", k - 1, u_prev)
            if good_y and good_u:
                out = self.supervisor.step(y, u_prev)
            else:
                out = self.supervisor.held()
            self._publish(k, out)
            self.step = k + 1
            if self.step == self.config.steps:
                self.finish()

    def _publish(self, k: int, out) -> None:
        """The controller's command first (β, or θσ for APPC: the loop waits for it), then the rest.

        In real time the rest waits until u(k) is here or the next y comes (:meth:`_publish_later`), so that
        neither its publication nor its deliveries compete with the controller and the plant for the CPU while
        the loop waits for u(k). In lock-step it goes at once: there it overlaps the controller's and the
        plant's step, where after u(k) it would delay this node's next one. A process's first step publishes it
        all at once: its diagnostics tell the controller at which step this process's commands begin."""
        fault = k == self.runtime["inject_fault_at"]  # test facility: a wrong-length β and a NaN θσ
        theta = [float("nan")] * len(out.theta_sigma) if fault else list(out.theta_sigma)
        if "beta" in self.pubs:
            self.pubs["beta"].publish(Float64MultiArray(data=out.beta[:-1] if fault else out.beta))
        else:
            self.pubs["theta_sigma"].publish(Float64MultiArray(data=theta))
        self._publish_later()  # an earlier step's, where one callback ran several steps
        self.later = (k, out, theta)
        first, self.published = not self.published, True
        if first or self.lockstep or k in self.inputs:  # k in inputs: u(k) came first (a supervisor catching up)
            self._publish_later()

    def _publish_later(self) -> None:
        """The diagnostics of the last step published, and its θσ beside β (nothing if already sent)."""
        if self.later is None:
            return
        k, out, theta = self.later
        self.later = None
        diagnostics = [float(k), float(out.sigma + 1), *out.performance, *(v for e in out.estimates for v in e)]
        self.pubs["diagnostics"].publish(Float64MultiArray(data=diagnostics))
        if "beta" in self.pubs:
            self.pubs["theta_sigma"].publish(Float64MultiArray(data=theta))

    def finish(self) -> None:
        """The last step's diagnostics go out before the run ends."""
        self._publish_later()
        super().finish()

    def report(self) -> dict:
        return {"steps": self.step or 0, "rejected": dict(self.guard.rejected),
                "foreign": {"y": self.y_steps.foreign, "u": self.u_steps.foreign}}


def main(args=None) -> int:
    """Console entry point ``supervisor_node``."""
    return graph_main(SupervisorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
