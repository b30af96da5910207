"""Leg IK with a leftover-yaw tolerance, and its use by the stabiliser's swing compensation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import robot_model

from cipm_core.errors import ParameterError, UnreachableError
from cipm_core.gait.trajectory import SupportPhase
from cipm_core.robot import JOINT_NAMES
from cipm_core.robot.kinematics import LEG_JOINTS, rotation_x, rotation_y
from cipm_sim_bridge.backend import Observation
from cipm_sim_bridge.stabilizer import SWING_YAW_TOLERANCE, AnkleStabilizer, StabilizerConfig

KINEMATICS = robot_model.kinematics()
RIGHT = [JOINT_NAMES.index(f"r_{j}") for j in LEG_JOINTS]
LEFT = [JOINT_NAMES.index(f"l_{j}") for j in LEG_JOINTS]


def tilted_pelvis_target(roll: float, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """A flat right-sole target seen from a pelvis tilted by roll and pitch.

    Returns the sole position (1, 3) [m] and the pelvis-from-sole rotation (1, 3, 3).
    """
    tilt = rotation_y(np.array([pitch]))[0] @ rotation_x(np.array([roll]))[0]
    sole = tilt.T @ np.array([0.04, -0.03, -0.215])
    return sole[None, :], tilt.T[None, :, :]


def test_default_tolerance_refuses_a_target_that_needs_a_hip_yaw() -> None:
    """A flat foot under a pelvis tilted both ways needs a hip yaw: refused by default."""
    sole, rotation = tilted_pelvis_target(0.2, 0.25)
    with pytest.raises(UnreachableError, match="hip yaw"):
        KINEMATICS.leg_ik("r", np.zeros((1, 3)), sole, None, rotation)


def test_tolerated_yaw_gives_the_target_position_and_tilt() -> None:
    """Within the tolerance the leg reaches the target position and keeps the sole level.

    The leftover yaw (of the order roll x pitch) turns the sole about its vertical axis; the
    position misses by about the yaw times the horizontal hip-to-ankle offset.
    """
    roll, pitch = 0.05, -0.08
    sole, rotation = tilted_pelvis_target(roll, pitch)
    angles = KINEMATICS.leg_ik(
        "r", np.zeros((1, 3)), sole, None, rotation, yaw_tolerance=SWING_YAW_TOLERANCE
    )
    stabilizer = AnkleStabilizer()
    position, achieved = stabilizer.sole_in_pelvis("r", angles[0])
    assert position == pytest.approx(sole[0], abs=5e-4)
    level = rotation[0].T @ achieved  # target-from-achieved sole rotation: a pure yaw
    assert level[2, 2] == pytest.approx(1.0, abs=1e-6)
    assert abs(math.atan2(level[1, 0], level[0, 0])) < abs(roll * pitch) * 2.0


@pytest.mark.parametrize("tolerance", [-1e-3, math.nan, math.inf])
def test_invalid_yaw_tolerance_is_refused(tolerance: float) -> None:
    """A negative or non-finite yaw tolerance is a parameter error, not a silent accept."""
    sole, rotation = tilted_pelvis_target(0.0, 0.0)
    with pytest.raises(ParameterError, match="yaw_tolerance"):
        KINEMATICS.leg_ik("r", np.zeros((1, 3)), sole, None, rotation, yaw_tolerance=tolerance)


def observation(roll: float, pitch: float, joints: np.ndarray) -> Observation:
    """State with the pelvis at the given roll and pitch (no yaw), feet flat, at rest."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    quaternion = np.array([sr * cp, cr * sp, -sr * sp, cr * cp])
    zeros = np.zeros(3)
    flat = np.array([0.0, 0.0, 0.0, 1.0])
    return Observation(
        time=0.0,
        step_count=0,
        joint_positions=joints,
        joint_velocities=np.zeros(12),
        joint_torques=np.zeros(12),
        base_position_in_world=zeros,
        base_orientation_in_world=quaternion,
        base_linear_velocity_in_world=zeros,
        base_angular_velocity_in_world=zeros,
        com_position_in_world=zeros,
        zmp_in_world=zeros,
        left_foot_force_in_world=zeros,
        right_foot_force_in_world=zeros,
        left_sole_position_in_world=zeros,
        left_sole_orientation_in_world=flat,
        right_sole_position_in_world=zeros,
        right_sole_orientation_in_world=flat,
    )


def walking_posture() -> np.ndarray:
    """Left support, the right foot ahead and lifted."""
    return KINEMATICS.solve_ik(
        np.array([[0.0, 0.0, 0.225]]), np.array([[-0.02, 0.03, 0.0]]),
        np.array([[0.06, -0.03, 0.02]]),
    )[0]


def test_swing_compensation_beyond_the_yaw_tolerance_keeps_the_plan_and_counts() -> None:
    """A tilt whose leftover yaw exceeds SWING_YAW_TOLERANCE leaves the swing leg planned."""
    q = walking_posture()
    stabilizer = AnkleStabilizer(StabilizerConfig(tilt_gain=0.0, tilt_rate_gain=0.0))
    corrected = stabilizer.correct(observation(0.45, 0.45, q), q, SupportPhase.LEFT)
    assert np.array_equal(corrected[RIGHT], q[RIGHT])
    assert stabilizer.unreachable_count == 1


def test_swing_compensation_within_the_yaw_tolerance_re_solves_the_swing_leg() -> None:
    """A push-sized tilt (yaw well inside the tolerance) re-solves only the swing leg."""
    q = walking_posture()
    stabilizer = AnkleStabilizer(StabilizerConfig(tilt_gain=0.0, tilt_rate_gain=0.0))
    corrected = stabilizer.correct(observation(0.1, 0.12, q), q, SupportPhase.LEFT)
    assert stabilizer.unreachable_count == 0
    assert np.array_equal(corrected[LEFT], q[LEFT])
    assert np.max(np.abs(corrected[RIGHT] - q[RIGHT])) > 0.01
