#!/usr/bin/env python3
"""Where the graph's time goes: py-spy samples of every node and of the recorder during one run.

Starts ``run_graph.py`` (lock-step or real-time), attaches ``py-spy record`` to
the orchestrator (which holds the recorder) and to each node process, and
sorts every sampled stack into one category: building and waiting on the
wait set, our callbacks, serialising and publishing, numpy, logging, timers
and the time source, parameter events, start-up and imports, other (the
innermost frame that names a category decides; a stack inside an import is an import). Prints a
markdown table of each process's shares (and writes it with ``--out``).
py-spy must be installed (``.venv/bin/pip install py-spy``); it samples from
outside, so the nodes run unchanged. The shares are fractions of each
process's samples (idle included), so they hold up on a loaded machine
better than absolute times do.
"""
from __future__ import annotations

if __name__ == "__main__":
    import _venv
    _venv.use_project_python()  # ./scripts/x.py started with a python3 without the project's packages
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("profile_graph.py")

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import _cli

# First match wins, tested from the innermost frame outwards (see categorise).
CATEGORIES = (
    ("logging", ("rcutils_logger", "logging/__init__", "_log(", "get_logger")),
    ("parameter events", ("parameter_service", "parameter_event", "_parameter", "ParameterEvent")),
    ("timers, /clock and the time source", ("time_source", "TimeSource", "_clock", "Clock", "timer", "Timer")),
    ("serialising and publishing", ("publish", "serialize", "deserialize", "_rclpy.Publisher")),
    ("numpy", ("numpy/",)),
    ("our callbacks", ("multiamc_",)),
    ("building and waiting on the wait set", ("_wait_for_ready_callbacks", "wait_for_ready_callbacks", "WaitSet",
                                              "wait_set", "_wait(")),
)
IMPORTS = ("<frozen importlib", "_find_and_load", "exec_module")


def categorise(stack: str) -> str:
    """The category of one collapsed stack (frames separated by ';', outermost first)."""
    frames = stack.split(";")
    if any(n in frame for frame in frames for n in IMPORTS):
        return "start-up and imports"
    for frame in reversed(frames):
        for name, needles in CATEGORIES:
            if any(n in frame for n in needles):
                return name
    return "other"


def read_collapsed(path: Path) -> Counter:
    """Category → samples of a py-spy ``--format raw`` file (``stack count`` per line)."""
    shares = Counter()
    if not path.exists():
        return shares
    for line in path.read_text(errors="replace").splitlines():
        stack, _, count = line.rpartition(" ")
        if stack and count.isdigit():
            shares[categorise(stack)] += int(count)
    return shares


def node_processes(root_pid: int) -> dict[str, int]:
    """Node name → pid of the run's node processes (children of the orchestrator)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        parent = int(stat.rpartition(")")[2].split()[1])
        if parent != root_pid:
            continue
        for node in ("plant", "supervisor", "controller"):
            if f"/{node} " in cmdline or cmdline.rstrip().endswith(f"/{node}") or f"{node}_node" in cmdline:
                found[node] = int(entry.name)
    return found


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--duration", type=float, default=100.0, help="simulated seconds (default 100)")
    parser.add_argument("--rate", type=int, default=200, help="py-spy samples per second (default 200)")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the run")
    parser.add_argument("--active", action="store_true",
                        help="sample only while a thread runs (CPU shares); default: idle waiting included (time shares)")
    parser.add_argument("--out", metavar="PATH", help="also write the table (markdown) here")
    args = parser.parse_args(argv)
    spy = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    if not Path(spy).exists():
        _cli.fail("py-spy is not installed: .venv/bin/pip install py-spy")
    if args.out:
        _cli.require_output_file(args.out, "--out")
    work = Path(tempfile.mkdtemp(prefix="multiamc_profile_"))
    command = [sys.executable, str(_cli.ROOT / "scripts" / "run_graph.py"), "--mode", args.mode,
               "--duration", str(args.duration), "--no-figures", "--out", str(work / "run")]
    if args.domain_id is not None:
        command += ["--domain-id", str(args.domain_id)]
    run = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    spies = {"orchestrator + recorder": _attach(spy, run.pid, work / "orchestrator.txt", args.rate, args.active)}
    deadline = time.monotonic() + 30
    nodes = {}
    while len(nodes) < 3 and time.monotonic() < deadline and run.poll() is None:
        nodes = node_processes(run.pid)
        time.sleep(0.05)
    for name, pid in nodes.items():
        spies[name] = _attach(spy, pid, work / f"{name}.txt", args.rate, args.active)
    _, err = run.communicate()
    for proc in spies.values():
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.terminate()
    if run.returncode != 0:
        _cli.fail(f"run_graph.py failed ({run.returncode}): {err.strip().splitlines()[-1] if err.strip() else ''}",
                  code=1)
    files = {"orchestrator + recorder": work / "orchestrator.txt", **{n: work / f"{n}.txt" for n in nodes}}
    shares = {name: read_collapsed(path) for name, path in files.items()}
    names = [c for c, _ in CATEGORIES] + ["start-up and imports", "other"]
    kind = "CPU samples" if args.active else "samples, idle included"
    lines = [f"| share of {kind} ({args.mode}, {args.duration:g} s, {args.rate} Hz) | "
             + " | ".join(shares) + " |", "|---|" + "---|" * len(shares)]
    for category in names:
        cells = []
        for counts in shares.values():
            total = sum(counts.values())
            cells.append(f"{100 * counts[category] / total:.1f} %" if total else "-")
        lines.append(f"| {category} | " + " | ".join(cells) + " |")
    lines.append("| samples | " + " | ".join(str(sum(c.values())) for c in shares.values()) + " |")
    table = "\n".join(lines)
    print(table)
    print(f"(load average {os.getloadavg()[0]:.2f}; raw stacks in {work})", file=sys.stderr)
    if args.out:
        Path(args.out).write_text(table + "\n")
    return 0


def _attach(spy: str, pid: int, out: Path, rate: int, active: bool) -> subprocess.Popen:
    return subprocess.Popen([spy, "record", "--pid", str(pid), "--rate", str(rate), "--format", "raw",
                             "--output", str(out), "--nonblocking"] + ([] if active else ["--idle"]),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


if __name__ == "__main__":
    raise SystemExit(main())
