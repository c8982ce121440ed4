"""A node's end: its report is written first; a middleware teardown that hangs after it (even holding the GIL,
where no watchdog thread can run) is ended by the kernel within TEARDOWN_S, and the report says the exit code."""
import json
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from multiamc_graph.node import TEARDOWN_S

HANGING_TEARDOWN = textwrap.dedent("""
    import ctypes, sys, types
    from multiamc_graph import node as graph_node

    class Stuck:
        runtime = {"report_path": sys.argv[1]}
        outcome = None
        scheduling = None
        def get_logger(self):
            raise AssertionError("nothing to log")
        def report(self):
            return {"steps": 3}
        def destroy_node(self):
            ctypes.PyDLL(None).sleep(30)  # a C call that keeps the GIL: no Python thread runs meanwhile

    graph_node._shutdown(Stuck())
    print("teardown returned")
""")


@pytest.mark.alone
def test_a_teardown_that_hangs_holding_the_gil_is_ended_after_the_report(tmp_path):
    report = tmp_path / "report.json"
    started = time.monotonic()
    out = subprocess.run([sys.executable, "-c", HANGING_TEARDOWN, str(report)], capture_output=True, text=True,
                         timeout=20)
    took = time.monotonic() - started
    assert out.returncode == -signal.SIGALRM, out.stderr
    assert "teardown returned" not in out.stdout and "Traceback" not in out.stderr
    assert TEARDOWN_S <= took < TEARDOWN_S + 5
    written = json.loads(report.read_text())
    assert written["steps"] == 3 and written["exit_code"] == 0


WRITES_ITS_REPORT = textwrap.dedent("""
    import sys, types
    from multiamc_graph import node as graph_node

    class Done:
        runtime = {"report_path": sys.argv[1]}
        outcome = None
        scheduling = None
        def get_logger(self):
            return types.SimpleNamespace(error=lambda message: print("error:", message))
        def report(self):
            return {"steps": 3}
        def destroy_node(self):
            pass

    sys.exit(graph_node._shutdown(Done()))
""")


def _end(report) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", WRITES_ITS_REPORT, str(report)], capture_output=True, text=True,
                          timeout=20)


def test_the_report_replaces_the_file_whole_so_a_reader_never_sees_half_of_it(tmp_path):
    report = tmp_path / "report.json"
    report.write_text("{}")
    before = report.stat().st_ino
    out = _end(report)
    assert out.returncode == 0, out.stdout + out.stderr
    assert json.loads(report.read_text())["steps"] == 3
    assert report.stat().st_ino != before, "the report was written in place: a reader could read half of it"
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]


def test_a_report_that_cannot_be_written_is_said_and_leaves_nothing(tmp_path):
    out = _end(tmp_path / "gone" / "report.json")
    assert out.returncode == 1 and "cannot write the run report" in out.stdout
    assert "Traceback" not in out.stderr and list(tmp_path.iterdir()) == []
