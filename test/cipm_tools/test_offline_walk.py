"""Simulated 20-step walks: every model at both paper speeds, disturbances, determinism.

Each walk is about 16 s (slow) or 12 s (fast) of simulated time; plans and IK are cached per
model and speed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from paper_walks import CASES, PaperWalks, planned
from robot_model import kinematics

from cipm_core.errors import ParameterError
from cipm_core.gait import (
    CipmParameters,
    GaitParameters,
)
from cipm_core.wholebody.zmp_tracking import ZmpTrackingParameters
from cipm_sim_bridge.backend import ExternalPush, SimulationConfig
from cipm_sim_bridge.stabilizer import StabilizerConfig
from cipm_tools.offline_walk import WalkResult, run_planned_walk, run_walk

MAX_TILT = math.radians(15.0)
# The push tests push the trunk forward for 0.1 s at mid-walk, with forces kept away from the
# survival boundaries that bench/offline_push_boundary.py measures (a walk near its boundary
# survives or falls on the last bits of the floating-point results, which differ between
# x86-64 CPUs). SURVIVED_PUSH is survived with margin: the fast walks are the weak ones, and
# the smallest push seen to topple one is 7.5 N (the fast IPM walk with the push 10 ms early;
# it survives 7.0 N; at 10 N every fast walk falls with the push 4 ms late). 5 N is a third
# below that; every walk survives it, the fast ones with the push 10 ms early or 4 ms late
# too (the slow ones survive 7.5 N so).
SURVIVED_PUSH = 5.0  # [N]
# TOPPLING_PUSH topples the open loop with margin: without the stabiliser the slow CIPM walk
# survives up to 9.5 N (falls at 10 N); 15 N topples it with the push 10 ms earlier or 4 ms
# later too.
TOPPLING_PUSH = 15.0  # [N]
# The push is felt: the pelvis pitch departs from the undisturbed walk's by at least 0.30 deg
# at 5 N in every walk (0.30 deg: the slow LIPM walk; the fast walks far more).
FELT_PITCH = math.radians(0.1)


def walk(model: str, speed: str, config: SimulationConfig | None = None, **kw) -> WalkResult:
    plan, joint_plan = planned(model, speed)
    return run_planned_walk(plan, config, kinematics=kinematics(), joint_plan=joint_plan, **kw)


def assert_walked(result: WalkResult) -> None:
    """The walk criteria: no fall, tilt < 15 deg, pelvis > 70 %, distance within 15 %."""
    summary = result.summary
    assert summary.succeeded, summary.failure
    assert summary.max_abs_roll < MAX_TILT and summary.max_abs_pitch < MAX_TILT
    assert summary.min_height_ratio > 0.7
    assert abs(summary.distance_walked - summary.planned_distance) < 0.15 * (
        summary.planned_distance
    )
    assert len(result) == len(result.plan) + int(round(0.5 / result.dt))


def mid_walk_push(model: str, speed: str, force: float = SURVIVED_PUSH) -> SimulationConfig:
    """A ``force`` N, 0.1 s forward push on the trunk at the middle of the walk."""
    plan, _ = planned(model, speed)
    middle = plan.time[0] + plan.duration / 2
    push = ExternalPush(start_time=middle, duration=0.1, force_in_world=(force, 0.0, 0.0))
    return SimulationConfig(pushes=(push,))


def pitch_departure(result: WalkResult, nominal: WalkResult) -> float:
    """Largest |pelvis pitch - the undisturbed walk's pitch| over the samples of both [rad]."""
    n = min(len(result), len(nominal))
    pitch = result.base_roll_pitch_yaw[:n, 1] - nominal.base_roll_pitch_yaw[:n, 1]
    return float(np.max(np.abs(pitch)))


@pytest.mark.slow
@pytest.mark.parametrize(("model", "speed"), CASES)
def test_walks_twenty_steps(model: str, speed: str, paper_walks: PaperWalks) -> None:
    """Every model walks 20 steps at both paper speeds within the fall criteria (WalkCriteria)."""
    result = paper_walks.nominal(model, speed)
    assert_walked(result)
    assert result.plan.footsteps[-1].index >= 19  # twenty foot placements after the start
    # A nominal walk stays close to upright, far inside the 15 degree criterion.
    assert max(result.summary.max_abs_roll, result.summary.max_abs_pitch) < math.radians(2.0)


@pytest.mark.slow
@pytest.mark.parametrize(("model", "speed"), CASES)
def test_walks_with_the_trunk_com_four_cm_forward(model: str, speed: str) -> None:
    """With the stabiliser, a trunk COM 4 cm forward of the planner's model still walks."""
    config = SimulationConfig(trunk_com_offset=(0.04, 0.0, 0.0))
    assert_walked(walk(model, speed, config))


@pytest.mark.slow
@pytest.mark.parametrize(("model", "speed"), CASES)
def test_walks_after_a_mid_walk_push(model: str, speed: str, paper_walks: PaperWalks) -> None:
    """With the stabiliser, a 5 N, 0.1 s forward push on the trunk at mid-walk is survived.

    5 N is a third below the smallest push seen to topple a fast walk (SURVIVED_PUSH: the
    margin holds on any x86-64 machine), and the push is felt: the pelvis pitch departs from
    the undisturbed walk's.
    """
    result = walk(model, speed, mid_walk_push(model, speed))
    assert_walked(result)
    assert pitch_departure(result, paper_walks.nominal(model, speed)) > FELT_PITCH


@pytest.mark.slow
def test_the_push_topples_the_robot_without_the_stabiliser() -> None:
    """A 15 N push is a fall open loop, well above the 9.5 N the open loop survives.

    (TOPPLING_PUSH; the stabilised walks survive the survival tests' 5 N with margin.)
    """
    result = walk(
        "cipm", "slow", mid_walk_push("cipm", "slow", TOPPLING_PUSH),
        stabilizer=StabilizerConfig(enabled=False),
    )
    assert result.summary.fell
    assert len(result) < len(result.plan)  # the simulation stops at the fall


@pytest.mark.slow
def test_two_runs_give_identical_torques(paper_walks: PaperWalks) -> None:
    """Two runs of one configuration give the same torque integrals (to 1e-9, in fact equal)."""
    first = paper_walks.nominal("cipm", "fast")
    second = walk("cipm", "fast")
    assert second.summary.abs_torque_integral == pytest.approx(
        first.summary.abs_torque_integral, rel=1e-9
    )
    assert np.array_equal(first.joint_torques, second.joint_torques)


@pytest.mark.slow
def test_walks_with_multibody_zmp_tracking_and_less_stabiliser_effort(
    paper_walks: PaperWalks,
) -> None:
    """With zmp_tracking the fast CIPM walk follows the corrected COM and still walks.

    The IK then follows the corrected COM, not the plan's, and the trunk tilts less than
    without tracking (docs/design.md section 11).
    """
    plan, _ = planned("cipm", "fast")
    tracked = run_planned_walk(plan, kinematics=kinematics(), zmp_tracking=ZmpTrackingParameters())
    assert_walked(tracked)
    shift = np.abs(tracked.joint_plan.com_reference - plan.com_position)
    assert 0.002 < shift.max() < 0.01
    nominal = paper_walks.nominal("cipm", "fast")
    assert tracked.summary.max_abs_pitch < nominal.summary.max_abs_pitch


def test_result_arrays_line_up_with_the_plan() -> None:
    """Row k of the result is the state k physics steps after the reset, at plan time k."""
    plan, joint_plan = planned("lipm", "slow")
    result = run_planned_walk(
        plan, kinematics=kinematics(), joint_plan=joint_plan, settle_time=0.0
    )
    assert len(result) == len(plan)
    assert result.time == pytest.approx(np.arange(len(plan)) * plan.dt, abs=1e-12)
    assert np.array_equal(result.support_phase, plan.support_phase)
    assert result.joint_targets[0] == pytest.approx(joint_plan.positions[0])
    assert result.com_reference == pytest.approx(plan.com_position)
    # The torque integral per joint sums to the total.
    assert result.abs_torque_integral_per_joint.sum() == pytest.approx(
        result.summary.abs_torque_integral, rel=1e-12
    )
    # Knees carry the most (docs/design.md section 7).
    per_joint = dict(zip(result.joint_names, result.abs_torque_integral_per_joint, strict=True))
    assert per_joint["l_knee"] > per_joint["l_ankle_roll"]


def test_pattern_sample_time_must_equal_the_physics_step() -> None:
    """A pattern sampled at 4 ms is refused by a 2 ms simulator (no silent resampling)."""
    with pytest.raises(ParameterError, match="physics step"):
        run_walk(CipmParameters(), GaitParameters(dt=0.004), SimulationConfig(dt=0.002))
