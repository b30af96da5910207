"""Whole walks: continuity, ZMP in the support polygon, speed, periodicity, rest (items 3, 4)."""

from __future__ import annotations

import numpy as np
import pytest
from gait_walks import planned_walk

from cipm_core.gait import (
    SupportPhase,
    point_mass_zmp,
    support_margin,
)

ALL = ["lipm", "cipm", "cipm_linearized", "ipm"]


@pytest.mark.parametrize("model", ALL)
def test_phase_boundaries_continuous_analytically(case: str, model: str) -> None:
    """End state of each phase equals the start of the next: < 1e-9 m, < 1e-6 m/s."""
    _, planner, _ = planned_walk(case, model)
    phases = list(planner.phases)
    assert len(phases) == 2 * planner.last_step_index + 3
    for before, after in zip(phases[:-1], phases[1:], strict=True):
        assert after.start_time == pytest.approx(before.start_time + before.duration, abs=1e-12)
        p0, v0, a0 = (x[0] for x in before.evaluate(np.array([before.duration])))
        p1, v1, a1 = (x[0] for x in after.evaluate(np.array([0.0])))
        assert np.max(np.abs(p1 - p0)) < 1e-9
        assert np.max(np.abs(v1 - v0)) < 1e-6
        assert np.max(np.abs(a1 - a0)) < 1e-6  # C2: the double support is a quintic


@pytest.mark.parametrize("model", ALL)
def test_samples_continuous_by_finite_differences(case: str, model: str) -> None:
    """Trapezoid residuals at phase boundaries are no larger than the smooth-motion bound.

    |dp - dt (v_k + v_k+1) / 2| <= dt^3 max|jerk| / 12 (a position jump would add to it), and
    the same one order up for the velocity with the acceleration.
    """
    _, _, walk = planned_walk(case, model)
    dt = walk.dt
    p, v, a = walk.com_position, walk.com_velocity, walk.com_acceleration
    res_p = np.abs(np.diff(p, axis=0) - dt * (v[1:] + v[:-1]) / 2).max(axis=1)
    res_v = np.abs(np.diff(v, axis=0) - dt * (a[1:] + a[:-1]) / 2).max(axis=1)
    jerk = np.abs(np.diff(a, axis=0)).max() / dt
    boundaries = np.flatnonzero(np.diff(walk.support_phase) != 0)
    assert boundaries.size == 2 * len([f for f in walk.footsteps if f.index >= 0])
    assert res_p[boundaries].max() <= 1.5 * dt**3 * jerk / 12
    assert res_v[boundaries].max() <= 1.5 * dt**2 * jerk / 4  # acceleration may kink


@pytest.mark.parametrize("model", ALL)
def test_zmp_inside_support_polygon_with_margin(case: str, model: str) -> None:
    """The point-mass ZMP keeps >= 5 mm inside the support polygon over the whole walk."""
    gait, _, walk = planned_walk(case, model)
    zmp = point_mass_zmp(walk.com_position, walk.com_acceleration, gait.gravity)
    margin = support_margin(walk, zmp, gait.foot_length, gait.foot_width)
    assert margin.min() >= 0.005


@pytest.mark.parametrize("model", ALL)
def test_reference_zmp_is_the_point_mass_zmp(case: str, model: str) -> None:
    """zmp_reference is the pivot in single support and the point-mass ZMP in double support."""
    gait, _, walk = planned_walk(case, model)
    double = walk.support_phase == SupportPhase.DOUBLE
    zmp = point_mass_zmp(walk.com_position, walk.com_acceleration, gait.gravity)
    np.testing.assert_allclose(walk.zmp_reference[double], zmp[double], atol=1e-12)
    assert np.all(walk.zmp_reference[:, 2] == 0.0)


@pytest.mark.parametrize("model", ALL)
def test_steady_speed_is_step_over_period(case: str, model: str) -> None:
    """Over the steady steps the mean forward speed is S / T within 1 %."""
    gait, _, walk = planned_walk(case, model)
    steady = np.flatnonzero((walk.step_index >= 2) & (walk.step_index <= gait.num_steps - 3))
    first, last = steady[0], steady[-1] + 1  # from one landing to a later landing
    speed = (walk.com_position[last, 0] - walk.com_position[first, 0]) / (
        walk.time[last] - walk.time[first]
    )
    assert speed == pytest.approx(gait.speed, rel=0.01)
    assert np.mean(walk.com_velocity[steady, 0]) == pytest.approx(gait.speed, rel=0.01)


@pytest.mark.parametrize("model", ALL)
def test_lateral_motion_is_periodic(case: str, model: str) -> None:
    """In steady walking y(t + 2T) = y(t) and x(t + 2T) = x(t) + 2S (to 1e-9 m)."""
    gait, _, walk = planned_walk(case, model)
    n = int(round(gait.step_period / walk.dt))
    k = np.flatnonzero((walk.step_index >= 2) & (walk.step_index <= gait.num_steps - 4))
    p = walk.com_position
    assert np.max(np.abs(p[k + 2 * n, 1] - p[k, 1])) < 1e-9
    assert np.max(np.abs(p[k + 2 * n, 0] - p[k, 0] - 2 * gait.step_length)) < 1e-9
    assert np.max(np.abs(p[k + n, 1] + p[k, 1])) < 1e-9  # left/right mirror images


@pytest.mark.parametrize("model", ALL)
def test_starts_and_ends_at_rest_between_the_feet(case: str, model: str) -> None:
    """Velocity and acceleration vanish at both ends; the COM is midway between the feet."""
    gait, _, walk = planned_walk(case, model)
    for k in (0, -1):
        assert np.max(np.abs(walk.com_velocity[k])) < 1e-12
        assert np.max(np.abs(walk.com_acceleration[k])) < 1e-12
        mid = (walk.left_foot_position[k] + walk.right_foot_position[k]) / 2
        np.testing.assert_allclose(walk.com_position[k, :2], mid[:2], atol=1e-12)
    np.testing.assert_allclose(walk.com_position[-1, 0], (gait.num_steps - 1) * gait.step_length)


def test_footsteps_alternate_and_advance(case: str) -> None:
    """Footholds alternate sides, advance S per step and the last lands beside the stance foot."""
    gait, _, walk = planned_walk(case, "cipm")
    steps = [f for f in walk.footsteps if f.index >= 0]
    assert [f.index for f in walk.footsteps[:2]] == [-2, -1]
    assert len(steps) == gait.num_steps
    sides = [f.side for f in steps]
    assert sides[0] == SupportPhase.RIGHT
    assert all(a != b for a, b in zip(sides[:-1], sides[1:], strict=True))
    x = np.array([f.position_in_world[0] for f in steps])
    np.testing.assert_allclose(np.diff(x[:-1]), gait.step_length, atol=1e-12)
    assert x[-1] == pytest.approx(x[-2])  # the closing foot lands beside the stance foot
    np.testing.assert_allclose(np.diff([f.time for f in steps]), gait.step_period, atol=1e-12)


def test_swing_foot_lifts_and_lands_softly(case: str) -> None:
    """The swing sole reaches swing_height and has zero velocity at lift-off and landing."""
    gait, _, walk = planned_walk(case, "lipm")
    for foot_pos, foot_vel in ((walk.left_foot_position, walk.left_foot_velocity),
                               (walk.right_foot_position, walk.right_foot_velocity)):
        assert foot_pos[:, 2].max() == pytest.approx(gait.swing_height, rel=1e-3)
        assert foot_pos[:, 2].min() == 0.0
        grounded = foot_pos[:, 2] == 0.0
        assert np.all(foot_vel[grounded] == 0.0)
    # Landing: velocity at the last swing sample tends to zero (quintic blend, order dt^2).
    ss = walk.support_phase != SupportPhase.DOUBLE
    ends = np.flatnonzero(ss[:-1] & ~ss[1:])
    speed = np.linalg.norm(walk.right_foot_velocity[ends] + walk.left_foot_velocity[ends], axis=1)
    assert speed.max() < 0.01
