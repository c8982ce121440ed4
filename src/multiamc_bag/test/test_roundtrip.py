"""(a) A bag written from an in-process simulation reads back exactly, with the same metrics (p = 1 and p = 2)."""
import json
import math

import numpy as np
import pytest
from bag_recording import NAMESPACE, SCHEMES, diagnostics_row, scenario

from multiamc_bag import BagRecorder, read_bag, run_metrics
from multiamc_bag.storage import SCENARIO_FILE


@pytest.fixture(params=["p1", "p2"])
def recorded(request):
    """(config, trajectories, bags) of config/two_cart.yaml (p = 1, N = 7) or config/two_cart_mass_grid.yaml (p = 2, N = 12)."""
    suffix = "" if request.param == "p1" else "_p2"
    return tuple(request.getfixturevalue(name + suffix) for name in ("config", "trajectories", "bags"))


@pytest.mark.parametrize("scheme", SCHEMES)
def test_arrays_equal_the_trajectories(scheme, recorded):
    config, trajectories, bags = recorded
    tr = trajectories[scheme]
    p = config.parameter_count
    run = read_bag(bags[scheme])
    steps = tr.y.shape[1]
    assert run.steps == steps and run.sample_time == config.sample_time
    assert run.scenario == {**scenario(config, scheme, steps), "namespace": NAMESPACE, "sample_time": config.sample_time}
    assert run.parameter_count == p and run.parameter_names == list(config.parameter_names)
    np.testing.assert_array_equal(run.theta_star, config.theta if p > 1 else [0.05])
    for name in ("y", "u", "y_ref"):
        np.testing.assert_array_equal(getattr(run, name), getattr(tr, name)[0], err_msg=name)
    assert run.theta_sigma.shape == (steps, p)
    np.testing.assert_array_equal(run.theta_sigma, tr.theta_sigma[0])
    if scheme == "appc":
        assert run.beta is None and run.sigma is None
    else:
        np.testing.assert_array_equal(run.beta, tr.beta[0])
        np.testing.assert_array_equal(run.sigma, tr.sigma[0])
    rows = np.array([diagnostics_row(tr, k) for k in range(steps)])
    m = (7 if p == 1 else 12) if scheme == "multi-amc" else 1
    assert rows.shape[1] == 2 + m + m * p
    assert run.performance.shape == (steps, m) and run.estimates.shape == (steps, m, p)
    np.testing.assert_array_equal(run.performance, rows[:, 2:2 + m])
    np.testing.assert_array_equal(run.estimates, rows[:, 2 + m:].reshape(steps, m, p))
    np.testing.assert_array_equal(run.estimates[:, -1], tr.theta_sigma[0] - (m - 1))  # θ_M: its p values in a row
    np.testing.assert_array_equal(run.y_history, [0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(run.clock, np.arange(steps) * 100_000_000)
    np.testing.assert_array_equal(run.time, tr.time)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_metrics_equal_the_in_process_ones(scheme, recorded):
    config, trajectories, bags = recorded
    tr = trajectories[scheme]
    expected = {k: v[0].item() for k, v in tr.metrics().items()}
    got = run_metrics(read_bag(bags[scheme]))
    assert got["rms"] == expected["rms"]
    for key in ("convergence_s", "switches"):
        if math.isnan(expected[key]):
            assert got[key] is None, key
        else:
            assert got[key] == expected[key], key
    assert got["diverged"] is bool(expected["diverged"]) is False
    if config.parameter_count == 1:  # a float, as before θ ∈ R^p
        assert type(got["final_theta_sigma"]) is float and got["final_theta_sigma"] == tr.theta_sigma[0, -1, 0]
    else:
        assert got["final_theta_sigma"] == tr.theta_sigma[0, -1].tolist()
        assert all(type(v) is float for v in got["final_theta_sigma"])
    assert got["final_sigma"] == (None if tr.sigma is None else tr.sigma[0, -1] + 1)
    json.dumps(got, allow_nan=False)


def test_scenario_sidecar_and_no_overwrite(bags, config):
    assert (bags["amc"] / SCENARIO_FILE).is_file()
    with pytest.raises(FileExistsError, match="not overwriting"):
        BagRecorder(bags["amc"], NAMESPACE, config.sample_time, {"scheme": "amc"})


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="namespace"):
        BagRecorder(tmp_path / "a", "multiamc", 0.1, {})
    with pytest.raises(ValueError, match="contradicts"):
        BagRecorder(tmp_path / "b", "/m", 0.1, {"sample_time": 0.2})
    with BagRecorder(tmp_path / "c", "/m", 0.1, {"scheme": "amc"}) as rec:
        with pytest.raises(ValueError, match="unknown topic 'x'"):
            rec.write("x", 0, 1.0)
        with pytest.raises(ValueError, match="step must be >= 0"):
            rec.write("y", -1, 1.0)
    rec.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        rec.write("y", 0, 1.0)

