"""The walk IK with pitched soles (heel-strike, toe-off) on the paper's walks.

Each pitched sole target is turned by the foot yaw its 5-DOF leg needs about the edge it
stands on or turns about, inside the whole-body COM placement
(cipm_core.wholebody.walk_ik, docs/design.md section 9).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from heel_toe_walks import IDS, KEYS, ROBOT_HEIGHTS, paper_walk, with_rotation

from cipm_core.errors import JointLimitError, ParameterError
from cipm_core.gait import POINT_MASS_ONLY, GaitParameters, plan_walk
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.trajectory import ContactState
from cipm_core.robot.kinematics import rotation_y
from cipm_core.robot.support import default_sole_geometry, sole_pivot_x
from cipm_core.wholebody.walk_ik import (
    leg_reach_margin,
    place_pelvis,
    solve_walk_ik,
    solve_walk_trajectory_ik,
)

SOLE = default_sole_geometry()
FEET = (("l", "left"), ("r", "right"))


@pytest.fixture(scope="module")
def solved(model):
    """The six heel-toe walks and their joint plans: {(model, case): (walk, plan)}."""
    result = {}
    for key in KEYS:
        walk = paper_walk(*key, heel_toe=True)
        result[key] = (walk, solve_walk_trajectory_ik(model, walk))
    return result


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    change = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b)) for a, b in zip(change[::2], change[1::2], strict=True)]


def _pivot_points(position: np.ndarray, rotation: np.ndarray, pivot: np.ndarray) -> np.ndarray:
    offset = np.zeros((pivot.shape[0], 3))
    offset[:, 0] = pivot
    return position + np.einsum("nij,nj->ni", rotation, offset)


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_ik_then_fk_returns_the_pitched_yaw_compensated_sole_poses(model, solved, key):
    """FK of the solution puts each sole on the pose it was solved for within 1e-9 m.

    That pose is the planned one turned about the vertical through its pivot: its pitch is
    the planned pitch, its y axis horizontal, and its pivot point (the contact edge's
    midpoint, for a swinging foot the edge it turns about) is the planned one within 1e-9 m.
    """
    walk, plan = solved[key]
    frames = model.forward_kinematics(plan.pelvis_position, plan.positions)
    for side, name in FEET:
        position = frames.position(f"{side}_sole")
        rotation = frames.rotation(f"{side}_sole")
        pitch = getattr(walk, f"{name}_foot_pitch")
        assert np.abs(position - getattr(plan, f"{name}_sole_position")).max() < 1e-9
        assert np.abs(rotation - getattr(plan, f"{name}_sole_rotation")).max() < 1e-9
        assert np.abs(np.arcsin(-rotation[:, 2, 0]) - pitch).max() < 1e-9
        assert np.abs(rotation[:, 2, 1]).max() < 1e-9  # the sole's y axis stays horizontal
        pivot = sole_pivot_x(pitch, SOLE, getattr(walk, f"{name}_contact"))
        planned = _pivot_points(getattr(walk, f"{name}_foot_position"), rotation_y(pitch), pivot)
        assert np.abs(_pivot_points(position, rotation, pivot) - planned).max() < 1e-9


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_the_contact_edge_stays_level_and_fixed_on_the_ground(model, solved, key):
    """A foot on its toe or heel edge keeps that edge level and fixed on the ground.

    FK keeps both edge ends on the ground (level, z within 1e-9 m) and the edge's midpoint
    where it touched down (< 1e-9 m slip); the edge turns about that midpoint by the foot
    yaw only.
    """
    walk, plan = solved[key]
    frames = model.forward_kinematics(plan.pelvis_position, plan.positions)
    seen = set()
    for side, name in FEET:
        contact = getattr(walk, f"{name}_contact")
        position = frames.position(f"{side}_sole")
        rotation = frames.rotation(f"{side}_sole")
        for state in (ContactState.TOE, ContactState.HEEL):
            edge = SOLE.edge_x(state)
            for first, end in _runs(contact == state):
                seen.add(state)
                rows = slice(first, end)
                for y in (SOLE.left, 0.0, SOLE.right):
                    point = position[rows] + rotation[rows] @ np.array([edge, y, 0.0])
                    assert np.abs(point[:, 2]).max() < 1e-9
                middle = position[rows] + rotation[rows] @ np.array([edge, 0.0, 0.0])
                assert np.abs(middle - middle[0]).max() < 1e-9
    assert seen == {ContactState.TOE, ContactState.HEEL}


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_whole_body_com_follows_the_reference_with_pitched_feet(solved, key):
    """The whole-body COM of the solution is on the planned COM within 1e-9 m."""
    _, plan = solved[key]
    assert plan.com_error.max() < 1e-9


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_a_pitched_sole_is_turned_by_the_small_yaw_and_a_flat_one_is_not(solved, key):
    """The foot yaw is non-zero only where the sole is pitched, and below 2 degrees at 15."""
    walk, plan = solved[key]
    for name in ("left", "right"):
        yaw = getattr(plan, f"{name}_sole_yaw")
        pitched = getattr(walk, f"{name}_foot_pitch") != 0.0
        assert not np.any(yaw[~pitched])
        assert 0.0 < np.abs(yaw[pitched]).max() < math.radians(2.0)


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_heel_toe_angles_and_speeds_stay_inside_the_urdf_limits(model, solved, key):
    """Every angle and finite-difference velocity of the heel-toe plans is within its limit."""
    _, plan = solved[key]
    assert np.all(plan.positions >= model.lower_limits)
    assert np.all(plan.positions <= model.upper_limits)
    assert np.all(np.abs(plan.velocities) <= model.velocity_limits)


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_flat_walks_take_the_flat_code_path_bit_for_bit(model, key):
    """A flat walk gives exactly the joints of place_pelvis + solve_ik, also with zero pitches."""
    walk = paper_walk(*key, heel_toe=False)
    plan = solve_walk_trajectory_ik(model, walk)
    pelvis, _ = place_pelvis(model, walk.com_position, walk.left_foot_position,
                             walk.right_foot_position)
    joints = model.solve_ik(pelvis, walk.left_foot_position, walk.right_foot_position)
    assert np.array_equal(plan.pelvis_position, pelvis)
    assert np.array_equal(plan.positions, joints)
    zero = np.zeros(len(walk))
    explicit = solve_walk_ik(
        model, walk.com_position, walk.left_foot_position, walk.right_foot_position, walk.dt,
        time=walk.time, left_foot_pitch=zero, right_foot_pitch=zero,
    )
    assert np.array_equal(explicit.positions, plan.positions)
    assert np.array_equal(plan.left_sole_position, walk.left_foot_position)
    assert np.array_equal(plan.right_sole_rotation, np.broadcast_to(np.eye(3), (len(walk), 3, 3)))


def test_heel_toe_leaves_more_spare_reach_than_flat_feet(model):
    """At the same CIPM radius the heel-toe walk's least spare reach is larger than flat's.

    The binding leg is the swing leg before touchdown; heel-strike lands it with the ankle
    higher and further back (15 degrees: about 1 mm more in the first step, 2 mm in the
    steady ones).
    """
    least = {}
    for heel_toe in (False, True):
        walk = paper_walk("cipm", "slow", heel_toe=heel_toe)
        margin = leg_reach_margin(
            model, walk.com_position, walk.left_foot_position, walk.right_foot_position,
            left_foot_pitch=walk.left_foot_pitch, right_foot_pitch=walk.right_foot_pitch,
        )
        least[heel_toe] = float(margin.min())
    assert least[True] > least[False] + 0.0005


def test_a_rotation_window_too_short_for_the_joints_raises_joint_limit_error(model):
    """A rotation window too short for the joints raises JointLimitError.

    30 degrees in 0.05 s asks a joint for more than 10 rad/s: the error names the joint, its
    velocity, the limit and the sample's time; without the velocity check the same walk
    solves (it is reachable).
    """
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=4)
    fast = FootRotationParameters(
        toe_off_angle=math.radians(30.0), heel_strike_angle=math.radians(30.0),
        toe_off_before=0.05, toe_off_after=0.05, heel_strike_before=0.05,
        heel_strike_after=0.05,
    )
    walk = with_rotation(plan_walk(gait, ROBOT_HEIGHTS["cipm"], feasibility=POINT_MASS_ONLY), fast)
    pattern = (r"[lr]_(hip_roll|hip_pitch|knee|ankle_pitch|ankle_roll) velocity -?\d+\.\d+ "
               r"rad/s at sample \d+ \(t = \d+\.\d{4} s\) exceeds its limit 10\.000 rad/s")
    with pytest.raises(JointLimitError, match=pattern):
        solve_walk_trajectory_ik(model, walk)
    plan = solve_walk_trajectory_ik(model, walk, check_velocity_limits=False)
    assert np.abs(plan.velocities).max() > 10.0


def test_explicit_pivots_equal_to_the_edge_rule_give_the_same_plan(model, solved):
    """Passing the pivots of sole_pivot_x explicitly changes nothing (the default rule)."""
    walk, plan = solved["cipm", "fast"]
    pivots = {
        f"{name}_pivot_x": sole_pivot_x(getattr(walk, f"{name}_foot_pitch"), SOLE)
        for name in ("left", "right")
    }
    explicit = solve_walk_ik(
        model, walk.com_position, walk.left_foot_position, walk.right_foot_position, walk.dt,
        time=walk.time, left_foot_pitch=walk.left_foot_pitch,
        right_foot_pitch=walk.right_foot_pitch, **pivots,
    )
    assert np.array_equal(explicit.positions, plan.positions)


def test_bad_pitch_and_pivot_arguments_are_refused_naming_them(model):
    """A pitch of the wrong shape or beyond pi/2, or a pivot without a pitch: ParameterError."""
    walk = paper_walk("lipm", "slow", heel_toe=False)
    n = len(walk)
    args = (model, walk.com_position, walk.left_foot_position, walk.right_foot_position)
    for kwargs, name in (
        ({"left_foot_pitch": np.zeros(n - 1)}, "left_foot_pitch"),
        ({"right_foot_pitch": np.full(n, 2.0)}, "right_foot_pitch"),
        ({"left_pivot_x": np.zeros(n)}, "left_pivot_x"),
        ({"right_foot_pitch": np.full(n, 0.1), "right_pivot_x": np.zeros(3)}, "right_pivot_x"),
    ):
        with pytest.raises(ParameterError, match=name):
            place_pelvis(*args, **kwargs)


def test_a_contact_that_contradicts_the_pitch_is_refused():
    """A TOE contact on a toe-up sole (or HEEL toe down, FLAT pitched): ParameterError."""
    pitch = np.array([0.0, 0.2, -0.2])
    for contact in ([ContactState.TOE, 1, 2], [0, ContactState.HEEL, 2], [0, 1, 0]):
        with pytest.raises(ParameterError, match="contact (TOE|HEEL|FLAT) at sample"):
            sole_pivot_x(pitch, SOLE, np.array(contact, dtype=np.int8))
    ok = sole_pivot_x(pitch, SOLE, np.array([0, 1, 2], dtype=np.int8))
    assert ok.tolist() == [0.0, SOLE.toe, SOLE.heel]
