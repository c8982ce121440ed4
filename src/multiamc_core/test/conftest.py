import pathlib

import pytest

from multiamc_core.config import load_config

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[3] / "config"


@pytest.fixture(scope="session")
def config():
    return load_config(CONFIG_DIR / "two_cart.yaml")


@pytest.fixture(scope="session")
def printed_config():
    return load_config(CONFIG_DIR / "paper_as_printed.yaml")
