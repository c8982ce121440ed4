"""(c) check_complete names the topic and the first bad step."""
import pytest
from bag_recording import short_trajectories, write_run

from multiamc_bag import BagError, check_complete, read_bag


@pytest.fixture(scope="module")
def short(config):
    return short_trajectories(config)


@pytest.mark.parametrize("topic, step, message", [
    ("u", 17, r"/multiamc/u: step 17 missing"),
    ("beta", 0, r"/multiamc/beta: step 0 missing"),
    ("/clock", 39, r"/clock: step 39 missing"),
    ("diagnostics", 39, r"/multiamc/diagnostics: step 39 missing \(the bag ends at step 38 of 40\)"),
])
def test_missing_step(tmp_path, config, short, topic, step, message):
    write_run(tmp_path / "bag", config, short, skip=(topic, step))
    with pytest.raises(BagError, match=message):
        read_bag(tmp_path / "bag")
    run = read_bag(tmp_path / "bag", complete=False)
    with pytest.raises(BagError, match=message):
        check_complete(run)


@pytest.mark.parametrize("topic", ["y", "theta_sigma", "y_history"])
def test_duplicated_step(tmp_path, config, short, topic):
    write_run(tmp_path / "bag", config, short, duplicate=(topic, 0 if topic == "y_history" else 23))
    message = "expected one message, found 2" if topic == "y_history" else "step 23 recorded 2 times"
    with pytest.raises(BagError, match=f"/multiamc/{topic}: {message}"):
        read_bag(tmp_path / "bag")


def test_complete_short_run_passes(tmp_path, config, short):
    write_run(tmp_path / "bag", config, short)
    check_complete(read_bag(tmp_path / "bag"))


@pytest.mark.parametrize("bad, message", [
    ("clock", r"/clock: step 2 carries 123 ns, expected 200000000 ns"),
    ("diagnostics", r"/multiamc/diagnostics: step 2 carries k = 7"),
])
def test_wrong_clock_or_diagnostics_step(tmp_path, bad, message):
    from multiamc_bag import BagRecorder
    with BagRecorder(tmp_path / "bag", "/multiamc", 0.1, {"scheme": "appc", "steps": 3, "mode": "lock-step"}) as rec:
        rec.write("y_history", 0, [0.0])
        for k in range(3):
            for topic in ("y", "u", "y_ref", "theta_sigma"):
                rec.write(topic, k, 0.0)
            rec.write("/clock", k, 123 if (bad, k) == ("clock", 2) else k * 100_000_000)
            rec.write("diagnostics", k, [7 if (bad, k) == ("diagnostics", 2) else k, 1, 0.0, 0.5])
    with pytest.raises(BagError, match=message):
        read_bag(tmp_path / "bag")
