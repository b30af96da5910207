"""The footstep plan as messages (cipm_msgs_py.markers)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from visualization_msgs.msg import Marker

from cipm_core.errors import MessageError
from cipm_core.gait.trajectory import Footstep
from cipm_core.phases import SupportPhase
from cipm_msgs_py import convert
from cipm_msgs_py.markers import footstep_plan_to_msgs
from cipm_msgs_py.names import ODOM_FRAME

FOOT_LENGTH, FOOT_WIDTH = 0.1, 0.06  # [m]


def _walk_start() -> list[Footstep]:
    """The two initial footholds and two steps, in time order."""
    return [
        Footstep(-2, SupportPhase.LEFT, np.array([0.0, 0.04, 0.0]), 0.5),
        Footstep(-1, SupportPhase.RIGHT, np.array([0.0, -0.04, 0.0]), 0.5),
        Footstep(0, SupportPhase.LEFT, np.array([0.05, 0.04, 0.0]), 1.1),
        Footstep(1, SupportPhase.RIGHT, np.array([0.1, -0.04, 0.001]), 1.7),
    ]


def test_the_path_has_one_pose_per_footstep_at_its_landing() -> None:
    """Path stamp = the plan's stamp; per footstep a pose stamped at its landing time."""
    footsteps = _walk_start()
    path, _ = footstep_plan_to_msgs(footsteps, 0.25, FOOT_LENGTH, FOOT_WIDTH)
    assert path.header.frame_id == ODOM_FRAME
    assert convert.time_msg_to_seconds(path.header.stamp) == pytest.approx(0.25)
    assert len(path.poses) == len(footsteps)
    for pose, footstep in zip(path.poses, footsteps, strict=True):
        assert pose.header.frame_id == ODOM_FRAME
        assert convert.time_msg_to_seconds(pose.header.stamp) == pytest.approx(footstep.time)
        p, q = pose.pose.position, pose.pose.orientation
        assert (p.x, p.y, p.z) == tuple(footstep.position_in_world.tolist())
        assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)


def test_each_footstep_is_a_sole_sized_cube_at_its_pose() -> None:
    """A CUBE marker per footstep: the pose's header and pose, the sole's size, 5 mm thick."""
    path, markers = footstep_plan_to_msgs(_walk_start(), 0.25, FOOT_LENGTH, FOOT_WIDTH)
    assert len(markers.markers) == len(path.poses)
    for marker, pose in zip(markers.markers, path.poses, strict=True):
        assert (marker.type, marker.action, marker.ns) == (Marker.CUBE, Marker.ADD, "footsteps")
        assert marker.header == pose.header
        assert marker.pose == pose.pose
        assert (marker.scale.x, marker.scale.y, marker.scale.z) == (
            FOOT_LENGTH, FOOT_WIDTH, 0.005)


def test_marker_ids_are_the_step_index_plus_two() -> None:
    """The initial footholds (-2, -1) get ids 0 and 1: ids are unique and not negative."""
    _, markers = footstep_plan_to_msgs(_walk_start(), 0.0, FOOT_LENGTH, FOOT_WIDTH)
    assert [m.id for m in markers.markers] == [0, 1, 2, 3]


def test_left_feet_are_blue_and_right_feet_red() -> None:
    """Colour by side: left (0.2, 0.4, 1.0), right (1.0, 0.3, 0.2), alpha 0.8."""
    footsteps = _walk_start()
    _, markers = footstep_plan_to_msgs(footsteps, 0.0, FOOT_LENGTH, FOOT_WIDTH)
    for marker, footstep in zip(markers.markers, footsteps, strict=True):
        c = marker.color
        expected = (0.2, 0.4, 1.0) if footstep.side == SupportPhase.LEFT else (1.0, 0.3, 0.2)
        assert (c.r, c.g, c.b) == pytest.approx(expected)
        assert c.a == pytest.approx(0.8)


def test_no_footsteps_is_an_empty_plan() -> None:
    """Nothing planned: a stamped, empty Path and no markers."""
    path, markers = footstep_plan_to_msgs([], 3.0, FOOT_LENGTH, FOOT_WIDTH, frame_id="map")
    assert (path.header.frame_id, list(path.poses), list(markers.markers)) == ("map", [], [])
    assert convert.time_msg_to_seconds(path.header.stamp) == pytest.approx(3.0)


def test_a_time_that_cannot_be_a_stamp_is_refused() -> None:
    """A negative landing time raises MessageError."""
    bad = [Footstep(0, SupportPhase.LEFT, np.zeros(3), -1.0)]
    with pytest.raises(MessageError):
        footstep_plan_to_msgs(bad, 0.0, FOOT_LENGTH, FOOT_WIDTH)


@settings(max_examples=50, deadline=None)
@given(
    steps=st.lists(
        st.tuples(st.booleans(), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0),
                  st.floats(0.0, 100.0)),
        max_size=12,
    )
)
def test_path_and_markers_carry_every_footstep_in_order(
    steps: list[tuple[bool, float, float, float]],
) -> None:
    """Any footholds: the i-th pose and marker are the i-th footstep's, positions exact."""
    footsteps = [
        Footstep(i - 2, SupportPhase.LEFT if left else SupportPhase.RIGHT,
                 np.array([x, y, 0.0]), t)
        for i, (left, x, y, t) in enumerate(steps)
    ]
    path, markers = footstep_plan_to_msgs(footsteps, 1.0, FOOT_LENGTH, FOOT_WIDTH)
    assert len(path.poses) == len(markers.markers) == len(footsteps)
    for pose, marker, footstep in zip(path.poses, markers.markers, footsteps, strict=True):
        assert (pose.pose.position.x, pose.pose.position.y) == tuple(
            footstep.position_in_world[:2].tolist())
        assert marker.id == footstep.index + 2
        assert marker.pose == pose.pose
