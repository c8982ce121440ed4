#!/usr/bin/env python3
"""Soak benchmark: a long real-time run with recording; deadline misses, latency, memory.

Samples the resident memory (VmRSS) of each node and of this process (the
orchestrator, which records) every few seconds and reports its growth from the
end of the first minute to the end of the run. Writes results/soak.md. Not a
test: it takes as long as --minutes says.
"""
from __future__ import annotations

import argparse
import datetime
import os
import shlex
import sys
import tempfile
import threading
import time
from pathlib import Path

import _cli
from bench import machine

ORCHESTRATOR = "orchestrator and recorder (this process)"


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(_cli.DEFAULT_CONFIG))
    parser.add_argument("--minutes", type=float, default=10.0, help="run length (default 10)")
    parser.add_argument("--interval", type=float, default=5.0, help="seconds between memory samples (default 5)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME:=VALUE",
                        help="a configuration override, e.g. sample_time:=0.01 (repeatable)")
    parser.add_argument("--out", default=str(_cli.ROOT / "results" / "soak.md"))
    args = parser.parse_args(argv)
    overrides = {**_cli.param_overrides(args.param), "scenario.duration": args.minutes * 60}
    config = _cli.load_config_or_exit(args.config, overrides)
    from multiamc_bringup.graph import Graph
    graph = Graph(config, overrides, "realtime", "/soak", Path(tempfile.mkdtemp(prefix="multiamc-soak-")),
                  _cli.ROOT / "ros2_ws" / "install")
    samples: dict[str, list[tuple[float, float]]] = {}
    done = threading.Event()

    def sample():
        start = time.monotonic()
        while not done.wait(args.interval):
            pids = {name: proc.pid for name, proc in list(graph.procs.items())}
            pids[ORCHESTRATOR] = os.getpid()
            for name, pid in pids.items():
                mb = rss_mb(pid)
                if mb is not None:
                    samples.setdefault(name, []).append((time.monotonic() - start, mb))

    thread = threading.Thread(target=sample, daemon=True)
    thread.start()
    print(f"soak: {args.minutes:g} min real-time at Ts = {config.sample_time:g} s, recording to {graph.bag_path}",
          file=sys.stderr)
    result = graph.run()
    done.set()
    rep = result.plant_report
    lat = rep["latency_ms"]
    from multiamc_graph.scheduling import describe, of_reports
    scheduling = of_reports(result.node_reports)
    lines = ["# Soak", "", f"Command: `{' '.join(shlex.quote(a) for a in ['scripts/soak.py'] + sys.argv[1:])}`  ",
             f"Date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M UTC}  ", f"Machine: {machine()}", "",
             f"Real-time run of {rep['steps']} steps at Ts = {config.sample_time:g} s with recording: "
             f"**{rep['deadline_misses']} deadline misses**, y→u latency p50 / p99 / max = "
             f"{lat['p50']:.2f} / {lat['p99']:.2f} / {lat['max']:.2f} ms; node failures: {result.failures or 'none'}; "
             f"the nodes' scheduling: {describe(scheduling) if scheduling else 'not reported'}.", "",
             "| process | RSS after 1 min (MB) | RSS at the end (MB) | growth (MB) |", "|---|---|---|---|"]
    for name, points in samples.items():
        after_minute = next((mb for t, mb in points if t >= 60), points[0][1])
        end = points[-1][1]
        lines.append(f"| {name} | {after_minute:.1f} | {end:.1f} | {end - after_minute:+.1f} |")
    from multiamc_bringup.recorder import KEEP_SAMPLES
    lines += ["", f"Goal: 0 misses, and no growth beyond a few MB per process. The orchestrator keeps the first "
              f"{KEEP_SAMPLES:,} samples of each topic in memory as well as in the bag (for a caller that inspects a "
              f"short run in-process), then only counts them."]
    text = "\n".join(lines)
    Path(args.out).write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
