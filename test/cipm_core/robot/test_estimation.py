"""State estimation from joint encoders and a pelvis IMU (cipm_core.robot.estimation)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import robot_model

from cipm_core.errors import MessageError, ParameterError
from cipm_core.gait import POINT_MASS_ONLY, CipmParameters, GaitParameters, SupportPhase, plan_walk
from cipm_core.robot.description import default_robot_dimensions
from cipm_core.robot.estimation import EstimatorSettings, StateEstimator
from cipm_core.robot.kinematics import rotation_about_axis, rotations_from_quaternions
from cipm_core.wholebody import solve_walk_trajectory_ik

KINEMATICS = robot_model.kinematics()
UPRIGHT = np.array([0.0, 0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def planned() -> tuple:
    """A 6-step CIPM walk and its joint solution (upright pelvis)."""
    gait = dataclasses.replace(GaitParameters.for_robot(default_robot_dimensions()), num_steps=6)
    walk = plan_walk(gait, CipmParameters(), feasibility=POINT_MASS_ONLY)
    return walk, solve_walk_trajectory_ik(KINEMATICS, walk)


def _run(walk, joints, settings=None):  # type: ignore[no-untyped-def]
    estimator = StateEstimator(KINEMATICS, settings, left_sole_in_odom=walk.left_foot_position[0])
    return [
        estimator.update(float(walk.time[k]), joints.positions[k], UPRIGHT)
        for k in range(len(walk))
    ]


def test_quaternions_give_the_rotations_they_stand_for() -> None:
    """(x, y, z, w) about an axis by an angle equals Rodrigues' rotation; norm is checked."""
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    angles = np.array([0.0, 0.3, -1.2, math.pi])
    q = np.column_stack([np.outer(np.sin(angles / 2), axis), np.cos(angles / 2)])
    np.testing.assert_allclose(
        rotations_from_quaternions(q), rotation_about_axis(axis, angles), atol=1e-15
    )
    with pytest.raises(ParameterError, match="norm"):
        rotations_from_quaternions(np.array([[0.0, 0.0, 0.0, 2.0]]))
    with pytest.raises(MessageError, match="NaN"):
        rotations_from_quaternions(np.array([[0.0, 0.0, math.nan, 1.0]]), error=MessageError)


def test_com_relative_to_the_stance_sole_is_the_plans(planned: tuple) -> None:
    """From the IK's joint angles: COM - stance sole equals the plan's, to 1e-9 m."""
    walk, joints = planned
    estimates = _run(walk, joints)
    feet = {
        SupportPhase.LEFT: walk.left_foot_position,
        SupportPhase.RIGHT: walk.right_foot_position,
    }
    for k, e in enumerate(estimates):
        expected = joints.com_position[k] - feet[e.stance][k]
        np.testing.assert_allclose(e.com_position_in_stance_sole, expected, atol=1e-9)


def test_leg_odometry_follows_the_com_when_feet_do_not_slip(planned: tuple) -> None:
    """The planned feet stand still: odometry gives the COM in the world to 1e-9 m."""
    walk, joints = planned
    positions = np.array([e.com_position_in_odom for e in _run(walk, joints)])
    np.testing.assert_allclose(positions, joints.com_position, atol=1e-9)


def test_velocity_is_the_com_velocity(planned: tuple) -> None:
    """Backward differences of COM - standing sole: within 5 mm/s of the planned velocity."""
    walk, joints = planned
    velocities = np.array([e.com_velocity_in_world for e in _run(walk, joints)])
    assert np.all(np.isnan(velocities[0]))
    error = np.linalg.norm(velocities[1:] - walk.com_velocity[1:], axis=1)
    assert error.max() < 5e-3


def test_support_state_is_the_plans_away_from_the_threshold(planned: tuple) -> None:
    """Single support is seen once the swing sole is above the threshold; never the wrong foot."""
    walk, joints = planned
    estimates = _run(walk, joints)
    swing_height = np.abs(walk.left_foot_position[:, 2] - walk.right_foot_position[:, 2])
    for k, e in enumerate(estimates):
        phase = SupportPhase(int(walk.support_phase[k]))
        if swing_height[k] > 0.004:
            assert e.support == phase and e.stance == phase, walk.time[k]
        elif swing_height[k] < 0.002:
            assert e.support == SupportPhase.DOUBLE
        assert e.support in (SupportPhase.DOUBLE, phase)


def test_bad_measurements_are_refused_and_the_state_kept(planned: tuple) -> None:
    """NaN, wrong sizes, time going back, a COM jump: MessageError; the next sample goes on."""
    walk, joints = planned
    estimator = StateEstimator(KINEMATICS)
    first = estimator.update(0.0, joints.positions[0], UPRIGHT)
    with pytest.raises(MessageError, match="NaN"):
        estimator.update(0.002, np.full(12, math.nan), UPRIGHT)
    with pytest.raises(MessageError, match="shape"):
        estimator.update(0.002, joints.positions[0][:11], UPRIGHT)
    with pytest.raises(MessageError, match="not after"):
        estimator.update(0.0, joints.positions[1], UPRIGHT)
    with pytest.raises(MessageError, match="max_com_speed"):
        estimator.update(0.002, joints.positions[0] + 0.3, UPRIGHT)
    second = estimator.update(0.002, joints.positions[1], UPRIGHT)
    np.testing.assert_allclose(
        second.com_velocity_in_world,
        (second.com_position_in_stance_sole - first.com_position_in_stance_sole) / 0.002,
    )


def test_settings_are_validated() -> None:
    """Non-positive or non-finite thresholds are refused naming the field."""
    with pytest.raises(ParameterError, match="contact_height"):
        EstimatorSettings(contact_height=0.0)
    with pytest.raises(ParameterError, match="max_com_speed"):
        EstimatorSettings(max_com_speed=math.inf)


@pytest.mark.slow
def test_estimate_against_pybullet_ground_truth(paper_walks) -> None:  # type: ignore[no-untyped-def]
    """Slow CIPM walk in PyBullet: velocity within 0.03 m/s, odometry within 5 mm (20 steps).

    The walk is the suite's shared 20-step slow CIPM walk (``paper_walks``: the robot's slow
    gait, ``run_walk(CipmParameters(), gait)``).
    """
    result = paper_walks.nominal("cipm", "slow")
    estimator = StateEstimator(KINEMATICS, left_sole_in_odom=result.plan.left_foot_position[0])
    estimates = [
        estimator.update(float(result.time[k]), result.joint_positions[k],
                         result.base_orientation[k])
        for k in range(len(result))
    ]
    velocity = np.array([e.com_velocity_in_world for e in estimates])[1:]
    truth = np.diff(result.com_position, axis=0) / np.diff(result.time)[:, None]
    assert np.linalg.norm(velocity - truth, axis=1).max() < 0.03
    position = np.array([e.com_position_in_odom for e in estimates])
    assert np.linalg.norm(position - result.com_position, axis=1).max() < 0.005
