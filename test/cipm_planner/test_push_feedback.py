"""A push through the bridge mid-walk is answered by the planner's closed loop.

The four nodes with ``feedback.enabled`` (state from ``/joint_states`` + ``/imu/data``), and
a 4 N, 0.1 s push to the right on the trunk in the middle of step 4's single support (left
stance, the right foot swinging). The planner must publish a changed footstep plan with the
right foot's landing moved right, stamped (with the state sample it acted on) while the push
acts or within one control period after it, and the robot must keep walking to the planned
end. Without the push the same walk moves no landing by more than the path correction.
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
from cipm_tools.runner import ProcessGroup, WalkWatch, walk_specs

pytestmark = pytest.mark.slow

PUSH_START = 3.95  # [s] from the robot's creation (the bridge's push timing): step 4, mid-SSP
PUSH_DURATION = 0.1  # [s]
CONTROL_PERIOD = 0.01  # [s] the planner's feedback.loop.control_period default


def _walk(ros_env: dict[str, str], tmp_path: Path, push: bool) -> tuple[list[Any], WalkWatch,
                                                                         float]:
    """Run the walk; return the footstep plans received, the watch, the walk's start."""
    from nav_msgs.msg import Path as PathMsg

    bridge: dict[str, Any] = {}
    if push:
        bridge = {"push.start_time": PUSH_START, "push.duration": PUSH_DURATION,
                  "push.force": [0.0, -4.0, 0.0]}
    specs = walk_specs(
        "cipm", "slow", CONFIG_DIR, steps=8,
        extra_parameters={names.PLANNER_NODE: {"feedback.enabled": True},
                          names.SIM_BRIDGE_NODE: bridge},
    )
    group = ProcessGroup(ros_env, tmp_path / "logs")
    clock = ClockFollower(ros_env, "push_feedback_test")
    walk = WalkWatch(clock.node)
    plans: list[Any] = []
    clock.node.create_subscription(
        PathMsg, names.FOOTSTEP_PLAN_TOPIC, plans.append, qos_for(names.FOOTSTEP_PLAN_TOPIC)
    )
    deadline = time.monotonic() + 240.0
    try:
        for spec in specs:
            group.start(spec)
        while not walk.reached_end(clock.latest_time):
            assert time.monotonic() < deadline, f"the walk froze at {clock.latest_time:.3f} s"
            assert not group.exited(), group.exited()
            clock.spin(0.05)
    finally:
        group.stop()
        clock.close()
    log = (tmp_path / "logs" / f"{names.PLANNER_NODE}.log").read_text()
    start = float(log.split("walk starts at t = ")[1].split(" s")[0])
    return plans, walk, start


def _landings(plan: Any) -> list[tuple[float, float]]:
    return [(p.pose.position.x, p.pose.position.y) for p in plan.poses]


def _changes(plans: list[Any]) -> list[tuple[float, int, float, float]]:
    """(stamp, footstep number, dx, dy) of every landing that moved between two plans."""
    out = []
    for before, after in zip(plans[:-1], plans[1:], strict=True):
        old, new = _landings(before), _landings(after)
        stamp = after.header.stamp.sec + after.header.stamp.nanosec * 1e-9
        for i, (a, b) in enumerate(zip(old, new, strict=False)):
            if abs(a[0] - b[0]) > 1e-6 or abs(a[1] - b[1]) > 1e-6:
                out.append((stamp, i, b[0] - a[0], b[1] - a[1]))
    return out


def test_a_push_changes_the_footstep_plan_within_a_control_period(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """Right push mid step 4: the right landing moves right in time; the walk goes on."""
    plans, walk, start = _walk(ros_env, tmp_path, push=True)
    assert walk.plan_at_rest, "the walk did not reach its planned end at rest"
    push_start = start + PUSH_START  # sim time (the robot is created at the walk's start)
    push_end = push_start + PUSH_DURATION
    answers = [c for c in _changes(plans) if c[0] >= push_start - 1e-9]
    assert answers, f"no footstep moved after the push at {push_start:.3f} s"
    stamp, _, _, dy = answers[0]
    assert stamp <= push_end + CONTROL_PERIOD + 1e-6, (
        f"first change at {stamp:.3f} s, push {push_start:.3f}-{push_end:.3f} s"
    )
    assert dy < -0.002, f"the landing moved by {dy * 1e3:.1f} mm in y; expected to the right"
    log = (tmp_path / "logs" / f"{names.PLANNER_NODE}.log").read_text()
    assert "landing moved by" in log


def test_without_a_push_the_loop_only_follows_the_path(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """No push: the walk ends at rest; landings move by at most the path correction."""
    plans, walk, _ = _walk(ros_env, tmp_path, push=False)
    assert walk.plan_at_rest
    moves = _changes(plans)
    assert all(abs(dx) <= 0.004 + 1e-6 and abs(dy) <= 0.004 + 1e-6
               for _, _, dx, dy in moves), moves
