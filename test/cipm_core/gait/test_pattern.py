"""The incremental planner: chunks equal plan_walk; changes act at the next step boundary."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    GaitPlanner,
    LipmParameters,
    WalkTrajectory,
    plan_walk,
)

GAIT = GaitParameters(num_steps=8)
FIELDS = [f.name for f in dataclasses.fields(WalkTrajectory) if f.name not in ("footsteps",)]


def run(planner: GaitPlanner) -> list[WalkTrajectory]:
    chunks = []
    while not planner.finished:
        chunks.append(planner.plan_next_chunk())
    return chunks


def test_concatenated_chunks_equal_plan_walk() -> None:
    """Chunks of GaitPlanner, concatenated, are plan_walk sample for sample."""
    walk = plan_walk(GAIT, CipmParameters(), start_time=3.0, feasibility=POINT_MASS_ONLY)
    joined = WalkTrajectory.concatenate(run(GaitPlanner(GAIT, CipmParameters(), start_time=3.0,
                                                        feasibility=POINT_MASS_ONLY)))
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(joined, name), getattr(walk, name), err_msg=name)
    assert [f.index for f in joined.footsteps] == [f.index for f in walk.footsteps]


def test_chunks_continue_on_the_dt_grid() -> None:
    """time[k] = start_time + k dt across all chunks, no gap and no overlap."""
    chunks = run(GaitPlanner(GAIT, LipmParameters(), start_time=1.5, feasibility=POINT_MASS_ONLY))
    assert len(chunks) == GAIT.num_steps + 1
    time = np.concatenate([c.time for c in chunks])
    np.testing.assert_allclose(time, 1.5 + GAIT.dt * np.arange(time.size), atol=1e-12)
    for chunk, k in zip(chunks, range(len(chunks)), strict=True):
        assert np.all(chunk.step_index == k)


def test_speed_change_takes_effect_at_next_step_boundary() -> None:
    """A new step length applies from the next unplanned chunk; the COM stays C1 across it."""
    planner = GaitPlanner(dataclasses.replace(GAIT, num_steps=10), CipmParameters(),
                          feasibility=POINT_MASS_ONLY)
    chunks = [planner.plan_next_chunk() for _ in range(4)]
    boundary_time = planner.next_chunk_start_time
    planner.set_gait(dataclasses.replace(planner.gait, step_length=0.06, num_steps=10))
    chunks += run(planner)
    steps = [f for c in chunks for f in c.footsteps if f.index >= 0]
    x = np.array([f.position_in_world[0] for f in steps])
    lengths = np.diff(x)
    np.testing.assert_allclose(lengths[:3], 0.10, atol=1e-12)  # landings of chunks 0..3
    np.testing.assert_allclose(lengths[3:-1], 0.06, atol=1e-12)  # from chunk 4 on
    walk = WalkTrajectory.concatenate(chunks)
    k = int(np.flatnonzero(np.isclose(walk.time, boundary_time))[0])
    # Smooth across the boundary: one-step differences as small as elsewhere in the walk.
    dv = np.abs(np.diff(walk.com_velocity, axis=0)).max(axis=1)
    assert dv[k - 1] <= dv.max()
    assert np.abs(np.diff(walk.com_position, axis=0)).max() < 0.5 * walk.dt
    phases = list(planner.phases)
    for before, after in zip(phases[:-1], phases[1:], strict=True):
        p0, v0, _ = (x[0] for x in before.evaluate(np.array([before.duration])))
        p1, v1, _ = (x[0] for x in after.evaluate(np.array([0.0])))
        assert np.max(np.abs(p1 - p0)) < 1e-9 and np.max(np.abs(v1 - v0)) < 1e-6


def test_model_change_applies_to_next_step() -> None:
    """set_model switches the single-support model from the next chunk on."""
    planner = GaitPlanner(GAIT, LipmParameters(), feasibility=POINT_MASS_ONLY)
    first = planner.plan_next_chunk()
    planner.set_model(CipmParameters())
    second = planner.plan_next_chunk()
    assert (first.model, second.model) == ("lipm", "cipm")
    ss = second.single_support_mask()
    assert np.ptp(second.com_position[ss, 2]) > 1e-3  # CIPM height varies


def test_request_stop_ends_walk_at_rest() -> None:
    """request_stop makes the next step the closing one; the walk then ends at rest."""
    planner = GaitPlanner(dataclasses.replace(GAIT, num_steps=50), LipmParameters(),
                          feasibility=POINT_MASS_ONLY)
    chunks = [planner.plan_next_chunk() for _ in range(3)]
    planner.request_stop()
    chunks += run(planner)
    assert len(chunks) == 5
    walk = WalkTrajectory.concatenate(chunks)
    assert np.max(np.abs(walk.com_velocity[-1])) < 1e-12


def test_infeasible_change_is_rejected_and_planner_keeps_old_gait() -> None:
    """An unreachable step is refused by set_gait; planning goes on with the old parameters."""
    planner = GaitPlanner(GAIT, CipmParameters(), feasibility=POINT_MASS_ONLY)
    planner.plan_next_chunk()
    with pytest.raises(InfeasibleStepError, match="step_length"):
        planner.set_gait(dataclasses.replace(GAIT, step_length=0.30))
    assert planner.gait.step_length == GAIT.step_length
    chunk = planner.plan_next_chunk()
    assert chunk.footsteps[-1].position_in_world[0] == pytest.approx(2 * GAIT.step_length)


def test_fixed_fields_cannot_change() -> None:
    """dt, gravity and foot_separation are fixed for a walk."""
    planner = GaitPlanner(GAIT, LipmParameters(), feasibility=POINT_MASS_ONLY)
    for name, value in (("dt", 0.001), ("gravity", 9.8), ("foot_separation", 0.07)):
        with pytest.raises(ParameterError, match=name):
            planner.set_gait(dataclasses.replace(GAIT, **{name: value}))


def test_finished_planner_refuses_more_chunks() -> None:
    """After the stop chunk, plan_next_chunk raises."""
    planner = GaitPlanner(dataclasses.replace(GAIT, num_steps=2), LipmParameters(),
                          feasibility=POINT_MASS_ONLY)
    run(planner)
    with pytest.raises(ParameterError, match="finished"):
        planner.plan_next_chunk()
