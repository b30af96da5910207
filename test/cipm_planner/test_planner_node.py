"""planner_node with real rclpy in one process: sim-time look-ahead, cmd_vel, parameters.

The suite's isolated DDS domain (test/conftest.py: ros_env, ros_context).
The test publishes /clock itself, so the node runs on sim time.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
from urdf_variants import modified_urdf

from cipm_core.gait import CipmParameters

rclpy = pytest.importorskip("rclpy")

pytestmark = pytest.mark.ros


class Harness:
    """Planner node plus a probe node that drives /clock and records outputs."""

    def __init__(self, context: Any, overrides: dict[str, Any]) -> None:
        from geometry_msgs.msg import PointStamped, Twist
        from nav_msgs.msg import Path
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import UInt8
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        from cipm_msgs_py import names
        from cipm_msgs_py.qos import qos_for
        from cipm_planner.planner_node import PlannerNode

        params = [Parameter("use_sim_time", value=True)]
        params += [Parameter(k, value=v) for k, v in overrides.items()]
        self.node = PlannerNode(context=context, parameter_overrides=params)
        self.probe = rclpy.create_node("planner_probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.clock_pub = self.probe.create_publisher(Clock, "/clock", 10)
        self.cmd_pub = self.probe.create_publisher(Twist, names.CMD_VEL_TOPIC,
                                                   qos_for(names.CMD_VEL_TOPIC))
        self.chunks: list[Any] = []
        self.phases: list[int] = []
        self.com: list[Any] = []
        self.paths: list[Any] = []

        def sub(msg_type: type, topic: str, sink: Callable[[Any], None]) -> None:
            self.probe.create_subscription(msg_type, topic, sink, qos_for(topic))

        sub(MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC, self.chunks.append)
        sub(UInt8, names.SUPPORT_PHASE_TOPIC, lambda m: self.phases.append(m.data))
        sub(PointStamped, names.COM_REFERENCE_TOPIC, self.com.append)
        sub(Path, names.FOOTSTEP_PLAN_TOPIC, self.paths.append)
        self.time = 0.0
        self._clock = Clock

    def run_until(self, sim_time: float, step: float = 0.01) -> None:
        from cipm_msgs_py.convert import seconds_to_time_msg

        while self.time < sim_time:
            self.time += step
            self.clock_pub.publish(self._clock(clock=seconds_to_time_msg(self.time)))
            for _ in range(3):
                self.executor.spin_once(timeout_sec=0.002)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def harness(ros_context: Any) -> Iterator[Harness]:
    h = Harness(ros_context, {"model": "cipm", "gait.num_steps": 6, "start_delay": 0.2})
    yield h
    h.close()


def test_reference_chunks_stay_ahead_of_sim_time(harness: Harness) -> None:
    """Chunks are published ahead of the clock, at least steps_ahead periods, on the dt grid."""
    from cipm_msgs_py.convert import reference_chunk_from_msg

    harness.run_until(1.5)
    walk = harness.node.walk
    assert walk is not None
    assert walk.planned_until >= harness.time + 2 * 0.8 - 0.02 or walk.finished
    chunks = [reference_chunk_from_msg(m) for m in harness.chunks]
    assert len(chunks) >= 3
    for before, after in zip(chunks[:-1], chunks[1:], strict=True):
        assert after.times[0] == pytest.approx(before.end_time + 0.002, abs=1e-6)
    assert chunks[-1].end_time > harness.time + 0.8
    assert harness.phases[:2] == [0, 1]  # double support, then left stance
    assert harness.paths and len(harness.paths[-1].poses) >= 3


def test_cmd_vel_changes_step_length_of_next_unplanned_step(harness: Harness) -> None:
    """cmd_vel 0.1 m/s ramps S to 0.08 m from the next unplanned step; bad speeds are refused.

    The ramp moves S by at most MAX_SPEED_CHANGE_PER_STEP T (16 mm at T = 0.8 s) per step.
    """
    from geometry_msgs.msg import Twist

    from cipm_core.gait.online import MAX_SPEED_CHANGE_PER_STEP

    most = MAX_SPEED_CHANGE_PER_STEP * 0.8
    harness.run_until(0.5)
    walk = harness.node.walk
    first_unplanned = walk.planner.next_step_index
    msg = Twist()
    msg.linear.x = 0.1
    harness.cmd_pub.publish(msg)
    harness.run_until(0.6)
    assert walk.planner.gait.step_length == pytest.approx(0.10 - most)
    bad = Twist()
    bad.linear.x = 5.0  # 4 m steps: refused, the walk goes on ramping to 0.08 m
    harness.cmd_pub.publish(bad)
    harness.run_until(0.7)
    assert walk.planner.gait.step_length == pytest.approx(0.10 - most)
    harness.run_until(3.0)
    # Landing j advances by the step length of chunk j (landing 0 from x = 0).
    x = [0.0] + [f.position_in_world[0] for f in walk.footsteps if f.index >= 0]
    lengths = [b - a for a, b in zip(x[:-2], x[1:-1], strict=True)]  # without the closing step
    changed = next(j for j, length in enumerate(lengths) if abs(length - 0.10) > 1e-9)
    assert changed >= first_unplanned  # nothing already planned was altered
    assert lengths[changed] == pytest.approx(0.10 - most)
    assert lengths[changed + 1:] == pytest.approx([0.08] * (len(lengths) - changed - 1))


def test_a_cmd_vel_before_the_walk_starts_is_not_lost(harness: Harness) -> None:
    """cmd_vel 0.1 m/s sent before the first /clock: the walk starts with S = 0.08 m."""
    from geometry_msgs.msg import Twist

    msg = Twist()
    msg.linear.x = 0.1
    harness.cmd_pub.publish(msg)
    for _ in range(20):
        harness.executor.spin_once(timeout_sec=0.01)
    assert harness.node.walk is None
    harness.run_until(0.3)
    assert harness.node.walk is not None
    assert harness.node.walk.planner.gait.step_length == pytest.approx(0.08)


def test_invalid_parameter_rejected_with_reason(harness: Harness) -> None:
    """An unreachable radius or bad double-support share is refused; the old value stays."""
    from rclpy.parameter import Parameter

    harness.run_until(0.3)
    results = harness.node.set_parameters([Parameter("cipm.radius", value=0.3)])
    assert not results[0].successful and "radius" in results[0].reason
    results = harness.node.set_parameters([Parameter("gait.double_support_ratio", value=1.2)])
    assert not results[0].successful and "double_support_ratio" in results[0].reason
    assert harness.node.parameters.cipm.radius == CipmParameters().radius
    ok = harness.node.set_parameters([Parameter("model", value="lipm")])
    assert ok[0].successful
    assert harness.node.walk.planner.model.name == "lipm"


def test_robot_facts_come_from_the_urdf_at_urdf_path(ros_context: Any, tmp_path: Any) -> None:
    """The point mass, reach, foot separation and sole are the URDF's; none is a parameter."""
    from rclpy.parameter import Parameter

    from cipm_core.gait.parameters import ROBOT_FACT_FIELDS, robot_facts
    from cipm_core.robot.description import default_robot_dimensions, load_robot_dimensions
    from cipm_planner.planner_node import PlannerNode

    urdf = modified_urdf(tmp_path)
    for path, expected in (("", default_robot_dimensions()), (str(urdf), None)):
        # With the wider hips the default radius takes the closing step's swing ankle 0.3 deg
        # past its limit (the robot check refuses it): a radius both robots can walk.
        node = PlannerNode(
            context=ros_context,
            parameter_overrides=[Parameter("urdf_path", value=path),
                                 Parameter("cipm.radius", value=0.21)],
        )
        try:
            dims = expected or load_robot_dimensions(urdf)
            gait = node.parameters.gait
            assert node.robot == dims
            assert {name: getattr(gait, name) for name in ROBOT_FACT_FIELDS} == robot_facts(dims)
            assert not any(node.has_parameter(f"gait.{name}") for name in ROBOT_FACT_FIELDS)
            assert node.describe_parameter("urdf_path").read_only
        finally:
            node.destroy_node()
    assert load_robot_dimensions(urdf).mass != default_robot_dimensions().mass


def test_describe_parameters_returns_the_ranges(harness: Harness) -> None:
    """DescribeParameters over DDS (what `ros2 param describe` calls) carries the ranges."""
    import time

    from rcl_interfaces.srv import DescribeParameters

    client = harness.probe.create_client(
        DescribeParameters, f"/{harness.node.get_name()}/describe_parameters"
    )
    assert client.wait_for_service(timeout_sec=10.0)
    wanted = ["gait.step_length", "gait.double_support_ratio", "gait.num_steps", "cipm.radius"]
    future = client.call_async(DescribeParameters.Request(names=wanted))
    deadline = time.monotonic() + 10.0
    while not future.done() and time.monotonic() < deadline:
        harness.executor.spin_once(timeout_sec=0.05)
    descriptors = {d.name: d for d in future.result().descriptors}
    assert descriptors["gait.step_length"].floating_point_range[0].to_value == 0.5
    assert "reach" in descriptors["gait.step_length"].description  # the dependent limit
    assert descriptors["gait.double_support_ratio"].floating_point_range[0].to_value == 0.99
    assert descriptors["gait.num_steps"].integer_range[0].from_value == 2
    assert descriptors["cipm.radius"].floating_point_range[0].from_value == 0.01


def test_heel_toe_parameters_reach_the_wire(ros_context: Any) -> None:
    """foot_rotation.* parameters make the planner publish pitched feet on /gait/reference."""
    import math

    import numpy as np

    from cipm_msgs_py.convert import reference_chunk_from_msg

    overrides = {
        "model": "lipm", "gait.num_steps": 4, "start_delay": 0.2,
        "foot_rotation.toe_off_angle": math.radians(10.0),
        "foot_rotation.heel_strike_angle": math.radians(10.0),
        "foot_rotation.toe_off_before": 0.05, "foot_rotation.heel_strike_after": 0.05,
    }
    h = Harness(ros_context, overrides)
    try:
        h.run_until(1.0)
        assert h.chunks
        pitch = np.concatenate([reference_chunk_from_msg(c).foot_pitch for c in h.chunks])
        assert pitch.min() == pytest.approx(-math.radians(10.0), abs=1e-9)  # heel-strike
        assert pitch.max() == pytest.approx(math.radians(10.0), abs=1e-9)  # toe-off
    finally:
        h.close()


def test_foot_rotation_that_does_not_fit_is_refused(harness: Harness) -> None:
    """A toe-off window longer than the double support is refused; the old value stays."""
    from rclpy.parameter import Parameter

    harness.run_until(0.3)
    on = harness.node.set_parameters([Parameter("foot_rotation.toe_off_angle", value=0.2)])
    assert on[0].successful
    long = harness.node.set_parameters([Parameter("foot_rotation.toe_off_before", value=0.5)])
    assert not long[0].successful and "toe_off_before 0.5 s" in long[0].reason
    assert harness.node.parameters.foot_rotation.toe_off_before == 0.1
    overlap = harness.node.set_parameters(
        [Parameter("foot_rotation.heel_strike_angle", value=0.2)]  # 0.1 s + 0.1 s > 0.16 s
    )
    assert not overlap[0].successful and "min_support_margin" in overlap[0].reason
    assert harness.node.parameters.foot_rotation.heel_strike_angle == 0.0
    bad = harness.node.set_parameters([Parameter("foot_rotation.heel_strike_angle", value=-0.1)])
    assert not bad[0].successful and "heel_strike_angle" in bad[0].reason


def test_a_gait_the_robot_cannot_walk_is_refused_at_param_set(harness: Harness) -> None:
    """The robot check refuses a radius the IK cannot realise, naming leg and instant."""
    from rclpy.parameter import Parameter

    harness.run_until(0.3)
    result = harness.node.set_parameters([Parameter("cipm.radius", value=0.2115)])[0]
    assert not result.successful
    assert "the robot cannot walk this gait" in result.reason and " leg (" in result.reason
    assert " at t = " in result.reason
    assert harness.node.parameters.cipm.radius == CipmParameters().radius
    off = harness.node.set_parameters([Parameter("robot_check", value=False)])[0]
    assert off.successful
    assert harness.node.set_parameters([Parameter("cipm.radius", value=0.2115)])[0].successful


@pytest.fixture
def velocity(ros_context: Any) -> Iterator[Harness]:
    """The planner in velocity mode, one step ahead (config/planner_velocity.yaml)."""
    h = Harness(ros_context, {"model": "lipm", "walk_mode": "velocity", "steps_ahead": 1,
                              "start_delay": 0.2})
    yield h
    h.close()


def _twist(x: float, y: float = 0.0) -> Any:
    from geometry_msgs.msg import Twist

    msg = Twist()
    msg.linear.x, msg.linear.y = x, y
    return msg


def test_velocity_mode_stands_until_cmd_vel(velocity: Harness) -> None:
    """walk_mode velocity: standing chunks (double support, COM still) until a command."""
    from cipm_msgs_py.convert import reference_chunk_from_msg

    velocity.run_until(3.0)
    chunks = [reference_chunk_from_msg(m) for m in velocity.chunks]
    assert len(chunks) >= 3 and chunks[-1].end_time > velocity.time
    assert all(c.ends_at_rest for c in chunks)
    assert set(velocity.phases) == {0}
    assert not [f for f in velocity.node.walk.footsteps if f.index >= 0]


def test_velocity_mode_walks_stops_and_walks_again(velocity: Harness) -> None:
    """Set off on a command, close the walk on zero, walk backward on the next one.

    After the stop the robot stands with at most two more landings after the step in
    progress; the backward walk's footholds go behind the stop's.
    """
    velocity.run_until(1.0)
    velocity.cmd_pub.publish(_twist(0.1))
    velocity.run_until(6.0)
    walk = velocity.node.walk
    assert 1 in velocity.phases and 2 in velocity.phases
    velocity.cmd_pub.publish(_twist(0.0))
    stop_time = velocity.time
    velocity.run_until(10.0)
    assert walk.planner.standing
    after = [f for f in walk.footsteps if f.time > stop_time]
    assert 1 <= len(after) <= 3  # the step in progress, then at most two
    x_stop = after[-1].position_in_world[0]
    velocity.cmd_pub.publish(_twist(-0.1))
    velocity.run_until(15.0)
    back = [f for f in walk.footsteps if f.time > 10.0]
    assert len(back) >= 3 and back[-1].position_in_world[0] < x_stop - 0.1
    assert velocity.paths[-1].poses[-1].pose.position.x == pytest.approx(
        back[-1].position_in_world[0])


def test_velocity_mode_refuses_side_steps_in_place(velocity: Harness) -> None:
    """linear.y alone is refused with the reason; the robot goes on standing."""
    velocity.run_until(1.0)
    velocity.cmd_pub.publish(_twist(0.0, 0.003))
    velocity.run_until(3.0)
    assert velocity.node.walk.planner.standing
    assert set(velocity.phases) == {0}
