"""The plant's settle before its first sample, counted per participant (multiamc_graph.settle)."""
from types import SimpleNamespace

from multiamc_graph.settle import ReaderSettle, participant_of


def test_each_participant_settles_from_its_own_first_reader():
    settle = ReaderSettle(0.3)
    a, b = b"a" * 12, b"b" * 12
    assert not settle.settled(10.0, [a])
    assert not settle.settled(10.29, [a, a])
    assert settle.settled(10.3, [a, a])  # a second reader of a counts from a's first
    assert not settle.settled(10.5, [a, a, b])  # b is new: the whole settle again, for b
    assert not settle.settled(10.79, [a, b])
    assert settle.settled(10.8, [a, b])
    assert settle.settled(10.8, [])  # nobody listed: nothing to wait for (the counts are checked apart)


def test_a_participant_is_the_gid_prefix_of_its_endpoints():
    reader = SimpleNamespace(endpoint_gid=list(range(16)))
    other_reader_same_participant = SimpleNamespace(endpoint_gid=list(range(12)) + [9, 9, 9, 9])
    assert participant_of(reader) == bytes(range(12)) == participant_of(other_reader_same_participant)
