"""Real-time scheduling: every thread of the process on SCHED_FIFO where Linux permits it, none where it does
not, and nothing half-done. Each case runs in a child process (this one's scheduling stays as it is); the
threads' policies are read back from /proc/<pid>/task/<tid>/stat, not through the module under test."""
import json
import shutil
import subprocess
import sys
import textwrap

import pytest

from multiamc_graph.scheduling import Scheduling, describe, run_at_fifo
from multiamc_graph.testing import CAP_SYS_NICE, fifo_permitted

CHILD = textwrap.dedent("""
    import json, os, sys, threading
    from multiamc_graph import scheduling

    priority, refuse_second = int(sys.argv[1]), sys.argv[2] == "refuse-second"
    if refuse_second:  # a thread the kernel refuses after one it accepted
        real, calls = os.sched_setscheduler, []
        def setscheduler(tid, policy, param):
            calls.append(tid)
            if len(calls) == 2 and policy == os.SCHED_FIFO:
                raise PermissionError(1, "Operation not permitted")
            real(tid, policy, param)
        os.sched_setscheduler = setscheduler

    def policies():  # (policy, rt_priority) of every thread: fields 41 and 40 of /proc/<pid>/task/<tid>/stat
        out = []
        for tid in os.listdir("/proc/self/task"):
            with open(f"/proc/self/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            out.append((int(fields[38]), int(fields[37])))
        return out

    gate = threading.Event()
    before = threading.Thread(target=gate.wait)
    before.start()
    result = scheduling.run_at_fifo(priority)
    after = threading.Thread(target=gate.wait)  # started by a thread that was moved: it inherits the policy
    after.start()
    status = dict(line.split(":\\t", 1) for line in open("/proc/self/status").read().splitlines() if ":\\t" in line)
    print(json.dumps({"applied": result.applied, "reason": result.reason, "policies": policies(),
                      "in_effect": scheduling.threads_at_fifo(priority),
                      "cap_effective": int(status["CapEff"], 16),
                      "rtprio_limit": scheduling.rtprio_limit()}))
    gate.set()
""")
SCHED_FIFO, SCHED_OTHER = 1, 0


def _child(priority: int, *prefix: str, refuse_second: bool = False) -> dict:
    out = subprocess.run([*prefix, sys.executable, "-c", CHILD, str(priority),
                          "refuse-second" if refuse_second else "-"], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def _check(child: dict, priority: int) -> None:
    threads = len(child["policies"])
    assert threads == 3  # the main thread and the two started around the call
    if fifo_permitted(priority, child["cap_effective"], child["rtprio_limit"]):
        assert child["applied"] and child["reason"] is None
        assert child["policies"] == [[SCHED_FIFO, priority]] * threads
        assert child["in_effect"] == [threads, threads]
    else:
        assert not child["applied"]
        assert f"SCHED_FIFO {priority} not permitted" in child["reason"] and "ulimit -r" in child["reason"]
        assert child["policies"] == [[SCHED_OTHER, 0]] * threads
        assert child["in_effect"] == [0, threads]


def test_every_thread_goes_to_fifo_where_the_kernel_permits_it_and_none_where_not():
    _check(_child(37), 37)


def test_without_cap_sys_nice_or_rtprio_limit_nothing_moves_and_the_reason_says_how_to_allow_it():
    if shutil.which("setpriv") is None:
        pytest.skip("setpriv (util-linux) is not installed: cannot drop CAP_SYS_NICE for the child")
    probe = subprocess.run(["setpriv", "--bounding-set=-sys_nice", "true"], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"setpriv cannot drop CAP_SYS_NICE here: {probe.stderr.strip()}")
    child = _child(37, "setpriv", "--bounding-set=-sys_nice")
    assert not child["cap_effective"] >> CAP_SYS_NICE & 1
    _check(child, 37)
    if child["rtprio_limit"] == 0:
        assert not child["applied"] and "now 0" in child["reason"]


def test_a_refusal_after_a_first_thread_moved_puts_that_thread_back():
    child = _child(37, refuse_second=True)
    assert not child["applied"] and "not permitted" in child["reason"]
    assert child["policies"] == [[SCHED_OTHER, 0]] * len(child["policies"])


def test_priority_zero_leaves_the_scheduling_and_a_bad_priority_is_refused():
    assert run_at_fifo(0) == Scheduling(0, False, "rt_priority 0")
    for bad in (100, -1):
        with pytest.raises(ValueError, match=f"SCHED_FIFO priority must be in 1..99, not {bad}"):
            run_at_fifo(bad)


def test_the_summary_line_says_the_outcome_once_or_which_node_had_which():
    fifo = {"policy": "SCHED_FIFO", "priority": 50, "reason": None, "fifo_threads": 14, "threads": 14}
    refused = {"policy": "normal", "priority": 50, "reason": "SCHED_FIFO 50 not permitted: ..."}
    assert describe({"plant": fifo, "supervisor": fifo, "controller": fifo}) == "SCHED_FIFO 50"
    assert describe({"plant": refused, "controller": refused}) == "normal (SCHED_FIFO 50 not permitted: ...)"
    assert describe({"plant": {"policy": "normal", "priority": 0, "reason": "rt_priority 0"}}) == "normal"
    partly = dict(fifo, fifo_threads=13)
    assert describe({"plant": fifo, "supervisor": partly, "controller": refused}) == (
        "plant: SCHED_FIFO 50; supervisor: SCHED_FIFO 50 (13 of 14 threads at the end); "
        "controller: normal (SCHED_FIFO 50 not permitted: ...)")
