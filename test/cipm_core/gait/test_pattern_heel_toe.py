"""Heel-toe walks from the planner: feet on their edges, ZMP in the true support region."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from gait_walks import MODELS, PAPER_CASES, planned_walk

from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.gait import POINT_MASS_ONLY, GaitParameters, GaitPlanner, plan_walk, point_mass_zmp
from cipm_core.gait.foot_motion import HEEL_TOE, FootRotationParameters, plan_foot_motion
from cipm_core.gait.trajectory import ContactState, SupportPhase
from cipm_core.robot.kinematics import rotation_y
from cipm_core.robot.support import default_sole_geometry, support_region_margin

ALL = ["lipm", "cipm", "cipm_linearized", "ipm"]
SOLE = default_sole_geometry()


def _edge_points(walk: object, side: str, edge_x: float) -> np.ndarray:
    position = getattr(walk, f"{side}_foot_position")
    pitch = getattr(walk, f"{side}_foot_pitch")
    return position + np.einsum("nij,j->ni", rotation_y(pitch), np.array([edge_x, 0.0, 0.0]))


@pytest.mark.parametrize("model", ALL)
def test_single_support_is_the_flat_gaits(case: str, model: str) -> None:
    """Foot rotation leaves single support to the model: the same COM samples, bit for bit."""
    _, _, flat = planned_walk(case, model)
    _, _, walk = planned_walk(case, model, "heeltoe")
    ssp = walk.support_phase != SupportPhase.DOUBLE
    assert np.array_equal(walk.support_phase, flat.support_phase)
    for name in ("com_position", "com_velocity", "com_acceleration", "zmp_reference"):
        assert np.array_equal(getattr(walk, name)[ssp], getattr(flat, name)[ssp])


@pytest.mark.parametrize("model", ALL)
def test_planned_chunks_equal_the_whole_walk_foot_motion(case: str, model: str) -> None:
    """Chunk-by-chunk rotations equal plan_foot_motion of the whole flat walk, bit for bit."""
    _, _, flat = planned_walk(case, model)
    _, _, walk = planned_walk(case, model, "heeltoe")
    motion = plan_foot_motion(flat, HEEL_TOE)
    for side in ("left", "right"):
        foot = getattr(motion, side)
        assert np.array_equal(foot.position, getattr(walk, f"{side}_foot_position"))
        assert np.array_equal(foot.pitch, getattr(walk, f"{side}_foot_pitch"))
        assert np.array_equal(foot.pitch_rate, getattr(walk, f"{side}_foot_pitch_rate"))
        assert np.array_equal(foot.contact, getattr(walk, f"{side}_contact"))


@pytest.mark.parametrize("model", ALL)
def test_every_lift_off_but_the_first_is_a_toe_off(case: str, model: str) -> None:
    """Both rotations happen at every step of the walk except setting off and closing."""
    gait, _, walk = planned_walk(case, model, "heeltoe")
    toe = (walk.left_contact == ContactState.TOE) | (walk.right_contact == ContactState.TOE)
    heel = (walk.left_contact == ContactState.HEEL) | (walk.right_contact == ContactState.HEEL)
    starts = lambda mask: int(np.sum(np.diff(mask.astype(int)) == 1))  # noqa: E731
    assert starts(toe) == gait.num_steps - 1
    assert starts(heel) == gait.num_steps - 1


@pytest.mark.parametrize("model", ALL)
@pytest.mark.parametrize("side", ["left", "right"])
def test_edge_on_the_ground_stays_fixed(case: str, model: str, side: str) -> None:
    """A foot on its toe or heel edge keeps that edge on the ground and still (< 1e-9 m)."""
    _, _, walk = planned_walk(case, model, "heeltoe")
    contact = getattr(walk, f"{side}_contact")
    for state, edge_x in ((ContactState.TOE, SOLE.toe), (ContactState.HEEL, SOLE.heel)):
        on_edge = contact == state
        assert on_edge.any()
        edge = _edge_points(walk, side, edge_x)
        assert np.max(np.abs(edge[on_edge, 2])) < 1e-9
        index = np.flatnonzero(on_edge)
        for run in np.split(index, np.flatnonzero(np.diff(index) > 1) + 1):
            assert np.max(np.abs(edge[run] - edge[run[0]])) < 1e-9


@pytest.mark.parametrize("model", ALL)
@pytest.mark.parametrize("side", ["left", "right"])
def test_sole_never_goes_below_the_ground(case: str, model: str, side: str) -> None:
    """Every corner of the sole stays at or above the ground (1e-12 m rounding)."""
    _, _, walk = planned_walk(case, model, "heeltoe")
    for edge_x in (SOLE.toe, SOLE.heel):
        assert _edge_points(walk, side, edge_x)[:, 2].min() >= -1e-12


@pytest.mark.parametrize("model", ALL)
def test_zmp_inside_the_true_support_region_with_margin(case: str, model: str) -> None:
    """The point-mass ZMP keeps >= 5 mm inside the support region, edge contacts included."""
    gait, _, walk = planned_walk(case, model, "heeltoe")
    zmp = point_mass_zmp(walk.com_position, walk.com_acceleration, gait.gravity)
    margin = support_region_margin(
        zmp, walk.left_foot_position, walk.right_foot_position, walk.left_contact,
        walk.right_contact, SOLE, left_rotation=rotation_y(walk.left_foot_pitch),
        right_rotation=rotation_y(walk.right_foot_pitch),
    )
    assert margin.min() >= 0.005


@pytest.mark.parametrize("model", ALL)
def test_double_support_correction_keeps_c2_joins(case: str, model: str) -> None:
    """The edge-aware double support still joins its neighbours in position, velocity, acc."""
    _, planner, _ = planned_walk(case, model, "heeltoe")
    phases = list(planner.phases)
    for before, after in zip(phases[:-1], phases[1:], strict=True):
        p0, v0, a0 = (x[0] for x in before.evaluate(np.array([before.duration])))
        p1, v1, a1 = (x[0] for x in after.evaluate(np.array([0.0])))
        assert np.max(np.abs(p1 - p0)) < 1e-9
        assert np.max(np.abs(v1 - v0)) < 1e-6
        assert np.max(np.abs(a1 - a0)) < 1e-6


def test_double_support_correction_is_small(case: str) -> None:
    """The correction that keeps the ZMP off the edges moves the COM by well under 1 mm."""
    _, _, flat = planned_walk(case, "cipm")
    _, _, walk = planned_walk(case, "cipm", "heeltoe")
    assert 0.0 < np.max(np.abs(walk.com_position - flat.com_position)) < 1e-3


def test_overlapping_edge_contacts_are_refused() -> None:
    """Toe-off and heel-strike on the ground that overlap leave no margin: InfeasibleStepError."""
    step_length, step_period = PAPER_CASES["slow"]
    gait = GaitParameters(step_length=step_length, step_period=step_period, num_steps=4)
    rotation = dataclasses.replace(HEEL_TOE, toe_off_before=0.12, heel_strike_after=0.12)
    with pytest.raises(InfeasibleStepError, match="toe_off_before .*heel_strike_after"):
        plan_walk(gait, MODELS["lipm"], foot_rotation=rotation, feasibility=POINT_MASS_ONLY)


def test_window_longer_than_the_double_support_is_refused() -> None:
    """A rotation window that does not fit its phase is refused when the planner is made."""
    gait = GaitParameters(step_length=0.12, step_period=0.6, num_steps=4)
    rotation = dataclasses.replace(HEEL_TOE, toe_off_before=0.2)
    with pytest.raises(ParameterError, match="toe_off_before 0.2 s"):
        GaitPlanner(gait, MODELS["lipm"], foot_rotation=rotation, feasibility=POINT_MASS_ONLY)


def test_rotation_change_applies_from_the_next_step() -> None:
    """set_foot_rotation keeps the chunk already planned and the landing it planned."""
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=6)
    planner = GaitPlanner(gait, MODELS["lipm"], foot_rotation=HEEL_TOE,
                          feasibility=POINT_MASS_ONLY)
    first = planner.plan_next_chunk()
    planner.set_foot_rotation(FootRotationParameters())
    second = planner.plan_next_chunk()
    assert np.any(first.right_foot_pitch < 0.0)  # lands on its heel
    # The stance foot finishes the heel-strike it landed with, the swing foot stays flat.
    assert np.any(second.right_foot_pitch < 0.0)
    assert not np.any(second.left_foot_pitch)
    assert planner.foot_rotation.flat


def test_zero_angles_are_the_flat_gait_bit_for_bit() -> None:
    """The flat preset (zero angles, any windows) plans exactly the flat-foot walk."""
    gait = GaitParameters(step_length=0.12, step_period=0.6, num_steps=4)
    rotation = FootRotationParameters(toe_off_before=0.03, heel_strike_after=0.04)
    flat = plan_walk(gait, MODELS["cipm"], feasibility=POINT_MASS_ONLY)
    same = plan_walk(gait, MODELS["cipm"], foot_rotation=rotation, feasibility=POINT_MASS_ONLY)
    for field in dataclasses.fields(flat):
        a, b = getattr(flat, field.name), getattr(same, field.name)
        if isinstance(a, np.ndarray):
            assert a.tobytes() == b.tobytes(), field.name
    assert math.isclose(flat.duration, same.duration)
