"""Tests of cipm_core.wholebody.zmp_tracking: the COM reference corrected for the multibody ZMP.

The walks are the paper's two speeds with 4 steps (setting off, two steady steps, closing) at
the heights of test_paper_walks; the steady steps repeat, so a longer walk adds nothing.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from robot_model import kinematics

from cipm_core.constants import GRAVITY
from cipm_core.errors import ParameterError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    GaitPlanner,
    IpmParameters,
    LipmParameters,
    WalkTrajectory,
    plan_walk,
    point_mass_zmp,
)
from cipm_core.robot import multibody_zmp
from cipm_core.wholebody import (
    WalkZmpTracking,
    ZmpTrackingParameters,
    solve_walk_trajectory_ik,
    track_multibody_zmp,
    track_walk_zmp,
)

CASES = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}  # the paper's (S [m], T [s])
HEIGHTS = {
    "lipm": LipmParameters(com_height=0.205),
    "cipm": CipmParameters(radius=0.2075),
    "ipm": IpmParameters(radius=0.2075),
}
KEYS = [(model, case) for case in CASES for model in HEIGHTS]
IDS = [f"{m}-{c}" for m, c in KEYS]
GOAL = 0.5e-3  # [m] asserted; measured 0.07-0.13 mm (goal 5 mm, stretch 2 mm)



@functools.cache
def chunks(model: str, case: str) -> tuple[WalkTrajectory, ...]:
    """The planner's chunks of the 4-step walk, as the IK node receives them."""
    step_length, step_period = CASES[case]
    planner = GaitPlanner(
        GaitParameters(step_length=step_length, step_period=step_period, num_steps=4),
        HEIGHTS[model], feasibility=POINT_MASS_ONLY,
    )
    parts = []
    while not planner.finished:
        parts.append(planner.plan_next_chunk())
    return tuple(parts)


@functools.cache
def walk(model: str, case: str) -> WalkTrajectory:
    return WalkTrajectory.concatenate(chunks(model, case))


@functools.cache
def tracked(model: str, case: str) -> WalkZmpTracking:
    return track_walk_zmp(kinematics(), walk(model, case))


def single_support_error(plan: WalkTrajectory, com_walk: WalkTrajectory, **options) -> float:
    """Largest single-support |multibody ZMP - planned ZMP| of the IK of ``com_walk`` [m]."""
    joints = solve_walk_trajectory_ik(kinematics(), com_walk)
    zmp = multibody_zmp(kinematics(), joints.pelvis_position, joints.positions, plan.dt, **options)
    error = np.linalg.norm((zmp - plan.zmp_reference)[:, :2], axis=1)
    return float(error[plan.single_support_mask()].max())


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_tracked_walk_keeps_the_multibody_zmp_on_the_plan(key):
    """Tracked chunk by chunk, the walk's multibody ZMP is within 0.5 mm of the plan.

    Single support, multibody ZMP of the IK motion of the whole walk; 18-35 mm without.
    """
    plan = walk(*key)
    assert single_support_error(plan, plan) > 0.015
    assert single_support_error(plan, tracked(*key).walk) <= GOAL


@pytest.mark.parametrize("case", list(CASES))
def test_heel_toe_walk_tracking_keeps_the_multibody_zmp_on_the_plan(case):
    """With heel-strike and toe-off the tracking solves the pitched feet: within 0.5 mm.

    30-46 mm without (the pitched feet swing the legs further than flat ones).
    """
    from cipm_core.gait.foot_motion import HEEL_TOE

    step_length, step_period = CASES[case]
    plan = plan_walk(
        GaitParameters(step_length=step_length, step_period=step_period, num_steps=4),
        HEIGHTS["cipm"], foot_rotation=HEEL_TOE, feasibility=POINT_MASS_ONLY,
    )
    assert not plan.flat_feet
    assert single_support_error(plan, plan) > 0.015
    assert single_support_error(plan, track_walk_zmp(kinematics(), plan).walk) <= GOAL


def test_whole_walk_tracking_keeps_the_multibody_zmp_on_the_plan():
    """Tracking the walk as one problem (by_chunk=False) reaches the same goal."""
    plan = walk("cipm", "fast")
    result = track_walk_zmp(kinematics(), plan, by_chunk=False)
    assert len(result.chunks) == 1
    assert single_support_error(plan, result.walk) <= GOAL


def test_tracking_with_angular_momentum_tracks_that_zmp():
    """With include_angular_momentum the ZMP with the links' angular momentum is tracked."""
    plan = walk("lipm", "fast")
    params = ZmpTrackingParameters(include_angular_momentum=True)
    result = track_walk_zmp(kinematics(), plan, params)
    error = single_support_error(plan, result.walk, include_angular_momentum=True)
    assert error <= GOAL


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_walk_correction_is_zero_at_rest_at_both_ends(key):
    """The walk starts and stops at rest where it was planned.

    The correction is zero at the first two and the last two samples, its velocity and
    acceleration at the first and the last.
    """
    plan, result = walk(*key), tracked(*key).walk
    for rows in (slice(0, 2), slice(-2, None)):
        np.testing.assert_array_equal(result.com_position[rows], plan.com_position[rows])
    for row in (0, -1):
        np.testing.assert_array_equal(result.com_velocity[row], plan.com_velocity[row])
        np.testing.assert_array_equal(result.com_acceleration[row], plan.com_acceleration[row])


def test_correction_is_horizontal():
    """The COM height profile (the model's surface) is left as planned."""
    plan, result = walk("ipm", "slow"), tracked("ipm", "slow").walk
    np.testing.assert_array_equal(result.com_position[:, 2], plan.com_position[:, 2])
    np.testing.assert_array_equal(result.com_acceleration[:, 2], plan.com_acceleration[:, 2])


def test_chunks_join_with_continuous_position_and_velocity():
    """Across every chunk boundary the correction has no jump in position or velocity.

    Its second difference there is no larger than inside the chunks (a jump of 1 um in
    position would make it 250 m/s^2).
    """
    result = tracked("lipm", "fast")
    dt = result.walk.dt
    d = result.correction
    second = np.abs(d[2:] - 2 * d[1:-1] + d[:-2]) / dt**2  # samples 1..N-2
    boundaries = np.cumsum([c.correction.shape[0] for c in result.chunks[:-1]])
    at_boundary = np.zeros(second.shape[0], dtype=bool)
    for k in boundaries:
        at_boundary[k - 2 : k + 1] = True  # samples k-1 and k (and k-2), rows shifted by 1
    assert second[at_boundary].max() <= second[~at_boundary].max()
    assert second.max() < 2.0


def test_corrected_reference_is_consistent_with_its_zmp_relation():
    """The corrected reference satisfies its own point-mass ZMP relation.

    The returned velocity and acceleration are the central differences of the returned
    position, so its point-mass ZMP is the planned one plus d - z d'' / (z'' + g).
    """
    plan, result = walk("cipm", "slow"), tracked("cipm", "slow").walk
    dt = plan.dt
    d = result.com_position[:, :2] - plan.com_position[:, :2]
    inner = slice(1, -1)
    velocity = (d[2:] - d[:-2]) / (2 * dt)
    acceleration = (d[2:] - 2 * d[1:-1] + d[:-2]) / dt**2
    np.testing.assert_allclose(
        result.com_velocity[inner, :2] - plan.com_velocity[inner, :2], velocity, atol=1e-9
    )
    np.testing.assert_allclose(
        result.com_acceleration[inner, :2] - plan.com_acceleration[inner, :2],
        acceleration, atol=1e-6,
    )
    ratio = plan.com_position[:, 2] / (plan.com_acceleration[:, 2] + GRAVITY)
    shift = point_mass_zmp(result.com_position, result.com_acceleration)[:, :2] - point_mass_zmp(
        plan.com_position, plan.com_acceleration
    )[:, :2]
    np.testing.assert_allclose(shift[inner], d[inner] - ratio[inner, None] * acceleration,
                               atol=1e-9)


def test_error_record_starts_uncorrected_and_ends_within_tolerance():
    """The error record starts uncorrected, stops at the tolerance and ends within it."""
    result = tracked("lipm", "slow")
    first = result.chunks[0]
    assert first.errors[0] > 0.005
    assert first.converged and first.errors[-1] <= ZmpTrackingParameters().tolerance
    assert np.all(first.errors[:-1] > ZmpTrackingParameters().tolerance)
    assert first.iterations == first.errors.shape[0] - 1


def test_chunk_handover_feeds_the_next_chunk():
    """Chunks tracked one by one with handovers (as the IK node does) equal track_walk_zmp."""
    parts = chunks("ipm", "fast")
    handover = None
    positions = []
    for i, part in enumerate(parts):
        result = track_multibody_zmp(
            kinematics(), part.com_position, part.com_velocity, part.com_acceleration,
            part.zmp_reference, part.left_foot_position, part.right_foot_position,
            part.support_phase, part.dt, handover=handover, ends_at_rest=i == len(parts) - 1,
        )
        handover = result.handover
        positions.append(result.com_position)
    np.testing.assert_allclose(
        np.concatenate(positions), tracked("ipm", "fast").walk.com_position, atol=1e-12
    )
    np.testing.assert_array_equal(handover, np.zeros((3, 2)))


def test_free_end_hands_over_on_the_stable_mode():
    """A chunk that does not end at rest hands over on the stable mode.

    The handed-over correction decays with a point-mass ZMP shift d - c d'' of zero, so the
    next chunk starts without a ZMP jump of its own.
    """
    part = chunks("lipm", "slow")[1]
    result = track_multibody_zmp(
        kinematics(), part.com_position, part.com_velocity, part.com_acceleration,
        part.zmp_reference, part.left_foot_position, part.right_foot_position,
        part.support_phase, part.dt,
    )
    d = result.handover
    ratio = part.com_position[-1, 2] / (part.com_acceleration[-1, 2] + GRAVITY)
    assert np.all(np.abs(d[0]) > 1e-4)
    np.testing.assert_allclose(d[1] - ratio * (d[2] - 2 * d[1] + d[0]) / part.dt**2, 0.0,
                               atol=1e-9)


@pytest.mark.parametrize(
    ("bad", "name"),
    [
        ({"iterations": 0}, "iterations"),
        ({"iterations": 51}, "iterations"),
        ({"iterations": True}, "iterations"),
        ({"tolerance": -1e-3}, "tolerance"),
        ({"tolerance": float("nan")}, "tolerance"),
        ({"acceleration_weight": -1.0}, "acceleration_weight"),
        ({"double_support_weight": 0.0}, "double_support_weight"),
        ({"double_support_weight": 1.5}, "double_support_weight"),
        ({"include_angular_momentum": "yes"}, "include_angular_momentum"),
    ],
)
def test_bad_parameters_raise_parameter_error_naming_them(bad, name):
    """Out-of-range or mistyped settings raise ParameterError naming the setting."""
    with pytest.raises(ParameterError, match=name):
        ZmpTrackingParameters(**bad)


def test_bad_arrays_raise_parameter_error_naming_them():
    """A wrong handover shape, too few samples or a COM below the ground is refused."""
    part = chunks("lipm", "slow")[0]
    args = [
        kinematics(), part.com_position, part.com_velocity, part.com_acceleration,
        part.zmp_reference, part.left_foot_position, part.right_foot_position,
        part.support_phase, part.dt,
    ]
    with pytest.raises(ParameterError, match="handover"):
        track_multibody_zmp(*args, handover=np.zeros((2, 2)))
    short = [a[:4] if isinstance(a, np.ndarray) else a for a in args]
    with pytest.raises(ParameterError, match="at least 5"):
        track_multibody_zmp(*short)
    low = args.copy()
    low[1] = part.com_position * np.array([1.0, 1.0, -1.0])
    with pytest.raises(ParameterError, match="height ratio"):
        track_multibody_zmp(*low)
    with pytest.raises(ParameterError, match="support_phase"):
        track_multibody_zmp(*args[:7], part.support_phase[:-1], part.dt)
