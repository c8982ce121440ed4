"""The plant node's logic on an in-memory transport."""
import pathlib

import numpy as np
import pytest

from multiamc_core.config import load_config
from multiamc_core.simulation import make_plant
from multiamc_plant.plant_node import PlantNode
from multiamc_transport.runtime import RUNTIME_PARAMETERS, MatchTimeout, RunFailure, Shutdown
from multiamc_transport.testing import FakeNode

CONFIG = pathlib.Path(__file__).resolve().parents[3] / "config" / "two_cart.yaml"


def _runtime(**kw):
    return dict(RUNTIME_PARAMETERS, settle_time=0.0, **kw)


def test_lockstep_plant_applies_each_u_before_the_next_step():
    config = load_config(CONFIG, {"scenario.duration": 3.0, "scenario.case": "noisy", "scenario.theta": 0.3})
    inputs = np.sin(np.arange(30))
    node = FakeNode(lambda n, topic, value: topic == "y" and n.deliver("u", float(inputs[len(n.published["y"]) - 1])))
    report = PlantNode(config, node, _runtime()).run(Shutdown())
    reference = make_plant(config, [0.3], ["noisy"], [config.seed])
    expected = []
    for u in inputs:
        expected.append(reference.measure()[0])
        reference.actuate(np.array([u]))
    assert node.published["y"] == pytest.approx(expected, abs=0)
    assert node.published["y_history"][0] == pytest.approx(reference.past_outputs[0])
    assert node.published["/clock"] == [round(k * 0.1 * 1e9) for k in range(30)]
    assert report["steps"] == 30 and report["deadline_misses"] == 0


def test_lockstep_plant_fails_clearly_when_u_stops():
    config = load_config(CONFIG, {"scenario.duration": 1.0})
    node = FakeNode()
    with pytest.raises(RunFailure, match="no u for step 0"):
        PlantNode(config, node, _runtime(step_timeout=0.05)).run(Shutdown())


def test_plant_waits_for_its_subscribers_and_names_the_topic():
    config = load_config(CONFIG, {"scenario.duration": 1.0})
    node = FakeNode()
    node.matches["y"] = 1  # supervisor and controller expected: 2
    with pytest.raises(MatchTimeout, match="topic y: 1 of 2"):
        PlantNode(config, node, _runtime(match_timeout=0.05)).run(Shutdown())
    assert node.published["y"] == []


def test_realtime_plant_counts_a_late_u_as_one_deadline_miss():
    config = load_config(CONFIG, {"scenario.duration": 1.0})

    def late_for_step_3(n, topic, value):
        if topic == "y":
            k = len(n.published["y"]) - 1
            for late in ([] if k == 3 else [3] if k == 4 else []):
                n.deliver("u", float(late))
            if k != 3:
                n.deliver("u", float(k))

    node = FakeNode(late_for_step_3)
    report = PlantNode(config, node, _runtime(mode="realtime")).run(Shutdown())
    assert report["mode"] == "realtime" and report["steps"] == 10
    assert report["deadline_misses"] == 1
    assert node.published["/clock"] == [round(k * 0.1 * 1e9) for k in range(10)]
