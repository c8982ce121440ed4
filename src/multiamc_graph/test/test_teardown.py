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
