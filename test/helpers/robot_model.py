"""The project's robot model, built once per test process and shared by the whole suite.

The ``kinematics`` fixture of test/conftest.py returns this object; module constants and
cached helpers outside fixtures call :func:`kinematics` for the same one.
"""

from __future__ import annotations

from functools import cache

from cipm_core.robot import load_robot_description
from cipm_core.robot.kinematics import RobotKinematics


@cache
def kinematics() -> RobotKinematics:
    """The URDF's kinematics (read once)."""
    return RobotKinematics(load_robot_description())
