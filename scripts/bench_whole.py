#!/usr/bin/env python3
"""The whole `run_graph.py` command's wall time and CPU, for one tree or alternated between trees.

  bench_whole.py TREE [TREE ...] [--rounds N] [--duration S]

Each round runs `run_graph.py --duration S --no-figures` once in every TREE (a
checkout of this project with its own .venv and built workspace; the order
alternates between rounds) and prints one line per run: the wall time of the
whole command, the CPU (user + system) of the command and all its nodes
(getrusage of the children), the nodes' own CPU (their reports' cpu_s) and the
start-up to step 0 (summary.json). The medians per tree come last. This is how
results/profile.md's last section was measured.
"""
from __future__ import annotations

if __name__ == "__main__":  # first of all: Ctrl-C/SIGTERM at any moment exit 130/143, one line, no traceback
    import _venv
    _venv.use_project_python()  # ./scripts/x.py started with a python3 without the project's packages
    from multiamc_bag.signals import exit_on_signals
    exit_on_signals("bench_whole.py")

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _cli

NODES = ("plant", "supervisor", "controller")


def run_once(tree: Path, duration: float, domain: int) -> tuple[float, float, float, float]:
    """(wall s, CPU of the command and its nodes s, CPU of the nodes s, start-up s) of one command in ``tree``."""
    out = Path(tempfile.mkdtemp(prefix="multiamc-whole-")) / "run"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([str(tree / ".venv" / "bin" / "python"), str(tree / "scripts" / "run_graph.py"),
                           "--duration", str(duration), "--no-figures", "--out", str(out), "--domain-id", str(domain)],
                          cwd=tree, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        _cli.fail(f"{tree}: run_graph.py exited {done.returncode}: {done.stderr.strip()[-300:]}", code=1)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    nodes = sum(json.loads((out / f"{n}_report.json").read_text())["cpu_s"] for n in NODES)
    return wall, cpu, nodes, json.loads((out / "summary.json").read_text())["startup_s"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    parser.add_argument("trees", nargs="+", type=Path, metavar="TREE")
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run (default 10)")
    parser.add_argument("--domain-id", type=int, default=209)
    args = parser.parse_args(argv)
    if args.rounds < 1 or not args.duration > 0:
        _cli.fail("--rounds must be >= 1 and --duration > 0")
    for tree in args.trees:
        if not (tree / ".venv" / "bin" / "python").exists() or not (tree / "ros2_ws" / "install").is_dir():
            _cli.fail(f"{tree}: no .venv or built workspace (run {tree}/scripts/build)")
    rows = {tree: [] for tree in args.trees}
    for r in range(args.rounds):
        for tree in args.trees if r % 2 == 0 else args.trees[::-1]:
            row = run_once(tree.resolve(), args.duration, args.domain_id)
            rows[tree].append(row)
            print(f"round {r} {tree}: whole {row[0]:.2f} s, CPU {row[1]:.2f} s (nodes {row[2]:.2f} s), "
                  f"start-up {row[3]:.2f} s", flush=True)
    for tree, values in rows.items():
        medians = [statistics.median(v[i] for v in values) for i in range(4)]
        print(f"{tree}: median whole {medians[0]:.2f} s, CPU {medians[1]:.2f} s, nodes {medians[2]:.2f} s, "
              f"start-up {medians[3]:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
