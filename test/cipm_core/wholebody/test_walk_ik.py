"""Tests of cipm_core.wholebody.walk_ik on a synthetic step (COM placement, trajectory IK)."""

from __future__ import annotations

import numpy as np
import pytest

from cipm_core.errors import JointLimitError, ParameterError, UnreachableError
from cipm_core.wholebody.walk_ik import place_pelvis, solve_walk_ik, stance_knee_angle

DT = 0.0025  # [s]


def synthetic_step(n: int = 320, com_height: float = 0.20):
    """A right-foot swing over a left stance: COM sways left and moves forward."""
    s = np.linspace(0.0, 1.0, n)
    com = np.c_[0.1 * s - 0.05, 0.02 * np.sin(np.pi * s), com_height + 0.01 * np.sin(np.pi * s)]
    left = np.c_[np.zeros(n), np.full(n, 0.03), np.zeros(n)]
    right = np.c_[-0.1 + 0.2 * s, np.full(n, -0.03), 0.025 * np.sin(np.pi * s) ** 2]
    return com, left, right


def test_whole_body_com_follows_the_reference(model):
    """The COM of all links of the IK solution equals the reference within 1e-9 m."""
    com, left, right = synthetic_step()
    trajectory = solve_walk_ik(model, com, left, right, DT)
    assert trajectory.com_error.max() < 1e-9


def test_pelvis_is_not_the_com(model):
    """The pelvis placed for the whole-body COM differs from the COM by centimetres."""
    com, left, right = synthetic_step()
    trajectory = solve_walk_ik(model, com, left, right, DT)
    offset = trajectory.pelvis_position - com
    assert np.all(offset[:, 2] > 0.02)


def test_trajectory_feet_match_the_targets(model):
    """FK of the returned angles and pelvis puts the soles on the targets within 1e-12 m."""
    com, left, right = synthetic_step()
    trajectory = solve_walk_ik(model, com, left, right, DT)
    frames = model.forward_kinematics(trajectory.pelvis_position, trajectory.positions)
    np.testing.assert_allclose(frames.position("l_sole"), left, atol=1e-12)
    np.testing.assert_allclose(frames.position("r_sole"), right, atol=1e-12)


def test_velocities_are_the_derivative_of_positions(model):
    """Velocities integrate (trapezoid) back to the positions within the FD error."""
    com, left, right = synthetic_step()
    trajectory = solve_walk_ik(model, com, left, right, DT)
    qd = trajectory.velocities
    integrated = trajectory.positions[0] + np.cumsum(0.5 * (qd[1:] + qd[:-1]) * DT, axis=0)
    np.testing.assert_allclose(integrated, trajectory.positions[1:], atol=1e-4)


def test_trunk_attitude_is_applied_at_the_waist(model):
    """A commanded trunk pitch and roll appear on the waist joints and the COM still follows."""
    com, left, right = synthetic_step()
    pitch = np.full(com.shape[0], 0.1)
    roll = np.full(com.shape[0], -0.05)
    trajectory = solve_walk_ik(model, com, left, right, DT, trunk_pitch=pitch, trunk_roll=roll)
    assert trajectory.column("waist_pitch") == pytest.approx(pitch)
    assert trajectory.column("waist_roll") == pytest.approx(roll)
    assert trajectory.com_error.max() < 1e-9


def test_upright_trunk_by_default(model):
    """Without a commanded attitude the waist joints stay at zero."""
    com, left, right = synthetic_step()
    trajectory = solve_walk_ik(model, com, left, right, DT)
    assert np.all(trajectory.column("waist_pitch") == 0.0)
    assert np.all(trajectory.column("waist_roll") == 0.0)


def test_com_too_high_is_unreachable(model):
    """A COM reference above what straight legs allow raises UnreachableError for a leg."""
    com, left, right = synthetic_step(com_height=0.26)
    with pytest.raises(UnreachableError, match=r"(left|right) leg: .* mm beyond full reach"):
        solve_walk_ik(model, com, left, right, DT)


def test_deep_crouch_hits_the_knee_limit(model):
    """A COM so low that the leg folds past its limits raises JointLimitError for a leg joint."""
    com, left, right = synthetic_step(com_height=0.10)
    with pytest.raises(JointLimitError, match=r"[lr]_(hip_pitch|knee|ankle_pitch) = .* limit"):
        solve_walk_ik(model, com, left, right, DT, check_velocity_limits=False)


def test_nan_reference_is_rejected(model):
    """A NaN in the COM reference raises ParameterError naming the array."""
    com, left, right = synthetic_step()
    com[5, 0] = np.nan
    with pytest.raises(ParameterError, match="com_position"):
        solve_walk_ik(model, com, left, right, DT)


def test_mismatched_lengths_are_rejected(model):
    """Foot arrays of another length than the COM raise ParameterError."""
    com, left, right = synthetic_step()
    with pytest.raises(ParameterError, match="left_foot_position"):
        solve_walk_ik(model, com, left[:-1], right, DT)


def test_non_positive_dt_is_rejected(model):
    """A dt <= 0 raises ParameterError."""
    com, left, right = synthetic_step()
    with pytest.raises(ParameterError, match="dt"):
        solve_walk_ik(model, com, left, right, 0.0)


def test_place_pelvis_converges_in_few_iterations(model):
    """The chord iteration reaches 1e-10 m in at most 10 iterations on a normal step."""
    com, left, right = synthetic_step()
    _, iterations = place_pelvis(model, com, left, right, com_tolerance=1e-10)
    assert iterations <= 10


def test_stance_knee_is_nan_in_double_support(model):
    """stance_knee_angle picks the stance leg's knee and is NaN in double support."""
    com, left, right = synthetic_step()
    trajectory = solve_walk_ik(model, com, left, right, DT)
    phase = np.ones(len(trajectory), dtype=np.int8)
    phase[:10] = 0
    knee = stance_knee_angle(trajectory, phase)
    assert np.all(np.isnan(knee[:10]))
    assert knee[10:] == pytest.approx(trajectory.column("l_knee")[10:])
