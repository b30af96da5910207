"""The planned footholds as messages: /gait/footstep_plan (Path) and /gait/footsteps (markers).

This module is the ROS boundary of the footstep plan, like :mod:`cipm_msgs_py.convert` is of
arrays: it builds message objects, no node machinery.
"""

from __future__ import annotations

from collections.abc import Sequence

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from visualization_msgs.msg import Marker, MarkerArray

from cipm_core.gait.trajectory import Footstep
from cipm_core.phases import SupportPhase
from cipm_msgs_py.convert import seconds_to_time_msg
from cipm_msgs_py.names import ODOM_FRAME

#: The markers' namespace on /gait/footsteps.
FOOTSTEP_MARKER_NS = "footsteps"
#: Marker id of footstep ``index``: ``index + FOOTSTEP_MARKER_ID_OFFSET`` (the two initial
#: footholds of a walk have indices -2 and -1, so ids start at 0).
FOOTSTEP_MARKER_ID_OFFSET = 2
#: Thickness of a footstep marker [m].
FOOTSTEP_MARKER_HEIGHT = 0.005
#: Colour (r, g, b) of the left and the right foot's markers, and their alpha.
LEFT_FOOT_RGB = (0.2, 0.4, 1.0)
RIGHT_FOOT_RGB = (1.0, 0.3, 0.2)
FOOTSTEP_MARKER_ALPHA = 0.8


def footstep_plan_to_msgs(
    footsteps: Sequence[Footstep],
    stamp: float,
    foot_length: float,
    foot_width: float,
    frame_id: str = ODOM_FRAME,
) -> tuple[Path, MarkerArray]:
    """The footholds as the footstep plan (Path) and its markers (MarkerArray).

    Args:
        footsteps: The footholds, in time order.
        stamp: The Path's header stamp [s] (when the plan was made).
        foot_length: Sole length, the markers' x size [m].
        foot_width: Sole width, the markers' y size [m].
        frame_id: Frame of the positions.

    Returns:
        ``(path, markers)``: per footstep one pose (stamp = landing time [s], sole origin,
        identity orientation) and one CUBE marker of the same header and pose, namespace
        :data:`FOOTSTEP_MARKER_NS`, id = index + :data:`FOOTSTEP_MARKER_ID_OFFSET`, the sole's
        size, blue for the left foot and red for the right.

    Raises:
        MessageError: If a stamp or a landing time cannot be a stamp (not finite, negative).
    """
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp = seconds_to_time_msg(stamp)
    markers = MarkerArray()
    for footstep in footsteps:
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp = seconds_to_time_msg(footstep.time)
        position = pose.pose.position
        position.x, position.y, position.z = (float(v) for v in footstep.position_in_world)
        pose.pose.orientation.w = 1.0
        path.poses.append(pose)
        marker = Marker()
        marker.header = pose.header
        marker.ns = FOOTSTEP_MARKER_NS
        marker.id = footstep.index + FOOTSTEP_MARKER_ID_OFFSET
        marker.type = Marker.CUBE
        marker.action = Marker.ADD
        marker.pose = pose.pose
        marker.scale.x, marker.scale.y, marker.scale.z = (
            foot_length, foot_width, FOOTSTEP_MARKER_HEIGHT)
        left = footstep.side == SupportPhase.LEFT
        marker.color.r, marker.color.g, marker.color.b = LEFT_FOOT_RGB if left else RIGHT_FOOT_RGB
        marker.color.a = FOOTSTEP_MARKER_ALPHA
        markers.markers.append(marker)
    return path, markers


__all__ = [
    "FOOTSTEP_MARKER_ALPHA",
    "FOOTSTEP_MARKER_HEIGHT",
    "FOOTSTEP_MARKER_ID_OFFSET",
    "FOOTSTEP_MARKER_NS",
    "LEFT_FOOT_RGB",
    "RIGHT_FOOT_RGB",
    "footstep_plan_to_msgs",
]
