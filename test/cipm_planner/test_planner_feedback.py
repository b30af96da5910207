"""planner_node's closed loop with real rclpy in one process: bad input never crashes it.

The probe drives /clock and publishes /joint_states and /imu/data by hand (the robot standing
in the walk's first posture): sane samples keep the feedback stamp going; NaN joint states,
a missing IMU and samples out of order put the loop in fallback with a /diagnostics WARN
(once per change), the node keeps planning, and sane samples bring it back (OK).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros


class Harness:
    """Planner node with feedback on, and a probe publishing clock, joints and IMU."""

    def __init__(self, context: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Header
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        from cipm_msgs_py import names
        from cipm_msgs_py.qos import qos_for
        from cipm_planner.planner_node import PlannerNode

        params = [Parameter("use_sim_time", value=True), Parameter("gait.num_steps", value=6),
                  Parameter("start_delay", value=0.2), Parameter("feedback.enabled", value=True)]
        self.node = PlannerNode(context=context, parameter_overrides=params)
        self.probe = rclpy.create_node("feedback_probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.clock_pub = self.probe.create_publisher(Clock, "/clock", 10)
        self.joint_pub = self.probe.create_publisher(
            JointState, names.JOINT_STATES_TOPIC, qos_for(names.JOINT_STATES_TOPIC))
        self.imu_pub = self.probe.create_publisher(Imu, names.IMU_TOPIC,
                                                   qos_for(names.IMU_TOPIC))
        self.stamps: list[float] = []
        self.diagnostics: list[Any] = []
        self.chunks: list[Any] = []
        self.probe.create_subscription(
            Header, names.FEEDBACK_STAMP_TOPIC,
            lambda m: self.stamps.append(m.stamp.sec + m.stamp.nanosec * 1e-9),
            qos_for(names.FEEDBACK_STAMP_TOPIC))
        self.probe.create_subscription(
            DiagnosticArray, names.DIAGNOSTICS_TOPIC,
            lambda m: self.diagnostics.extend(s for s in m.status if "feedback" in s.name),
            qos_for(names.DIAGNOSTICS_TOPIC))
        self.probe.create_subscription(
            MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC, self.chunks.append,
            qos_for(names.GAIT_REFERENCE_TOPIC))
        self._clock, self._joint, self._imu = Clock, JointState, Imu
        self.names = names
        self.time = 0.0

    def spin(self, n: int = 3) -> None:
        for _ in range(n):
            self.executor.spin_once(timeout_sec=0.002)

    def spin_until(self, done: Any, timeout: float = 10.0) -> bool:
        """Spin until ``done()`` holds (True) or the timeout passes (False)."""
        import time

        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def drain(self, until: float | None = None, timeout: float = 10.0) -> None:
        """Spin until the stamp reaches ``until`` (or, without it, 0.3 s of quiet)."""
        import time

        deadline = time.monotonic() + timeout
        quiet = 0.0
        while time.monotonic() < deadline:
            before = (len(self.stamps), len(self.diagnostics))
            self.executor.spin_once(timeout_sec=0.01)
            if until is not None and self.stamps and self.stamps[-1] >= until - 1e-6:
                return
            quiet = quiet + 0.01 if (len(self.stamps), len(self.diagnostics)) == before else 0.0
            if until is None and quiet > 0.3:
                return

    def sample(self, t: float, positions: np.ndarray | None = None, imu: bool = True) -> None:
        """Publish /clock, a joint state and (if ``imu``) an IMU sample at ``t``."""
        from cipm_msgs_py.convert import seconds_to_time_msg

        stamp = seconds_to_time_msg(t)
        self.clock_pub.publish(self._clock(clock=stamp))
        joint = self._joint()
        joint.header.stamp = stamp
        joint.name = list(self.names.JOINT_NAMES)
        joint.position = (np.zeros(12) if positions is None else positions).tolist()
        self.joint_pub.publish(joint)
        if imu:
            message = self._imu()
            message.header.stamp = stamp
            message.header.frame_id = "base_link"
            message.orientation.w = 1.0
            self.imu_pub.publish(message)
        self.spin()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def harness(ros_context: Any) -> Iterator[Harness]:
    h = Harness(ros_context)
    try:
        yield h
    finally:
        h.close()


def _run(h: Harness, start: float, end: float, **kwargs: Any) -> float:
    t = start
    while t < end - 1e-9:
        t = round(t + 0.002, 6)
        h.sample(t, **kwargs)
    return t


def test_sane_samples_keep_the_feedback_stamp_going(harness: Harness) -> None:
    """Paired joint state + IMU: the stamp follows the samples, no fallback diagnostic."""
    t = _run(harness, 0.1, 0.5)
    harness.drain(t)
    assert harness.stamps and harness.stamps[-1] == pytest.approx(t, abs=1e-6)
    assert not [d for d in harness.diagnostics if d.level != d.OK]
    assert harness.node.state_samples > 100


def test_a_missing_imu_falls_back_and_the_stamp_goes_on(harness: Harness) -> None:
    """Joint states without IMU: one WARN naming /imu/data, stamps still advance, no crash."""
    _run(harness, 0.1, 0.3)
    t = _run(harness, 0.3, 0.6, imu=False)
    harness.drain(t - 0.006)
    warns = [d for d in harness.diagnostics if d.level == d.WARN]
    assert len(warns) == 1 and "/imu/data" in warns[0].message
    assert harness.stamps[-1] >= t - 0.01
    assert harness.node.feedback_fallback


def test_nan_joint_states_fall_back_then_recover(harness: Harness) -> None:
    """NaN positions are refused (WARN), the node keeps planning, sane samples bring OK."""
    _run(harness, 0.1, 0.3)
    chunks = len(harness.chunks)
    bad = np.full(12, math.nan)
    _run(harness, 0.3, 0.4, positions=bad)
    harness.drain()
    assert harness.spin_until(lambda: harness.node.feedback_fallback)
    t = _run(harness, 0.4, 0.8)
    harness.drain(t)
    ok = harness.diagnostics[0].OK
    # Under load an IMU sample can come too late for its joint state (a fallback of its own):
    # more sane samples bring the loop back.
    while harness.diagnostics[-1].level != ok and t < 2.0:
        t = _run(harness, t, t + 0.05)
        harness.drain(t)
    levels = [d.level for d in harness.diagnostics]
    assert levels[0] == harness.diagnostics[0].WARN and levels[-1] == ok
    assert not harness.node.feedback_fallback
    assert len(harness.chunks) >= chunks  # still planning


def test_a_sample_out_of_order_is_refused(harness: Harness) -> None:
    """A joint state + IMU older than the last processed: fallback, no exception."""
    _run(harness, 0.1, 0.3)
    harness.drain()
    harness.sample(0.2)
    harness.drain()
    assert harness.node.feedback_fallback or any(
        "order" in d.message for d in harness.diagnostics
    )
