"""The paper's two walks from the gait library: IK, COM tracking, limits and ZMP margins.

Heights: the gait library's defaults (r = 0.22 m, h = 0.21 m) put this robot's trailing leg
up to 10 mm beyond full stretch (its whole-body COM lies about 40 mm below the hip axis, and
with flat feet the rear leg must reach back at the end of double support). The walks here
use the heights bench/knee_angles.py derives by its rule: the largest h (LIPM) or r (CIPM,
IPM) on a 2.5 mm grid that leaves every leg at least 2 mm of spare reach on both walks.
"""

from __future__ import annotations

import numpy as np
import pytest

# The paper's two walks and the heights every leg reaches with 2 mm to spare (flat feet),
# shared with the heel-toe tests.
from heel_toe_walks import CASES, KEYS, ROBOT_HEIGHTS

from cipm_core.errors import UnreachableError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    plan_walk,
)
from cipm_core.robot import multibody_zmp, support_polygon_margin
from cipm_core.wholebody import (
    leg_reach_margin,
    single_support_knee_angles,
    solve_walk_trajectory_ik,
)


@pytest.fixture(scope="module")
def walks(model):
    """Plan and solve the six walks once: {(model, case): (plan, joint trajectory)}."""
    result = {}
    for model_name, case in KEYS:
        step_length, step_period = CASES[case]
        plan = plan_walk(
            GaitParameters(step_length=step_length, step_period=step_period),
            ROBOT_HEIGHTS[model_name], feasibility=POINT_MASS_ONLY,
        )
        result[model_name, case] = (plan, solve_walk_trajectory_ik(model, plan))
    return result


@pytest.mark.parametrize("key", KEYS, ids=[f"{m}-{c}" for m, c in KEYS])
def test_ik_then_fk_returns_the_foot_targets(model, walks, key):
    """FK of the IK solution puts both soles on their targets within 1e-9 m, flat."""
    plan, joints = walks[key]
    frames = model.forward_kinematics(joints.pelvis_position, joints.positions)
    for name, target in (
        ("l_sole", plan.left_foot_position),
        ("r_sole", plan.right_foot_position),
    ):
        assert np.abs(frames.position(name) - target).max() < 1e-9
        flat = np.broadcast_to(np.eye(3), frames.rotation(name).shape)
        assert np.abs(frames.rotation(name) - flat).max() < 1e-9


@pytest.mark.parametrize("key", KEYS, ids=[f"{m}-{c}" for m, c in KEYS])
def test_joint_angles_and_velocities_stay_inside_the_urdf_limits(model, walks, key):
    """Every angle lies within its URDF position limits and every velocity within its limit."""
    _, joints = walks[key]
    assert np.all(joints.positions >= model.lower_limits)
    assert np.all(joints.positions <= model.upper_limits)
    assert np.all(np.abs(joints.velocities) <= model.velocity_limits)


@pytest.mark.parametrize("key", KEYS, ids=[f"{m}-{c}" for m, c in KEYS])
def test_whole_body_com_follows_the_reference(walks, key):
    """The whole-body COM of the IK solution is within 0.5 mm (in fact 1e-9 m) of the plan."""
    plan, joints = walks[key]
    error = np.linalg.norm(joints.com_position - plan.com_position, axis=1)
    assert error.max() < 1e-9


@pytest.mark.parametrize("key", KEYS, ids=[f"{m}-{c}" for m, c in KEYS])
def test_every_leg_keeps_the_spare_reach_of_the_height_rule(model, walks, key):
    """At the heights used, every leg keeps at least 2 mm of reach all along the walk."""
    plan, _ = walks[key]
    margin = leg_reach_margin(
        model, plan.com_position, plan.left_foot_position, plan.right_foot_position
    )
    assert margin.min() >= 0.002


@pytest.mark.parametrize("angular", [False, True], ids=["eq20-21", "with-angular-momentum"])
@pytest.mark.parametrize("key", KEYS, ids=[f"{m}-{c}" for m, c in KEYS])
def test_multibody_zmp_stays_inside_the_support_polygon(model, walks, key, angular):
    """The multibody ZMP of the IK solution stays strictly inside the support polygon."""
    plan, joints = walks[key]
    zmp = multibody_zmp(
        model, joints.pelvis_position, joints.positions, plan.dt, include_angular_momentum=angular
    )
    margin = support_polygon_margin(
        zmp, plan.left_foot_position, plan.right_foot_position, plan.support_phase, model.foot_size
    )
    assert margin.min() > 0.0


@pytest.mark.parametrize("case", list(CASES))
def test_cipm_walks_with_a_straighter_mid_stance_knee_than_lipm(walks, case):
    """The paper's point: the CIPM stance knee is straighter at mid-stance than the LIPM's."""
    knees = {}
    for model_name in ("lipm", "cipm"):
        plan, joints = walks[model_name, case]
        knees[model_name] = single_support_knee_angles(joints, plan.support_phase)[1:-1, 1]
    assert knees["cipm"].mean() < knees["lipm"].mean()


def test_walk_too_high_for_the_robot_is_rejected_naming_the_leg(model):
    """A CIPM radius of 0.225 m needs more than full stretch: UnreachableError names a leg."""
    plan = plan_walk(
        GaitParameters(step_length=0.10, step_period=0.8), CipmParameters(radius=0.225),
        feasibility=POINT_MASS_ONLY
    )
    with pytest.raises(UnreachableError, match=r"(left|right) leg: .* mm beyond full reach"):
        solve_walk_trajectory_ik(model, plan)
