"""Fixtures of every test directory of the repository."""
import os

import pytest


@pytest.fixture(autouse=True)
def _hold_the_shared_memory_lock_beside_other_workers():
    """On a pytest-xdist worker, each test holds the machine's shared-memory lock shared
    (:class:`multiamc_bringup.shared_memory.GraphsLock`), so that no graph started by a test beside it runs
    ``fastdds shm clean`` while this test creates participants outside a graph (a node started by hand, a ros2
    tool). The tests marked ``alone`` run without workers, where graphs clean as they do for users."""
    if "PYTEST_XDIST_WORKER" not in os.environ:
        yield
        return
    from multiamc_bringup.shared_memory import GraphsLock
    lock = GraphsLock()
    problem = lock.hold()
    assert not problem, problem
    yield
    lock.release()
