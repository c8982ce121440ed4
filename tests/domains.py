"""What the repository-level tests share: the repository, the install space, ROS_DOMAIN_IDs that never collide."""
import threading
import time
from pathlib import Path

from multiamc_graph.testing import next_domain

ROOT = Path(__file__).resolve().parent.parent
INSTALL = ROOT / "ros2_ws" / "install"

next_domain_id = next_domain  # one sequence for the node tests and these: never the same domain twice at once


def signal_when(graph, name: str, at_step: int, sig) -> threading.Thread:
    """Send ``sig`` to the graph's node ``name`` once its recorder holds ``at_step`` samples of y (a thread)."""
    def run():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            rec = graph.recorder.recording if graph.recorder is not None else None
            proc = graph.procs.get(name)
            if proc is not None and rec is not None and rec.count("y") >= at_step:
                proc.send_signal(sig)
                return
            time.sleep(0.01)
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread
