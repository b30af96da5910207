"""Simulated 20-step heel-toe walks: every model at both paper speeds, disturbances, contact.

The heel-toe gait through the offline pipeline: plan with heel-strike and toe-off (the
planner's ``HEEL_TOE`` preset: 8 degrees of toe-off, 12 of heel-strike, 0.05 / 0.06 s on the
ground, 0.2 s in the air), the walk IK
with the pitched soles, PyBullet with the contact-aware stabiliser and the heel-toe contact
setting (:func:`cipm_sim_bridge.backend.heel_toe_simulation`), then the fall criteria of the
flat-foot tests (test_offline_walk.py). Plans and IK are cached per model and speed.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
import pytest
from robot_model import kinematics

from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    IpmParameters,
    LipmParameters,
    WalkTrajectory,
    plan_walk,
)
from cipm_core.gait.foot_motion import HEEL_TOE, FootRotationParameters
from cipm_core.gait.trajectory import ContactState
from cipm_core.rotations import quaternion_to_matrix
from cipm_core.wholebody.walk_ik import WalkJointPlan, solve_walk_trajectory_ik
from cipm_sim_bridge import engines, pybullet_backend
from cipm_sim_bridge.backend import (
    HEEL_TOE_FOOT_SPINNING_FRICTION,
    ExternalPush,
    SimulationConfig,
    heel_toe_simulation,
)
from cipm_tools.offline_walk import WalkResult, run_planned_walk, run_walk

MODELS = {"lipm": LipmParameters, "cipm": CipmParameters, "ipm": IpmParameters}
SPEEDS = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}  # the paper's (S [m], T [s])
CASES = [(model, speed) for speed in SPEEDS for model in MODELS]
MAX_TILT = math.radians(15.0)
# The forward push on the trunk, 0.1 s at mid-walk [N], kept away from the survival boundary
# (see test_offline_walk.py): the heel-toe IPM fast walk survives 9.5 N and falls at 10 N
# (bench/offline_push_boundary.py), and every heel-toe walk survives 7.5 N, 1.5 times this
# push, with the push 10 ms early or 4 ms late (same bench).
SURVIVED_PUSH = 5.0  # [N]
# The push is felt: the pelvis pitch departs from the undisturbed walk's by at least 0.29 deg
# at 5 N in every heel-toe walk (the slow IPM walk; the fast walks far more).
FELT_PITCH = math.radians(0.1)



@functools.cache
def planned(model: str, speed: str, steps: int = 20) -> tuple[WalkTrajectory, WalkJointPlan]:
    """The heel-toe walk of the model at the speed (default heights), and its IK."""
    step_length, step_period = SPEEDS[speed]
    gait = GaitParameters(step_length=step_length, step_period=step_period, num_steps=steps)
    plan = plan_walk(gait, MODELS[model](), foot_rotation=HEEL_TOE, feasibility=POINT_MASS_ONLY)
    return plan, solve_walk_trajectory_ik(kinematics(), plan)


def walk(model: str, speed: str, config: SimulationConfig | None = None, **kw) -> WalkResult:
    plan, joint_plan = planned(model, speed)
    return run_planned_walk(plan, config, kinematics=kinematics(), joint_plan=joint_plan, **kw)


@pytest.fixture(scope="module")
def nominal() -> Callable[[str, str], WalkResult]:
    """The undisturbed heel-toe walk of a model and speed, run once for the module."""
    return functools.cache(lambda model, speed: walk(model, speed))


def assert_walked(result: WalkResult) -> None:
    """The walk criteria: no fall, tilt < 15 deg, pelvis > 70 %, distance within 15 %."""
    summary = result.summary
    assert summary.succeeded, summary.failure
    assert summary.max_abs_roll < MAX_TILT and summary.max_abs_pitch < MAX_TILT
    assert summary.min_height_ratio > 0.7
    assert abs(summary.distance_error_ratio) < 0.15
    assert len(result) == len(result.plan) + int(round(0.5 / result.dt))


def measured_sole_pitch(result: WalkResult) -> np.ndarray:
    """Pitch of both simulated soles about the world y axis per sample, shape (M, 2) [rad]."""
    rotations = np.array([quaternion_to_matrix(q) for q in result.base_orientation])
    frames = kinematics().forward_kinematics(
        result.base_position, result.joint_positions, rotations
    )
    pitch = []
    for link in ("l_sole", "r_sole"):
        r = frames.rotation(link)
        pitch.append(np.arctan2(r[:, 0, 2], r[:, 2, 2]))
    return np.stack(pitch, axis=1)


def mid_walk_push(model: str, speed: str) -> SimulationConfig:
    """A 5 N, 0.1 s forward push on the trunk at the middle of the walk (heel-toe contact)."""
    plan, _ = planned(model, speed)
    middle = plan.time[0] + plan.duration / 2
    push = ExternalPush(start_time=middle, duration=0.1,
                        force_in_world=(SURVIVED_PUSH, 0.0, 0.0))
    return heel_toe_simulation(SimulationConfig(pushes=(push,)))


@pytest.mark.slow
@pytest.mark.parametrize(("model", "speed"), CASES)
def test_heel_toe_walks_twenty_steps(
    model: str, speed: str, nominal: Callable[[str, str], WalkResult]
) -> None:
    """Every model walks 20 heel-toe steps at both paper speeds, the feet rotating as planned.

    The plan starts and stops standing (flat first lift-off and closing landing), and in the
    simulator the soles follow their planned pitch while on their toe or heel edge.
    """
    result = nominal(model, speed)  # no settings given: the heel-toe ones
    assert_walked(result)
    assert result.plan.footsteps[-1].index >= 19
    assert max(result.summary.max_abs_roll, result.summary.max_abs_pitch) < math.radians(3.0)
    assert abs(result.summary.final_yaw) < math.radians(3.0)
    measured = measured_sole_pitch(result)
    planned_pitch = np.stack([result.plan.left_foot_pitch, result.plan.right_foot_pitch], 1)
    n = len(result.plan)
    for state, angle in (
        (ContactState.TOE, HEEL_TOE.toe_off_angle),
        (ContactState.HEEL, HEEL_TOE.heel_strike_angle),
    ):
        on_edge = result.foot_contact[:n] == state
        assert on_edge.sum() > 20 * 5  # 25-30 samples per rotation, 19 rotations
        error = np.abs(measured[:n][on_edge] - planned_pitch[on_edge])
        assert np.mean(error) < math.radians(1.0), state.name
        assert np.max(np.abs(measured[:n][on_edge])) > 0.9 * angle  # it did rotate


@pytest.mark.slow
@pytest.mark.parametrize(("model", "speed"), CASES)
def test_heel_toe_walks_with_the_trunk_com_four_cm_forward(model: str, speed: str) -> None:
    """With the stabiliser, a trunk COM 4 cm forward of the planner's model still walks."""
    config = heel_toe_simulation(SimulationConfig(trunk_com_offset=(0.04, 0.0, 0.0)))
    assert_walked(walk(model, speed, config))


@pytest.mark.slow
@pytest.mark.parametrize(("model", "speed"), CASES)
def test_heel_toe_walks_after_a_mid_walk_push(
    model: str, speed: str, nominal: Callable[[str, str], WalkResult]
) -> None:
    """With the stabiliser, a 5 N, 0.1 s forward push on the trunk at mid-walk is survived.

    5 N is half the force that topples the heel-toe IPM fast walk (SURVIVED_PUSH: the margin
    holds on any x86-64 machine), and the push is felt: the pelvis pitch departs from the
    undisturbed walk's.
    """
    result = walk(model, speed, mid_walk_push(model, speed))
    assert_walked(result)
    undisturbed = nominal(model, speed)
    n = min(len(result), len(undisturbed))
    departure = result.base_roll_pitch_yaw[:n, 1] - undisturbed.base_roll_pitch_yaw[:n, 1]
    assert np.max(np.abs(departure)) > FELT_PITCH


@pytest.mark.slow
def test_without_spinning_friction_a_heel_toe_walk_can_turn() -> None:
    """The measurement behind the heel-toe contact setting (docs/design.md section 12).

    PyBullet lets the box foot rest on one corner; without torsional friction such a contact
    holds no yaw. With swing rotations of 0.1 s (the first heel-toe preset: 10 degrees, 0.05 s
    on the ground), the fast CIPM walk rocks its stance foot onto a corner after every
    lift-off and turns by tens of degrees (about 60 when measured), falling short; with the
    setting it walks straight.
    """
    rotation = FootRotationParameters(
        toe_off_angle=math.radians(10.0), heel_strike_angle=math.radians(10.0),
        toe_off_before=0.05, toe_off_after=0.1, heel_strike_before=0.1, heel_strike_after=0.05,
    )
    step_length, step_period = SPEEDS["fast"]
    gait = GaitParameters(step_length=step_length, step_period=step_period, num_steps=20)
    plan = plan_walk(gait, CipmParameters(), foot_rotation=rotation, feasibility=POINT_MASS_ONLY)
    joint_plan = solve_walk_trajectory_ik(kinematics(), plan)
    common = {"kinematics": kinematics(), "joint_plan": joint_plan}
    bare = run_planned_walk(plan, SimulationConfig(), **common).summary
    assert abs(bare.final_yaw) > math.radians(20.0)
    assert bare.distance_error_ratio < -0.1
    held = run_planned_walk(plan, **common).summary  # the heel-toe setting
    assert abs(held.final_yaw) < math.radians(3.0)
    assert abs(held.distance_error_ratio) < 0.02


def test_a_heel_toe_plan_runs_with_the_heel_toe_contact_and_its_contact_states(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """run_walk(foot_rotation=...) simulates heel-toe with the heel-toe contact setting.

    The stabiliser gets the plan's contact states; a flat plan keeps the flat-foot settings,
    and settings given are used as they are.
    """
    configs: list[SimulationConfig | None] = []

    class Recording(pybullet_backend.PyBulletBackend):
        def __init__(self, config: SimulationConfig | None = None) -> None:
            configs.append(config)
            super().__init__(config)

    monkeypatch.setattr(engines, "PyBulletBackend", Recording)  # what make_backend builds
    gait = GaitParameters(step_length=0.12, step_period=0.6, num_steps=4)
    result = run_walk(CipmParameters(), gait, foot_rotation=HEEL_TOE, settle_time=0.0)
    assert configs[-1] is not None
    assert configs[-1].foot_spinning_friction == HEEL_TOE_FOOT_SPINNING_FRICTION
    assert result.summary.succeeded, result.summary.failure
    contacts = np.stack([result.plan.left_contact, result.plan.right_contact], axis=1)
    assert np.array_equal(result.foot_contact, contacts)
    assert {int(c) for c in np.unique(contacts)} == {int(c) for c in ContactState}
    run_walk(CipmParameters(), GaitParameters(num_steps=2), settle_time=0.0)
    assert configs[-1] == SimulationConfig()  # the flat-foot defaults, exactly as before
    given = SimulationConfig(solver_iterations=60)
    run_walk(CipmParameters(), gait, given, foot_rotation=HEEL_TOE, settle_time=0.0)
    assert configs[-1] is given  # settings given are used as they are


@pytest.mark.parametrize(("model", "speed"), CASES)
def test_flat_walks_hand_the_stabiliser_flat_stance_feet_only(model: str, speed: str) -> None:
    """For the paper's flat-foot walks the contacts the offline pipeline passes change nothing.

    Every stance foot of the planner's phase is FLAT and every pitch is zero, so the
    stabiliser takes its flat-foot path on every sample: the flat preset's numbers stay.
    """
    step_length, step_period = SPEEDS[speed]
    gait = GaitParameters(step_length=step_length, step_period=step_period, num_steps=20)
    plan = plan_walk(gait, MODELS[model](), feasibility=POINT_MASS_ONLY)
    assert plan.flat_feet
    flat = int(ContactState.FLAT)
    left_stance = plan.support_phase != 2  # LEFT or DOUBLE
    right_stance = plan.support_phase != 1
    assert np.all(plan.left_contact[left_stance] == flat)
    assert np.all(plan.right_contact[right_stance] == flat)
