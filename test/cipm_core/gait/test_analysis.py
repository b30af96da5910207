"""Analysis helpers: point-mass ZMP, work integral, convex hull and polygon margin."""

from __future__ import annotations

import numpy as np
import pytest

from cipm_core.gait.analysis import (
    convex_hull,
    leg_force,
    leg_length_rate,
    point_mass_zmp,
    polygon_margin,
    work_integral,
)


def test_point_mass_zmp_of_static_com_is_its_projection() -> None:
    """A COM at rest has its ZMP straight below it."""
    c = np.array([[0.1, -0.2, 0.3]])
    np.testing.assert_allclose(point_mass_zmp(c, np.zeros((1, 3))), [[0.1, -0.2, 0.0]])


def test_point_mass_zmp_shifts_against_acceleration() -> None:
    """p_x = x - z x'' / (z'' + g)."""
    c = np.array([[0.0, 0.0, 0.2]])
    a = np.array([[1.0, -2.0, 0.19]])
    zmp = point_mass_zmp(c, a, 9.81)
    np.testing.assert_allclose(zmp[0, :2], [-0.2 / 10.0, 0.4 / 10.0])


def test_work_of_constant_push_is_force_times_distance() -> None:
    """W = F * dL for a constant force and a constant extension rate."""
    t = np.linspace(0.0, 2.0, 201)
    assert work_integral(t, np.full(201, 3.0), np.full(201, -0.5)) == pytest.approx(3.0)


def test_leg_force_of_resting_mass_is_weight() -> None:
    """A mass at rest straight above the pivot pushes the leg with m g; dL/dt = 0."""
    c = np.array([[0.0, 0.0, 0.2]])
    assert leg_force(c, np.zeros((1, 3)), np.zeros(3), 2.0, 9.81)[0] == pytest.approx(19.62)
    assert leg_length_rate(c, np.array([[1.0, 0.0, 0.0]]), np.zeros(3))[0] == 0.0


def test_hull_of_two_feet_and_margins() -> None:
    """Hull of two side-by-side soles is their bounding box; margins are edge distances."""
    corners = np.array([[-0.045, 0.005], [0.045, 0.005], [0.045, 0.055], [-0.045, 0.055],
                        [-0.045, -0.055], [0.045, -0.055], [0.045, -0.005], [-0.045, -0.005]])
    hull = convex_hull(corners)
    assert len(hull) == 4
    margin = polygon_margin(np.array([[0.0, 0.0], [0.04, 0.0], [0.0, 0.06]]), hull)
    np.testing.assert_allclose(margin, [0.045, 0.005, -0.005])
