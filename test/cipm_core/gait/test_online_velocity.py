"""Backward walking and the velocity mode (stand, walk, stop, stand, walk again)."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

import cipm_core.wholebody  # noqa: F401  (the robot check behind feasibility=ROBOT)
from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    IpmParameters,
    LipmParameters,
    SupportPhase,
    plan_walk,
)
from cipm_core.gait.limits import SPEED_RESOLUTION
from cipm_core.gait.online import OnlineWalk
from cipm_core.gait.parameters import ModelParameters
from cipm_core.gait.pattern import GaitPlanner
from cipm_core.gait.registry import make_model
from cipm_core.gait.step_adjustment import landing_from_state, orbit_for
from cipm_core.gait.trajectory import WalkTrajectory

GAIT = GaitParameters(num_steps=6)
MODELS: list[ModelParameters] = [LipmParameters(), CipmParameters(), IpmParameters()]
FLIP = np.array([-1.0, 1.0, 1.0])


def _chunks(planner: GaitPlanner, n: int) -> list[WalkTrajectory]:
    return [planner.plan_next_chunk() for _ in range(n)]


def _stack(chunks: list[WalkTrajectory], name: str) -> np.ndarray:
    return np.vstack([getattr(c, name) for c in chunks])


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
def test_backward_walk_is_the_forward_walk_reflected(model: ModelParameters) -> None:
    """A walk with -S is the walk with +S under x -> -x: COM, ZMP, feet, footsteps."""
    forward = plan_walk(GAIT, model, feasibility=POINT_MASS_ONLY)
    backward = plan_walk(dataclasses.replace(GAIT, step_length=-GAIT.step_length), model,
                         feasibility=POINT_MASS_ONLY)
    for name, scale in (("com_position", FLIP), ("com_velocity", FLIP),
                        ("com_acceleration", FLIP), ("zmp_reference", FLIP),
                        ("left_foot_position", FLIP), ("right_foot_position", FLIP)):
        np.testing.assert_allclose(getattr(backward, name), getattr(forward, name) * scale,
                                   atol=1e-12, err_msg=name)
    np.testing.assert_array_equal(backward.support_phase, forward.support_phase)
    for b, f in zip(backward.footsteps, forward.footsteps, strict=True):
        np.testing.assert_allclose(b.position_in_world, f.position_in_world * FLIP, atol=1e-15)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
def test_backward_capture_is_the_forward_capture_reflected(model: ModelParameters) -> None:
    """landing_from_state(backward) of a reflected state is the forward landing reflected."""
    pendulum = make_model(model, GAIT.gravity)
    orbit = orbit_for(pendulum, GAIT, SupportPhase.RIGHT)
    arc = pendulum.steady_step(GAIT.step_length, GAIT.foot_separation,
                               GAIT.single_support_duration, GAIT.double_support_duration).arc
    position, velocity, _ = arc.state_at(0.3)  # left stance, pushed a little
    c, v = position[:2] + np.array([0.002, 0.001]), velocity[:2] + np.array([0.02, 0.01])
    remaining = GAIT.single_support_duration - 0.3
    ahead = landing_from_state(pendulum, orbit, c, v, remaining, GAIT.double_support_duration)
    behind = landing_from_state(pendulum, orbit, c * FLIP[:2], v * FLIP[:2], remaining,
                                GAIT.double_support_duration, backward=True)
    np.testing.assert_allclose(behind, ahead * FLIP[:2], atol=1e-12)
    back = orbit_for(pendulum, dataclasses.replace(GAIT, step_length=-0.1), SupportPhase.RIGHT)
    np.testing.assert_array_equal(back.position_in_pivot, orbit.position_in_pivot)
    np.testing.assert_array_equal(back.velocity, orbit.velocity)


def test_velocity_mode_stands_until_commanded() -> None:
    """Before a command: standing chunks, both feet down, the COM at rest over their middle."""
    planner = GaitPlanner(GAIT, CipmParameters(), continuous=True, feasibility=POINT_MASS_ONLY)
    chunks = _chunks(planner, 3)
    assert planner.standing and not planner.finished
    for chunk in chunks:
        assert np.all(chunk.support_phase == SupportPhase.DOUBLE)
        assert np.all(chunk.com_velocity == 0.0)
        np.testing.assert_allclose(chunk.com_position[:, :2], 0.0, atol=1e-15)
        assert chunk.time[-1] - chunk.time[0] == pytest.approx(GAIT.step_period - GAIT.dt)
    assert [f.index for f in chunks[0].footsteps] == [-2, -1]
    assert not chunks[1].footsteps and not chunks[2].footsteps


def test_set_off_from_standing_is_the_first_step_later() -> None:
    """The set-off after standing equals a fresh walk's first chunk, shifted in time."""
    planner = GaitPlanner(GAIT, LipmParameters(), continuous=True, feasibility=POINT_MASS_ONLY)
    _chunks(planner, 2)
    assert planner.command(GAIT) == "setting off"
    late = planner.plan_next_chunk()
    first = GaitPlanner(GAIT, LipmParameters(), feasibility=POINT_MASS_ONLY).plan_next_chunk()
    np.testing.assert_allclose(late.time - late.time[0], first.time - first.time[0],
                               atol=1e-12)
    for name in ("com_position", "com_velocity", "right_foot_position", "zmp_reference"):
        np.testing.assert_allclose(getattr(late, name), getattr(first, name), atol=1e-12)
    assert late.footsteps[-1].index == 2 and late.footsteps[-1].side == SupportPhase.RIGHT


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
def test_walk_stop_reverse_and_restart_is_continuous(model: ModelParameters) -> None:
    """Stand, forward, reverse (through a stop), stop, restart: C1 across every chunk.

    Every sample joins the next with a COM position step below v dt and a velocity step
    below a dt, and each stop leaves the feet side by side with the COM at rest.
    """
    planner = GaitPlanner(GAIT, model, continuous=True, feasibility=POINT_MASS_ONLY)
    chunks = _chunks(planner, 1)
    planner.command(GAIT)
    chunks += _chunks(planner, 4)
    assert planner.command(dataclasses.replace(GAIT, step_length=-0.06)) == "reversing"
    chunks += _chunks(planner, 6)
    assert planner.command(None) == "stopping"
    chunks += _chunks(planner, 4)
    assert planner.standing
    left, right = planner.standing_foot(SupportPhase.LEFT), planner.standing_foot(
        SupportPhase.RIGHT)
    assert left[0] == pytest.approx(right[0]) and left[1] - right[1] == pytest.approx(
        GAIT.foot_separation)
    assert np.all(chunks[-1].com_velocity == 0.0)
    planner.command(GAIT)
    chunks += _chunks(planner, 3)
    time = np.concatenate([c.time for c in chunks])
    np.testing.assert_allclose(np.diff(time), GAIT.dt, atol=1e-9)
    pos, vel = _stack(chunks, "com_position"), _stack(chunks, "com_velocity")
    assert np.max(np.abs(np.diff(pos, axis=0))) < 0.5 * GAIT.dt
    assert np.max(np.abs(np.diff(vel, axis=0))) < 3.0 * GAIT.dt
    stops = [c for c in chunks if not c.footsteps and np.any(c.com_velocity != 0.0)]
    assert len(stops) == 2  # the reversal's stop and the stop
    backward = [f for c in chunks for f in c.footsteps if 5 <= f.index <= 11]
    assert all(b.position_in_world[0] <= a.position_in_world[0] + 1e-12
               for a, b in zip(backward, backward[1:], strict=False))


def test_stop_lands_within_two_steps_with_one_step_ahead() -> None:
    """Velocity mode, steps_ahead 1: a stop closes the walk within two steps, feet together."""
    walk = OnlineWalk(GAIT, LipmParameters(), start_time=0.0, steps_ahead=1, continuous=True,
                      feasibility=POINT_MASS_ONLY)
    walk.advance(0.0)
    walk.command_velocity(0.1, 0.0)
    now = 0.0
    while not walk.footsteps or walk.footsteps[-1].index < 6:
        now += 0.01
        walk.advance(now)
    walk.command_velocity(0.0, 0.0)
    assert walk.command_outcome == "stopping"
    walk.advance(now + 20.0)
    assert walk.planner.standing
    after = [f for f in walk.footsteps if f.time > now]
    assert 1 <= len(after) <= 3  # the landing of the step in progress, then at most two
    left = walk.planner.standing_foot(SupportPhase.LEFT)
    right = walk.planner.standing_foot(SupportPhase.RIGHT)
    assert left[0] == pytest.approx(right[0], abs=1e-12)
    np.testing.assert_allclose(after[-1].position_in_world,
                               left if after[-1].side == SupportPhase.LEFT else right)


def test_velocity_commands_refused_with_reason() -> None:
    """Side steps without linear.x, fixed-walk command(), reversal of a fixed walk: refused."""
    walk = OnlineWalk(GAIT, LipmParameters(), start_time=0.0, continuous=True,
                      feasibility=POINT_MASS_ONLY)
    with pytest.raises(ParameterError, match="stepping in place"):
        walk.command_velocity(0.0, 0.003)
    with pytest.raises(ParameterError, match="velocity-mode"):
        GaitPlanner(GAIT, LipmParameters(), feasibility=POINT_MASS_ONLY).command(GAIT)
    fixed = GaitPlanner(GAIT, LipmParameters(), feasibility=POINT_MASS_ONLY)
    fixed.plan_next_chunk()
    with pytest.raises(ParameterError, match="reverses the walk"):
        fixed.set_gait(dataclasses.replace(GAIT, step_length=-0.05))


def test_repeated_command_changes_nothing() -> None:
    """A teleop stream repeating its command is applied once."""
    walk = OnlineWalk(GAIT, LipmParameters(), start_time=0.0, continuous=True,
                      feasibility=POINT_MASS_ONLY)
    walk.command_velocity(0.1, 0.0)
    assert walk.command_outcome == "setting off"
    walk.command_velocity(0.1, 0.0)
    assert walk.command_outcome == "unchanged"


@pytest.mark.parametrize("continuous", [False, True])
def test_speed_change_is_ramped(continuous: bool) -> None:
    """A /cmd_vel speed change moves the step length by at most MAX_SPEED_CHANGE_PER_STEP T."""
    from cipm_core.gait.online import MAX_SPEED_CHANGE_PER_STEP

    gait = GaitParameters(step_length=0.075, step_period=0.6, num_steps=40)
    walk = OnlineWalk(gait, LipmParameters(), start_time=0.0, steps_ahead=1,
                      continuous=continuous, feasibility=POINT_MASS_ONLY)
    now = 0.0
    for when, speed in ((0.5, 0.125), (6.0, 0.2), (12.0, 0.125)):
        while now < when:
            walk.advance(now)
            now += 0.01
        walk.command_velocity(speed, 0.0)
    walk.advance(now + 6.0)
    x = [f.position_in_world[0] for f in walk.footsteps if f.index >= 0]
    steps = np.diff(x)
    walking = steps[steps > 1e-9]
    assert np.max(np.abs(np.diff(walking))) <= MAX_SPEED_CHANGE_PER_STEP * 0.6 + 1e-12
    assert np.any(np.isclose(walking, 0.12)) and walking[-1] == pytest.approx(0.075)


def test_footsteps_kept_do_not_grow_with_the_walk() -> None:
    """A long walk keeps only the latest KEPT_FOOTSTEPS footsteps (the plan stays bounded)."""
    from cipm_core.gait.online import KEPT_FOOTSTEPS

    walk = OnlineWalk(GAIT, LipmParameters(), start_time=0.0, continuous=True,
                      feasibility=POINT_MASS_ONLY)
    walk.command_velocity(0.1, 0.0)
    walk.advance(0.8 * (KEPT_FOOTSTEPS + 40))
    assert len(walk.footsteps) == KEPT_FOOTSTEPS
    indices = [f.index for f in walk.footsteps]
    assert indices == sorted(indices) and indices[-1] >= KEPT_FOOTSTEPS + 30


def test_the_path_goes_on_from_where_the_last_walk_left_it() -> None:
    """Setting off after standing a long while: the path resumes at the feet's last landings.

    (Standing chunks take step indices; the path landings of the walk before must not be
    forgotten, else the path would jump back to the start.)
    """
    walk = OnlineWalk(GAIT, LipmParameters(), start_time=0.0, continuous=True,
                      feasibility=POINT_MASS_ONLY)
    walk.command_velocity(0.1, 0.0)
    walk.advance(8.0)
    walk.command_velocity(0.0, 0.0)
    walk.advance(20.0)  # closes, then stands for many chunks
    assert walk.planner.standing
    first = walk.planner.set_off_index
    walk.command_velocity(0.1, 0.0)
    now = 20.0
    while walk.planner.set_off_index == first:  # until the new walk's first step is planned
        now += 0.01
        walk.advance(now)
    set_off = walk.planner.set_off_index
    assert set_off > 10
    stance = walk.path_stance(set_off)
    assert stance is not None
    last_left = max((f for f in walk.footsteps if f.side == SupportPhase.LEFT
                     and 0 <= f.index < set_off), key=lambda f: f.index)
    # no adjustment: the path is the plan, so the left foot's path landing is where it stands
    np.testing.assert_allclose(stance, last_left.position_in_world)
    assert stance[0] > 0.5  # not the start (x = 0)


def test_a_refused_ramp_step_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    """A ramp step the checks refuse ends the ramp with a message (never silently)."""
    from cipm_core.errors import InfeasibleStepError

    walk = OnlineWalk(GaitParameters(step_length=0.075, step_period=0.6), LipmParameters(),
                      start_time=0.0, steps_ahead=1, continuous=True, feasibility=POINT_MASS_ONLY)
    walk.command_velocity(0.125, 0.0)
    walk.advance(3.0)
    walk.command_velocity(0.2, 0.0)  # ramped: the first step is taken at once

    def refuse(**_: object) -> None:
        raise InfeasibleStepError("knee margin")

    monkeypatch.setattr(walk.planner, "change", refuse)
    walk.advance(6.0)
    assert len(walk.messages) == 1 and "not reached" in walk.messages[0]
    assert "knee margin" in walk.messages[0]


@pytest.mark.parametrize("forward", [0.15, -0.2])
def test_a_refused_speed_names_the_fastest_the_robot_walks_now(forward: float) -> None:
    """A /cmd_vel the robot check refuses names a speed that is accepted, 1 mm/s above not."""

    def walk() -> OnlineWalk:
        standing = OnlineWalk(GaitParameters(), CipmParameters(), start_time=1.0,
                              continuous=True)
        standing.advance(1.0)
        return standing

    with pytest.raises(InfeasibleStepError, match="accepted now is") as refused:
        walk().command_velocity(forward, 0.0)
    found = re.search(r"accepted now is (-?[0-9.]+) m/s", str(refused.value))
    assert found is not None
    fastest = float(found.group(1))
    assert np.sign(fastest) == np.sign(forward) and abs(fastest) < abs(forward)
    assert walk().command_velocity(fastest, 0.0).speed == pytest.approx(fastest, abs=1e-12)
    with pytest.raises(InfeasibleStepError):
        walk().command_velocity(fastest + np.sign(forward) * SPEED_RESOLUTION, 0.0)
