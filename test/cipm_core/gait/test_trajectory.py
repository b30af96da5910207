"""The flat-foot support test, the support-phase timeline and a reference chunk's phase."""

import numpy as np
import pytest

from cipm_core.errors import ParameterError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    plan_walk,
)
from cipm_core.gait.trajectory import SupportPhase, SupportPhaseTimeline, foot_supports
from cipm_core.robot.support import support_phase_of_contacts
from cipm_msgs_py.arrays import ReferenceChunk


def _walk(model=None):
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=4)
    return plan_walk(gait, model or CipmParameters(), feasibility=POINT_MASS_ONLY)


def _rule(plan):
    """The one support rule on the plan's flat feet: their contacts (FLAT or SWING)."""
    return support_phase_of_contacts(plan.left_contact, plan.right_contact)


def test_a_raised_or_moving_foot_does_not_support() -> None:
    """Height or speed above the tolerance makes a flat foot swing."""
    ground, rest = np.zeros((1, 3)), np.zeros((1, 3))
    assert not foot_supports(np.array([[0.0, 0.0, 1e-6]]), rest)[0]
    assert not foot_supports(ground, np.array([[1e-6, 0.0, 0.0]]))[0]
    assert foot_supports(ground, rest)[0]


def test_reference_chunk_phase_is_the_rule() -> None:
    """A reference chunk's support phase is the rule applied to its feet."""
    plan = _walk()
    chunk = ReferenceChunk.from_walk_trajectory(plan)
    np.testing.assert_array_equal(chunk.support_phase, _rule(plan))


def test_timeline_answers_by_time_and_knows_its_end() -> None:
    """The timeline returns the phase of the latest sample at or before a time."""
    plan = _walk()
    phases = _rule(plan)
    timeline = SupportPhaseTimeline()
    assert timeline.at(0.0) == SupportPhase.DOUBLE and not timeline.covers(0.0)
    timeline.add(plan.time[:400], phases[:400])
    k = int(np.flatnonzero(phases != SupportPhase.DOUBLE)[0]) + 5
    assert timeline.at(plan.time[k]) == phases[k]
    assert timeline.covers(plan.time[399]) and not timeline.covers(plan.time[400])
    timeline.discard_before(plan.time[300])
    assert timeline.at(plan.time[350]) == phases[350]


def test_timeline_newer_chunk_replaces_the_overlap() -> None:
    """A chunk replaces the buffered samples from its first time on."""
    times = np.arange(10) * 0.002
    timeline = SupportPhaseTimeline()
    timeline.add(times, np.zeros(10, dtype=np.int8))
    timeline.add(times[5:], np.full(5, SupportPhase.LEFT, dtype=np.int8))
    assert timeline.at(times[4]) == SupportPhase.DOUBLE
    assert timeline.at(times[7]) == SupportPhase.LEFT


def test_timeline_rejects_mismatched_arrays() -> None:
    """Times and phases of different shapes are a ParameterError naming both shapes."""
    with pytest.raises(ParameterError, match=r"\(3,\) and \(2,\)"):
        SupportPhaseTimeline().add(np.zeros(3), np.zeros(2, dtype=np.int8))


def test_reference_chunk_knows_whether_it_ends_the_walk() -> None:
    """A whole planned walk ends at rest; a chunk cut in single support does not."""
    plan = _walk()
    assert ReferenceChunk.from_walk_trajectory(plan).ends_at_rest
    k = int(np.flatnonzero(plan.support_phase != SupportPhase.DOUBLE)[10])
    assert not ReferenceChunk.from_walk_trajectory(plan, 0, k).ends_at_rest
