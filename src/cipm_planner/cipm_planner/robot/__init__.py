"""The robot: its URDF, the description read from it, and its kinematics (no rclpy)."""

from cipm_planner.robot.description import (
    JOINT_NAMES,
    JointDescription,
    LinkDescription,
    RobotDescription,
    default_urdf_path,
    load_robot_description,
    parse_urdf,
)

__all__ = [
    "JOINT_NAMES",
    "JointDescription",
    "LinkDescription",
    "RobotDescription",
    "default_urdf_path",
    "load_robot_description",
    "parse_urdf",
]
