"""The orchestrator's view of a node's exit code: a node ended by its teardown alarm (SIGALRM, after its report)
counts with the code its report gives; any other end counts as the process's own code."""
import json
import signal
from types import SimpleNamespace

import pytest

from multiamc_bringup.graph import Graph


def _graph(tmp_path, returncode, report):
    path = tmp_path / "plant_report.json"
    if report is not None:
        path.write_text(json.dumps(report))
    graph = SimpleNamespace(procs={"plant": SimpleNamespace(returncode=returncode)},
                            report_path=lambda name: tmp_path / f"{name}_report.json")
    graph._report = lambda name: Graph._report(graph, name)
    return graph


@pytest.mark.parametrize("returncode, report, expected", [
    (-signal.SIGALRM, {"steps": 100, "exit_code": 0}, 0),  # teardown outlived its 2 s after a good run
    (-signal.SIGALRM, {"steps": 40, "exit_code": 1}, 1),  # ... after a failed run
    (-signal.SIGALRM, None, -signal.SIGALRM),  # no report: the alarm is all there is
    (-signal.SIGKILL, {"steps": 100, "exit_code": 0}, -signal.SIGKILL),  # killed: not the report's word
    (3, {"steps": 0, "exit_code": 3}, 3),
    (None, None, None),  # still running
])
def test_exit_code(tmp_path, returncode, report, expected):
    assert Graph.exit_code(_graph(tmp_path, returncode, report), "plant") == expected
