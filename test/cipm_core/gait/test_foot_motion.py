"""Heel-strike and toe-off on top of a planned flat-foot walk (cipm_core.gait.foot_motion)."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest
from gait_walks import planned_walk

from cipm_core.errors import ParameterError
from cipm_core.gait import POINT_MASS_ONLY, GaitParameters, LipmParameters, SupportPhase, plan_walk
from cipm_core.gait.foot_motion import (
    FeetMotion,
    FootMotion,
    FootRotationParameters,
    plan_foot_motion,
)
from cipm_core.gait.pattern import GaitPlanner
from cipm_core.gait.trajectory import WalkTrajectory, foot_supports
from cipm_core.robot.support import ContactState, SoleGeometry, default_sole_geometry

HEEL_TOE = FootRotationParameters(toe_off_angle=0.35, heel_strike_angle=0.3)
SOLE = default_sole_geometry()


def _rotated(case: str, model: str = "cipm") -> tuple[WalkTrajectory, FeetMotion]:
    _, _, walk = planned_walk(case, model)
    return walk, plan_foot_motion(walk, HEEL_TOE)


def _feet(motion: FeetMotion) -> tuple[tuple[str, FootMotion], ...]:
    return (("left", motion.left), ("right", motion.right))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    change = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b)) for a, b in zip(change[::2], change[1::2], strict=True)]


@pytest.mark.parametrize("model", ["lipm", "cipm", "ipm"])
def test_zero_angles_give_the_flat_foot_poses_bit_for_bit(case: str, model: str) -> None:
    """Zero angles (the default) return the walk's flat sole poses and velocities exactly."""
    _, _, walk = planned_walk(case, model)
    motion = plan_foot_motion(walk)
    for foot, position, velocity in (
        (motion.left, walk.left_foot_position, walk.left_foot_velocity),
        (motion.right, walk.right_foot_position, walk.right_foot_velocity),
    ):
        assert np.array_equal(foot.position, position)
        assert np.array_equal(foot.velocity, velocity)
        assert not np.any(foot.pitch) and not np.any(foot.pitch_rate)
        assert np.array_equal(foot.rotation, np.broadcast_to(np.eye(3), (len(walk), 3, 3)))
        assert set(np.unique(foot.contact)) == {ContactState.FLAT, ContactState.SWING}


def test_outside_the_rotation_windows_the_poses_are_the_flat_ones_bit_for_bit(case: str) -> None:
    """With rotation on, every sample of zero pitch keeps the flat pose and velocity exactly."""
    walk, motion = _rotated(case)
    for foot, position, velocity in (
        (motion.left, walk.left_foot_position, walk.left_foot_velocity),
        (motion.right, walk.right_foot_position, walk.right_foot_velocity),
    ):
        flat = foot.pitch == 0.0
        assert np.count_nonzero(~flat) > 0
        assert np.array_equal(foot.position[flat], position[flat])
        assert np.array_equal(foot.velocity[flat], velocity[flat])


@pytest.mark.parametrize("contact", [ContactState.TOE, ContactState.HEEL])
def test_the_edge_a_foot_stands_on_stays_fixed_on_the_ground(
    case: str, contact: ContactState
) -> None:
    """On its toe (heel) edge, both ends of that edge stay put and at z = 0 within 1e-9 m."""
    _, motion = _rotated(case)
    edge = SOLE.edge_x(contact)
    for _, foot in _feet(motion):
        runs = _runs(foot.contact == contact)
        assert len(runs) >= 9  # 19 lift-offs after the first, shared by two feet
        for y in (SOLE.left, SOLE.right):
            point = foot.point_in_world(np.array([edge, y, 0.0]))
            for a, b in runs:
                # The run starts at the sample where the flat foot is at rest at that place.
                slip = np.linalg.norm(point[a:b] - point[a], axis=1)
                assert float(np.max(slip)) < 1e-9
                assert float(np.max(np.abs(point[a:b, 2]))) < 1e-9


@pytest.mark.parametrize("model", ["lipm", "cipm"])
def test_the_sole_never_goes_below_the_ground(case: str, model: str) -> None:
    """No corner of either sole (nor of the sole plate's top face) is ever below z = 0."""
    _, motion = _rotated(case, model)
    thickness = 0.01  # any plate thickness: the top face lies above the underside
    for _, foot in _feet(motion):
        for corner in SOLE.corners():
            for z in (0.0, thickness):
                point = foot.point_in_world(corner + np.array([0.0, 0.0, z]))
                assert float(np.min(point[:, 2])) >= -1e-12


def test_the_rotation_is_c1_no_jump_in_pitch_or_pitch_rate(case: str) -> None:
    """Pitch and pitch rate change between samples by no more than the quintic's bounds."""
    walk, motion = _rotated(case)
    dt = walk.dt
    windows = [
        (HEEL_TOE.toe_off_angle, min(HEEL_TOE.toe_off_before, HEEL_TOE.toe_off_after)),
        (HEEL_TOE.heel_strike_angle,
         min(HEEL_TOE.heel_strike_before, HEEL_TOE.heel_strike_after)),
    ]
    # Quintic blend 10 s^3 - 15 s^4 + 6 s^5: largest slope 1.875, curvature 10 / sqrt(3).
    largest_rate = max(1.875 * angle / window for angle, window in windows)
    largest_acceleration = max(
        10.0 / math.sqrt(3.0) * angle / window**2 for angle, window in windows
    )
    for _, foot in _feet(motion):
        assert float(np.max(np.abs(foot.pitch_rate))) <= largest_rate * (1.0 + 1e-12)
        assert float(np.max(np.abs(np.diff(foot.pitch)))) <= largest_rate * dt
        jump = float(np.max(np.abs(np.diff(foot.pitch_rate))))
        assert jump <= largest_acceleration * dt


def test_velocities_are_the_derivatives_of_the_poses(case: str) -> None:
    """Sole velocity and pitch rate match central differences of position and pitch."""
    walk, motion = _rotated(case)
    for _, foot in _feet(motion):
        rate = np.gradient(foot.pitch, walk.dt)[1:-1]
        assert np.max(np.abs(rate - foot.pitch_rate[1:-1])) < 2e-2 * np.max(np.abs(rate))
        speed = np.gradient(foot.position, walk.dt, axis=0)[1:-1]
        error = np.abs(speed - foot.velocity[1:-1])
        assert np.max(error) < 2e-2 * np.max(np.abs(speed))


def test_contact_states_agree_with_the_support_phases(case: str) -> None:
    """Stance foot FLAT in single support; the other SWING but at its lift-off sample."""
    walk, motion = _rotated(case)
    phase = walk.support_phase
    for stance, own, other in (
        (SupportPhase.LEFT, motion.left, motion.right),
        (SupportPhase.RIGHT, motion.right, motion.left),
    ):
        single = phase == stance
        assert np.all(own.contact[single] == ContactState.FLAT)
        for a, b in _runs(single):
            # The lift-off sample is the planner's first single-support sample (foot at rest).
            assert other.contact[a] in (ContactState.TOE, ContactState.FLAT)
            assert np.all(other.contact[a + 1:b] == ContactState.SWING)
    double = phase == SupportPhase.DOUBLE
    for _, foot in _feet(motion):
        assert not np.any(foot.contact[double] == ContactState.SWING)


def test_a_foot_is_on_the_ground_exactly_where_the_flat_foot_supports(case: str) -> None:
    """Contact != SWING is the project's flat-foot support rule (trajectory.foot_supports)."""
    walk, motion = _rotated(case)
    for foot, position, velocity in (
        (motion.left, walk.left_foot_position, walk.left_foot_velocity),
        (motion.right, walk.right_foot_position, walk.right_foot_velocity),
    ):
        supports = foot_supports(position, velocity)
        assert np.array_equal(foot.contact != ContactState.SWING, supports)


def test_the_toe_leaves_last_behind_and_the_heel_lands_first_ahead(case: str) -> None:
    """TOE only on the rear foot, HEEL only on the front one, each while the other supports."""
    _, motion = _rotated(case)
    for (_, foot), (_, other) in ((_feet(motion)), (_feet(motion)[::-1])):
        toe = foot.contact == ContactState.TOE
        heel = foot.contact == ContactState.HEEL
        assert np.all(foot.position[toe, 0] < other.position[toe, 0])
        assert np.all(foot.position[heel, 0] > other.position[heel, 0])
        assert np.all(other.contact[toe | heel] != ContactState.SWING)
        assert np.all(foot.pitch[toe] > 0.0) and np.all(foot.pitch[heel] < 0.0)


def test_first_lift_off_and_closing_landing_stay_flat(case: str) -> None:
    """Toe-off at every lift-off but the first, heel-strike at every touchdown but the last.

    The first lift-off has the feet side by side, the closing landing is beside the stance
    foot: both stay flat.
    """
    gait, _, walk = planned_walk(case, "cipm")
    motion = plan_foot_motion(walk, HEEL_TOE)
    toe_runs = sum(len(_runs(f.contact == ContactState.TOE)) for _, f in _feet(motion))
    heel_runs = sum(len(_runs(f.contact == ContactState.HEEL)) for _, f in _feet(motion))
    assert toe_runs == gait.num_steps - 1
    assert heel_runs == gait.num_steps - 1
    start = walk.time < walk.time[0] + gait.start_duration
    end = walk.time > walk.time[-1] - gait.stop_duration
    for _, foot in _feet(motion):
        assert not np.any(foot.pitch[start]) and not np.any(foot.pitch[end])


def test_the_angles_and_windows_are_the_ones_asked_for(case: str) -> None:
    """Peak pitch is +toe-off / -heel-strike angle; a toe-off lasts its two windows."""
    walk, motion = _rotated(case)
    for _, foot in _feet(motion):
        assert float(np.max(foot.pitch)) == pytest.approx(HEEL_TOE.toe_off_angle, abs=1e-15)
        assert float(np.min(foot.pitch)) == pytest.approx(-HEEL_TOE.heel_strike_angle, abs=1e-15)
        for a, b in _runs(foot.pitch > 0.0):
            duration = walk.time[b - 1] - walk.time[a] + walk.dt
            expected = HEEL_TOE.toe_off_before + HEEL_TOE.toe_off_after - walk.dt
            assert duration == pytest.approx(expected, abs=1e-9)


def test_the_ankle_rises_and_moves_forward_as_the_geometry_says() -> None:
    """At lift-off the ankle is where docs/design.md section 8 says (20 degrees).

    With the ankle h = 30 mm above the sole and d = 45 mm behind the toe edge it is
    d sin t + h (cos t - 1) higher and d (1 - cos t) + h sin t further forward than flat.
    """
    gait, _, walk = planned_walk("slow", "cipm")
    theta = 20.0 * math.pi / 180.0
    motion = plan_foot_motion(walk, FootRotationParameters(toe_off_angle=theta))
    ankle = np.array([0.0, 0.0, 0.03])
    d, h = SOLE.toe, 0.03
    peak = int(np.argmax(motion.right.pitch))
    moved = motion.right.point_in_world(ankle)[peak] - (walk.right_foot_position[peak] + ankle)
    assert moved[2] == pytest.approx(d * math.sin(theta) + h * (math.cos(theta) - 1.0), abs=1e-15)
    assert moved[0] == pytest.approx(d * (1.0 - math.cos(theta)) + h * math.sin(theta), abs=1e-15)
    assert moved[2] == pytest.approx(0.0136, abs=1e-4)
    assert moved[0] == pytest.approx(0.0130, abs=1e-4)


def test_toe_off_only_and_heel_strike_only_leave_the_other_edge_unused(case: str) -> None:
    """An angle of zero switches its rotation off and leaves the other one as it was."""
    _, _, walk = planned_walk(case, "cipm")
    both = plan_foot_motion(walk, HEEL_TOE)
    toe = plan_foot_motion(walk, FootRotationParameters(toe_off_angle=HEEL_TOE.toe_off_angle))
    for (_, a), (_, b) in zip(_feet(both), _feet(toe), strict=True):
        assert not np.any(b.contact == ContactState.HEEL)
        assert not np.any(b.pitch < 0.0)
        assert np.array_equal(b.pitch[b.pitch > 0.0], a.pitch[b.pitch > 0.0])


def test_the_support_margin_sees_edge_contacts() -> None:
    """With the feet on edges the planned ZMP's margin shrinks; flat it is the flat margin."""
    _, _, walk = planned_walk("slow", "cipm")
    flat = plan_foot_motion(walk).support_margin(walk.zmp_reference)
    rotated = plan_foot_motion(walk, HEEL_TOE).support_margin(walk.zmp_reference)
    assert float(np.min(flat)) > 0.02
    assert np.all(rotated <= flat + 1e-15)
    assert float(np.min(rotated)) < float(np.min(flat)) - 0.01


# ------------------------------------------------------------------------- bad parameters
def test_every_field_has_a_range_and_the_defaults_are_the_flat_gait() -> None:
    """Each field carries ``range`` metadata; the default parameters are the flat gait."""
    for f in fields(FootRotationParameters):
        low, high = f.metadata["range"]
        assert low <= getattr(FootRotationParameters(), f.name) <= high
    assert FootRotationParameters().flat


@pytest.mark.parametrize(
    ("name", "value", "allowed"),
    [
        ("toe_off_angle", -0.1, "heel edge below the ground"),
        ("heel_strike_angle", -0.1, "toe edge below the ground"),
        ("toe_off_angle", math.pi / 2, "[0, pi/2)"),
        ("heel_strike_angle", 2.0, "[0, pi/2)"),
        ("toe_off_angle", math.nan, "finite"),
        ("heel_strike_angle", math.inf, "finite"),
        ("toe_off_angle", True, "bool"),
        ("toe_off_before", 0.0, "(0, 10]"),
        ("toe_off_after", -0.1, "(0, 10]"),
        ("heel_strike_before", 11.0, "(0, 10]"),
        ("heel_strike_after", "0.1", "number"),
    ],
)
def test_a_bad_parameter_is_refused_naming_it(name: str, value: object, allowed: str) -> None:
    """Each out-of-range, non-finite or non-numeric value raises ParameterError naming it."""
    with pytest.raises(ParameterError) as error:
        FootRotationParameters(**{name: value})  # type: ignore[arg-type]
    message = str(error.value)
    assert name in message and allowed in message


@pytest.mark.parametrize(
    ("fields_", "name", "limit"),
    [
        ({"toe_off_angle": 0.2, "toe_off_before": 0.2}, "toe_off_before", "<= 0.16 s"),
        ({"heel_strike_angle": 0.2, "heel_strike_after": 0.17}, "heel_strike_after", "<= 0.16 s"),
        (
            {"toe_off_angle": 0.2, "heel_strike_angle": 0.2, "toe_off_after": 0.4,
             "heel_strike_before": 0.3},
            "toe_off_after + heel_strike_before",
            "<= 0.64 s",
        ),
        ({"toe_off_angle": 0.2, "toe_off_after": 0.006}, "toe_off_after", ">= 0.008 s"),
    ],
)
def test_windows_that_do_not_fit_the_walk_are_refused(
    fields_: dict[str, float], name: str, limit: str
) -> None:
    """check_gait refuses a window longer than its phase, or shorter than 4 samples."""
    rotation = FootRotationParameters(**fields_)
    with pytest.raises(ParameterError) as error:
        rotation.check_gait(GaitParameters())
    assert name in str(error.value) and limit in str(error.value)


def test_windows_of_a_rotation_that_is_off_are_not_checked() -> None:
    """Long windows with zero angles are the flat gait, which every walk accepts."""
    FootRotationParameters(toe_off_before=5.0, heel_strike_after=5.0).check_gait(GaitParameters())


def test_plan_foot_motion_refuses_a_window_longer_than_the_plans_double_support() -> None:
    """A 0.1 s toe-off on the plan's 0.06 s double support is refused, naming all of it.

    The message names the window, its value, the allowed length and the lift-off time.
    """
    gait = GaitParameters(double_support_ratio=0.075, num_steps=4)
    walk = plan_walk(gait, LipmParameters(), feasibility=POINT_MASS_ONLY)
    with pytest.raises(ParameterError, match=r"toe_off_before 0\.1 s .* <= 0\.06 s") as error:
        plan_foot_motion(walk, FootRotationParameters(toe_off_angle=0.2))
    assert "lift-off at t = " in str(error.value)


def test_plan_foot_motion_refuses_a_chunk_cut_in_mid_swing() -> None:
    """A planner chunk ends in mid-swing: with rotation on it is refused, flat it is not."""
    planner = GaitPlanner(GaitParameters(), LipmParameters(), feasibility=POINT_MASS_ONLY)
    chunk = planner.plan_next_chunk()
    with pytest.raises(ParameterError, match="whole walk"):
        plan_foot_motion(chunk, HEEL_TOE)
    flat = plan_foot_motion(chunk)
    assert np.array_equal(flat.left.position, chunk.left_foot_position)


@pytest.mark.parametrize(
    ("arguments", "name"),
    [
        ({"walk": "walk"}, "walk"),
        ({"rotation": {"toe_off_angle": 0.1}}, "rotation"),
        ({"sole": (0.045, -0.045, 0.025, -0.025)}, "sole"),
    ],
)
def test_plan_foot_motion_refuses_wrong_argument_types(
    arguments: dict[str, object], name: str
) -> None:
    """A walk that is not a WalkTrajectory, rotation or sole of the wrong type: named."""
    _, _, walk = planned_walk("slow", "lipm")
    call: dict[str, object] = {"walk": walk, **arguments}
    with pytest.raises(ParameterError, match=name):
        plan_foot_motion(**call)  # type: ignore[arg-type]


def test_a_custom_sole_moves_the_edges() -> None:
    """A longer toe (sole origin nearer the heel) pivots about that toe edge."""
    _, _, walk = planned_walk("slow", "lipm")
    sole = SoleGeometry(toe=0.06, heel=-0.03, left=0.025, right=-0.025)
    motion = plan_foot_motion(walk, HEEL_TOE, sole)
    toe = motion.right.contact == ContactState.TOE
    edge = motion.right.point_in_world(np.array([0.06, 0.0, 0.0]))[toe]
    flat = walk.right_foot_position[toe] + np.array([0.06, 0.0, 0.0])
    assert float(np.max(np.abs(edge - flat))) < 1e-15
