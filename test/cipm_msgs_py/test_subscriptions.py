"""Input subscriptions: latched history, volatile publishers, each message handed on once."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import pytest

from cipm_msgs_py.subscriptions import CopyPairing


def _pairing() -> tuple[CopyPairing, list[bytes]]:
    received: list[bytes] = []
    return CopyPairing(received.append), received


def test_a_copy_on_both_readers_is_handed_on_once_in_either_order() -> None:
    """The second copy of a message, whichever reader takes it, is dropped."""
    pairing, received = _pairing()
    pairing.receive(0, b"a")
    pairing.receive(1, b"b")
    pairing.receive(1, b"a")
    pairing.receive(0, b"b")
    assert received == [b"a", b"b"]
    assert pairing.dropped == 2


def test_messages_on_one_reader_only_are_all_handed_on() -> None:
    """A volatile publisher reaches only the twin: its messages, repeats too, all count."""
    pairing, received = _pairing()
    for _ in range(3):
        pairing.receive(1, b"same")
    assert received == [b"same"] * 3
    assert pairing.dropped == 0


def test_a_repeated_latched_message_is_handed_on_as_often_as_it_was_sent() -> None:
    """Two identical messages from a latched publisher (four copies) give two callbacks."""
    pairing, received = _pairing()
    for reader in (0, 0, 1, 1):
        pairing.receive(reader, b"m")
    assert received == [b"m", b"m"]


def test_expected_copies_are_bounded() -> None:
    """Copies that never come (history, volatile publishers) do not grow memory for ever."""
    pairing, received = _pairing()
    for k in range(5000):
        pairing.receive(1, k.to_bytes(4, "little"))
    assert len(received) == 5000
    assert max(len(e) for e in pairing._expected) <= 1024


def _spin_until(executor: Any, condition: Callable[[], bool], timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if condition():
            return True
    return False


@pytest.mark.ros
def test_latched_topic_takes_default_qos_publishers_and_history_once(ros_context: Any) -> None:
    """Over DDS: a latched publisher's history and a default-QoS publisher's messages, once."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from std_msgs.msg import UInt8

    from cipm_msgs_py import names
    from cipm_msgs_py.qos import qos_for
    from cipm_msgs_py.subscriptions import subscribe_input

    topic = names.SUPPORT_PHASE_TOPIC  # latched, depth 1
    node = rclpy.create_node("subscriptions_test", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        latched = node.create_publisher(UInt8, topic, qos_for(topic))
        latched.publish(UInt8(data=7))  # before any subscriber: history
        received: list[int] = []
        subscriptions = subscribe_input(node, UInt8, topic, lambda m: received.append(m.data))
        assert len(subscriptions) == 2
        default = node.create_publisher(UInt8, topic, QoSProfile(depth=10))  # rclpy's default
        assert _spin_until(executor, lambda: default.get_subscription_count() == 1)
        assert _spin_until(executor, lambda: latched.get_subscription_count() == 2)
        assert _spin_until(executor, lambda: received == [7])
        # depth 1: each message is taken before the next is sent
        for publisher, value in ((default, 1), (latched, 2), (default, 1)):
            count = len(received)
            publisher.publish(UInt8(data=value))
            assert _spin_until(executor, lambda n=count: len(received) > n)  # type: ignore[misc]
        executor.spin_once(timeout_sec=0.3)
        assert received == [7, 1, 2, 1]
    finally:
        executor.shutdown(timeout_sec=0.0)
        node.destroy_node()
