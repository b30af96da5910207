"""The report's support-phase split and footsteps for a heel-toe reference (pitched feet)."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    WalkTrajectory,
    plan_walk,
)
from cipm_core.gait.foot_motion import HEEL_TOE
from cipm_core.gait.trajectory import ContactState, SupportPhase
from cipm_core.robot.support import foot_contact_states, support_phase_of_contacts
from cipm_msgs_py.arrays import LEFT_FOOT, RIGHT_FOOT, ReferenceChunk
from cipm_msgs_py.fastcdr import reference_chunk_from_cdr, reference_chunk_to_cdr
from cipm_tools.report import (
    RunData,
    _merge_reference,
    _still_feet,
    phase_at,
    reference_contacts,
    support_phase_from_reference,
)


@functools.cache
def plan(heel_toe: bool) -> WalkTrajectory:
    gait = GaitParameters(step_length=0.12, step_period=0.6, num_steps=6)
    return plan_walk(gait, CipmParameters(), foot_rotation=HEEL_TOE if heel_toe else None,
                     feasibility=POINT_MASS_ONLY)



def flat_feet_phase(left_position, left_velocity, right_position, right_velocity):
    """The one support rule on the feet as if flat (zero pitch), from their poses alone."""
    zero = np.zeros(len(left_position))
    return support_phase_of_contacts(
        foot_contact_states(left_position, left_velocity, zero, zero),
        foot_contact_states(right_position, right_velocity, zero, zero),
    )

def run_of(walk: WalkTrajectory) -> RunData:
    """A run whose /gait/reference is ``walk`` in 400-sample chunks, over the wire's bytes."""
    chunks = [
        reference_chunk_from_cdr(
            reference_chunk_to_cdr(
                ReferenceChunk.from_walk_trajectory(walk, start, min(start + 400, len(walk)))
            )
        )
        for start in range(0, len(walk), 400)
    ]
    time, position, velocity, pitch, rate = _merge_reference(chunks)
    empty = np.zeros((0, 3))
    return RunData(
        path=Path("heel_toe"), meta={}, joint_names=(), joint_time=np.zeros(0),
        joint_position=np.zeros((0, 12)), joint_velocity=np.zeros((0, 12)),
        joint_effort=np.zeros((0, 12)), odom_time=np.zeros(0), base_position=empty,
        base_orientation=np.zeros((0, 4)), com_time=np.zeros(0), com_position=empty,
        reference_time=time, reference_position=position, reference_velocity=velocity,
        phase_message_time=np.zeros(0), phase_message_value=np.zeros(0, dtype=np.int64),
        robot_mass=None, reference_foot_pitch=pitch, reference_foot_pitch_rate=rate,
    )


def test_a_foot_on_its_edge_supports_in_the_reports_split() -> None:
    """Toe-off and heel-strike are double support, as planned, by the feet's contact states.

    The flat-foot rule would call the raised sole origins of those feet swing.
    """
    walk = plan(True)
    run = run_of(walk)
    left, right = reference_contacts(run)
    assert np.array_equal(left, walk.left_contact) and np.array_equal(right, walk.right_contact)
    phase = support_phase_from_reference(run)
    assert np.array_equal(phase, support_phase_of_contacts(walk.left_contact, walk.right_contact))
    on_edge = (left == ContactState.TOE) | (right == ContactState.HEEL)
    assert on_edge.sum() > 100 and np.all(phase[on_edge] == SupportPhase.DOUBLE)
    naive = flat_feet_phase(
        run.reference_position[:, LEFT_FOOT], run.reference_velocity[:, LEFT_FOOT],
        run.reference_position[:, RIGHT_FOOT], run.reference_velocity[:, RIGHT_FOOT],
    )
    assert np.any(naive[on_edge] != SupportPhase.DOUBLE)  # what the flat rule got wrong
    # The planner's own phase differs only at the lift-off samples (double support here).
    differ = np.flatnonzero(phase != walk.support_phase)
    assert np.all(phase[differ] == SupportPhase.DOUBLE)
    assert np.all(walk.support_phase[differ - 1] == SupportPhase.DOUBLE)
    assert np.array_equal(phase_at(run, walk.time), phase)


def test_flat_feet_keep_the_flat_foot_rule() -> None:
    """Without pitch the split is the one rule on flat feet, sample for sample."""
    run = run_of(plan(False))
    assert not np.any(run.reference_foot_pitch)
    expected = flat_feet_phase(
        run.reference_position[:, LEFT_FOOT], run.reference_velocity[:, LEFT_FOOT],
        run.reference_position[:, RIGHT_FOOT], run.reference_velocity[:, RIGHT_FOOT],
    )
    assert np.array_equal(support_phase_from_reference(run), expected)


def test_footsteps_are_where_the_feet_stand_flat() -> None:
    """A foot rotating on an edge moves its sole origin; only its flat samples mark a step."""
    flat, heel_toe = _still_feet(run_of(plan(False))), _still_feet(run_of(plan(True)))
    assert len(heel_toe) == len(flat) == len(plan(True).footsteps)
    assert sorted(map(tuple, heel_toe.tolist())) == sorted(map(tuple, flat.tolist()))
