"""cipm_tools.clock.ClockFollower: the one /clock follower of the runner, experiment and bench."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from cipm_msgs_py import names
from cipm_msgs_py.convert import clock_msg
from cipm_tools.clock import ClockFollower

pytestmark = pytest.mark.ros


class FakeWall:
    """A wall clock the test sets by hand [s]."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class ClockSource:
    """A /clock publisher in the test's own context that waits for each message to arrive."""

    def __init__(self, context: Any, follower: ClockFollower) -> None:
        import rclpy
        from rclpy.qos import QoSProfile
        from rosgraph_msgs.msg import Clock

        self.follower = follower
        self.node = rclpy.create_node("test_clock_source", context=context)
        self.publisher = self.node.create_publisher(
            Clock, names.CLOCK_TOPIC, QoSProfile(depth=100)
        )
        self._until(lambda: self.publisher.get_subscription_count() > 0, "the follower")

    def _until(self, condition: Callable[[], bool], what: str, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out waiting for {what}")
            if self.follower._thread is None:
                self.follower.spin(0.02)
            else:
                time.sleep(0.02)

    def send(self, *times: float) -> None:
        """Publish each time and wait until the follower has counted it."""
        for t in times:
            before = self.follower.messages
            self.publisher.publish(clock_msg(t))
            self._until(lambda b=before: self.follower.messages > b, f"/clock {t}")

    def close(self) -> None:
        self.node.destroy_node()


@pytest.fixture
def wall() -> FakeWall:
    return FakeWall()


@pytest.fixture
def follower(ros_env: dict[str, str], wall: FakeWall) -> Iterator[ClockFollower]:
    with ClockFollower(
        ros_env, "test_clock_follower", reliable=True, depth=100, record=True, wall_clock=wall
    ) as f:
        yield f


@pytest.fixture
def source(ros_context: Any, follower: ClockFollower) -> Iterator[ClockSource]:
    s = ClockSource(ros_context, follower)
    yield s
    s.close()


def test_nothing_seen_before_the_first_message(follower: ClockFollower) -> None:
    """Before any /clock the times are NaN, nothing is counted and the clock has not moved."""
    assert math.isnan(follower.first_time) and math.isnan(follower.latest_time)
    assert follower.messages == 0 and follower.advances == []
    assert not follower.has_moved


def test_first_latest_and_count(source: ClockSource, follower: ClockFollower) -> None:
    """First time, largest time and message count follow the published clock."""
    source.send(0.0, 0.0, 0.5, 0.3, 1.25)
    assert (follower.first_time, follower.latest_time, follower.messages) == (0.0, 1.25, 5)


def test_only_advances_are_recorded(
    source: ClockSource, follower: ClockFollower, wall: FakeWall
) -> None:
    """Repeated and older times are counted but recorded as no advance; wall times are kept."""
    for t, at in ((0.0, 1.0), (0.0, 2.0), (0.5, 3.0), (0.3, 4.0), (1.0, 5.0)):
        wall.now = at
        source.send(t)
    assert follower.advances == [(0.0, 1.0), (0.5, 3.0), (1.0, 5.0)]


def test_a_repeated_first_time_is_not_a_move(source: ClockSource, follower: ClockFollower) -> None:
    """A simulator repeating its first time (waiting for a command) has not moved the clock."""
    source.send(0.5, 0.5, 0.5)
    assert not follower.has_moved
    source.send(0.502)
    assert follower.has_moved


def test_idle_seconds_count_from_the_last_advance(
    source: ClockSource, follower: ClockFollower, wall: FakeWall
) -> None:
    """Idle time is the wall time since the latest advance; a repeated time does not reset it."""
    wall.now = 10.0
    source.send(0.0, 0.002)
    wall.now = 11.5
    source.send(0.002)
    wall.now = 13.0
    assert follower.idle_seconds() == pytest.approx(3.0)
    assert follower.last_advance_wall == 10.0


def test_callback_sees_every_advance_once(ros_env: dict[str, str], ros_context: Any) -> None:
    """on_advance receives the sim time of each advance and of nothing else."""
    seen: list[float] = []
    with ClockFollower(
        ros_env, "test_clock_callback", reliable=True, depth=100, on_advance=seen.append
    ) as follower:
        source = ClockSource(ros_context, follower)
        source.send(0.0, 0.1, 0.1, 0.05, 0.2)
        source.close()
    assert seen == [0.0, 0.1, 0.2]


def test_background_thread_follows_without_spinning(
    ros_env: dict[str, str], ros_context: Any
) -> None:
    """After start() the follower receives /clock with no spin call from the caller."""
    with ClockFollower(ros_env, "test_clock_thread", reliable=True, depth=100) as follower:
        follower.start()
        source = ClockSource(ros_context, follower)
        source.send(0.25, 0.75)
        source.close()
        assert follower.latest_time == 0.75


def test_close_is_idempotent(ros_env: dict[str, str]) -> None:
    """Closing twice (context manager exit after close) is harmless."""
    follower = ClockFollower(ros_env, "test_clock_close").start()
    follower.close()
    follower.close()


def test_queue_depth_must_be_positive(ros_env: dict[str, str]) -> None:
    """A queue depth of 0 is refused with ParameterError."""
    from cipm_core.errors import ParameterError

    with pytest.raises(ParameterError, match="depth"):
        ClockFollower(ros_env, "test_clock_depth", depth=0)
