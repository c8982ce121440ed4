"""Real-time scheduling of a node's process: SCHED_FIFO on every one of its threads, where Linux permits it.

Under Linux's default policy (SCHED_OTHER) a real-time node shares the CPU
fairly with every other program, so a busy neighbour delays its callbacks by
tens of milliseconds: at Ts = 10 ms, a deadline miss. A SCHED_FIFO thread runs
before every normal one. The priority goes to every thread (the executor's and
the middleware's, which deliver the samples), and threads they start later
inherit it. A process may use SCHED_FIFO with CAP_SYS_NICE (root) or with an
RLIMIT_RTPRIO of at least the priority (``ulimit -r``; ``rtprio`` in
/etc/security/limits.conf). The kernel's real-time throttling
(/proc/sys/kernel/sched_rt_runtime_us, 95 % of each second by default) keeps
a runaway thread from taking the whole machine.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

_TASKS = Path("/proc/self/task")
#: SCHED_FIFO's priorities on Linux.
PRIORITIES = range(1, 100)


@dataclass(frozen=True)
class Scheduling:
    """What a node asked for and got: ``priority`` 0 asks for normal scheduling; ``applied`` says whether every
    thread runs at SCHED_FIFO ``priority``; ``reason``, why not when it was asked for."""

    priority: int
    applied: bool
    reason: str | None = None

    def __str__(self) -> str:
        return f"SCHED_FIFO {self.priority}" if self.applied else "normal scheduling"

    def report(self) -> dict:
        """For the node's run report: what was asked and got, and, at SCHED_FIFO, how many of the process's
        threads run at that priority now (at the end of the run) of how many."""
        report = {"policy": "SCHED_FIFO" if self.applied else "normal", "priority": self.priority,
                  "reason": self.reason}
        if self.applied:
            report["fifo_threads"], report["threads"] = threads_at_fifo(self.priority)
        return report


def _threads() -> list[int]:
    return sorted(int(name) for name in os.listdir(_TASKS))


def rtprio_limit() -> int | None:
    """This process's soft RLIMIT_RTPRIO (None: unlimited): the highest SCHED_FIFO priority it may take without
    CAP_SYS_NICE."""
    import resource
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    return None if soft == resource.RLIM_INFINITY else soft


def run_at_fifo(priority: int) -> Scheduling:
    """Put every thread of this process on SCHED_FIFO at ``priority`` (1–99; 0: leave the scheduling as it is).

    All or nothing: if one thread is refused, those already moved go back to SCHED_OTHER, and the result says why.
    """
    if priority == 0:
        return Scheduling(0, False, "rt_priority 0")
    if priority not in PRIORITIES:
        raise ValueError(f"SCHED_FIFO priority must be in 1..99, not {priority}")
    if not hasattr(os, "SCHED_FIFO") or not _TASKS.is_dir():
        return Scheduling(priority, False, "SCHED_FIFO is not available on this system")
    moved = []
    try:
        for tid in _threads():
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            except ProcessLookupError:  # the thread ended meanwhile
                continue
            moved.append(tid)
    except PermissionError:
        limit = rtprio_limit()
        for tid in moved:
            try:
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            except ProcessLookupError:
                pass
        now = "unlimited" if limit is None else limit
        return Scheduling(priority, False, f"SCHED_FIFO {priority} not permitted: it needs CAP_SYS_NICE or an "
                                           f"RLIMIT_RTPRIO of at least {priority} (`ulimit -r`, now {now}; rtprio "
                                           f"in /etc/security/limits.conf)")
    return Scheduling(priority, True)


def threads_at_fifo(priority: int) -> tuple[int, int]:
    """(threads of this process now on SCHED_FIFO at ``priority``, all its threads): what is in effect."""
    at, count = 0, 0
    for tid in _threads():
        try:
            fifo = (os.sched_getscheduler(tid) == os.SCHED_FIFO
                    and os.sched_getparam(tid).sched_priority == priority)
        except ProcessLookupError:
            continue
        count += 1
        at += fifo
    return at, count


def valid_priority(priority: int) -> bool:
    """Whether ``priority`` is an rt_priority: 0 (normal scheduling) or a SCHED_FIFO priority."""
    return priority == 0 or priority in PRIORITIES


def of_reports(node_reports: dict[str, dict]) -> dict[str, dict]:
    """The :meth:`Scheduling.report` s in the nodes' run reports, by node (the nodes whose report has one)."""
    return {name: report["scheduling"] for name, report in node_reports.items() if report.get("scheduling")}


def describe(reports: dict[str, dict]) -> str:
    """One line for the nodes' :meth:`Scheduling.report` s (by node name): the outcome, and which nodes had which
    where they differ."""
    groups: dict[str, list[str]] = {}
    for name, report in reports.items():
        if report["policy"] == "SCHED_FIFO":
            text = f"SCHED_FIFO {report['priority']}"
            if report["fifo_threads"] != report["threads"]:
                text += f" ({report['fifo_threads']} of {report['threads']} threads at the end)"
        else:
            text = f"normal ({report['reason']})" if report["priority"] else "normal"
        groups.setdefault(text, []).append(name)
    if len(groups) == 1:
        return next(iter(groups))
    return "; ".join(f"{', '.join(names)}: {text}" for text, names in groups.items())
