"""Shared fixtures of the repository-level tests (scripts, graph, end to end)."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))


@pytest.fixture(scope="session")
def workspace():
    """The built colcon workspace (built here if ./scripts/test did not already)."""
    if not (ROOT / "ros2_ws" / "install" / "setup.bash").exists():
        subprocess.run([str(ROOT / "scripts" / "build")], check=True)
    return ROOT / "ros2_ws" / "install"


@pytest.fixture(scope="session")
def default_config_path():
    return ROOT / "config" / "two_cart.yaml"

