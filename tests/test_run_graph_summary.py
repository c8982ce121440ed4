"""What a run's summary says: `error` null only for a run that succeeded (a node that failed while the loop went on
without it, in real time, makes the run fail, and the summary says why, as the command's FAILED line does); the
RMS in the plant's output unit."""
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


def test_the_rms_line_carries_the_plants_output_unit_or_none():
    from simulate import format_metrics
    metrics = {"rms": 0.25, "convergence_s": 1.0, "switches": 1, "final_sigma": 2, "final_theta_sigma": 0.5,
               "diverged": False}
    for unit, shown in (("rad", ": 0.25 rad\n"), ("", ": 0.25\n"), ("m", ": 0.25 m\n")):
        config = SimpleNamespace(scheme="amc", case="ideal", seed=0, steps=1000, sample_time=0.1,
                                 parameter_count=1, theta=np.array([0.5]), parameter_units=("N/m",),
                                 output_unit=unit)
        assert shown in format_metrics(config, metrics) + "\n"


def test_an_external_plant_sampling_at_another_rate_than_ts_is_warned_about(capsys, tmp_path):
    config = SimpleNamespace(scheme="amc", case="ideal", seed=0, steps=100, sample_time=0.1, parameter_count=1,
                             theta=np.array([0.5]), parameter_units=("N/m",), output_unit="m")
    metrics = {"rms": 0.25, "convergence_s": 1.0, "switches": 1, "final_sigma": 2, "final_theta_sigma": 0.5,
               "diverged": False}
    for p50, warned in ((50.0, True), (100.3, False), (130.0, True)):
        summary = dict(metrics, bag="b", external_plant={"node": "/multiamc/rig", "late_y": 0, "y_to_u_ms": {},
                                                          "y_interval_ms": {"p50": p50, "max": p50 + 1}})
        run_graph.print_summary(config, summary, tmp_path)
        out = capsys.readouterr().out
        assert (f"warning: the plant's y came every {p50:.1f} ms (p50), not every Ts = 100 ms" in out) == warned
