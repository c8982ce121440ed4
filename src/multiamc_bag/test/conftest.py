import pytest

from bag_recording import CONFIG, SCHEMES, THETA, write_run
from multiamc_core.config import load_config
from multiamc_core.simulation import simulate


@pytest.fixture(scope="session")
def config():
    return load_config(CONFIG)


@pytest.fixture(scope="session")
def trajectories(config):
    return {s: simulate(config, s, [THETA], ["ideal"], [0]) for s in SCHEMES}


@pytest.fixture(scope="session")
def bags(tmp_path_factory, config, trajectories):
    root = tmp_path_factory.mktemp("bags")
    out = {}
    for scheme, tr in trajectories.items():
        out[scheme] = root / scheme
        write_run(out[scheme], config, tr)
    return out
