"""Tests of cipm_core.robot.zmp: multibody ZMP and support-polygon margin."""

from __future__ import annotations

import numpy as np
import pytest

from cipm_core.errors import ParameterError
from cipm_core.robot.kinematics import rotation_x
from cipm_core.robot.zmp import (
    angular_velocities,
    multibody_zmp,
    second_difference,
    support_polygon_margin,
)

DT = 0.002  # [s]
G = 9.81  # [m/s^2]


def _posture(n):
    q = np.zeros((n, 12))
    for side in ("l", "r"):
        base = 2 if side == "l" else 7
        q[:, base + 1 : base + 4] = (-0.4, 0.8, -0.4)  # bent knees, flat feet
    return q


def test_static_posture_zmp_is_the_com_ground_projection(model):
    """Standing still, the multibody ZMP is the whole-body COM projected on the ground."""
    n = 10
    q = _posture(n)
    pelvis = np.tile([0.01, -0.02, 0.25], (n, 1))
    zmp = multibody_zmp(model, pelvis, q, DT)
    com = model.center_of_mass(model.forward_kinematics(pelvis, q))
    np.testing.assert_allclose(zmp[:, :2], com[:, :2], atol=1e-12)
    assert np.all(zmp[:, 2] == 0.0)


def test_rigid_translation_zmp_is_the_point_mass_zmp(model):
    """A rigid posture translated sinusoidally has the point-mass ZMP of its COM (eq. 20/21)."""
    n = 400
    t = np.arange(n) * DT
    q = _posture(n)
    pelvis = np.c_[0.02 * np.sin(3 * t), 0.01 * np.cos(5 * t), 0.25 + 0.005 * np.sin(4 * t)]
    zmp = multibody_zmp(model, pelvis, q, DT, include_angular_momentum=True)
    com = model.center_of_mass(model.forward_kinematics(pelvis, q))
    acc = np.c_[-0.02 * 9 * np.sin(3 * t), -0.01 * 25 * np.cos(5 * t), -0.005 * 16 * np.sin(4 * t)]
    expected = com[:, :2] - com[:, 2:3] * acc[:, :2] / (acc[:, 2:3] + G)
    np.testing.assert_allclose(zmp[2:-2, :2], expected[2:-2], atol=1e-7)


def test_angular_momentum_term_of_a_spinning_trunk(model):
    """Rolling the pelvis about its COM shifts the ZMP by -dHx/dt / (M g) in y."""
    n = 300
    t = np.arange(n) * DT
    angle = 0.2 * np.sin(6 * t)
    q = np.zeros((n, 12))
    rotation = rotation_x(angle)
    base = np.zeros((n, 3))
    plain = multibody_zmp(model, base, q, DT, pelvis_rotation=rotation, ground_height=-1.0)
    full = multibody_zmp(
        model,
        base,
        q,
        DT,
        pelvis_rotation=rotation,
        ground_height=-1.0,
        include_angular_momentum=True,
    )
    frames = model.forward_kinematics(base, q, rotation)
    inertia = frames.rotations @ model.link_inertias @ np.swapaxes(frames.rotations, -1, -2)
    angular_acc = -0.2 * 36 * np.sin(6 * t)
    angular_vel = 0.2 * 6 * np.cos(6 * t)
    # for a rotation about the fixed x axis, dHx/dt = sum_i (Ixx_i' w + Ixx_i w'), Ixx_i const
    ixx = inertia[:, :, 0, 0].sum(axis=1)
    acc = second_difference(model.link_com_positions(frames), DT)
    normal = (model.link_masses * (acc[..., 2] + G)).sum(axis=1)
    shift = full[:, 1] - plain[:, 1]
    np.testing.assert_allclose(shift[3:-3], (ixx * angular_acc / normal)[3:-3], atol=2e-6)
    assert np.max(np.abs(angular_vel)) > 0


def test_angular_velocity_of_a_constant_rate_rotation():
    """Finite-difference angular velocity of Rx(w t) is (w, 0, 0)."""
    t = np.arange(50) * DT
    omega = angular_velocities(rotation_x(1.5 * t), DT)
    np.testing.assert_allclose(omega, np.tile([1.5, 0, 0], (50, 1)), atol=1e-5)


def test_second_difference_is_exact_for_cubics():
    """The second difference of a cubic is its exact second derivative, ends included."""
    t = np.arange(20) * 0.01
    x = 2 * t**3 - t**2 + 3
    np.testing.assert_allclose(second_difference(x, 0.01), 12 * t - 2, atol=1e-8)


def test_flying_robot_is_rejected(model):
    """A vertical acceleration below -g makes the ZMP undefined: ParameterError."""
    n = 20
    t = np.arange(n) * DT
    pelvis = np.c_[np.zeros(n), np.zeros(n), 0.25 - 0.5 * 20.0 * t**2]
    with pytest.raises(ParameterError, match="leave the ground"):
        multibody_zmp(model, pelvis, np.zeros((n, 12)), DT)


FOOT = (0.09, 0.05)


def test_margin_in_single_support_is_distance_to_the_foot_edges():
    """At the sole origin the single-support margin is half the foot width."""
    left = np.array([[0.1, 0.03, 0.0]])
    right = np.array([[0.0, -0.03, 0.0]])
    margin = support_polygon_margin(left, left, right, np.array([1]), FOOT)
    assert margin[0] == pytest.approx(0.025)
    margin = support_polygon_margin(right + [0.05, 0, 0], left, right, np.array([2]), FOOT)
    assert margin[0] == pytest.approx(-0.005)


def test_margin_in_double_support_covers_the_hull_between_feet():
    """Midway between staggered feet is inside the double-support hull, outside either foot."""
    left = np.array([[0.1, 0.03, 0.0]])
    right = np.array([[0.0, -0.03, 0.0]])
    middle = (left + right) / 2
    assert support_polygon_margin(middle, left, right, np.array([0]), FOOT)[0] > 0.01
    assert support_polygon_margin(middle, left, right, np.array([1]), FOOT)[0] < 0.0


def test_margin_of_the_hull_edge_matches_geometry():
    """For feet side by side the hull is a 0.09 x 0.11 rectangle; margin at centre 0.045."""
    left = np.array([[0.0, 0.03, 0.0]])
    right = np.array([[0.0, -0.03, 0.0]])
    centre = np.zeros((1, 3))
    assert support_polygon_margin(centre, left, right, np.array([0]), FOOT)[0] == pytest.approx(
        0.045
    )
