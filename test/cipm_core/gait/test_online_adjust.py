"""OnlineWalk.adjust_landing: the current chunk from now on, the next step from the moved foot.

Default gait (S = 0.10 m, w = 0.06 m, T = 0.8 s), LIPM, 6 steps. At 1.4 s the walk is in
step 1's single support (right stance), steps 0-3 planned; step 1's nominal landing is the
left foot at (0.2, 0.03); it is moved by (+10, +10) mm.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cipm_core.errors import InfeasibleStepError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    GaitParameters,
    LipmParameters,
    SupportPhase,
    WalkTrajectory,
)
from cipm_core.gait.online import OnlineWalk

NOW = 1.4  # s, step 1's single support (1.2 s to 1.84 s)
NOMINAL = np.array([0.2, 0.03, 0.0])
MOVED = NOMINAL + [0.01, 0.01, 0.0]


def _walk() -> OnlineWalk:
    walk = OnlineWalk(GaitParameters(num_steps=6), LipmParameters(), start_time=0.0,
                      feasibility=POINT_MASS_ONLY)
    walk.advance(0.0)
    walk.advance(NOW)
    return walk


def _steps(chunks: list[WalkTrajectory]) -> list[int]:
    return [int(c.step_index[0]) for c in chunks]


def _snapshot(walk: OnlineWalk) -> tuple:
    """What adjust_landing may change, as comparable values."""
    return (
        [(int(c.step_index[0]), c.time[0], c.com_position.tobytes(),
          c.left_foot_position.tobytes()) for c in walk._chunks],
        [(f.index, f.side, f.position_in_world.tobytes(), f.time) for f in walk.footsteps],
        {k: v.tobytes() for k, v in walk.nominal_landings.items()},
        {k: v.tobytes() for k, v in walk.path_landings.items()},
        walk.planner.next_step_index,
        walk.planner.standing_foot(SupportPhase.LEFT).tobytes(),
        walk.adjustments,
        walk.footstep_revision,
    )


def test_the_walk_is_in_step_1_with_steps_0_to_3_planned() -> None:
    """The setup: step 1 single support at NOW, right stance, left foot landing at (0.2, 0.03)."""
    walk = _walk()
    assert _steps(list(walk._chunks)) == [0, 1, 2, 3]
    chunk = walk.chunk_at(NOW)
    assert chunk is not None and int(chunk.step_index[0]) == 1
    k = int(round((NOW - chunk.time[0]) / chunk.dt))
    assert SupportPhase(int(chunk.support_phase[k])) == SupportPhase.RIGHT
    np.testing.assert_array_equal(walk.nominal_landings[1], NOMINAL)


def test_adjust_returns_the_moved_chunk_and_the_next_step() -> None:
    """The result is [step 1 moved, step 2 replanned]; the kept chunks end there."""
    walk = _walk()
    out = walk.adjust_landing(1, NOW, MOVED)
    assert _steps(out) == [1, 2]
    assert _steps(list(walk._chunks)) == [0, 1, 2]
    assert walk.adjustments == 1


def test_the_moved_chunk_equals_the_old_one_before_now() -> None:
    """Every array of step 1's chunk is unchanged, bit for bit, before NOW."""
    walk = _walk()
    old = walk.chunk_of(1)
    assert old is not None
    moved = walk.adjust_landing(1, NOW, MOVED)[0]
    before = old.time < NOW
    assert before.any() and not before.all()
    for f in dataclasses.fields(WalkTrajectory):
        value = getattr(old, f.name)
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(getattr(moved, f.name)[before], value[before])
    np.testing.assert_array_equal(moved.com_position, old.com_position)
    np.testing.assert_allclose(moved.left_foot_position[-1], MOVED, atol=1e-6)


def test_the_next_step_stands_on_the_moved_foot() -> None:
    """Step 2 (left stance) has its stance foot at the moved landing, its pivot too."""
    walk = _walk()
    following = walk.adjust_landing(1, NOW, MOVED)[1]
    np.testing.assert_array_equal(
        following.left_foot_position, np.tile(MOVED, (len(following), 1)))
    stance = following.support_phase != SupportPhase.DOUBLE
    assert np.all(following.support_phase[stance] == SupportPhase.LEFT)
    pivot = walk.stance_pivot(2)
    assert pivot is not None
    np.testing.assert_array_equal(pivot, MOVED)
    # the next landing keeps the nominal step from the moved foot: (+0.1, -0.06)
    np.testing.assert_allclose(walk.nominal_landings[2], MOVED + [0.1, -0.06, 0.0], atol=1e-12)


def test_later_chunks_continue_seamlessly() -> None:
    """After advance() to the end, consecutive chunks join on the dt grid, the COM continuous.

    The COM's jump between chunks is v dt to 5e-6 m; the walk finishes at rest.
    """
    walk = OnlineWalk(GaitParameters(num_steps=6), LipmParameters(), start_time=0.0,
                      keep_chunks=20, feasibility=POINT_MASS_ONLY)
    walk.advance(0.0)
    walk.advance(NOW)
    walk.adjust_landing(1, NOW, MOVED)
    walk.advance(100.0)
    assert walk.finished and not walk.aborted
    chunks = list(walk._chunks)
    assert _steps(chunks) == list(range(len(chunks)))
    for a, b in zip(chunks, chunks[1:], strict=False):
        assert b.time[0] == pytest.approx(a.time[-1] + a.dt, abs=1e-9)
        jump = b.com_position[0] - a.com_position[-1]
        np.testing.assert_allclose(jump, a.com_velocity[-1] * a.dt, atol=5e-6)
        np.testing.assert_allclose(b.com_velocity[0], a.com_velocity[-1], atol=0.02)
    np.testing.assert_allclose(chunks[-1].com_velocity[-1], 0.0, atol=1e-9)


def test_footsteps_hold_the_moved_landing_once() -> None:
    """footsteps: each index once, step 1 at the moved landing; again after advance()."""
    walk = _walk()
    walk.adjust_landing(1, NOW, MOVED)
    for _ in range(2):
        indices = [f.index for f in walk.footsteps]
        assert len(indices) == len(set(indices))
        [step1] = [f for f in walk.footsteps if f.index == 1]
        np.testing.assert_array_equal(step1.position_in_world, MOVED)
        walk.advance(3.0)


def test_nominal_and_path_landings_keep_the_unadjusted_values() -> None:
    """nominal_landings[1] and path_landings[1] stay (0.2, 0.03) after the move."""
    walk = _walk()
    revision = walk.footstep_revision
    walk.adjust_landing(1, NOW, MOVED)
    np.testing.assert_array_equal(walk.nominal_landings[1], NOMINAL)
    np.testing.assert_array_equal(walk.path_landings[1], NOMINAL)
    # the path still puts step 2's landing where the unadjusted walk had it
    np.testing.assert_allclose(walk.path_landings[2], [0.3, -0.03, 0.0], atol=1e-12)
    assert walk.footstep_revision != revision


def test_dry_run_changes_nothing() -> None:
    """dry_run=True returns the chunks the real call returns, and the walk is as before."""
    walk = _walk()
    before = _snapshot(walk)
    preview = walk.adjust_landing(1, NOW, MOVED, dry_run=True)
    assert _snapshot(walk) == before
    real = walk.adjust_landing(1, NOW, MOVED)
    assert _steps(preview) == _steps(real) == [1, 2]
    for p, r in zip(preview, real, strict=True):
        np.testing.assert_array_equal(p.com_position, r.com_position)
        np.testing.assert_array_equal(p.left_foot_position, r.left_foot_position)
        np.testing.assert_array_equal(p.right_foot_position, r.right_foot_position)


def test_an_infeasible_landing_is_refused_with_nothing_changed() -> None:
    """A landing 1 m ahead raises InfeasibleStepError and leaves the walk as it was.

    The next step would need a 1 m leg. Chunks, footsteps, landings and planner are unchanged.
    """
    walk = _walk()
    before = _snapshot(walk)
    with pytest.raises(InfeasibleStepError):
        walk.adjust_landing(1, NOW, NOMINAL + [1.0, 0.0, 0.0])
    assert _snapshot(walk) == before
    assert _steps(walk.advance(NOW)) == []  # nothing to plan again either


def test_a_command_given_before_the_adjustment_is_kept() -> None:
    """A stop and a speed change given after the next step was planned survive a replan.

    adjust_landing replans from the state before step 2 was planned; the commands the walk's
    planner holds for its unplanned steps (here: step 4 on) are carried over, so the walk
    still closes where the stop put it, with the new step length before it.
    """
    for command in ("stop", "speed"):
        walk = _walk()
        if command == "stop":
            walk.planner.request_stop()
            closing = walk.planner.last_step_index
        else:
            walk.command_velocity(0.1, 0.0)  # S = 0.08 m from the next unplanned step
        walk.adjust_landing(1, NOW, MOVED)
        walk.advance(100.0)
        landings = {f.index: f.position_in_world for f in walk.footsteps if f.index >= 0}
        if command == "stop":
            assert max(landings) == closing
            assert walk.planner.finished
        else:
            last = max(landings)
            assert landings[last - 1][0] - landings[last - 2][0] == pytest.approx(0.08)


def test_an_adjustment_during_a_reversal_keeps_the_reversal() -> None:
    """Velocity mode, two steps ahead: a landing moved after the set-off backward was planned.

    The reversal (given before the closing step was planned) lives in the planner copy the
    replan starts from; the walk's planner has consumed it by planning the set-off. The
    replanned walk still closes, stands and walks backward (before the command log it
    walked on forward: the consumed start and the cancelled stop were taken over).
    """
    gait = GaitParameters(num_steps=6)
    walk = OnlineWalk(gait, LipmParameters(), start_time=0.0, steps_ahead=2, continuous=True,
                      feasibility=POINT_MASS_ONLY)
    walk.advance(0.0)
    walk.command_velocity(0.1, 0.0)
    now = 0.0
    while not walk.footsteps or walk.footsteps[-1].index < 4:
        now += 0.01
        walk.advance(now)
    walk.command_velocity(-0.1, 0.0)
    assert walk.command_outcome == "reversing"
    closing = walk.planner.last_step_index
    while walk.planner.standing or walk.planner.gait.step_length > 0.0:
        now += 0.01
        walk.advance(now)
    before = walk.chunk_of(closing - 1)
    assert before is not None
    own = next(f for f in before.footsteps if f.index == closing - 1)
    at = max(now, float(before.time[0]) + gait.double_support_duration + 0.05)
    walk.adjust_landing(closing - 1, at, own.position_in_world + np.array([0.005, 0.0, 0.0]))
    walk.advance(at + 10.0)
    assert walk.planner.gait.step_length < 0.0
    landings = [f.position_in_world[0] for f in walk.footsteps if f.index > closing + 2]
    assert len(landings) > 4 and landings[-1] < landings[0] - 0.2
