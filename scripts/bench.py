#!/usr/bin/env python3
"""Benchmarks: the batched Monte Carlo against a per-run loop, and the node graph against a bare rclpy ring.

In-process: both tables in full (2 cases × 3 schemes × 7 θ* × 20 runs × 1,000
steps), batched as scripts/monte_carlo.py runs them, and in the same run the
same work through a straightforward loop over single runs of the same core
objects (timed on a sample of runs; steps/s compared). Graph: lock-step
steps/s over 1,000-step runs with all nodes and recording, each beside a
minimal 3-process rclpy ring (scripts/ring_bench.py) on either executor in
the same run, so the ratio is measured side by side; the CPU time per step of each process beside
the ring's per round (``--part cpu``; a short and a long run, so start-up
cancels out); start-up time to the first step; the whole
command `run_graph.py --duration 10` (bag and summary; the figures are drawn
after it returns); real-time runs at
Ts = 0.1 s and 10 ms with deadline misses and y→u latency, the 10 ms run's
beside the ring's two hops, unpaced and paced at 10 ms; real time at 10 ms
on a busy machine, the nodes at normal scheduling and at
SCHED_FIFO, alternated, while one spinning process per core keeps every CPU
busy (``--part busy``); lock-step steps/s
without and with a live viewer (--foxglove), one that reads everything and one
that reads nothing. Writes results/bench.md.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from statistics import median_high

import _cli


def machine() -> str:
    cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() else "?"
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    return (f"{platform.node()}: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"
            f"; load average at the start {load}")


def bench_in_process(config, sample_runs: int) -> list[str]:
    import numpy as np
    from multiamc_core.montecarlo import monte_carlo, run_seed
    from multiamc_core.paper import PAPER_THETAS
    from multiamc_core.simulation import simulate
    cases, runs = ["ideal", "noisy"], 20
    rows, wall = monte_carlo(config, cases, PAPER_THETAS, runs, seed=0)
    total = len(cases) * len(PAPER_THETAS) * runs * 3 * config.steps
    batched = total / wall
    grid = [(c, t, s) for c in cases for t in PAPER_THETAS for s in ("multi-amc", "amc", "appc")]
    rng = np.random.default_rng(0)
    picks = [grid[i] for i in rng.choice(len(grid), size=min(sample_runs, len(grid)), replace=False)]
    start = time.perf_counter()
    for case, theta, scheme in picks:
        simulate(config, scheme, [theta], [case], [run_seed(0, theta, 0)])
    loop_wall = time.perf_counter() - start
    per_run = len(picks) * config.steps / loop_wall
    return [
        "## In-process (core)",
        "",
        "| what | wall | closed-loop steps/s |",
        "|---|---|---|",
        f"| both tables batched (840 runs × {config.steps} steps) | {wall:.2f} s | {batched:,.0f} |",
        f"| per-run loop, same objects ({len(picks)} runs sampled) | {loop_wall:.2f} s "
        f"(≈ {total / per_run:.0f} s for all 840) | {per_run:,.0f} |",
        "",
        f"Batched / per-run: **{batched / per_run:.1f}×** (goal ≥ 30×); both tables in {wall:.2f} s (goal ≤ 2 s).",
        "",
    ]


def _graph(config, overrides, mode, domain, live=None, node_parameters=None):
    from multiamc_bringup.graph import Graph
    out = Path(tempfile.mkdtemp(prefix="multiamc-bench-"))
    return Graph(config, overrides, mode, "/bench", out, _cli.ROOT / "ros2_ws" / "install", domain_id=domain,
                 live=live, node_parameters=node_parameters).run()


def _steal_ms() -> float | None:
    """CPU time the hypervisor has taken from this machine's CPUs since boot, all CPUs (ms; /proc/stat's steal
    column, in USER_HZ ticks of 10 ms), or None where there is no /proc/stat."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
    except OSError:
        return None
    return int(fields[8]) * 1e3 / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else None


def _scheduling(result) -> str:
    from multiamc_graph.scheduling import describe, of_reports
    return describe(of_reports(result.node_reports))


def bench_busy(config_path, seconds: float, pairs: int) -> list[str]:
    """Real time at 10 ms beside CPU-bound neighbours (one process per core, each spinning at normal priority):
    the nodes at normal scheduling (rt_priority 0) and at SCHED_FIFO 50 (the default), alternated."""
    overrides = {"sample_time": 0.01, "scenario.duration": seconds}
    config = _cli.load_config_or_exit(config_path, overrides)
    cores = os.cpu_count() or 1
    lines = [f"## Real time at 10 ms on a busy machine ({seconds:g} s runs, alternated)", "",
             f"{cores} processes (one per core) spin at normal priority through each run, so that the graph's "
             f"processes compete with them for every CPU.", "",
             "| run | nodes' scheduling | deadline misses | y sent → u sent p50 / p99 / max (ms) | "
             "hypervisor's steal during the run (ms) |", "|---|---|---|---|---|"]
    neighbours = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(cores)]
    try:
        for i in range(2 * pairs):
            priority = 0 if i % 2 == 0 else 50
            print(f"bench: 10 ms on a busy machine, rt_priority {priority} ...", file=sys.stderr, flush=True)
            before = _steal_ms()
            result = _graph(config, overrides, "realtime", 120 + i, node_parameters={"*": {"rt_priority": priority}})
            after = _steal_ms()
            rep, path = result.plant_report, result.plant_report["path_latency_ms"]
            steal = f"{after - before:.0f}" if before is not None and after is not None else "—"
            lines.append(f"| {i // 2 + 1} | {_scheduling(result)} | {rep['deadline_misses']} | {path['p50']:.2f} / "
                         f"{path['p99']:.2f} / {path['max']:.1f} | {steal} |")
    finally:
        for neighbour in neighbours:
            neighbour.kill()
            neighbour.wait()
    return lines + ["", "SCHED_FIFO needs root or an RLIMIT_RTPRIO of at least 50 (`ulimit -r`); where the nodes "
                        "could not take it, both rows say normal. Steal is time the hypervisor ran other machines "
                        "on this one's CPUs: no priority inside the machine wins it back.", ""]


def _viewer(port: int, read: bool, stop) -> None:
    """A Foxglove WebSocket client subscribed to every channel; it reads what comes, or (``read`` False) nothing."""
    import json
    from websockets.sync.client import connect
    from multiamc_bag.writer import TOPIC_TYPES
    with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        channels = {}
        while len(channels) < len(TOPIC_TYPES):  # the graph's topics and theta_star
            message = json.loads(ws.recv(timeout=10))
            if message["op"] == "advertise":
                channels |= {c["topic"]: c["id"] for c in message["channels"]}
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": c}
                                                                 for i, c in enumerate(channels.values())]}))
        while not stop.is_set():
            if not read:
                stop.wait(0.1)
                continue
            try:
                ws.recv(timeout=0.1)
            except TimeoutError:
                pass


def bench_viewer(config_path, repeats: int) -> list[str]:
    """Lock-step steps/s without a live view, with a viewer reading everything, with one reading nothing."""
    import threading
    from multiamc_bringup.live_view import LiveView
    config = _cli.load_config_or_exit(config_path)
    lines = ["## Lock-step graph with and without a live viewer (--foxglove; 1,000 steps, recording on)", "",
             "| run | no viewer | a viewer reading everything | a viewer reading nothing |", "|---|---|---|---|"]
    for i in range(repeats):
        print(f"bench: lock-step without and with a viewer, run {i + 1} of {repeats} ...", file=sys.stderr, flush=True)
        row = [_graph(config, {}, "lockstep", 190 + 3 * i).plant_report["steps_per_s"]]
        for j, read in enumerate((True, False)):
            live, stop = LiveView("127.0.0.1", 0, "/bench", config.sample_time), threading.Event()
            viewer = threading.Thread(target=_viewer, args=(live.port, read, stop), daemon=True)
            viewer.start()
            try:
                row.append(_graph(config, {}, "lockstep", 191 + 3 * i + j, live).plant_report["steps_per_s"])
            finally:
                stop.set()
                viewer.join(5)
                live.close()
        lines.append(f"| {i + 1} | " + " | ".join(f"{v:,.0f} steps/s" for v in row) + " |")
    lines += ["", "The view is fed by the recorder, outside the loop: it should cost the loop nothing.", ""]
    return lines


def bench_ring(config_path, repeats: int) -> list[str]:
    """Lock-step graph steps/s beside the bare rclpy ring on either executor, alternated in one run."""
    from ring_bench import ring_rounds_per_s
    config = _cli.load_config_or_exit(config_path)
    lines = ["## Lock-step graph against a bare rclpy ring (alternated, same run)", "",
             "| pair | graph steps/s (1,000 steps, recording on) | ring rounds/s (2,000 rounds), SingleThreadedExecutor "
             "| ring, EventsExecutor | graph / ring (single) | graph / ring (events) |",
             "|---|---|---|---|---|---|"]
    ratios, events_ratios = [], []
    for i in range(repeats):
        print(f"bench: rings and lock-step graph, pair {i + 1} of {repeats} ...", file=sys.stderr, flush=True)
        ring = ring_rounds_per_s(2000, domain_id=120 + i)
        graph = _graph(config, {}, "lockstep", 130 + i).plant_report["steps_per_s"]
        events = ring_rounds_per_s(2000, domain_id=125 + i, executor="events")
        ratios.append(graph / ring)
        events_ratios.append(graph / events)
        lines.append(f"| {i + 1} | {graph:,.0f} | {ring:,.0f} | {events:,.0f} | {graph / ring:.2f} | "
                     f"{graph / events:.2f} |")
    lines += ["", f"Median graph / ring: **{median_high(ratios):.2f}** against the ring on the SingleThreadedExecutor "
              f"(goal ≥ 0.5, set when the graph spun with that executor too); {median_high(events_ratios):.2f} against "
              f"the ring on the EventsExecutor, which the graph's nodes now use.", ""]
    return lines


def _graph_cpu(config_path, seconds: float, domain: int) -> dict[str, float]:
    """CPU seconds of each process of one lock-step run of ``seconds`` (the nodes' own reports; the recorder's
    from this process, which holds it)."""
    config = _cli.load_config_or_exit(config_path, {"scenario.duration": seconds})
    before = time.process_time()
    result = _graph(config, {"scenario.duration": seconds}, "lockstep", domain)
    cpu = {name: result.node_reports[name]["cpu_s"] for name in ("plant", "supervisor", "controller")}
    return cpu | {"recorder": time.process_time() - before}


def _ring_cpu(rounds: int, domain: int, executor: str = "single") -> float:
    """CPU seconds of the three ring processes together (reaped children) for ``rounds`` rounds."""
    import resource
    from ring_bench import ring_rounds_per_s

    def children() -> float:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return usage.ru_utime + usage.ru_stime
    start = children()
    ring_rounds_per_s(rounds, domain_id=domain, executor=executor)
    return children() - start


def bench_cpu(config_path, repeats: int) -> list[str]:
    """CPU time per lock-step step of each process, beside the ring's per round: the difference of a short and
    a long run, so that start-up cancels out."""
    short, long = 20.0, 100.0  # seconds: 200 and 1,000 steps; ring: the same numbers of rounds
    steps = round((long - short) * 10)
    lines = ["## CPU time per step (lock-step, recording on) beside the ring's per round", "",
             "Each figure is (CPU of a 1,000-step run − CPU of a 200-step run) / 800: start-up cancels out. "
             "The nodes' CPU is `time.process_time()` at their exit (every thread, the middleware's too).", "",
             "| pair | plant | supervisor | controller | recorder | graph, all | ring (single), all three | graph / ring "
             "| ring (events), all three | graph / ring (events) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for i in range(repeats):
        print(f"bench: CPU per step, pair {i + 1} of {repeats} ...", file=sys.stderr, flush=True)
        a, b = _graph_cpu(config_path, short, 160 + 6 * i), _graph_cpu(config_path, long, 161 + 6 * i)
        per_step = {name: (b[name] - a[name]) / steps * 1e3 for name in a}
        ring, events = ((_ring_cpu(round(long * 10), 162 + 6 * i + j, kind)
                         - _ring_cpu(round(short * 10), 164 + 6 * i + j, kind)) / steps * 1e3
                        for j, kind in enumerate(("single", "events")))
        total = sum(per_step.values())
        lines.append(f"| {i + 1} | " + " | ".join(f"{per_step[n]:.2f} ms" for n in
                                                  ("plant", "supervisor", "controller", "recorder"))
                     + f" | {total:.2f} ms | {ring:.2f} ms | {total / ring:.1f}× | {events:.2f} ms | "
                     f"{total / events:.1f}× |")
    lines += ["", "The ring's round is three deliveries; a graph step is fifteen (the recorder takes seven of them).", ""]
    return lines


def _gone_after(pid: int, start: float, limit_s: float = 120.0) -> float | None:
    """Seconds from ``start`` until process ``pid`` (not a child of this one) has ended; None after ``limit_s``."""
    end = time.perf_counter() + limit_s
    while time.perf_counter() < end:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            return time.perf_counter() - start
        if state == "Z":
            return time.perf_counter() - start
        time.sleep(0.02)
    return None


def bench_command(repeats: int) -> list[str]:
    """The whole `run_graph.py --duration 10` command (100 steps, bag, summary; the figures come after it returns),
    wall time; and when its figures were on disk. Each run starts once the one before has drawn its figures
    (their process, matplotlib's import and drawing, would otherwise share the cores with the next run)."""
    import json
    import re
    lines = ["## The whole command", "",
             "| run | `run_graph.py --duration 10` wall | its start-up to the first step | its figures drawn, from its start |",
             "|---|---|---|---|"]
    for i in range(repeats):
        out = Path(tempfile.mkdtemp(prefix="multiamc-bench-")) / "run"
        start = time.perf_counter()
        done = subprocess.run([sys.executable, str(_cli.ROOT / "scripts" / "run_graph.py"), "--duration", "10",
                               "--out", str(out), "--domain-id", str(140 + i)], check=True, capture_output=True,
                              text=True)
        wall = time.perf_counter() - start
        startup = json.loads((out / "summary.json").read_text())["startup_s"]
        found = re.search(r"in the background, pid (\d+)", done.stdout)
        drawn = _gone_after(int(found.group(1)), start) if found else None
        lines.append(f"| {i + 1} | {wall:.2f} s | {startup:.2f} s | "
                     f"{'not drawn' if drawn is None else f'{drawn:.2f} s'} |")
    lines += ["", "Goals: the whole command ≤ 3 s; start-up ≤ 1.5 s.", ""]
    return lines


def bench_graph(config_path, realtime_s: float, fast_realtime_s: float, lockstep_repeats: int) -> list[str]:
    lines = ["## Node graph (separate rclpy processes, Fast DDS on this host, recording on)", "",
             "| run | steps | wall | steps/s | start-up to first step | deadline misses | y→u latency p50 / p99 / max "
             "(ms), u at the plant | of it y sent → u sent, p50 / p99 (ms) |",
             "|---|---|---|---|---|---|---|---|"]
    runs = [(f"lock-step, 1,000 steps (run {i + 1} of {lockstep_repeats})", "lockstep", {})
            for i in range(lockstep_repeats)]
    runs += [(f"real-time Ts = 0.1 s, {realtime_s:g} s", "realtime", {"scenario.duration": realtime_s}),
             (f"real-time Ts = 10 ms, {fast_realtime_s:g} s", "realtime",
              {"sample_time": 0.01, "scenario.duration": fast_realtime_s})]
    for i, (label, mode, overrides) in enumerate(runs):
        if overrides.get("scenario.duration", 1) <= 0:
            continue
        config = _cli.load_config_or_exit(config_path, overrides)
        print(f"bench: {label} ...", file=sys.stderr, flush=True)
        result = _graph(config, overrides, mode, 150 + i % 50)
        rep = result.plant_report
        lat, path = rep["latency_ms"], rep["path_latency_ms"]
        scheduling = f" ({_scheduling(result)})" if mode == "realtime" else ""
        lines.append(f"| {label}{scheduling} | {rep['steps']} | {rep['wall_s']:.2f} s | {rep['steps_per_s']:,.0f} | "
                     f"{result.startup_s:.2f} s | {rep['deadline_misses']} | "
                     f"{lat['p50']:.2f} / {lat['p99']:.2f} / {lat['max']:.2f} | {path['p50']:.2f} / {path['p99']:.2f} |")
    lines += ["", "Goals: start-up ≤ 1.5 s; real time at 0.1 s and at 10 ms: 0 misses; at 10 ms the path y sent → "
              "u sent: p50 ≤ 2× and p99 ≤ 4× the ring's two hops (below)."]
    return lines + [""] + (_realtime_yardsticks(lat, path, fast_realtime_s) if fast_realtime_s > 0 else [])


def _realtime_yardsticks(lat: dict, path: dict, seconds: float) -> list[str]:
    """The 10 ms run's latencies (``lat``: y(k)→u(k) at the plant, ``path``: y sent → u sent) beside the bare ring's
    two hops, measured right after: unpaced on the SingleThreadedExecutor (the issue's yardstick), and paced at
    10 ms for as long as the run on either executor (every process sleeps between rounds, as the graph's do)."""
    from ring_bench import ring_rounds_per_s, run_ring
    print("bench: the rings' two hops, unpaced and paced at 10 ms ...", file=sys.stderr, flush=True)
    round_ms = 1e3 / ring_rounds_per_s(2000, domain_id=149)
    two_hops = 2 / 3 * round_ms  # ms: y → supervisor → controller is two hops
    paced = {kind: run_ring(round(seconds * 100), 147 - j, executor=kind, period=0.01).two_hops_ms
             for j, kind in enumerate(("single", "events"))}
    lines = ["### Real time at 10 ms against the bare ring's two hops", "",
             "y sent → u sent (y → supervisor → β → controller, two deliveries: u's DDS source timestamp less the "
             "plant's clock before it published y) beside the ring's two hops, each ring measured right after the "
             "graph's run.", "",
             "| yardstick | two hops p50 / p99 (ms) | the graph's path p50 / p99, as multiples of the two hops' p50 "
             "(goal ≤ 2× / ≤ 4×) |", "|---|---|---|"]
    rows = [("unpaced ring, SingleThreadedExecutor: 2/3 of its mean round (the issue's yardstick)", two_hops, None)]
    rows += [(f"ring paced at 10 ms, {name}, {round(seconds * 100):,} rounds", paced[kind]["p50"], paced[kind]["p99"])
             for kind, name in (("single", "SingleThreadedExecutor"), ("events", "EventsExecutor (the graph's)"))]
    for label, p50, p99 in rows:
        if p50 is None:  # a paced ring none of whose tokens came back within its period
            lines.append(f"| {label} | no round back within 10 ms | — |")
            continue
        spread = f"{p50:.2f} / {p99:.2f}" if p99 is not None else f"{p50:.2f} (a mean)"
        lines.append(f"| {label} | {spread} | {path['p50'] / p50:.2f}× / {path['p99'] / p50:.2f}× |")
    lines += ["", f"The graph's path: p50 / p99 {path['p50']:.2f} / {path['p99']:.2f} ms. The plant's y(k)→u(k), "
              f"taken where u(k) arrives, spans three deliveries (u to the plant too), as many as the unpaced ring's "
              f"round of {round_ms:.2f} ms: its p50 / p99 are {lat['p50'] / round_ms:.2f}× / "
              f"{lat['p99'] / round_ms:.2f}× that round.", ""]
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(_cli.DEFAULT_CONFIG))
    parser.add_argument("--part", choices=("all", "in-process", "ring", "cpu", "command", "graph", "busy", "viewer"),
                        default="all")
    parser.add_argument("--sample-runs", type=int, default=12, help="single runs timed for the per-run loop (default 12)")
    parser.add_argument("--realtime-s", type=float, default=300.0, help="real-time run at Ts = 0.1 s, seconds (default 300)")
    parser.add_argument("--fast-realtime-s", type=float, default=60.0, help="real-time run at Ts = 10 ms, seconds (default 60)")
    parser.add_argument("--busy-s", type=float, default=20.0,
                        help="each real-time run at 10 ms on the busy machine, seconds (default 20; 0: none)")
    parser.add_argument("--lockstep-repeats", type=int, default=3, help="lock-step runs (the machine is noisy; default 3)")
    parser.add_argument("--pairs", type=int, default=3, help="ring/graph pairs and whole-command runs (default 3)")
    parser.add_argument("--out", default=str(_cli.ROOT / "results" / "bench.md"))
    args = parser.parse_args(argv)
    config = _cli.load_config_or_exit(args.config)
    lines = ["# Benchmarks", "", f"Command: `{' '.join(shlex.quote(a) for a in ['scripts/bench.py'] + sys.argv[1:])}`  ",
             f"Date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M UTC}  ", f"Machine: {machine()}  ",
             f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}", ""]
    if args.part in ("all", "in-process"):
        lines += bench_in_process(config, args.sample_runs)
    if args.part != "in-process" and not (_cli.ROOT / "ros2_ws" / "install" / "setup.bash").exists():
        subprocess.run([str(_cli.ROOT / "scripts" / "build")], check=True)
    if args.part in ("all", "ring"):
        lines += bench_ring(args.config, args.pairs)
    if args.part in ("all", "cpu"):
        lines += bench_cpu(args.config, args.pairs)
    if args.part in ("all", "command"):
        lines += bench_command(args.pairs)
    if args.part in ("all", "graph"):
        lines += bench_graph(args.config, args.realtime_s, args.fast_realtime_s, args.lockstep_repeats)
    if args.part in ("all", "busy") and args.busy_s > 0:
        lines += bench_busy(args.config, args.busy_s, args.pairs)
    if args.part in ("all", "viewer"):
        lines += bench_viewer(args.config, args.pairs)
    text = "\n".join(lines)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
