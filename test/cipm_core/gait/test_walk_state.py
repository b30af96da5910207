"""The online walk's state machine: the documented table is the code's; states read right."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cipm_core.gait import POINT_MASS_ONLY, CipmParameters, GaitParameters
from cipm_core.gait.foot_motion import HEEL_TOE
from cipm_core.gait.online import OnlineWalk
from cipm_core.gait.walk_state import (
    FIXED_WALK_STATES,
    RULES,
    VELOCITY_MODE_STATES,
    Adjustment,
    Change,
    CommandKind,
    Effect,
    Rejection,
    Stop,
    Velocity,
    WalkState,
)

ROOT = Path(__file__).resolve().parents[3]


def test_the_documented_table_is_the_rules() -> None:
    """docs/state-machine.md holds exactly the table rendered from RULES."""
    result = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "state_machine_table.py"), "--check"],
        capture_output=True, text=True, check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_state_and_command_has_a_rule() -> None:
    """RULES covers every (state, command) pair, each with its words."""
    assert set(RULES) == {(s, k) for s in WalkState for k in CommandKind}
    assert all(rule.text for rule in RULES.values())
    assert set(FIXED_WALK_STATES) | set(VELOCITY_MODE_STATES) == set(WalkState)


def _walk(continuous: bool = False, steps: int = 6) -> OnlineWalk:
    gait = GaitParameters(step_length=0.1, step_period=0.8, num_steps=steps)
    return OnlineWalk(gait, CipmParameters(), 0.0, steps_ahead=1, continuous=continuous,
                      feasibility=POINT_MASS_ONLY)


def test_a_fixed_walk_goes_through_its_states_in_order() -> None:
    """Starting -> walking -> closing -> ending -> stopped, read off the planner."""
    walk = _walk(steps=3)
    seen = [walk.state]
    now = 0.0
    while not walk.finished:
        now += 0.1
        walk.advance(now)
        if walk.state is not seen[-1]:
            seen.append(walk.state)
    assert seen == [WalkState.STARTING, WalkState.WALKING, WalkState.CLOSING,
                    WalkState.ENDING, WalkState.STOPPED]


def test_a_velocity_walk_sets_off_walks_stops_and_stands() -> None:
    """Standing -> setting off -> walking -> closing -> stopping -> standing."""
    walk = _walk(continuous=True)
    walk.advance(0.0)
    assert walk.state is WalkState.STANDING
    assert walk.handle(Velocity(0.1)).accepted
    assert walk.state is WalkState.SETTING_OFF
    now = 0.0
    while walk.state is not WalkState.WALKING:
        now += 0.1
        walk.advance(now)
    assert walk.handle(Stop()).accepted
    assert walk.state is WalkState.CLOSING
    seen = [walk.state]
    while walk.state is not WalkState.STANDING:
        now += 0.1
        walk.advance(now)
        if walk.state is not seen[-1]:
            seen.append(walk.state)
    assert seen == [WalkState.CLOSING, WalkState.STOPPING, WalkState.STANDING]


def test_a_reversal_passes_through_reversing() -> None:
    """A command the other way while walking closes the walk with a set-off pending."""
    walk = _walk(continuous=True)
    walk.handle(Velocity(0.1))
    now = 0.0
    while walk.state is not WalkState.WALKING:
        now += 0.1
        walk.advance(now)
    decision = walk.handle(Velocity(-0.05))
    assert decision.accepted and decision.effect is Effect.NEXT_STEP
    assert walk.state is WalkState.REVERSING
    refused = walk.handle(Change(model=CipmParameters(radius=0.2)))
    assert not refused.accepted and "turning round" in refused.message


def test_a_change_after_the_closing_step_is_refused_with_nothing_changed() -> None:
    """Once only the stop is left, a change is refused and the walk stays as it was."""
    walk = _walk(steps=2)
    now = 0.0
    while walk.state is not WalkState.ENDING:
        now += 0.1
        walk.advance(now)
    gait = walk.planner.gait
    decision = walk.handle(Change(gait=dataclasses.replace(gait, step_length=0.08)))
    assert not decision.accepted and decision.effect is Effect.REFUSED
    assert "closing step is planned" in decision.message
    assert walk.planner.gait == gait


@pytest.mark.parametrize("speed", [0.1, 0.15])
def test_velocity_mode_keeps_its_speed_through_a_model_change(speed: float) -> None:
    """A model change while walking at a commanded speed keeps that speed (not the preset's)."""
    walk = _walk(continuous=True)
    walk.handle(Velocity(speed))
    now = 0.0
    while walk.state is not WalkState.WALKING or walk._target is not None:  # noqa: SLF001
        now += 0.1
        walk.advance(now)
    decision = walk.handle(Change(gait=GaitParameters(step_period=0.8), model=CipmParameters(
        radius=0.205)))
    assert decision.accepted, decision.message
    step = decision.step
    assert step is not None
    while walk.planner.next_step_index <= step + 1:
        now += 0.1
        walk.advance(now)
    assert walk.gait_of(step) is not None
    assert walk.gait_of(step).speed == pytest.approx(speed)  # type: ignore[union-attr]


def test_a_refused_velocity_command_while_standing_does_not_end_the_walk() -> None:
    """A /cmd_vel refused while standing leaves the walk standing, never finished."""
    walk = _walk(continuous=True)
    walk.advance(0.0)
    decision = walk.handle(Velocity(0.1, 0.2))  # far too wide a side step
    assert not decision.accepted
    assert walk.state is WalkState.STANDING and not walk.finished


def test_a_velocity_command_too_slow_to_tell_from_standing_is_refused() -> None:
    """A /cmd_vel of 1e-220 m/s used to step in place (a foot landed where it stood)."""
    walk = _walk(continuous=True)
    walk.advance(0.0)
    decision = walk.handle(Velocity(-1.9e-220))
    assert not decision.accepted and "at least 0.001 m" in decision.message
    assert walk.state is WalkState.STANDING


def test_an_adjustment_after_a_rejections_stop_plans_the_closing_step() -> None:
    """A rejection that closes the walk at step 1, then a step adjustment of step 0.

    The adjustment replans step 1 from a copy taken before the stop was installed; the stop
    used to be handed over after step 1 was planned, so step 1 was planned as an ordinary
    step, a stop chunk followed with the feet apart and the foot jumped 9 mm (found by the
    state machine's property test).
    """
    gait = GaitParameters(step_length=0.12, step_period=0.6, num_steps=3, dt=0.01)
    walk = OnlineWalk(gait, CipmParameters(), 0.0, steps_ahead=1,
                      foot_rotation=HEEL_TOE, feasibility=POINT_MASS_ONLY)
    walk.advance(0.75)
    assert walk.handle(Rejection(1, "beyond the knee limit"), 0.75).accepted
    own = next(f for f in walk.chunk_of(0).footsteps if f.index == 0)  # type: ignore[union-attr]
    decision = walk.handle(Adjustment(0, own.position_in_world.copy()), 0.75)
    assert decision.accepted
    replanned = decision.result[-1]  # type: ignore[index]
    walk.advance(2.0)
    stop = walk.chunk_of(2)
    assert stop is not None and walk.finished
    for side in ("left", "right"):
        jump = getattr(stop, f"{side}_foot_position")[0] - getattr(
            replanned, f"{side}_foot_position")[-1]
        assert float(np.max(np.abs(jump))) < 1e-4, side
    assert abs(stop.left_foot_position[-1][0] - stop.right_foot_position[-1][0]) < 1e-9
