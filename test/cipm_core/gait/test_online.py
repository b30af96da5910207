"""OnlineWalk: planning ahead of a clock, sampling the current reference, cmd_vel rules."""

from __future__ import annotations

import numpy as np
import pytest

from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.gait import POINT_MASS_ONLY, GaitParameters, LipmParameters, SupportPhase, plan_walk
from cipm_core.gait.online import OnlineWalk, Recovery
from cipm_core.gait.pattern import GaitPlanner

GAIT = GaitParameters(num_steps=6)


def test_advance_keeps_plan_ahead_of_clock() -> None:
    """After advance(now) the plan reaches beyond now + steps_ahead * T (or the walk is done)."""
    walk = OnlineWalk(GAIT, LipmParameters(), start_time=2.0, steps_ahead=2,
                      feasibility=POINT_MASS_ONLY)
    for now in np.arange(0.0, 10.0, 0.05):
        walk.advance(float(now))
        assert walk.finished or walk.planned_until > now + 2 * GAIT.step_period


def test_sample_at_matches_offline_walk() -> None:
    """sample_at(t) returns the offline plan's sample at t."""
    offline = plan_walk(GAIT, LipmParameters(), start_time=1.0, feasibility=POINT_MASS_ONLY)
    walk = OnlineWalk(GAIT, LipmParameters(), start_time=1.0, keep_chunks=100,
                      feasibility=POINT_MASS_ONLY)
    walk.advance(100.0)
    for k in (0, 137, 555, len(offline) - 1):
        sample = walk.sample_at(float(offline.time[k]) + 1e-4)
        assert sample is not None
        np.testing.assert_array_equal(sample.com_position, offline.com_position[k])
        assert sample.support_phase == SupportPhase(int(offline.support_phase[k]))


def test_command_velocity_rules() -> None:
    """cmd_vel: v T is the step length; too wide, reversing a fixed walk, unreachable: refused."""
    walk = OnlineWalk(GAIT, LipmParameters(), start_time=0.0, feasibility=POINT_MASS_ONLY)
    assert walk.command_velocity(0.1, 0.0).step_length == pytest.approx(0.08)
    with pytest.raises(ParameterError, match="linear.y"):
        walk.command_velocity(0.1, 0.05)
    walk.advance(0.0)
    with pytest.raises(ParameterError, match="reverses the walk"):
        walk.command_velocity(-0.1, 0.0)
    with pytest.raises(InfeasibleStepError, match="step_length"):
        walk.command_velocity(0.4, 0.0)
    assert walk.planner.gait.step_length == pytest.approx(0.08)


def test_command_velocity_side_steps_within_the_limit() -> None:
    """linear.y v_y: lateral_step v_y T within the limit; the leading foot lands wider.

    The left foot (leading for a step to the left) lands 2 v_y T wider than foot_separation,
    the right one back at foot_separation; the feet never come closer (no crossing).
    """
    walk = OnlineWalk(GaitParameters(num_steps=8), LipmParameters(), start_time=0.0,
                      feasibility=POINT_MASS_ONLY)
    gait = walk.command_velocity(0.125, 0.005)
    assert gait.lateral_step == pytest.approx(0.004)
    walk.advance(100.0)
    feet = {f.index: f.position_in_world for f in walk.footsteps}
    separations = [abs(feet[i][1] - feet[i - 1][1]) for i in range(1, 7)]
    assert min(separations) == pytest.approx(gait.foot_separation)
    assert max(separations) == pytest.approx(gait.foot_separation + 0.008)
    assert feet[6][1] - feet[-1][1] > 0.01  # the right foot (steps 0, 2, .., 6) moved left


def test_command_velocity_refuses_wide_side_steps() -> None:
    """A side step beyond 0.2 T_dsp^2 is refused, naming the limit; nothing changes."""
    walk = OnlineWalk(GAIT, LipmParameters(), start_time=0.0, feasibility=POINT_MASS_ONLY)
    limit = 0.2 * GAIT.double_support_duration**2
    with pytest.raises(ParameterError, match=f"at most {limit * 1e3:.1f} mm per step"):
        walk.command_velocity(0.1, 0.05)
    assert walk.planner.gait.lateral_step == 0.0


def test_zero_speed_stops_the_walk() -> None:
    """cmd_vel 0 closes the walk at the next unplanned step; it ends at rest."""
    walk = OnlineWalk(GaitParameters(num_steps=50), LipmParameters(), start_time=0.0,
                      feasibility=POINT_MASS_ONLY)
    walk.advance(0.0)
    walk.command_velocity(0.0, 0.0)
    walk.advance(1000.0)
    assert walk.finished
    assert walk.planner.last_step_index < 10


def _walk_with_a_faster_step(num_steps: int = 8) -> tuple[OnlineWalk, list]:
    """Steps 0-1 planned at the default S, then a cmd_vel that makes steps 2-3 longer."""
    walk = OnlineWalk(GaitParameters(num_steps=num_steps), LipmParameters(), start_time=0.0,
                      feasibility=POINT_MASS_ONLY)
    chunks = walk.advance(0.0)  # steps 0 and 1
    walk.command_velocity(0.15, 0.0)
    chunks += walk.advance(1.5)  # steps 2 and 3 with S = 0.12 m
    return walk, chunks


def _step(chunks: list, index: int) -> object:
    return next(c for c in chunks if int(c.step_index[0]) == index)


def test_a_rejected_step_is_replanned_with_the_previous_steps_parameters() -> None:
    """The step starts again at the same sample, from the same state, with the old S."""
    walk, chunks = _walk_with_a_faster_step()
    rejected = _step(chunks, 2)
    event = walk.reject(2, now=1.0, reason="ankle beyond reach")
    assert event.recovery is Recovery.REPLANNED
    assert "ankle beyond reach" in event.message and "step 2" in event.message
    assert walk.events == [event]
    default = GaitParameters(num_steps=8)
    assert walk.planner.gait == default  # the cmd_vel is undone
    replanned = walk.advance(1.5)
    assert [int(c.step_index[0]) for c in replanned] == [2, 3]
    first = replanned[0]
    assert first.time[0] == rejected.time[0]  # type: ignore[attr-defined]
    np.testing.assert_array_equal(first.com_position[0], rejected.com_position[0])  # type: ignore[attr-defined]
    undisturbed = OnlineWalk(default, LipmParameters(), start_time=0.0,
                             feasibility=POINT_MASS_ONLY)
    undisturbed.advance(1.0)
    [landing] = [f for f in walk.footsteps if f.index == 2]
    [expected] = [f for f in undisturbed.footsteps if f.index == 2]
    np.testing.assert_array_equal(landing.position_in_world, expected.position_in_world)


def test_a_step_rejected_again_becomes_the_closing_step() -> None:
    """Second rejection: the walk stops there and its last chunk ends at rest."""
    walk, _ = _walk_with_a_faster_step()
    walk.reject(2, now=1.0, reason="first")
    walk.advance(1.0)
    event = walk.reject(2, now=1.0, reason="again")
    assert event.recovery is Recovery.STOPPING
    rest = walk.advance(100.0)
    assert walk.finished and not walk.aborted
    assert [int(c.step_index[0]) for c in rest] == [2, 3]  # closing step, then the stop
    np.testing.assert_allclose(rest[-1].com_velocity[-1], 0.0, atol=1e-12)


def test_nothing_feasible_left_aborts_the_walk() -> None:
    """Third rejection (the stop too): aborted, nothing more is planned."""
    walk, _ = _walk_with_a_faster_step()
    for recovery in (Recovery.REPLANNED, Recovery.STOPPING, Recovery.ABORTED):
        assert walk.reject(2, now=1.0, reason="no").recovery is recovery
        walk.advance(1.0)
    assert walk.finished and walk.aborted
    assert walk.advance(100.0) == []
    assert max(int(c.step_index[0]) for c in walk._chunks) == 1


def test_a_steady_step_rejected_goes_straight_to_stopping() -> None:
    """Nothing changed before the step: replanning it the same way is pointless."""
    walk = OnlineWalk(GaitParameters(num_steps=8), LipmParameters(), start_time=0.0,
                      feasibility=POINT_MASS_ONLY)
    walk.advance(0.0)
    assert walk.reject(1, now=0.0, reason="no").recovery is Recovery.STOPPING


@pytest.mark.parametrize(
    ("step", "now", "why"),
    [(0, 0.0, "first step"), (2, 5.0, "before the current time"), (9, 0.0, "not one of")],
)
def test_unrecoverable_rejections_abort_and_say_why(step: int, now: float, why: str) -> None:
    """The first step, a step already started, a step not kept: aborted with the reason."""
    walk, _ = _walk_with_a_faster_step()
    event = walk.reject(step, now=now, reason="no")
    assert event.recovery is Recovery.ABORTED
    assert why in event.message
    assert walk.finished


def test_a_step_infeasible_at_planning_time_is_recovered_not_raised(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """advance() never raises for an infeasible step: it records the recovery and goes on."""
    walk, _ = _walk_with_a_faster_step()
    original = GaitPlanner.plan_next_chunk
    calls = []

    def fail_once(self: GaitPlanner) -> object:
        calls.append(self.next_step_index)
        if len(calls) == 1:
            raise InfeasibleStepError("a leg of 0.25 m is needed")
        return original(self)

    monkeypatch.setattr(GaitPlanner, "plan_next_chunk", fail_once)
    chunks = walk.advance(2.0)
    assert [e.recovery for e in walk.events] == [Recovery.STOPPING]
    assert "0.25 m" in walk.events[0].reason
    assert chunks and not walk.aborted
