"""The test sessions' ROS_DOMAIN_IDs: two pytest-xdist workers never hand out the same one."""
import itertools

from multiamc_graph.testing import DOMAIN_IDS, domain_ids


def _first(worker: str, base: int, count: int = DOMAIN_IDS // 2) -> list:
    environ = {"PYTEST_XDIST_WORKER_COUNT": "2", "PYTEST_XDIST_WORKER": worker,
               "MULTIAMC_TEST_DOMAIN_BASE": str(base)}
    return list(itertools.islice(domain_ids(environ), count))


def test_two_workers_hand_out_disjoint_valid_domains_whatever_their_bases():
    for base0, base1 in ((7, 8), (0, 0), (4242, 17)):  # workers started one after the other have close process ids
        gw0, gw1 = _first("gw0", base0), _first("gw1", base1)
        assert len(set(gw0)) == len(gw0) and len(set(gw1)) == len(gw1)  # no domain twice before the slice wraps
        assert not set(gw0) & set(gw1)
        assert all(1 <= d <= DOMAIN_IDS for d in gw0 + gw1)


def test_one_process_without_workers_has_the_whole_range():
    ids = list(itertools.islice(domain_ids({"MULTIAMC_TEST_DOMAIN_BASE": "100"}), DOMAIN_IDS))
    assert sorted(ids) == list(range(1, DOMAIN_IDS + 1)) and ids[0] == 101
