"""A chunk the IK node rejects mid-walk is replanned or the walk stops, never a silent freeze.

* A /cmd_vel that asks the slow walk for S = 0.12 m (accepted by the planner's reach check,
  beyond the robot's real reach): the IK node rejects the chunk and says so on
  /gait/reference_rejections; the planner replans that step with the previous step length
  (WARN on /diagnostics) and the walk reaches its planned end.
* An IK node that can follow no chunk at all: the planner aborts the walk with an ERROR on
  /diagnostics and in its log, and the runner reports the walk incomplete.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest
from ros_harness import CONFIG_DIR

from cipm_msgs_py import names
from cipm_msgs_py.qos import qos_for
from cipm_tools.clock import ClockFollower
from cipm_tools.runner import ProcessGroup, WalkWatch, run_walk, walk_specs

pytestmark = pytest.mark.slow


def _collect(clock: ClockFollower, topic: str) -> list[Any]:
    from diagnostic_msgs.msg import DiagnosticArray

    seen: list[Any] = []
    clock.node.create_subscription(
        DiagnosticArray, topic, lambda msg: seen.extend(msg.status), qos_for(topic)
    )
    return seen


def test_a_rejected_step_is_replanned_and_the_walk_ends(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """cmd_vel 0.15 m/s on the slow walk: IK rejection, replan (WARN), planned end reached.

    The planner's robot check would refuse the command up front (next test); with it off,
    only the point-mass reach check is left, and the IK node's rejection must save the walk.
    """
    from geometry_msgs.msg import Twist
    from rclpy.qos import QoSProfile

    specs = walk_specs(
        "cipm", "slow", CONFIG_DIR, steps=8,
        extra_parameters={names.PLANNER_NODE: {"robot_check": False}},
    )
    group = ProcessGroup(ros_env, tmp_path / "logs")
    clock = ClockFollower(ros_env, "ik_rejection_test")
    walk = WalkWatch(clock.node)
    rejections = _collect(clock, names.REFERENCE_REJECTIONS_TOPIC)
    diagnostics = _collect(clock, names.DIAGNOSTICS_TOPIC)
    cmd_vel = clock.node.create_publisher(Twist, names.CMD_VEL_TOPIC, QoSProfile(depth=10))
    deadline = time.monotonic() + 180.0
    try:
        for spec in specs:
            group.start(spec)
        # The one command must reach the planner: its reader matched before it is sent.
        while not (clock.latest_time >= 1.2 and cmd_vel.get_subscription_count() > 0):
            assert time.monotonic() < deadline, "the walk never reached 1.2 s"
            clock.spin(0.05)
        command = Twist()
        command.linear.x = 0.15
        cmd_vel.publish(command)
        while not walk.reached_end(clock.latest_time):
            assert time.monotonic() < deadline, (
                f"the walk froze at {clock.latest_time:.3f} s; rejections: "
                f"{[r.message for r in rejections]}"
            )
            clock.spin(0.05)
    finally:
        group.stop()
        clock.close()
    assert rejections, "the IK node rejected nothing: the test no longer exercises recovery"
    assert all(r.name == f"{names.IK_NODE}: {names.GAIT_REFERENCE_TOPIC}" for r in rejections)
    assert {kv.key for kv in rejections[0].values} >= {"reason", "start_time", "crc32"}
    replans = [d for d in diagnostics if d.name == f"{names.PLANNER_NODE}: walk"]
    assert replans and all(d.level == d.WARN for d in replans), [d.message for d in replans]
    assert "replanned with the previous step's parameters" in replans[0].message
    planner_log = (tmp_path / "logs" / f"{names.PLANNER_NODE}.log").read_text()
    assert "is infeasible" in planner_log and "step_length 0.1000 m" in planner_log
    assert walk.plan_at_rest


def test_a_command_the_robot_cannot_walk_is_refused_by_the_planner(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """cmd_vel 0.15 m/s on the slow walk: refused up front, naming the leg; nothing rejected."""
    from geometry_msgs.msg import Twist
    from rclpy.qos import QoSProfile

    specs = walk_specs("cipm", "slow", CONFIG_DIR, steps=6)
    group = ProcessGroup(ros_env, tmp_path / "logs")
    clock = ClockFollower(ros_env, "ik_refusal_test")
    walk = WalkWatch(clock.node)
    rejections = _collect(clock, names.REFERENCE_REJECTIONS_TOPIC)
    cmd_vel = clock.node.create_publisher(Twist, names.CMD_VEL_TOPIC, QoSProfile(depth=10))
    deadline = time.monotonic() + 180.0
    try:
        for spec in specs:
            group.start(spec)
        # The one command must reach the planner: its reader matched before it is sent.
        while not (clock.latest_time >= 1.2 and cmd_vel.get_subscription_count() > 0):
            assert time.monotonic() < deadline, "the walk never reached 1.2 s"
            clock.spin(0.05)
        command = Twist()
        command.linear.x = 0.15
        cmd_vel.publish(command)
        while not walk.reached_end(clock.latest_time):
            assert time.monotonic() < deadline, f"the walk froze at {clock.latest_time:.3f} s"
            clock.spin(0.05)
    finally:
        group.stop()
        clock.close()
    assert not rejections, [r.message for r in rejections]
    planner_log = (tmp_path / "logs" / f"{names.PLANNER_NODE}.log").read_text()
    assert "cmd_vel refused" in planner_log and " leg (" in planner_log, planner_log[-3000:]
    assert walk.plan_at_rest


def test_an_ik_that_follows_nothing_aborts_the_walk_loudly(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """Every chunk rejected: ERROR 'aborted' from the planner; the run is not ok."""
    specs = walk_specs(
        "lipm", "fast", CONFIG_DIR, steps=4,
        # one COM placement iteration cannot reach the 1e-9 m tolerance: every chunk fails
        extra_parameters={names.IK_NODE: {"max_iterations": 1}},
    )
    clock_env = dict(ros_env)
    result = run_walk(specs, clock_env, tmp_path / "logs", idle=3.0, timeout=120.0)
    assert not result.ok
    assert "froze" in result.incomplete or "the reference stops" in result.incomplete, (
        result.incomplete
    )
    planner_log = (tmp_path / "logs" / f"{names.PLANNER_NODE}.log").read_text()
    assert "[ERROR]" in planner_log and "aborted" in planner_log
    assert "the walk cannot start" in planner_log
    ik_log = (tmp_path / "logs" / f"{names.IK_NODE}.log").read_text()
    assert "rejected /gait/reference chunk" in ik_log
