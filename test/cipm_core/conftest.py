"""Shared fixtures of the cipm_core tests (robot and whole-body)."""

from __future__ import annotations

import pytest

from cipm_core.robot.kinematics import RobotKinematics


@pytest.fixture(scope="session")
def model(kinematics: RobotKinematics) -> RobotKinematics:
    """The robot and whole-body tests' name for the suite's ``kinematics`` (root conftest.py)."""
    return kinematics
