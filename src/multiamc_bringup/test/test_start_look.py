"""When the orchestrator looks again before step 0: as soon as its stranger check may pass, not on its 50 ms beat."""
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from multiamc_bringup.graph import LOOK_S, Graph
from multiamc_core.config import load_config

ROOT = Path(__file__).resolve().parents[3]
INSTALL = ROOT / "ros2_ws" / "install"

pytestmark = pytest.mark.skipif(not (INSTALL / "setup.bash").exists(), reason="build the workspace first")


@pytest.fixture
def graph(tmp_path):
    return Graph(load_config(ROOT / "config" / "two_cart.yaml"), {}, "realtime", "/look", tmp_path, INSTALL)


def test_without_a_pending_check_it_looks_on_its_beat(graph):
    assert graph.stranger_check is None and graph._until_next_look() == LOOK_S


def test_a_check_that_may_pass_soon_is_looked_at_then(graph):
    graph.stranger_check = SimpleNamespace(ready_at=time.monotonic() + 0.02)
    assert LOOK_S / 10 <= graph._until_next_look() <= 0.02


def test_a_check_far_from_passing_waits_a_beat(graph):
    graph.stranger_check = SimpleNamespace(ready_at=time.monotonic() + 1.0)
    assert graph._until_next_look() == LOOK_S


def test_a_check_that_may_pass_but_has_not_is_looked_at_often(graph):
    graph.stranger_check = SimpleNamespace(ready_at=time.monotonic() - 0.5)
    assert graph._until_next_look() == LOOK_S / 10
