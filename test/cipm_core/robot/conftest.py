"""Shared fixtures of the robot tests."""

from __future__ import annotations

import pytest

from cipm_core.robot.kinematics import RobotKinematics


@pytest.fixture(scope="session")
def model(kinematics: RobotKinematics) -> RobotKinematics:
    """The robot tests' name for the suite's ``kinematics`` (the repository's conftest.py)."""
    return kinematics
