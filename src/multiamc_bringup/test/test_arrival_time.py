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
