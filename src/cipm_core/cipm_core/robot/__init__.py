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
from cipm_core.robot.zmp import multibody_zmp, support_polygon_margin

__all__ = [
    "JOINT_NAMES",
    "FrameTransform",
    "JointDescription",
    "LegGeometry",
    "LinkDescription",
    "LinkFrames",
    "RobotDescription",
    "RobotKinematics",
    "RobotTransforms",
    "StampDecimator",
    "default_urdf_path",
    "load_robot_description",
    "multibody_zmp",
    "parse_urdf",
    "support_polygon_margin",
]
