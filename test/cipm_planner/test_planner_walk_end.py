"""planner_node says where its walk ends (/gait/walk_end), and nothing else ends a walk.

Real rclpy and DDS in one process: the probe publishes /clock (the node runs on sim time),
sends /cmd_vel and records /gait/reference, /gait/walk_end and the planner's /rosout.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")

pytestmark = pytest.mark.ros


class Harness:
    """Planner node and a probe that drives /clock and records what the planner says."""

    def __init__(self, context: Any, overrides: dict[str, Any]) -> None:
        from geometry_msgs.msg import Twist
        from rcl_interfaces.msg import Log
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from rclpy.qos import QoSProfile
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Header
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        from cipm_msgs_py import names
        from cipm_msgs_py.qos import qos_for
        from cipm_planner.planner_node import PlannerNode

        params = [Parameter("use_sim_time", value=True)]
        params += [Parameter(k, value=v) for k, v in overrides.items()]
        self.node = PlannerNode(context=context, parameter_overrides=params)
        self.probe = rclpy.create_node("walk_end_probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.clock_pub = self.probe.create_publisher(Clock, "/clock", 10)
        self.cmd_pub = self.probe.create_publisher(Twist, names.CMD_VEL_TOPIC,
                                                   qos_for(names.CMD_VEL_TOPIC))
        self.chunks: list[Any] = []
        self.walk_ends: list[float] = []
        self.logs: list[str] = []
        self.probe.create_subscription(
            MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC, self.chunks.append,
            qos_for(names.GAIT_REFERENCE_TOPIC))
        self.probe.create_subscription(
            Header, names.WALK_END_TOPIC,
            lambda m: self.walk_ends.append(m.stamp.sec + m.stamp.nanosec * 1e-9),
            qos_for(names.WALK_END_TOPIC))
        self.probe.create_subscription(
            Log, "/rosout",
            lambda m: self.logs.append(m.msg) if m.name == names.PLANNER_NODE else None,
            QoSProfile(depth=1000))
        self.time = 0.0
        self._clock, self._twist = Clock, Twist

    def run_until(self, sim_time: float, step: float = 0.01) -> None:
        from cipm_msgs_py.convert import seconds_to_time_msg

        while self.time < sim_time:
            self.time += step
            self.clock_pub.publish(self._clock(clock=seconds_to_time_msg(self.time)))
            for _ in range(3):
                self.executor.spin_once(timeout_sec=0.002)

    def drain(self, rounds: int = 50) -> None:
        for _ in range(rounds):
            self.executor.spin_once(timeout_sec=0.01)

    def cmd_vel(self, x: float, y: float = 0.0) -> None:
        msg = self._twist()
        msg.linear.x, msg.linear.y = x, y
        self.cmd_pub.publish(msg)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def velocity(ros_context: Any) -> Iterator[Harness]:
    """Velocity mode, one step ahead (config/planner_velocity.yaml), CIPM, slow preset."""
    h = Harness(ros_context, {"model": "cipm", "walk_mode": "velocity", "steps_ahead": 1,
                              "start_delay": 0.2})
    yield h
    h.close()


def test_a_fixed_walk_says_where_it_ends(ros_context: Any) -> None:
    """Steps mode: once the stop is planned, /gait/walk_end = its last sample, once."""
    from cipm_msgs_py.convert import reference_chunk_from_msg

    h = Harness(ros_context, {"model": "cipm", "gait.num_steps": 3, "start_delay": 0.2})
    try:
        h.run_until(1.0)
        assert not h.walk_ends and not h.node.walk.finished
        h.run_until(4.0)
        h.drain()
        assert h.node.walk.finished
        last = reference_chunk_from_msg(h.chunks[-1])
        assert last.ends_at_rest
        assert h.walk_ends == [pytest.approx(last.end_time, abs=1e-6)]
        assert any("walk planned to its end" in m for m in h.logs)
    finally:
        h.close()


def test_a_refused_cmd_vel_while_standing_does_not_end_the_walk(velocity: Harness) -> None:
    """Velocity mode: a /cmd_vel the robot cannot walk is refused; the robot goes on standing.

    No /gait/walk_end, no log line that says the walk ended; standing chunks go on being
    planned ahead of the clock, and the next good command sets off.
    """
    velocity.run_until(1.0)
    velocity.cmd_vel(0.15)  # S = 0.12 m at T = 0.8 s: beyond the robot's reach (robot check)
    velocity.run_until(3.0)
    velocity.drain()
    assert any("cmd_vel refused" in m for m in velocity.logs)
    walk = velocity.node.walk
    assert walk.planner.standing and not walk.finished
    assert walk.planned_until > velocity.time + 0.8 - 0.02
    assert not velocity.walk_ends
    assert not [m for m in velocity.logs if "walk planned to its end" in m or "walk over" in m]
    velocity.cmd_vel(0.1)
    velocity.run_until(5.0)
    velocity.drain()
    assert not walk.planner.standing and not velocity.walk_ends


def test_a_velocity_mode_stop_does_not_end_the_walk(velocity: Harness) -> None:
    """A zero /cmd_vel closes the walk and the robot stands: no /gait/walk_end either."""
    velocity.run_until(1.0)
    velocity.cmd_vel(0.1)
    velocity.run_until(4.0)
    velocity.cmd_vel(0.0)
    velocity.run_until(8.0)
    velocity.drain()
    assert velocity.node.walk.planner.standing
    assert not velocity.walk_ends
