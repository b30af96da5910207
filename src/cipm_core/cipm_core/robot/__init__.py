"""The robot: its URDF, the description read from it, and its kinematics (no rclpy)."""

from cipm_core.robot.description import (
    JOINT_NAMES,
    JointDescription,
    LinkDescription,
    RobotDescription,
    default_urdf_path,
    load_robot_description,
    parse_urdf,
)
from cipm_core.robot.kinematics import LegGeometry, LinkFrames, RobotKinematics
from cipm_core.robot.transforms import FrameTransform, RobotTransforms, StampDecimator
from cipm_core.robot.walk_ik import (
    WalkJointPlan,
    leg_reach_margin,
    place_pelvis,
    single_support_knee_angles,
    solve_walk_ik,
    solve_walk_trajectory_ik,
    stance_knee_angle,
)
from cipm_core.robot.zmp import multibody_zmp, support_polygon_margin
from cipm_core.robot.zmp_tracking import (
    WalkZmpTracking,
    ZmpTrackingParameters,
    ZmpTrackingResult,
    track_multibody_zmp,
    track_walk_zmp,
)

__all__ = [
    "JOINT_NAMES",
    "FrameTransform",
    "JointDescription",
    "WalkJointPlan",
    "WalkZmpTracking",
    "LegGeometry",
    "LinkDescription",
    "LinkFrames",
    "RobotDescription",
    "RobotKinematics",
    "RobotTransforms",
    "StampDecimator",
    "ZmpTrackingParameters",
    "ZmpTrackingResult",
    "default_urdf_path",
    "leg_reach_margin",
    "load_robot_description",
    "multibody_zmp",
    "parse_urdf",
    "place_pelvis",
    "single_support_knee_angles",
    "solve_walk_ik",
    "solve_walk_trajectory_ik",
    "stance_knee_angle",
    "support_polygon_margin",
    "track_multibody_zmp",
    "track_walk_zmp",
]
