"""Start the node graph as separate processes, run one experiment, stop it cleanly.

Plays ``ros2 run``'s part (finds ``lib/<pkg>/<exe>`` through the ament
index of each install prefix), records every topic from its own transport
node, and turns the recording into the run's metrics.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
INSTALL = ROOT / "ros2_ws" / "install"
NODES = (("supervisor", "multiamc_supervisor", "supervisor_node"),
         ("controller", "multiamc_controller", "controller_node"),
         ("plant", "multiamc_plant", "plant_node"))
LOOP_TOPICS = ("y", "u", "y_ref", "theta_sigma", "diagnostics")  # plus beta for mixing schemes
STOP_GRACE_S = 5.0
MAX_RESTARTS = 3  # restarts of a dead supervisor in one real-time run


class GraphError(RuntimeError):
    """The graph could not be started or a node failed."""


def workspace_environment(install: Path = INSTALL) -> dict[str, str]:
    """The environment after ``source install/setup.bash`` (what ``ros2 run`` needs)."""
    setup = install / "setup.bash"
    if not setup.exists():
        raise GraphError(f"{setup} not found: build the workspace first (./scripts/build)")
    dump = subprocess.run(["bash", "-c", f'source "{setup}" && env -0'], capture_output=True, check=True).stdout
    return dict(item.split("=", 1) for item in dump.decode().split("\0") if "=" in item)


def find_executable(package: str, executable: str, env: dict[str, str]) -> Path:
    """``ros2 run``'s lookup: the first AMENT_PREFIX_PATH entry whose ament index lists ``package``."""
    for prefix in filter(None, env.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        if (Path(prefix) / "share/ament_index/resource_index/packages" / package).exists():
            exe = Path(prefix) / "lib" / package / executable
            if exe.exists():
                return exe
            raise GraphError(f"package {package} has no executable {executable} in {prefix}/lib/{package}")
    raise GraphError(f"package {package} not found (build the workspace: ./scripts/build, "
                     f"or source ros2_ws/install/setup.bash)")


@dataclass
class Recording:
    """Every value received per topic with its step.

    The plant's and the controller's topics are placed by count (the k-th
    message is step k), diagnostics by the k they carry, the supervisor's
    commands by the diagnostics before them (so a restarted supervisor's
    messages land at the right steps), /clock by its time.
    """

    values: dict[str, list] = field(default_factory=dict)
    steps: dict[str, list] = field(default_factory=dict)
    first_y_at: float | None = None

    def count(self, topic: str) -> int:
        return len(self.values.get(topic, []))


class StepPlacer:
    """Places each received message at its step (see :class:`Recording`), stores it and writes it to the bag."""

    def __init__(self, recording: Recording, bag, sample_time: float, command_topics: list[str]):
        from multiamc_transport.runtime import CommandSteps
        self.recording, self.bag = recording, bag
        self.ts_ns = round(sample_time * 1e9)
        self.commands = {t: CommandSteps() for t in command_topics}

    def store(self, topic: str, k: int, value) -> None:
        self.recording.values[topic].append(value)
        self.recording.steps[topic].append(k)
        if self.bag is not None:
            self.bag.write(topic, k, value)

    def receiver(self, topic: str):
        """The subscription callback of ``topic``."""
        rec = self.recording

        def on_message(value):
            if topic == "y" and rec.first_y_at is None:
                rec.first_y_at = time.perf_counter()
            if topic in self.commands:
                placed = self.commands[topic].on_command(value)
            elif topic == "diagnostics":
                k = int(value[0]) if value and math.isfinite(value[0]) else rec.count(topic)
                placed = [(k, value)]
                for command_topic, placement in self.commands.items():
                    for step, command in placement.on_diagnostics(k):
                        self.store(command_topic, step, command)
            elif topic == "/clock":
                placed = [(round(value / self.ts_ns), value)]
            else:
                placed = [(rec.count(topic), value)]
            for k, v in placed:
                self.store(topic, k, v)
        return on_message


@dataclass
class GraphResult:
    """Outcome of one orchestrated run."""

    recording: Recording
    plant_report: dict
    startup_s: float
    wall_s: float
    exit_codes: dict[str, int]
    node_reports: dict[str, dict] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)  # nodes that died during a real-time run
    restarts: list[str] = field(default_factory=list)  # supervisor deaths followed by a restart


class Graph:
    """One experiment on the node graph.

    Parameters
    ----------
    config : multiamc_core.config.Config
        The validated scenario (its file is what the nodes read).
    overrides : dict
        Scenario fields given on the command line, passed to every node as ``-p``.
    mode : {'lockstep', 'realtime'}
    namespace : str
    out : Path
        Folder for logs and the plant's report.
    domain_id : int, optional
        ROS_DOMAIN_ID for the nodes and the recorder (set in this process's environment).
    record : bool
        Write every received message to the rosbag2 bag ``out/bag`` (MCAP).
    node_parameters : dict, optional
        Process parameters (multiamc_transport.runtime.RUNTIME_PARAMETERS) by node name, '*' for all.
    nodes : tuple of str
        The nodes to start (default all; fewer, e.g. to run one from elsewhere).
    """

    def __init__(self, config, overrides: dict, mode: str, namespace: str, out: Path,
                 domain_id: int | None = None, record: bool = True, node_parameters: dict | None = None,
                 nodes: tuple[str, ...] = tuple(n for n, _, _ in NODES)):
        self.config, self.overrides, self.mode = config, overrides, mode
        self.namespace, self.out = "/" + namespace.strip("/"), Path(out)
        self.env = dict(workspace_environment(), PYTHONUNBUFFERED="1")
        if domain_id is not None:  # the nodes and this process's recorder
            self.env["ROS_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"] = str(domain_id)
        self.record = record
        self.node_parameters = node_parameters or {}
        self.nodes = nodes
        self.failures: list[str] = []
        self.restarts: list[str] = []
        self.dead: set[str] = set()
        self.bag = None
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}

    def _command(self, package: str, executable: str) -> list[str]:
        args = [str(find_executable(package, executable, self.env)), "--ros-args", "--params-file", self.config.source,
                "-r", f"__ns:={self.namespace}", "-p", f"mode:={self.mode}", "-p", "with_recorder:=true"]
        for name, value in self.overrides.items():
            args += ["-p", f"{name}:={value}"]
        args += ["-p", f"report_path:={self.report_path(package)}"]
        node = package.removeprefix("multiamc_")
        for name, value in {**self.node_parameters.get("*", {}), **self.node_parameters.get(node, {})}.items():
            args += ["-p", f"{name}:={value}"]
        return args

    def report_path(self, package: str) -> Path:
        return self.out / f"{package.removeprefix('multiamc_')}_report.json"

    def _recorder(self, recording: Recording):
        """This process's transport node, subscribed to every topic of the graph."""
        from multiamc_transport import CLOCK, FLOAT64, FLOAT64_ARRAY
        from multiamc_transport.node import create_node
        node = create_node("recorder", self.namespace)
        topics = {"y": FLOAT64, "u": FLOAT64, "y_ref": FLOAT64, "theta_sigma": FLOAT64,
                  "diagnostics": FLOAT64_ARRAY, "y_history": FLOAT64_ARRAY, "/clock": CLOCK}
        if self.config.scheme != "appc":
            topics["beta"] = FLOAT64_ARRAY
        placing = StepPlacer(recording, self.bag, self.config.sample_time, [t for t in ("theta_sigma", "beta")
                                                                          if t in topics])
        for topic, kind in topics.items():
            recording.values[topic], recording.steps[topic] = [], []
            node.create_subscription(kind, topic, placing.receiver(topic), 1000)
        return node

    def run(self, timeout_s: float | None = None) -> GraphResult:
        """Start the nodes, run to the end of the scenario, stop them; raise GraphError on failure."""
        self.out.mkdir(parents=True, exist_ok=True)
        recording = self._live_recording = Recording()
        started = time.perf_counter()
        steps = self.config.steps
        limit = timeout_s or (60.0 + (steps * self.config.sample_time * 1.5 if self.mode == "realtime" else steps * 0.05))
        if self.record:
            self.bag = self._open_bag()
        node = self._recorder(recording)
        try:
            for name in self.nodes:
                self._start(name)
            self._wait_for_plant(node, recording, started + limit)
            self._drain(node, recording, steps)
        finally:
            codes = self.stop()
            node.close()
            reports = self._reports()
            if self.bag is not None:
                self.bag.update_scenario(deadline_misses=reports["plant"].get("deadline_misses"),
                                         restarts=self.restarts, failures=self.failures,
                                         rejected={n: r.get("rejected", {}) for n, r in reports.items()})
                self.bag.close()
        wall = time.perf_counter() - started
        startup = (recording.first_y_at - started) if recording.first_y_at else float("nan")
        return GraphResult(recording, reports["plant"], startup, wall, codes, reports, list(self.failures),
                           list(self.restarts))

    def _reports(self) -> dict[str, dict]:
        """The run report each node wrote at exit (empty for a node that wrote none)."""
        reports = {}
        for name, package, _ in NODES:
            path = self.report_path(package)
            reports[name] = json.loads(path.read_text()) if path.exists() else {}
        return reports

    @property
    def bag_path(self) -> Path:
        return self.out / "bag"

    def scenario(self) -> dict:
        """What the bag stores about the run."""
        c = self.config
        return {"scheme": c.scheme, "theta": c.theta, "case": c.case, "seed": c.seed, "steps": c.steps,
                "mode": self.mode, "config": c.source, "overrides": {k: str(v) for k, v in self.overrides.items()}}

    def _open_bag(self):
        from multiamc_bag import BagRecorder
        try:
            return BagRecorder(self.bag_path, self.namespace, self.config.sample_time, self.scenario(), qos_depth=1000)
        except FileExistsError:
            raise GraphError(f"{self.bag_path} already exists: choose another --out") from None

    def _start(self, name: str, *extra: str) -> None:
        """Start one node process, its output in logs/<name>[.<n>].log."""
        package, executable = next((p, e) for n, p, e in NODES if n == name)
        count = sum(1 for r in self.restarts if r.startswith(f"node {name} "))
        self.logs[name] = self.out / "logs" / (f"{name}.log" if not count else f"{name}.{count}.log")
        self.logs[name].parent.mkdir(exist_ok=True)
        with open(self.logs[name], "w") as log:
            self.procs[name] = subprocess.Popen(self._command(package, executable) + list(extra), stdout=log,
                                                stderr=subprocess.STDOUT, env=self.env)

    def _wait_for_plant(self, node, recording: Recording, deadline: float) -> None:
        """Record until the plant has run every step.

        A node that dies stops a lock-step run at once. In real-time mode the
        loop goes on without it (the plant holds u, the controller holds β): a
        dead supervisor is restarted from its initial estimates (at most
        MAX_RESTARTS times; reported in ``restarts``), any other death is
        reported in ``failures`` and the run counts as failed.
        """
        plant = self.procs["plant"]
        while plant.poll() is None:
            node.spin_once(0.05)
            for name, proc in self.procs.items():
                if name == "plant" or proc.poll() is None or name in self.dead:
                    continue
                self.dead.add(name)
                steps = recording.count("y")
                when = f"during the run at step {steps}" if steps else "during start-up"
                message = f"node {name} exited with code {proc.returncode} {when}: {self.log_tail(name)}"
                if self.mode == "lockstep":
                    raise GraphError(message)
                if name == "supervisor" and len(self.restarts) < MAX_RESTARTS:
                    print(f"orchestrator: {message}; restarting it", file=sys.stderr, flush=True)
                    self.restarts.append(message)
                    self._start(name, "-p", "resume:=true")
                    self.dead.discard(name)
                    break  # self.procs changed
                print(f"orchestrator: {message}; the loop goes on without it", file=sys.stderr, flush=True)
                self.failures.append(message)
            if time.perf_counter() > deadline:
                raise GraphError("the run did not finish in time")
        if plant.returncode != 0:
            when = "during the run" if recording.count("y") else "during start-up"
            raise GraphError(f"node plant exited with code {plant.returncode} {when}: {self.log_tail('plant')}")

    def _drain(self, node, recording: Recording, steps: int) -> None:
        """Receive what is still in flight until every loop topic has all its steps."""
        topics = [t for t in recording.values if t not in ("y_history", "/clock")]
        deadline = time.perf_counter() + (0.5 if self.failures or self.restarts else STOP_GRACE_S)
        while any(recording.count(t) < steps for t in topics) and time.perf_counter() < deadline:
            node.spin_once(0.05)
        short = {t: recording.count(t) for t in topics if recording.count(t) < steps}
        if short and not (self.failures or self.restarts):
            raise GraphError(f"recording incomplete after the run: {short} of {steps} steps")

    def stop(self) -> dict[str, int]:
        """SIGINT every node still running, then SIGTERM, then SIGKILL; return the exit codes."""
        for sig, grace in ((signal.SIGINT, STOP_GRACE_S), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            alive = [p for p in self.procs.values() if p.poll() is None]
            if not alive:
                break
            for p in alive:
                p.send_signal(sig)
            end = time.monotonic() + grace
            for p in alive:
                try:
                    p.wait(max(0.0, end - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        return {name: p.returncode for name, p in self.procs.items()}

    def log_tail(self, name: str, lines: int = 5) -> str:
        """The last lines a node printed."""
        path = self.logs.get(name)
        text = path.read_text().strip().splitlines() if path and path.exists() else []
        return " | ".join(text[-lines:]) or "(no output)"
