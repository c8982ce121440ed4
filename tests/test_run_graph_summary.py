"""summary.json's `error`: null only for a run that succeeded. A node that failed while the loop went on without
it (real time) makes the run fail, and the summary says why, as the command's FAILED line does."""
from types import SimpleNamespace

import numpy as np

import run_graph

FAILURE = "node controller was killed by SIGKILL (exit code -9) during the run at step 28; its log ends: ..."


def _summary(failures):
    reports = {"plant": {"deadline_misses": 3}, "supervisor": {}, "controller": {}}
    graph = SimpleNamespace(reports=reports, mode="realtime", namespace="/multiamc", bag_path="run/bag",
                            interrupts=SimpleNamespace(interrupted=False), steps_completed=lambda: 30,
                            plant="own", start_methods=lambda: {}, nodes=("plant", "supervisor", "controller"))
    result = SimpleNamespace(failures=failures, restarts=[], startup_s=1.3, wall_s=4.0, exit_codes={},
                             node_reports=reports, foreign=lambda: {}, strangers={})
    config = SimpleNamespace(scheme="multi-amc", theta=np.array([0.05]), case="ideal", seed=0, steps=30,
                             source="config/two_cart.yaml")
    return run_graph.summary_of(config, graph, result, {"rms": 1.0})


def test_a_run_where_a_node_failed_has_the_failure_as_its_error():
    summary = _summary([FAILURE])
    assert summary["error"] == FAILURE and summary["failures"] == [FAILURE]


def test_a_run_that_succeeded_has_no_error():
    assert _summary([])["error"] is None
