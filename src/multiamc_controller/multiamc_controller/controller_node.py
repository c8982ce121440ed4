"""The controller node: the mixing multicontroller (Multi-AMC, AMC) or APPC.

Subscribes to ``y`` and to the supervisor's command — ``beta`` for the mixing
schemes, ``theta_sigma`` for APPC — and its ``diagnostics``, which place
each command at its step k (:class:`~multiamc_graph.steps.CommandSteps`);
pairs y(k) with the command of step k and publishes ``u`` = u(k), then
``y_ref`` = y_m(k). A non-finite y or a non-finite or wrong-length command
is rejected and the last good one used. In real-time mode a command that has
not come ``command_wait``·Ts after y(k) is replaced by the last one (and
dropped when it comes late), so the loop stays closed without the
supervisor; the first command is always waited for.
"""
from __future__ import annotations

import math
import time

from std_msgs.msg import Float64

from multiamc_core.reference import square_wave_at
from multiamc_core.schemes import build_controller
from multiamc_graph.node import GraphNode, RunFailure, main as graph_main
from multiamc_graph.steps import CommandSteps, SequenceSteps


class ControllerNode(GraphNode):
    """Adapter between a one-run controller of :mod:`multiamc_core.multicontroller` (its ``one_run()``) and the
    topics."""

    ROLE = "controller"

    def __init__(self, argv=()):
        super().__init__(argv)
        cfg = self.config
        controller = build_controller(cfg, cfg.scheme, 1)
        controller.reset()
        self.controller = controller.one_run()  # floats in and out (the mixing bank steps in floats)
        self.pubs = {"u": self.publisher("u"), "y_ref": self.publisher("y_ref")}
        self.command_topic = self.controller.command
        self.command_length = cfg.parameter_count if self.command_topic == "theta_sigma" else cfg.bank.size
        self.y_steps = SequenceSteps("y")
        self.placement = CommandSteps()
        self.outputs: dict[int, tuple[float, float]] = {}  # step -> (y(k), arrival time)
        self.commands: dict[int, object] = {}  # step -> command
        self.step = 0
        self.last_y = None
        self.prepared = None  # (y_m(k), the controller's prepared step) of the current step k, once y(k) is there
        self.last_command = None  # the last good command (held when one is late or rejected)
        self.held_commands = 0
        self.command_timeout = self.runtime["command_wait"] * cfg.sample_time  # s
        self.ready = False
        self.subscription("y", self._on_y)
        self.subscription(self.command_topic, self._on_command)
        self.subscription("diagnostics", self._on_diagnostics)
        self.deadline_step = None  # real time: the step the deadline timer is armed for
        if not self.lockstep:  # hold β when it is late: one wake-up per waiting step, none while nothing waits
            self.deadline = self.wall_timer(self.command_timeout, self._on_deadline, autostart=False)
        self.when_matched(self.expected_subscribers(self.pubs), self._on_matched)

    def _on_matched(self) -> None:
        self.ready = True
        self._run_ready_steps()

    def _on_y(self, msg, info) -> None:
        k = self.step_of(self.y_steps, info)
        if k is None:
            return
        self.outputs[k] = (msg.data, time.monotonic())
        self._run_ready_steps()
        self.check_plant_mode(k)  # after the step's work: off the loop's path

    def _on_command(self, msg, info) -> None:
        self._place(self.placement.on_command(info, tuple(msg.data)))

    def _on_diagnostics(self, msg, info) -> None:
        if msg.data and math.isfinite(msg.data[0]):
            self._place(self.placement.on_diagnostics(info, int(msg.data[0])))

    def _place(self, placed) -> None:
        for k, command in placed:
            if k >= self.step:  # a command for a step already served (held) is dropped
                self.commands[k] = command
        if placed:
            self._run_ready_steps()

    def y_ref(self, k: int) -> float:
        """y_m(k), also past the scenario's duration."""
        cfg = self.config
        return square_wave_at(k, cfg.sample_time, cfg.reference_low, cfg.reference_high, cfg.reference_period)

    def _command_for_step(self, arrived: float, late: bool):
        """The command of this step, the last good one if it is rejected or (real-time) late; None: wait."""
        command = self._take_command(arrived, late)
        if command is None:
            self._arm_deadline()
        elif self.deadline_step == self.step:  # served: its deadline is not needed
            self.deadline.cancel()
            self.deadline_step = None
        return command

    def _take_command(self, arrived: float, late: bool):
        if self.step in self.commands:
            command = self.commands.pop(self.step)
            if self.guard.accept(self.command_topic, self.step, command, self.command_length):
                self.last_command = command
            elif self.last_command is None:
                raise RunFailure(f"the supervisor's first {self.command_topic} (step {self.step}) is unusable "
                                 f"and there is no earlier one to hold")
            return self.last_command
        if (not self.lockstep and self.last_command is not None
                and (late or time.monotonic() - arrived > self.command_timeout)):
            self.held_commands += 1
            return self.last_command
        return None

    def _arm_deadline(self) -> None:
        """Real time, with a command to hold: wake once, ``command_timeout`` from now, to hold it if this step's
        command is still missing then (armed as y(k) comes, so the hold is ``command_wait``·Ts after it)."""
        if not self.lockstep and self.last_command is not None and self.deadline_step != self.step:
            self.deadline_step = self.step
            self.deadline.reset()

    def _on_deadline(self) -> None:
        self.deadline.cancel()
        self._run_ready_steps(late=self.deadline_step)

    def _run_ready_steps(self, late: int | None = None) -> None:
        """Compute u(k) for every step whose y(k) and command(k) are there (or, real-time, whose command is
        late: step ``late`` has passed its deadline). The part of u(k) that needs only y(k) is done as soon as
        y(k) is there, before the command is waited for."""
        while self.ready and self.step in self.outputs and not self.done:
            k = self.step
            y, arrived = self.outputs[k]
            if self.prepared is None:
                self.prepared = self._prepare(k, y)
            command = self._command_for_step(arrived, late == k)
            if command is None:
                return
            del self.outputs[k]
            ref, prepared = self.prepared
            self.prepared = None
            u = self.controller.complete(prepared, command)
            fault = k == self.runtime["inject_fault_at"]  # test facility: a NaN u
            self.pubs["u"].publish(Float64(data=float("nan") if fault else u))
            self.pubs["y_ref"].publish(Float64(data=ref))
            self.step = k + 1
            if self.step == self.config.steps:
                self.finish()

    def _prepare(self, k: int, y: float) -> tuple:
        """(y_m(k), the controller's step as far as e(k) takes it); a rejected y(k) is replaced by the last
        good one (by y_m(k) before there is one)."""
        if self.guard.accept("y", k, y):
            self.last_y = y
        ref = self.y_ref(k)
        y_used = ref if self.last_y is None else self.last_y
        return ref, self.controller.prepare(y_used - ref)

    def report(self) -> dict:
        return {"steps": self.step, "rejected": dict(self.guard.rejected), "held_commands": self.held_commands,
                "foreign": {"y": self.y_steps.foreign}}


def main(args=None) -> int:
    """Console entry point ``controller_node``."""
    return graph_main(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
