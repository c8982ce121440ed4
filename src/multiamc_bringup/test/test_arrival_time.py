"""The recorder's arrival times come from the middleware's reception time stamps, not from when it took a sample."""
import time

from multiamc_bringup.recorder import arrival_time


def info(received_ns: int) -> dict:
    """A subscription's message info as rclpy gives it."""
    return {"source_timestamp": received_ns, "received_timestamp": received_ns,
            "publication_sequence_number": 1, "reception_sequence_number": None}


def test_a_sample_taken_late_keeps_the_time_it_arrived():
    received = time.time_ns() - 50_000_000  # received 50 ms ago, taken only now
    assert abs(time.perf_counter() - arrival_time(info(received)) - 0.050) < 0.005


def test_without_a_time_stamp_or_with_one_in_the_future_it_is_now():
    for stamp in (0, time.time_ns() + 10**9):
        before = time.perf_counter()
        assert before <= arrival_time(info(stamp)) <= time.perf_counter()
    before = time.perf_counter()
    assert before <= arrival_time({}) <= time.perf_counter()


def test_the_timing_pairs_each_u_with_the_y_of_its_step_and_counts_late_ys():
    from multiamc_bringup.recorder import ArrivalTiming
    timing = ArrivalTiming(sample_time=0.1)
    for k, at in enumerate([0.0, 0.1, 0.2, 0.45, 0.55]):  # y(3) comes 0.25 s after y(2): late (> 1.5 Ts)
        timing.y(k, at)
    for k in (1, 0, 4, 3):  # u(2) never comes; the others out of order
        timing.u(k, [0.0, 0.1, 0.2, 0.45, 0.55][k] + 0.003 * (k + 1))
    assert timing.late == 1 and timing.intervals.count == 4 and timing.answers.count == 4
    answers = timing.answers.summary()
    assert abs(answers["max"] - 15.0) < 1e-9 and abs(answers["p50"] - 6.0) < 0.05  # 3, 6, 12, 15 ms
    assert abs(timing.intervals.summary()["max"] - 250.0) < 1e-9


def test_the_timing_of_a_long_run_stays_in_bounded_memory():
    from multiamc_bringup.recorder import PENDING_STEPS, ArrivalTiming
    timing = ArrivalTiming(sample_time=0.01)
    for k in range(50_000):  # no u ever comes: a plant whose loop never closes
        timing.y(k, k * 0.01)
    assert len(timing._y_at) == PENDING_STEPS and timing.intervals.count == 49_999 and timing.late == 0
