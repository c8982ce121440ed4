import numpy as np
import pytest

from bag_recording import CONFIG, CONFIG_P2, SCHEMES, THETA, write_run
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


@pytest.fixture(scope="session")
def config_p2():
    """config/two_cart_mass_grid.yaml: θ ∈ R^2, N = 12 candidates."""
    return load_config(CONFIG_P2)


@pytest.fixture(scope="session")
def trajectories_p2(config_p2):
    return {s: simulate(config_p2, s, config_p2.theta[None], ["ideal"], [0]) for s in SCHEMES}


@pytest.fixture(scope="session")
def bags_p2(tmp_path_factory, config_p2, trajectories_p2):
    root = tmp_path_factory.mktemp("bags_p2")
    out = {}
    for scheme, tr in trajectories_p2.items():
        out[scheme] = root / scheme
        write_run(out[scheme], config_p2, tr)
    return out
