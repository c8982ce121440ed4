"""What spins a node: the EventsExecutor where it can be made, the caller's signal handlers kept, and a
subscription callback that gets the message info under both of rclpy's executors."""
import io
import signal
import sys
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions

from multiamc_graph.executors import MessageAndInfo, make_executor


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def _kind(executor) -> str:
    return type(executor).__name__


def test_events_also_with_a_standard_error_that_has_no_file_descriptor(context, monkeypatch):
    replaced = io.StringIO()  # as pytest's capture or a notebook leave it: rclpy's faulthandler.enable() fails
    monkeypatch.setattr(sys, "stderr", replaced)
    executor = make_executor("events", context)
    assert _kind(executor) == "EventsExecutor" and sys.stderr is replaced


def test_without_any_usable_standard_error_the_single_threaded_executor_and_a_warning(context, monkeypatch):
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    monkeypatch.setattr(sys, "__stderr__", None)
    warnings = []
    assert _kind(make_executor("events", context, warnings.append)) == "SingleThreadedExecutor"
    assert len(warnings) == 1 and "SingleThreadedExecutor" in warnings[0]


def test_the_callers_signal_handlers_stay(context):
    def mine(signum, frame):
        pass
    before = {s: signal.signal(s, mine) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        make_executor("events", context)
        assert signal.getsignal(signal.SIGINT) is mine and signal.getsignal(signal.SIGTERM) is mine
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


def test_single_gives_the_single_threaded_executor(context):
    assert _kind(make_executor("single", context)) == "SingleThreadedExecutor"


def test_message_and_info_takes_both_calling_conventions():
    got = []
    callback = MessageAndInfo(lambda msg, info: got.append((msg, info["publication_sequence_number"])))
    callback("m1", {"publication_sequence_number": 1})  # SingleThreadedExecutor: callback(msg, info)
    callback(("m2", {"publication_sequence_number": 2}))  # EventsExecutor (rclpy 7.1.6): callback((msg, info))
    assert got == [("m1", 1), ("m2", 2)]


@pytest.mark.parametrize("kind", ["events", "single"])
def test_a_sample_reaches_it_with_its_sequence_number_under_either_executor(context, kind):
    from std_msgs.msg import Float64
    from multiamc_graph.topics import loop_qos
    node = rclpy.create_node("probe", context=context)
    executor = make_executor(kind, context)
    try:
        got = []
        node.create_subscription(Float64, "probe_topic", MessageAndInfo(
            lambda msg, info: got.append((msg.data, info["publication_sequence_number"]))), loop_qos())
        pub = node.create_publisher(Float64, "probe_topic", loop_qos())
        executor.add_node(node)
        for value in (1.5, 2.5):
            pub.publish(Float64(data=value))
        end = time.monotonic() + 10
        while len(got) < 2 and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        assert got == [(1.5, 1), (2.5, 2)]
    finally:
        executor.shutdown(timeout_sec=0)
        node.destroy_node()
