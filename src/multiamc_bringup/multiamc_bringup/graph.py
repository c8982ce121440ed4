"""Start the node graph as separate processes, run one experiment, stop it cleanly.

Plays ``ros2 run``'s part: each node's executable is found through the
ament index of the sourced workspace, started with ``--ros-args
--params-file`` (the scenario file, then the node's own file with the process
parameters and the overrides), in the graph's namespace with ``/clock``
remapped into it, with this process as its parent (a node exits when its
parent dies); where a fork of this process is the same as that start, it is
forked instead (:mod:`.launcher`). This process records every topic
(:class:`~multiamc_bringup.recorder.Recorder`) into a rosbag2 bag. One graph
per namespace and ROS_DOMAIN_ID (:mod:`.claim`). With an external plant it
starts only the supervisor and controller and waits for a plant node that
follows the plant contract (docs/graph.md).
"""
from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from multiamc_core.config import NODE_FIELDS
from multiamc_core.family import point_value
from multiamc_graph.environment import (PARENT_ENV, STOP_SIGNALS, EnvironmentProblem, environment_domain_id,
                                       middleware_defaults)
from multiamc_graph.strangers import StrangerCheck, StrangerFound, node_names
from multiamc_graph.topics import DEPTH, NODES, TOPICS, graph_topics

from multiamc_bag.signals import Interrupted, Interrupts

from . import launcher, workspace
from .claim import GraphClaim, GraphInUse
from .node_table import EXECUTABLES, clock_topic, ros_arguments
from .shared_memory import GraphsLock

STOP_GRACE_S = 5.0  # for each rung of SIGINT → SIGTERM → SIGKILL
EXIT_WAIT_S = 3.0  # for the supervisor and controller to end by themselves after the last step
BATCH_S = 0.005  # lock-step: the recorder's pause when nothing is waiting (see Graph._spin)
REALTIME_BATCH_S = 0.02  # real time: the same
LOOK_S = 0.05  # how often the orchestrator looks at its nodes while it records (Graph._wait_for_plant)
MAX_RESTARTS = 3  # restarts of a dead supervisor in one real-time run
RESUME_WAIT_S = 10.0  # a restarted supervisor with no diagnostics this long (plus its history's steps) is restarted
PLANTS = ("own", "external")  # the project's plant node, or any node that follows the plant contract
SILENCE_STEPS = 10  # an external real-time plant silent for this many Ts (at least SILENCE_S) has stopped
SILENCE_S = 3.0  # not less: on a loaded machine a plant or this process may be descheduled for a second
LOCKSTEP_SILENCE_S = 10.0  # ... a lock-step one silent this long (the own plant's step_timeout)
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # the graph API's name for a node not discovered yet


#: Lock-step, external plant: the steps of y after which a plant that has sent no clock is told so (its clock goes
#: with each y, so by then its first sample has long come).
CLOCK_STEPS = 20


class GraphError(RuntimeError):
    """The graph could not be started or a node failed."""


def workspace_environment(install: Path) -> dict[str, str]:
    """The environment after ``source install/setup.bash`` (what ``ros2 run`` needs); read in the background
    since the command's first lines where it called :func:`.workspace.start_reading`."""
    try:
        return workspace.environment(install)
    except FileNotFoundError as exc:
        raise GraphError(str(exc)) from None


def find_executable(package: str, executable: str, env: dict[str, str]) -> Path:
    """``ros2 run``'s lookup: ``lib/<package>/<executable>`` under the package's ament prefix."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    saved = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = env.get("AMENT_PREFIX_PATH", "")
    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise GraphError(f"package {package} not found (build the workspace: ./scripts/build)") from None
    finally:
        if saved is None:
            os.environ.pop("AMENT_PREFIX_PATH", None)
        else:
            os.environ["AMENT_PREFIX_PATH"] = saved
    exe = prefix / "lib" / package / executable
    if not exe.exists():
        raise GraphError(f"package {package} has no executable {executable} in {exe.parent}")
    return exe


def node_command(package: str, executable: str, env: dict[str, str]) -> list[str]:
    """How the graph starts a node: the module of ``ros2 run package executable``'s console script (by this
    project's convention ``package.executable``, whose ``main`` is the entry point) as ``python -m``, run by the
    script's own interpreter. The script would first import importlib.metadata to look its entry point up, about
    0.13 s of CPU per node on a 2-core machine; the module and the interpreter are the same."""
    exe = find_executable(package, executable, env)
    try:
        first = exe.read_text(encoding="utf-8", errors="replace").splitlines()[0]
    except (OSError, IndexError):
        first = ""
    if not first.startswith("#!"):
        raise GraphError(f"{exe} is not a Python console script (no #! line): rebuild the workspace (./scripts/build)")
    return [*shlex.split(first[2:]), "-m", f"{package}.{executable}"]


def owner_of(field_name: str) -> str | None:
    """The node whose own section holds a scenario field; None for a shared one."""
    top = field_name.split(".")[0]
    return next((node for node, fields in NODE_FIELDS.items() if top in fields), None)


#: Bag bytes per message of a recording (MCAP record, index entry, zstd-compressed CDR), measured on lock-step
#: runs of the two carts, with a margin: what the free-space check before a run assumes.
BAG_BYTES_PER_MESSAGE = 60


def estimate_bag_bytes(config) -> int:
    """About how large the bag of a run of ``config`` grows (one message per loop topic and step)."""
    return config.steps * len(TOPICS) * BAG_BYTES_PER_MESSAGE


def _parameter_value(value):
    """``value`` as a ROS parameter takes it: a list of numbers with a float in it as floats (rcl refuses
    mixed arrays)."""
    if isinstance(value, (list, tuple)) and any(isinstance(v, float) for v in value) \
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return [float(v) for v in value]
    return list(value) if isinstance(value, tuple) else value


@dataclass
class GraphResult:
    """Outcome of one orchestrated run."""

    recording: object  # multiamc_bringup.recorder.Recording
    plant_report: dict
    startup_s: float | None
    wall_s: float
    exit_codes: dict[str, int]
    node_reports: dict[str, dict] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)  # nodes that died during a real-time run
    restarts: list[str] = field(default_factory=list)  # supervisor deaths followed by a restart
    strangers: dict[str, list[str]] = field(default_factory=dict)  # topic -> publishers seen outside the graph
    plant: dict = field(default_factory=dict)  # which plant ran; for an external one, its y timing

    def foreign(self) -> dict[str, dict[str, int]]:
        """Samples set aside as not from the graph, per receiver and topic (only those with some)."""
        return foreign_counts(self.node_reports, self.recording)


def foreign_counts(node_reports: dict, recording) -> dict[str, dict[str, int]]:
    """Samples set aside as not from the graph, per receiver (the nodes, by their reports; the recorder) and
    topic, only those with some."""
    counts = {name: {t: n for t, n in rep.get("foreign", {}).items() if n} for name, rep in node_reports.items()}
    if recording is not None:
        counts["recorder"] = dict(recording.foreign)
    return {name: c for name, c in counts.items() if c}


class Graph:
    """One experiment on the node graph.

    Parameters
    ----------
    config : multiamc_core.config.Config
        The validated scenario (its file is what the nodes read).
    overrides : dict
        Scenario fields given on the command line; each goes, in a params file of its own, to the nodes that read it.
    mode : {'lockstep', 'realtime'}
    namespace : str
    out : Path
        Folder for logs, node reports and the bag.
    install : Path
        The colcon install space whose nodes run.
    domain_id : int, optional
        ROS_DOMAIN_ID of the nodes and the recorder (default: the environment's, else 0).
    record : bool
        Write every sample to the rosbag2 bag ``out/bag`` (MCAP).
    node_parameters : dict, optional
        Process parameters (multiamc_graph.parameters.PROCESS_PARAMETERS) by node name, '*' for all.
    nodes : tuple of str
        The nodes to start (default all; fewer, e.g. to run one from elsewhere).
    interrupts : multiamc_bringup.interrupts.Interrupts, optional
        The program's signal handling: bag writes and closing are protected
        sections, and an interrupted run is marked so in the bag.
    plant : {'own', 'external'}
        'external': start the supervisor and controller only and wait for a
        plant node that follows the plant contract (``nodes`` is ignored).
    plant_timeout : float
        External plant: seconds to wait for its first y (the nodes wait as long for it to match).
    live : optional
        A live view (:class:`~multiamc_bringup.live_view.LiveView`) that gets every recorded sample.
    """

    def __init__(self, config, overrides: dict, mode: str, namespace: str, out: Path, install: Path,
                 domain_id: int | None = None, record: bool = True, node_parameters: dict | None = None,
                 nodes: tuple[str, ...] = tuple(EXECUTABLES), interrupts: Interrupts | None = None,
                 plant: str = "own", plant_timeout: float = 60.0, live=None):
        if plant not in PLANTS:
            raise GraphError(f"plant {plant!r}: must be one of {', '.join(PLANTS)}")
        self.config, self.overrides, self.mode = config, overrides, mode
        self.plant, self.plant_timeout, self.live = plant, float(plant_timeout), live
        self.namespace, self.out = "/" + namespace.strip("/"), Path(out)
        # Unbuffered output, so that a node's log file holds its last lines even if the node is killed.
        self.env = dict(workspace_environment(install), PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0",
                        **{PARENT_ENV: str(os.getpid())})
        middleware_defaults(self.env)
        if domain_id is not None:
            self.env["ROS_DOMAIN_ID"] = str(domain_id)
        try:
            self.domain_id = environment_domain_id(self.env)
        except EnvironmentProblem as exc:
            raise GraphError(str(exc)) from None
        self.env["ROS_DOMAIN_ID"] = str(self.domain_id)
        self.claim: GraphClaim | None = None
        self.shm_lock = GraphsLock()
        self.reports: dict[str, dict] = {name: {} for name in NODES}  # the nodes' reports, once they have ended
        self.bag_state = "no bag (the run stopped before it was opened)" if record else "no bag recorded"
        self.unfinished_bag: str | None = None  # why the bag could not be closed ('FILE: reason')
        self.record = record
        self.node_parameters = node_parameters or {}
        self.nodes = nodes
        self.plant_node: str | None = None  # an external plant's node, once seen
        if plant == "external":
            self.nodes = tuple(n for n in EXECUTABLES if n != "plant")
            # the controller's u waits for the plant's subscription: as long as we wait for the plant, and a
            # little longer, so that the orchestrator's message about the missing plant comes first
            shared = dict(self.node_parameters.get("*", {}))
            shared.setdefault("match_timeout", self.plant_timeout + 5.0)
            self.node_parameters = {**self.node_parameters, "*": shared}
        self.interrupts = interrupts or Interrupts("multiamc")  # not installed: only protected sections
        self.failures: list[str] = []
        self.restarts: list[str] = []
        self.dead: set[str] = set()
        self.resuming: tuple[float, int] | None = None  # a restarted supervisor: (when, diagnostics then)
        self.bag = None
        self.recorder = None
        self.stranger_check: StrangerCheck | None = None  # the orchestrator's, until it has passed
        self.procs: dict[str, subprocess.Popen] = {}  # or launcher.ForkedProcess
        self.cleaning = None  # the second half of the start's shared-memory clean, until it has run
        self.logs: dict[str, Path] = {}

    # -- processes ----------------------------------------------------------------------------------
    def _command(self, name: str) -> list[str]:
        package, executable = EXECUTABLES[name]
        files = [self.config.source, self._parameters_file(name)]
        return [*node_command(package, executable, self.env), "--ros-args",
                *ros_arguments(files, self.namespace, remaps={"/clock": self.clock_topic})]

    @property
    def checks_strangers(self) -> bool:
        """Whether the orchestrator looks for strangers before step 0 and holds its plant back until then (its
        own plant, started here); otherwise the plant looks itself, after its own discovery wait."""
        return self.plant == "own" and "plant" in self.nodes

    @property
    def clock_topic(self) -> str:
        """The graph's /clock, remapped into its namespace: lock-step graphs in other namespaces never meet."""
        return clock_topic(self.namespace)

    def _parameters_file(self, name: str) -> Path:
        """``name``'s own params file (``/**/<name>``): the process parameters and the command-line overrides of
        the fields it reads (the shared ones and its own section's).

        Written with YAML's own quoting, so nothing a user typed (a folder with
        ``#``, ``:``, quotes, spaces) is re-read by rcl's ``-p`` parser; the
        node's own section beats the scenario file's, whose fields it overrides.
        """
        import yaml
        tree: dict = {}
        fields = {f: v for f, v in self.overrides.items() if owner_of(f) in (None, name)}
        fields.update({"mode": self.mode, "with_recorder": True, "report_path": str(self.report_path(name))})
        if name == "plant" and self.checks_strangers:
            fields["discovery_wait"] = 0.0  # the recorder's participant, older, has looked (Graph._check_strangers)
        fields.update({**self.node_parameters.get("*", {}), **self.node_parameters.get(name, {})})
        for field_name, value in fields.items():
            *parents, leaf = field_name.split(".")
            target = tree
            for part in parents:
                target = target.setdefault(part, {})
            target[leaf] = _parameter_value(value)
        path = self.out / "params" / f"{name}.yaml"
        path.parent.mkdir(exist_ok=True)
        path.write_text(yaml.safe_dump({f"/**/{name}": {"ros__parameters": tree}}, allow_unicode=True),
                        encoding="utf-8")
        return path

    def report_path(self, name: str) -> Path:
        return self.out / f"{name}_report.json"

    def _start(self, name: str, *extra: str) -> None:
        """Start one node process (:func:`.launcher.start`: forked where that equals a fresh start), its output
        in logs/<name>[.<n>].log, with SIGINT and SIGTERM blocked until its handlers are in
        (:class:`multiamc_graph.node._StopRequest`)."""
        count = sum(1 for r in self.restarts if r.startswith(f"node {name} "))
        self.logs[name] = self.out / "logs" / (f"{name}.log" if not count else f"{name}.{count}.log")
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)  # the node unblocks them in its main
        try:
            command = self._command(name) + list(extra)  # forked only before rclpy loads: not a restart in a run
            self.procs[name] = launcher.start(command, self.env, self.logs[name],
                                              fork=launcher.can_fork(command, self.env))
        except OSError as exc:
            raise GraphError(f"cannot start node {name} ({exc.filename or 'fork'}: {exc.strerror or exc})") from None
        finally:  # a signal that came meanwhile is delivered here, to this process's own handlers
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)

    def _clean_shared_memory(self) -> None:
        """Remove dead processes' Fast DDS shared-memory files unless another graph runs on this machine, and
        hold the machine's :class:`.shared_memory.GraphsLock` shared; what was done goes to logs/shm_clean.log."""
        self._start_cleaning_shared_memory()
        self._finish_cleaning()

    def _start_cleaning_shared_memory(self) -> None:
        """The first half of :meth:`_clean_shared_memory`: the tool runs in the background
        (:meth:`.shared_memory.GraphsLock.start_clean`) until :meth:`_finish_cleaning`, which must come before this
        graph creates a participant."""
        self.cleaning = self.shm_lock.start_clean(self.env)

    def _finish_cleaning(self) -> None:
        """The second half, once: wait for the tool, hold the lock shared, log what was done."""
        finish, self.cleaning = self.cleaning, None
        if finish is not None:
            with open(self.out / "logs" / "shm_clean.log", "a") as log:
                print(finish(), file=log)

    def log_tail(self, name: str, lines: int = 5) -> str:
        """The last lines a node printed."""
        path = self.logs.get(name)
        text = path.read_text(errors="replace").strip().splitlines() if path and path.exists() else []
        return " | ".join(text[-lines:]) or "(no output)"

    # -- the run ------------------------------------------------------------------------------------
    @property
    def bag_path(self) -> Path:
        return self.out / "bag"

    def scenario(self) -> dict:
        """What the bag stores about the run."""
        c = self.config
        return {"scheme": c.scheme, "theta": point_value(c.theta),
                "parameters": list(c.parameter_names), "parameter_units": list(c.parameter_units),
                "output_unit": c.output_unit,
                "case": c.case, "seed": c.seed, "steps": c.steps,
                "mode": self.mode, "config": c.source, "overrides": {k: str(v) for k, v in self.overrides.items()},
                "plant": self.plant}

    def run(self, timeout_s: float | None = None) -> GraphResult:
        """Start the nodes, run to the end of the scenario, stop them; raise GraphError on failure.

        First the namespace is claimed on the domain (:mod:`.claim`): a second
        graph there is refused, naming the first, before anything is created.
        """
        try:
            self.claim = GraphClaim(self.domain_id, self.namespace, self.out)
        except GraphInUse as exc:
            raise GraphError(str(exc)) from None
        try:
            return self._run(timeout_s)
        finally:
            self.shm_lock.release()
            self.claim.release()

    def _run(self, timeout_s: float | None) -> GraphResult:
        (self.out / "logs").mkdir(parents=True, exist_ok=True)
        started = time.perf_counter()
        steps = self.config.steps
        run_s = steps * self.config.sample_time * 1.5 if self.mode == "realtime" else steps * 0.05
        limit = timeout_s or (60.0 + run_s + (self.plant_timeout if self.plant == "external" else 0.0))
        if self.record:
            with self.interrupts.protected():
                self.bag = self._open_bag()
        self._start_cleaning_shared_memory()  # it runs while this process forks and imports, below
        # Nodes that can be forked (.launcher) are started before this process imports rclpy, which cannot be
        # forked; they wait for the recorder's participant. Nodes started afresh come after it, so that its
        # participant's discovery wait (the stranger check) runs while they start.
        forks = bool(self.nodes) and launcher.can_fork(node_command(*EXECUTABLES[self.nodes[0]], self.env), self.env)
        context = executor = None
        try:
            for name in self.nodes if forks else ():
                self._start(name)
            try:
                import rclpy
                from rclpy.context import Context
                from rclpy.signals import SignalHandlerOptions

                from multiamc_graph.executors import make_executor
                from .recorder import Recorder
            except ImportError:  # a signal inside rclpy's C extension comes out as its 'not present on the system'
                if self.interrupts.interrupted:
                    raise Interrupted(self.interrupts.signum) from None
                raise
            self._finish_cleaning()  # before this graph's first participant
            for name in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "FASTRTPS_DEFAULT_PROFILES_FILE"):  # the recorder's too
                os.environ[name] = self.env[name]
            context = Context()
            rclpy.init(context=context, domain_id=self.domain_id, signal_handler_options=SignalHandlerOptions.NO)
            self.recorder = Recorder(self.namespace, self.config.scheme, self.mode, self.config.sample_time,
                                     self.bag, context, self.interrupts.protected, steps=steps,
                                     live=None if self.live is None else self.live.log, clock_topic=self.clock_topic,
                                     theta_star=self.config.theta if self.plant == "own" else None,
                                     hold_history=self.checks_strangers)
            if self.checks_strangers:
                self.stranger_check = StrangerCheck(
                    self.recorder, self.namespace, self.config.scheme, self.mode,
                    lambda name: self.clock_topic if name == "/clock" else self._topic(name), self.recorder.created,
                    own_first=True)
            executor = make_executor("events", context)
            executor.add_node(self.recorder)
            for name in self.nodes:
                if forks:  # they waited for the recorder's participant: it starts sooner, and with it the check
                    launcher.release(self.procs[name])
                else:
                    self._start(name)
            self._wait_for_plant(executor, started + limit)
            self._drain(executor, steps)
            self._wait_for_exit(executor)
        finally:
            with self.interrupts.protected():
                self._finish_cleaning()  # the tool ends before the lock is let go (Graph.run)
                codes = self.stop()
                self.reports = reports = self._reports()
                if self.bag is not None:
                    self._close_bag(reports)
                if executor is not None:
                    executor.shutdown()
                if self.recorder is not None:
                    self.recorder.destroy_node()
                if context is not None:
                    rclpy.try_shutdown(context=context)
        if self.unfinished_bag is not None:  # the run went well, the disk refused the bag's last write
            raise GraphError(f"writing the bag failed at step {self.recorder.recording.count('y')}, as it was "
                             f"closed ({self.unfinished_bag}); the run itself had ended")
        recording = self.recorder.recording
        wall = time.perf_counter() - started
        startup = (recording.first_y_at - started) if recording.first_y_at else None
        return GraphResult(recording, reports["plant"], startup, wall, codes, reports, list(self.failures),
                           list(self.restarts), dict(self.recorder.strangers), self.plant_summary())

    def plant_summary(self) -> dict:
        """Which plant ran; for an external one its node and the timing of y and u as the recorder saw them:
        the intervals between y samples, the late ones, and y(k) → u(k) (the supervisor and controller)."""
        if self.plant != "external":
            return {"source": "own"}
        from .recorder import ArrivalTiming
        timing = (self.recorder.recording.timing if self.recorder is not None
                  else ArrivalTiming(self.config.sample_time))
        return {"source": "external", "node": self.plant_node, "y_interval_ms": timing.intervals.summary(),
                "late_y": timing.late if self.mode == "realtime" else None, "y_to_u_ms": timing.answers.summary()}

    def _close_bag(self, reports: dict) -> None:
        """Store the outcome and finish the bag; if the disk refuses, leave what reached it for recover_bag."""
        try:
            self.bag.update_scenario(**self.outcome(reports))
            self.bag.close()
            self.bag_state = f"the bag so far, closed, in {self.bag_path}"
        except OSError as exc:
            self.bag.abandon()
            self.unfinished_bag = f"{exc.filename or self.bag.file}: {exc.strerror or exc}"
            self.bag_state = (f"the bag could not be finished ({self.unfinished_bag}); rebuild what reached the "
                              f"disk with scripts/recover_bag.py {self.bag_path}")

    def start_methods(self) -> dict[str, str]:
        """How each node's (last) process was started: 'fork' of this process or 'exec' of its command
        (:mod:`.launcher`)."""
        return {name: "fork" if isinstance(proc, launcher.ForkedProcess) else "exec"
                for name, proc in self.procs.items()}

    def steps_completed(self) -> int:
        """Steps whose u was recorded: the loop closed that far."""
        return self.recorder.recording.count("u") if self.recorder is not None else 0

    def outcome(self, reports: dict) -> dict:
        """What is known only at the end of a run (stored in the bag next to the scenario)."""
        return {"deadline_misses": reports["plant"].get("deadline_misses"), "restarts": self.restarts,
                "failures": self.failures, "rejected": {n: r.get("rejected", {}) for n, r in reports.items()},
                "interrupted": self.interrupts.interrupted, "steps_completed": self.steps_completed()}

    def _open_bag(self):
        from multiamc_bag import BagRecorder
        try:
            return BagRecorder(self.bag_path, self.namespace, self.config.sample_time, self.scenario(), qos_depth=DEPTH)
        except FileExistsError:
            raise GraphError(f"{self.bag_path} already exists: choose another --out") from None
        except OSError as exc:
            raise GraphError(f"cannot create the bag ({exc.filename or self.bag_path}: {exc.strerror or exc})") from None

    def _reports(self) -> dict[str, dict]:
        """The run report each node wrote at exit (empty for a node that wrote none)."""
        return {name: self._report(name) for name in NODES}

    def _spin(self, executor, seconds: float) -> None:
        """Deliver samples to the recorder for about ``seconds``; a failed bag write ends the run.

        The recorder takes what has come, then sleeps (BATCH_S in lock-step, REALTIME_BATCH_S in real time)
        when nothing was waiting: one wait per sample was the recorder's largest cost in lock-step, and in real
        time a recorder that woke at each sample competed for the cores with the loop's hops (results/profile.md).
        It is outside the loop, and the arrival times it keeps (the external plant's timing report) are the
        middleware's reception times (:func:`.recorder.arrival_time`), whenever the sample is taken.
        """
        end = time.monotonic() + seconds
        recording = self.recorder.recording
        pause = BATCH_S if self.mode == "lockstep" else REALTIME_BATCH_S
        while (left := end - time.monotonic()) > 0:
            # a signal during a callback is raised once spin_once has returned, never through the executor's
            # C++ (the EventsExecutor logs an exception that crosses it, with its traceback)
            with self.interrupts.protected():
                taken = recording.received
                executor.spin_once(timeout_sec=0)
                if recording.received == taken:
                    time.sleep(min(pause, left))
            error = self.recorder.write_error
            if error is not None:
                raise GraphError(f"writing the bag failed at step {self.recorder.recording.count('y')} "
                                 f"({error.filename or self.bag.file}: {error.strerror or error}); the run was stopped")

    def _wait_for_plant(self, executor, deadline: float) -> None:
        """Record until the plant has run every step.

        A node that dies stops a lock-step run at once. In real-time mode the
        loop goes on without it (the plant holds u, the controller holds β): a
        dead supervisor is restarted from its initial estimates (at most
        MAX_RESTARTS times; reported in ``restarts``), any other death is
        reported in ``failures`` and the run counts as failed. Without a plant
        among ``nodes`` (it runs elsewhere), until every started node has ended.
        """
        plant = self.procs.get("plant")  # None: the plant runs elsewhere (another host); wait for the others
        recording = self.recorder.recording
        if self.plant == "external":
            print(f"orchestrator: waiting up to {self.plant_timeout:g} s for the plant: a node publishing "
                  f"{self._topic('y')} and subscribing {self._topic('u')} (docs/graph.md, the plant contract)",
                  file=sys.stderr, flush=True)
        plant_deadline = time.perf_counter() + self.plant_timeout

        def running() -> bool:
            if plant is not None:
                return plant.poll() is None
            return any(p.poll() is None for p in self.procs.values())
        while running():
            self._spin(executor, self._until_next_look())
            self._check_strangers()
            if self.plant == "external":
                self._watch_external_plant(plant_deadline)
            for name, proc in list(self.procs.items()):
                if name == "plant" or proc.poll() is None or name in self.dead or self._completed(name):
                    continue
                self.dead.add(name)
                steps = recording.count("y")
                when = f"during the run at step {steps}" if steps else "during start-up"
                message = self._ended(name, when)
                if self.mode == "lockstep":
                    raise GraphError(message)
                if name == "supervisor" and len(self.restarts) < MAX_RESTARTS:
                    print(f"orchestrator: {message}; restarting it", file=sys.stderr, flush=True)
                    self.restarts.append(message)
                    self._clean_shared_memory()  # the dead supervisor's files, before its successor starts
                    self._start(name, "-p", "resume:=true")
                    self.resuming = (time.perf_counter(), recording.count("diagnostics"))
                    self.dead.discard(name)
                    continue
                print(f"orchestrator: {message}; the loop goes on without it", file=sys.stderr, flush=True)
                self.failures.append(message)
            self._check_resumed()
            if time.perf_counter() > deadline:
                raise GraphError("the run did not finish in time")
        if plant is not None and self.exit_code("plant") != 0:
            when = "during the run" if recording.count("y") else "during start-up"
            raise GraphError(self._ended("plant", when))

    def _until_next_look(self) -> float:
        """Seconds to record before the next round of checks: LOOK_S, but while the stranger check is pending,
        until the moment it may pass and then LOOK_S / 10, so that the plant is let go as soon as it can be."""
        if self.stranger_check is None:
            return LOOK_S
        return min(LOOK_S, max(LOOK_S / 10, self.stranger_check.ready_at - time.monotonic()))

    def _check_strangers(self) -> None:
        """Before step 0: once nobody outside the graph publishes on its topics, let the plant start (the
        recorder subscribes to y_history, the plant's last subscriber); GraphError naming them otherwise."""
        if self.stranger_check is None:
            return
        try:
            passed = self.stranger_check.passed()
        except StrangerFound as exc:
            raise GraphError(f"before step 0: {exc}") from None
        if passed:
            self.stranger_check = None
            self.recorder.release_history()

    def _check_resumed(self) -> None:
        """Kill a restarted supervisor that has sent no diagnostics RESUME_WAIT_S (plus the n + 1 steps of its
        filters' history) after its start, so that the death check restarts it once more. Fast DDS was seen,
        rarely, to leave a restarted supervisor's y subscription without samples for the rest of the run."""
        if self.resuming is None:
            return
        started, before = self.resuming
        if self.recorder.recording.count("diagnostics") > before:
            self.resuming = None
            return
        wait = RESUME_WAIT_S + (self.config.family.order + 1) * self.config.sample_time
        proc = self.procs["supervisor"]
        if time.perf_counter() - started > wait and proc.poll() is None:
            self.resuming = None
            print(f"orchestrator: the restarted supervisor sent nothing for {wait:.1f} s; killing it to start it "
                  f"again", file=sys.stderr, flush=True)
            proc.kill()
            proc.wait()

    def _topic(self, name: str) -> str:
        return f"{self.namespace.rstrip('/')}/{name}"

    def _publishers(self, topic: str) -> list:
        return self.recorder.get_publishers_info_by_topic(self._topic(topic))

    def _watch_external_plant(self, deadline: float) -> None:
        """GraphError when the external plant does not come, comes wrong, or stops before the last step."""
        recording = self.recorder.recording
        now = time.perf_counter()
        if self.plant_node is None:
            publishers = [i for i in self._publishers("y") if i.node_name != UNKNOWN_NODE]  # still being discovered
            if publishers:
                info = publishers[0]
                self.plant_node = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                print(f"orchestrator: plant {self.plant_node} publishes {self._topic('y')}", file=sys.stderr,
                      flush=True)
        if "y" not in recording.last_at:
            if recording.foreign["y"]:
                raise GraphError(f"the plant published {self._topic('y')} before the loop's subscribers had "
                                 f"matched (the first sample received was not its first): a plant must wait "
                                 f"until y has its 3 subscribers (supervisor, controller, recorder)")
            if now > deadline:
                raise GraphError(f"no plant within {self.plant_timeout:g} s: {self._plant_diagnosis()}")
            return
        steps = recording.count("y")
        silence = (max(SILENCE_S, SILENCE_STEPS * self.config.sample_time) if self.mode == "realtime"
                   else LOCKSTEP_SILENCE_S)
        if steps < self.config.steps and now - recording.last_at["y"] > silence:
            raise GraphError(f"the plant stopped: no y for {silence:g} s after step {steps - 1} "
                             f"({steps} of {self.config.steps} steps)")
        if self.mode == "lockstep" and steps >= min(CLOCK_STEPS, self.config.steps) and not recording.count("/clock"):
            raise GraphError(f"{self._no_clock()}, and y has come up to step {steps - 1}")
        answered = recording.count("u")
        if answered < steps and now - recording.last_at.get("u", recording.first_y_at) > silence:
            got = f"u only up to step {answered - 1}" if answered else "no u at all"
            raise GraphError(f"the loop does not close: y has come up to step {steps - 1}, {got}, and none for "
                             f"{silence:g} s ({self._why_no_u()}; logs/controller.log)")

    def _no_clock(self) -> str:
        return (f"lock-step: the plant publishes no clock on {self._topic('clock')} (the contract: "
                f"rosgraph_msgs/msg/Clock = k·Ts with each y(k); docs/graph.md, the plant contract)")

    def _plant_subscribes_u(self) -> bool:
        """Whether a node outside the graph (the plant) subscribes u."""
        return any(i.node_name not in ("supervisor", "recorder")
                   for i in self.recorder.get_subscriptions_info_by_topic(self._topic("u")))

    def _why_no_u(self) -> str:
        """The likeliest reason the controller's u does not come, for an external plant."""
        if not self._plant_subscribes_u():
            return (f"the plant does not subscribe {self._topic('u')}: the controller sends its first u only once "
                    f"u has matched the plant")
        return "a plant that published y before the controller had matched is taken for a stranger"

    def _plant_diagnosis(self) -> str:
        """What is wrong with the plant side of the graph, from the graph API."""
        from rclpy.qos import ReliabilityPolicy
        y, u = self._topic("y"), self._topic("u")
        publishers = self._publishers("y")
        if not publishers:
            return f"nobody publishes {y}"
        for info in publishers:
            name = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
            if info.topic_type != "std_msgs/msg/Float64":
                return f"{name} publishes {y} as {info.topic_type}, expected std_msgs/msg/Float64"
            if info.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
                return f"{name} publishes {y} best-effort; the loop needs reliable"
        names = ", ".join(node_names(publishers))
        if not self._plant_subscribes_u():
            return f"{names} publishes {y}, but no plant subscribes {u}"
        return f"{names} publishes {y} but sent no sample (it waits for more subscribers, or for something else?)"

    def _report(self, name: str) -> dict:
        """The run report the node wrote at exit (empty if none, or unreadable)."""
        try:
            return json.loads(self.report_path(name).read_text())
        except (OSError, ValueError):
            return {}

    def exit_code(self, name: str) -> int | None:
        """The node's exit code (None while it runs). A node whose middleware teardown outlived its 2 s after
        the report is ended by SIGALRM (multiamc_graph.node); its code is then the one its report gives."""
        code = self.procs[name].returncode
        if code == -signal.SIGALRM:
            return self._report(name).get("exit_code", code)
        return code

    def _ended(self, name: str, when: str) -> str:
        """'node NAME exited with code N WHEN; its log ends: ...' (for a process a signal ended: 'was killed by
        SIGNAME (exit code -N)')."""
        code, how = self.exit_code(name), None
        if code is not None and code < 0:
            try:
                how = f"was killed by {signal.Signals(-code).name} (exit code {code})"
            except ValueError:
                pass
        return f"node {name} {how or f'exited with code {code}'} {when}; its log ends: {self.log_tail(name)}"

    def _completed(self, name: str) -> bool:
        """A node that ended by itself after the last step (exit 0, its report says so)."""
        return self.exit_code(name) == 0 and self._report(name).get("steps") == self.config.steps

    def _drain(self, executor, steps: int) -> None:
        """Receive what is still in flight until every loop topic has all its steps."""
        recording = self.recorder.recording
        topics = [t.name for t in graph_topics(self.config.scheme, self.mode) if t.name != "y_history"]
        deadline = time.monotonic() + (0.5 if self.failures or self.restarts else STOP_GRACE_S)
        while any(recording.count(t) < steps for t in topics) and time.monotonic() < deadline:
            self._spin(executor, 0.02)
        short = {t: recording.count(t) for t in topics if recording.count(t) < steps}
        if short and not (self.failures or self.restarts):
            if self.plant == "external" and short.get("/clock") == 0:
                raise GraphError(self._no_clock())
            counts = ", ".join(f"{t} {n}" for t, n in short.items())
            raise GraphError(f"recording incomplete after the run: of {steps} steps the bag holds {counts}")

    def _wait_for_exit(self, executor) -> None:
        """The supervisor and controller end by themselves after the last step; give them a moment."""
        end = time.monotonic() + EXIT_WAIT_S
        while any(p.poll() is None for p in self.procs.values()) and time.monotonic() < end:
            self._spin(executor, 0.02)

    def stop(self) -> dict[str, int]:
        """SIGINT every node still running, then SIGTERM, then SIGKILL; return the exit codes."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [p for p in self.procs.values() if p.poll() is None]
            if not alive:
                break
            for p in alive:
                p.send_signal(sig)
            end = time.monotonic() + STOP_GRACE_S
            for p in alive:
                try:
                    p.wait(max(0.0, end - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        return {name: self.exit_code(name) for name in self.procs}
