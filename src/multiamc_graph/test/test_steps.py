"""Step placement by publication sequence number (multiamc_graph.steps), without ROS."""
import itertools
import random

import pytest

from multiamc_graph.steps import CommandSteps, SequenceSteps, foreign_counts


def info(n):
    return {"publication_sequence_number": n, "source_timestamp": 0, "received_timestamp": 0}


def test_sample_n_is_step_n_minus_one():
    steps = SequenceSteps("y")
    assert [steps.step(info(n)) for n in range(1, 6)] == [0, 1, 2, 3, 4]
    assert steps.foreign == 0


def test_a_foreign_sample_is_set_aside_and_does_not_shift_the_steps():
    steps = SequenceSteps("u")
    assert steps.step(info(1)) == 0
    assert steps.step(info(2)) == 1
    # a stranger's writer starts its own numbering at 1, then 2, ...
    assert steps.step(info(1)) is None
    assert steps.step(info(2)) is None
    assert steps.step(info(3)) == 2  # the graph's writer goes on where it was
    assert steps.step(info(7)) is None  # a number ahead of the sequence is not the graph's either
    assert steps.step(info(4)) == 3
    assert steps.foreign == 3


def test_a_duplicate_is_foreign():
    steps = SequenceSteps("y")
    assert steps.step(info(1)) == 0
    assert steps.step(info(1)) is None
    assert steps.step(info(2)) == 1
    assert steps.foreign == 1


def test_a_late_joiner_takes_its_place_from_the_first_sample():
    steps = SequenceSteps("y", join_late=True)
    assert steps.step(info(41)) == 40
    assert steps.step(info(42)) == 41
    assert steps.step(info(1)) is None  # a stranger after the join
    assert steps.step(info(43)) == 42
    assert steps.foreign == 1


def test_foreign_counts_only_lists_topics_with_some():
    y, u = SequenceSteps("y"), SequenceSteps("u")
    y.step(info(1))
    u.step(info(5))
    u.step(info(6))
    assert foreign_counts([y, u]) == {"u": 2}


def _streams(processes):
    """Diagnostics and commands of consecutive supervisor processes, each (first step, number of steps)."""
    diagnostics, commands, expected = [], [], []
    for p, (k0, n) in enumerate(processes):
        for i in range(n):
            diagnostics.append((info(i + 1), k0 + i))
            commands.append((info(i + 1), f"cmd{p}.{k0 + i}"))
            expected.append((k0 + i, f"cmd{p}.{k0 + i}"))
    return diagnostics, commands, expected


def _interleave(diagnostics, commands, rng):
    """The two topics' samples in a random arrival order, each topic's own order kept."""
    order = sorted(["d"] * len(diagnostics) + ["c"] * len(commands), key=lambda _: rng.random())
    di, ci = iter(diagnostics), iter(commands)
    return [(kind, next(di) if kind == "d" else next(ci)) for kind in order]


def _place(events):
    placement, placed = CommandSteps(), []
    for kind, (i, payload) in events:
        placed += placement.on_diagnostics(i, payload) if kind == "d" else placement.on_command(i, payload)
    return placed


@pytest.mark.parametrize("seed", range(20))
def test_commands_are_placed_at_their_steps_in_any_arrival_order(seed):
    diagnostics, commands, expected = _streams([(0, 30)])
    placed = _place(_interleave(diagnostics, commands, random.Random(seed)))
    assert sorted(placed) == expected


def test_commands_before_any_diagnostics_wait_and_commands_after_are_placed_at_once():
    placement = CommandSteps()
    assert placement.on_command(info(1), "a") == []
    assert placement.on_command(info(2), "b") == []
    assert sorted(placement.on_diagnostics(info(1), 0)) == [(0, "a"), (1, "b")]
    assert placement.on_diagnostics(info(2), 1) == []
    assert placement.on_command(info(3), "c") == [(2, "c")]


@pytest.mark.parametrize("seed", range(20))
def test_a_restarted_supervisor_is_placed_from_its_own_diagnostics(seed):
    # the first process ran steps 0..24, the restarted one (numbers from 1 again) runs 31..59
    diagnostics, commands, expected = _streams([(0, 25), (31, 29)])
    placed = _place(_interleave(diagnostics, commands, random.Random(seed)))
    assert sorted(placed) == expected


def test_three_supervisor_processes_one_step_each():
    diagnostics, commands, expected = _streams([(0, 1), (5, 1), (9, 1)])
    for order in itertools.permutations(range(6)):
        events = [("d", d) for d in diagnostics] + [("c", c) for c in commands]
        # keep each topic's own order: only interleavings where d and c each appear in sequence
        seq = [events[i] for i in order]
        ds = [e for e in seq if e[0] == "d"]
        cs = [e for e in seq if e[0] == "c"]
        if ds != events[:3] or cs != events[3:]:
            continue
        assert sorted(_place(seq)) == expected


@pytest.mark.xfail(strict=True, reason="known limit: processes are told apart per topic by numbers that do not "
                                       "grow, so a supervisor that died between its first diagnostics and its "
                                       "first command shifts the next process's commands onto its own first step")
def test_a_supervisor_that_died_before_its_first_command_does_not_shift_the_next():
    placement, placed = CommandSteps(), []
    placed += placement.on_diagnostics(info(1), 0)  # process A: diagnostics(0), then killed
    placed += placement.on_diagnostics(info(1), 12)  # process B from step 12
    placed += placement.on_command(info(1), "b12")
    assert placed == [(12, "b12")]


@pytest.mark.xfail(strict=True, reason="known limit, the mirror of the one above: the supervisor publishes β before "
                                       "its diagnostics, so one killed between its first β and its first "
                                       "diagnostics (a window of microseconds) pairs the next process's "
                                       "diagnostics with its own β, and the next process's commands wait")
def test_a_supervisor_that_died_before_its_first_diagnostics_does_not_hold_up_the_next():
    placement, placed = CommandSteps(), []
    placed += placement.on_command(info(1), "a0")  # process A: β(0), then killed
    placed += placement.on_command(info(1), "b12")  # process B from step 12: β first, then its diagnostics
    placed += placement.on_diagnostics(info(1), 12)
    placed += placement.on_command(info(2), "b13")
    assert placed == [(12, "b12"), (13, "b13")]


@pytest.mark.xfail(strict=True, reason="known bug: after one lost sample of the graph's own writer (keep-last "
                                       "overflow), every later sample is counted as foreign")
def test_a_lost_sample_does_not_make_the_rest_of_the_topic_foreign():
    steps = SequenceSteps("y_ref")
    assert steps.step(info(1)) == 0
    steps.step(info(3))  # sample 2 was lost
    assert steps.step(info(4)) == 3


def test_a_strangers_clock_sample_with_the_next_number_is_still_set_aside():
    from multiamc_graph.steps import ClockSteps
    clock = ClockSteps(100)
    assert clock.step(info(1), 0) == 0
    assert clock.step(info(2), 5_000) is None  # the next number, a stranger's time
    assert clock.step(info(2), 100) == 1  # the plant's, still placed
    assert clock.step(info(1), 0) is None  # a second writer's first sample
    assert clock.foreign == 2
