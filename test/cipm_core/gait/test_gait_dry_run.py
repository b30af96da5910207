"""Run-time changes of an online walk tried first (cipm_core.gait.dry_run), and the ramp."""

from __future__ import annotations

import dataclasses

import pytest

from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.gait import POINT_MASS_ONLY, CipmParameters, GaitParameters, LipmParameters
from cipm_core.gait.dry_run import (
    WalkChange,
    apply_change,
    check_change,
    gait_keeping_step,
)
from cipm_core.gait.online import MAX_SPEED_CHANGE_PER_STEP, OnlineWalk

GAIT = GaitParameters(num_steps=8)


def _steps_walk() -> OnlineWalk:
    walk = OnlineWalk(GAIT, CipmParameters(), start_time=0.0, feasibility=POINT_MASS_ONLY)
    walk.advance(0.0)  # steps 0 and 1 planned
    return walk


def _velocity_walk(speed: float = 0.1) -> OnlineWalk:
    walk = OnlineWalk(GAIT, CipmParameters(), start_time=0.0, steps_ahead=1, continuous=True,
                          feasibility=POINT_MASS_ONLY)
    walk.command_velocity(speed, 0.0)
    walk.advance(3.0)
    return walk


def _planned_gaits(walk: OnlineWalk, start: float, end: float) -> list[GaitParameters]:
    """The walk parameters of every step planned while the clock runs from start to end."""
    gaits: list[GaitParameters] = []
    now = start
    while now < end:
        first = walk.planner.next_step_index
        walk.advance(now)
        for i in range(first, walk.planner.next_step_index):
            gait = walk.gait_of(i)
            assert gait is not None
            gaits.append(gait)
        now += 0.05
    return gaits


def test_a_dry_run_says_from_which_step_and_changes_nothing() -> None:
    """check_change reports the next unplanned step and the new parameters; the walk stays."""
    walk = _steps_walk()
    before = walk.planner.gait
    outcome = check_change(walk, WalkChange(model=LipmParameters()))
    assert outcome.from_step == walk.planner.next_step_index == 2
    assert outcome.model.name == "lipm" and outcome.gait == before
    assert walk.planner.model.name == "cipm" and walk.planner.gait is before


def test_a_dry_run_refuses_with_the_planners_own_message() -> None:
    """A reversal of a fixed walk: the message change() gives; nothing changes."""
    walk = _steps_walk()
    backward = dataclasses.replace(GAIT, step_length=-0.1)
    with pytest.raises(ParameterError) as dry:
        check_change(walk, WalkChange(gait=backward))
    with pytest.raises(ParameterError) as real:
        walk.planner.copy().change(gait=backward)
    assert str(dry.value) == str(real.value) and "reverses the walk" in str(dry.value)
    assert walk.planner.gait.step_length == 0.1


def test_apply_change_makes_the_change_the_dry_run_accepted() -> None:
    """apply_change gives the dry run's outcome, and the next step is planned with it."""
    walk = _steps_walk()
    change = WalkChange(gait=dataclasses.replace(GAIT, step_length=0.08), steps_ahead=3)
    dry = check_change(walk, change)
    assert apply_change(walk, change) == dry
    walk.advance(0.0)
    assert walk.gait_of(2) == dry.gait and walk.steps_ahead == 3


def test_a_refused_change_leaves_the_robot_check_as_it_was() -> None:
    """A new feasibility is only kept with a change the planner takes."""
    walk = _steps_walk()
    unreachable = dataclasses.replace(GAIT, step_length=0.45)
    with pytest.raises(InfeasibleStepError):
        apply_change(walk, WalkChange(gait=unreachable, feasibility=None))
    assert walk.planner.gait.step_length == 0.1


def test_a_walk_that_is_over_takes_no_change() -> None:
    """Nothing more is planned: any change is refused, saying so."""
    walk = OnlineWalk(GaitParameters(num_steps=2), CipmParameters(), start_time=0.0,
                          feasibility=POINT_MASS_ONLY)
    walk.advance(100.0)
    assert walk.finished
    with pytest.raises(ParameterError, match="the walk is over"):
        check_change(walk, WalkChange(steps_ahead=3))


def test_velocity_mode_keeps_the_commanded_speed_over_a_new_period() -> None:
    """gait_keeping_step: the walk's speed and side speed at the new step period."""
    walk = OnlineWalk(GAIT, CipmParameters(), start_time=0.0, continuous=True,
                          feasibility=POINT_MASS_ONLY)
    walk.command_velocity(0.1, 0.004)
    walk.advance(2.0)
    faster = dataclasses.replace(GAIT, step_period=0.7)
    kept = gait_keeping_step(walk, faster)
    assert kept.step_length == pytest.approx(0.1 * 0.7)
    assert kept.lateral_step == pytest.approx(0.004 * 0.7)
    assert kept.step_period == 0.7
    fixed = _steps_walk()
    assert gait_keeping_step(fixed, faster) is faster


def test_velocity_mode_refuses_a_side_step_the_new_double_support_cannot_carry() -> None:
    """The kept side step must fit the side-step limit of the new double support."""
    walk = OnlineWalk(GAIT, CipmParameters(), start_time=0.0, continuous=True,
                          feasibility=POINT_MASS_ONLY)
    walk.command_velocity(0.1, 0.006)  # 4.8 mm of the 5.1 mm allowed at T_dsp = 0.16 s
    walk.advance(2.0)
    with pytest.raises(ParameterError, match="side step 4.8 mm"):
        gait_keeping_step(walk, dataclasses.replace(GAIT, double_support_ratio=0.15))


def test_a_gait_change_during_a_speed_ramp_is_kept_by_the_ramp() -> None:
    """The ramp goes on towards the commanded speed with the walk parameters changed since.

    (A ramp step once rebuilt the gait from the command's, undoing the change.)
    """
    walk = _velocity_walk(0.1)
    walk.command_velocity(0.16, 0.0)  # 0.06 m/s more: three ramp steps
    changed = dataclasses.replace(gait_keeping_step(walk, GAIT), swing_height=0.03)
    apply_change(walk, WalkChange(gait=changed))
    gaits = _planned_gaits(walk, 3.0, 12.0)
    assert all(g.swing_height == 0.03 for g in gaits)
    lengths = [g.step_length for g in gaits]
    assert lengths[-1] == pytest.approx(0.16 * 0.8)
    steps = [b - a for a, b in zip([0.1 * 0.8, *lengths[:-1]], lengths, strict=True)]
    assert max(steps) <= MAX_SPEED_CHANGE_PER_STEP * 0.8 + 1e-12


def test_a_period_change_during_a_speed_ramp_keeps_the_commanded_speed() -> None:
    """After T changes the ramp ends at the commanded speed over the new period."""
    walk = _velocity_walk(0.1)
    walk.command_velocity(0.16, 0.0)
    changed = gait_keeping_step(walk, dataclasses.replace(GAIT, step_period=0.7))
    apply_change(walk, WalkChange(gait=changed))
    gaits = _planned_gaits(walk, 3.0, 12.0)
    assert all(g.step_period == 0.7 for g in gaits)
    assert gaits[-1].speed == pytest.approx(0.16)


def test_no_change_while_a_set_off_is_pending() -> None:
    """Standing with a commanded set-off not planned yet: refused (it would be dropped)."""
    walk = OnlineWalk(GAIT, CipmParameters(), start_time=0.0, steps_ahead=1, continuous=True,
                          feasibility=POINT_MASS_ONLY)
    walk.advance(0.5)
    walk.command_velocity(0.1, 0.0)
    taller = WalkChange(gait=dataclasses.replace(GAIT, swing_height=0.03))
    with pytest.raises(ParameterError, match="set-off is pending"):
        check_change(walk, taller)
    with pytest.raises(ParameterError, match="set-off is pending"):
        apply_change(walk, WalkChange(model=LipmParameters()))
    with pytest.raises(ParameterError, match="set-off is pending"):
        check_change(walk, WalkChange(steps_ahead=2))  # every change waits for the set-off
    walk.advance(2.0)  # the set-off is planned
    assert not walk.planner.standing
    kept = gait_keeping_step(walk, dataclasses.replace(GAIT, swing_height=0.03))
    assert check_change(walk, WalkChange(gait=kept)).gait.swing_height == 0.03


def test_no_change_while_the_walk_turns_round() -> None:
    """A reversal asked for (close, then set off the other way): every change is refused.

    The set-off the other way was checked with the walk's parameters when it was commanded;
    a change in between would set off with a combination never checked together.
    """
    walk = _velocity_walk(0.1)
    walk.command_velocity(-0.1, 0.0)  # a reversal: close, then set off backward
    with pytest.raises(ParameterError, match="turning round"):
        check_change(walk, WalkChange(gait=gait_keeping_step(walk, GAIT)))
    with pytest.raises(ParameterError, match="turning round"):
        check_change(walk, WalkChange(model=LipmParameters()))
