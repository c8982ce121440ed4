"""The node table that Graph (run_graph.py) and launch/graph.launch.py share, and the launch file built on it.

The `launch` package is not on PyPI, so the launch file is loaded here with stand-ins for launch and
launch_ros that record what it asks for; it was not run by `ros2 launch`.
"""
import importlib.util
import shlex
import sys
import types
from pathlib import Path

import pytest
import yaml

from multiamc_bringup.graph import Graph, find_executable, node_command, workspace_environment
from multiamc_bringup.node_table import NODE_TABLE
from multiamc_core.config import load_config
from multiamc_graph.topics import NODES

ROOT = Path(__file__).resolve().parents[3]
INSTALL = ROOT / "ros2_ws" / "install"
CONFIG = ROOT / "config" / "two_cart.yaml"
LAUNCH = INSTALL / "multiamc_bringup" / "share" / "multiamc_bringup" / "launch" / "graph.launch.py"

pytestmark = pytest.mark.skipif(not (INSTALL / "setup.bash").exists(), reason="build the workspace first")


def test_the_table_names_every_node_once_with_the_plant_last_and_its_executable_installed():
    assert sorted(e.name for e in NODE_TABLE) == sorted(NODES) and NODE_TABLE[-1].name == "plant"
    env = workspace_environment(INSTALL)
    for entry in NODE_TABLE:
        exe = find_executable(entry.package, entry.executable, env)
        assert exe.parts[-3:] == ("lib", entry.package, entry.executable)
        setup = (ROOT / "src" / entry.package / "setup.py").read_text()
        # the console script runs package.executable:main, which the graph starts as python -m package.executable
        assert f'"{entry.executable} = {entry.package}.{entry.executable}:main"' in setup, entry
        command = node_command(entry.package, entry.executable, env)
        assert command[-2:] == ["-m", f"{entry.package}.{entry.executable}"]
        assert command[:-2] == shlex.split(exe.read_text().splitlines()[0][2:])  # the script's own interpreter


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _load_launch_file(monkeypatch):
    """graph.launch.py as installed, with launch and launch_ros replaced by recorders of their calls."""
    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]
    stubs = {"launch": {"LaunchDescription": _Recorded}, "launch.actions": {
        "DeclareLaunchArgument": _Recorded, "OpaqueFunction": _Recorded},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration}, "launch_ros": {},
        "launch_ros.actions": {"Node": _Recorded}}
    for name, attributes in stubs.items():
        monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(**attributes))
    spec = importlib.util.spec_from_file_location("graph_launch", LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _launched(monkeypatch, **given):
    description = _load_launch_file(monkeypatch).generate_launch_description()
    (actions,) = description.args
    defaults = {a.args[0]: a.kwargs["default_value"] for a in actions if "default_value" in a.kwargs}
    (opaque,) = [a for a in actions if "function" in a.kwargs]
    return opaque.kwargs["function"]({**defaults, **given})


@pytest.mark.parametrize("plant", ["own", "external"])
def test_the_launch_file_starts_the_table_s_nodes_with_the_arguments_run_graph_gives(monkeypatch, tmp_path, plant):
    nodes = _launched(monkeypatch, params_file=str(CONFIG), namespace="/lab", mode="realtime", plant=plant)
    graph = Graph(load_config(CONFIG), {}, "realtime", "/lab", tmp_path, INSTALL, plant=plant)
    started = [e for e in NODE_TABLE if e.name in graph.nodes]
    assert [(n.kwargs["package"], n.kwargs["executable"]) for n in nodes] == [(e.package, e.executable)
                                                                               for e in started]
    for node, entry in zip(nodes, started):
        command = graph._command(entry.name)
        assert command[command.index("--ros-args") - 2:command.index("--ros-args")] == [
            "-m", f"{entry.package}.{entry.executable}"]
        command = command[command.index("--ros-args") - 1:]  # from here on as if it were the executable's
        assert command[1] == "--ros-args"
        args = node.kwargs["ros_arguments"]
        assert command[2:4] == args[:2] == ["--params-file", str(CONFIG)]  # the scenario file first, in both

        def items(words, flag):
            return [words[i + 1] for i in range(len(words) - 1) if words[i] == flag]
        assert items(command[2:], "-r") == items(args, "-r") == ["__ns:=/lab", "/clock:=/lab/clock"]
        # what the launch file gives as -p, the orchestrator writes into the node's own params file (no -p:
        # rcl would re-read what a user typed), with what only it adds: its recorder, the reports, and the plant's
        # discovery wait of 0 (the orchestrator's recorder looks for strangers, and holds the plant back meanwhile)
        (own,) = items(command[2:], "--params-file")[1:]
        written = yaml.safe_load(open(own))[f"/**/{entry.name}"]["ros__parameters"]
        for item in items(args, "-p"):
            name, value = item.split(":=")
            assert str(written[name]) == value
        assert items(command[2:], "-p") == []
        only_here = {"with_recorder", "report_path", "match_timeout"} | ({"discovery_wait"} if entry.name == "plant"
                                                                          else set())
        assert set(written) - {name.split(":=")[0] for name in items(args, "-p")} <= only_here, written


def test_the_launch_file_needs_a_params_file(monkeypatch):
    with pytest.raises(RuntimeError, match="params_file:="):
        _launched(monkeypatch)
