"""Shared fixtures of the robot tests."""

from __future__ import annotations

import pytest

from cipm_core.robot import load_robot_description
from cipm_core.robot.kinematics import RobotKinematics


@pytest.fixture(scope="session")
def model() -> RobotKinematics:
    return RobotKinematics(load_robot_description())
