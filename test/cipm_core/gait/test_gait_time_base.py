"""The planner's time base: every boundary is a sample index; numbers are Python numbers.

The subject is the point-mass plan: the robot check is off (POINT_MASS_ONLY).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cipm_core.errors import ParameterError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    GaitPlanner,
    LipmParameters,
    plan_walk,
)
from cipm_core.gait.pattern import walk_samples


def _plan_to_the_end(planner: GaitPlanner) -> tuple[int, list[int], object]:
    """Plan every chunk without keeping them: (samples, landing step indices, last chunk)."""
    samples, landings, last = 0, [], None
    while not planner.finished:
        last = planner.plan_next_chunk()
        samples += len(last)
        landings += [f.index for f in last.footsteps if f.index >= 0]
    return samples, landings, last


@pytest.mark.parametrize("num_steps", [259, 260, 400, 1000, 3000])
def test_a_long_walk_ends_at_rest_on_its_planned_sample(num_steps: int) -> None:
    """However long the walk, it has every step and ends at rest on its planned last sample.

    The step end times used to accumulate in floats: from 260 steps on the closing chunk
    lost a sample and the COM was still moving at the end.
    """
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=num_steps)
    planner = GaitPlanner(gait, CipmParameters(), feasibility=POINT_MASS_ONLY)
    samples, landings, last = _plan_to_the_end(planner)
    assert samples == walk_samples(gait)
    assert landings == list(range(num_steps))
    assert last is not None
    assert last.time[-1] == pytest.approx((walk_samples(gait) - 1) * gait.dt, abs=1e-9)
    assert np.max(np.abs(last.com_velocity[-1])) < 1e-12
    assert np.max(np.abs(last.com_acceleration[-1])) < 1e-9


@pytest.mark.parametrize("num_steps", [6, 12, 20])
def test_a_late_step_length_change_adds_no_landing(num_steps: int) -> None:
    """A step-length change at any of the last steps adds no landing and ends at rest.

    Once the closing step is planned the change is refused (nothing it could change is left);
    before that it is taken from the next step.
    """
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=num_steps)
    for at in range(num_steps - 3, num_steps + 1):
        planner = GaitPlanner(gait, CipmParameters(), feasibility=POINT_MASS_ONLY)
        landings: list[int] = []
        last = None
        while not planner.finished:
            if planner.next_step_index == at:
                if at >= num_steps:
                    with pytest.raises(ParameterError, match="closing step"):
                        planner.change(gait=dataclasses.replace(gait, step_length=0.08))
                else:
                    planner.change(gait=dataclasses.replace(gait, step_length=0.08))
            last = planner.plan_next_chunk()
            landings += [f.index for f in last.footsteps if f.index >= 0]
        assert landings == list(range(num_steps)), at
        assert last is not None and np.max(np.abs(last.com_velocity[-1])) < 1e-12


def test_numpy_scalars_are_stored_as_python_numbers() -> None:
    """NumPy integer and floating scalars are accepted and stored as int and float."""
    gait = GaitParameters(
        step_length=np.float64(0.1), step_period=np.float32(0.8),
        start_duration=np.float32(0.4), dt=np.float32(0.002), num_steps=np.int64(10),
    )
    assert type(gait.num_steps) is int and gait.num_steps == 10
    for name in ("step_length", "step_period", "start_duration", "dt"):
        assert type(getattr(gait, name)) is float, name
    assert gait.step_period == 0.8 and gait.dt == 0.002  # float32's shortest decimal
    assert type(LipmParameters(com_height=np.float32(0.2)).com_height) is float


def test_a_float32_step_period_walk_ends_at_rest() -> None:
    """A walk whose durations came as numpy.float32 ends at rest with every sample."""
    gait = GaitParameters(step_period=np.float32(0.1), num_steps=10)
    walk = plan_walk(gait, CipmParameters(), feasibility=POINT_MASS_ONLY)
    assert len(walk) == walk_samples(gait)
    assert np.max(np.abs(walk.com_velocity[-1])) < 1e-12


@pytest.mark.parametrize("flag", [True, np.True_])
def test_a_bool_is_not_a_number(flag: object) -> None:
    """A bool (Python or numpy) is refused for a numeric field."""
    with pytest.raises(ParameterError, match="bool"):
        GaitParameters(num_steps=flag)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="bool"):
        GaitParameters(step_period=flag)  # type: ignore[arg-type]


def test_a_phase_off_the_sample_grid_is_refused_with_the_nearest_durations() -> None:
    """A phase that is not a whole number of samples is refused, naming what is allowed."""
    with pytest.raises(ParameterError, match=r"0\.16 s or 0\.162 s"):
        GaitParameters(step_period=0.805)
    with pytest.raises(ParameterError, match="start_duration"):
        GaitParameters(start_duration=0.4011)


def test_a_start_time_where_the_grid_is_not_exact_is_refused() -> None:
    """At 1e9 s float seconds are 1.2e-7 s apart: the 2 ms grid would drift, so it is refused."""
    with pytest.raises(ParameterError, match="too far from 0"):
        GaitPlanner(GaitParameters(), CipmParameters(), start_time=1e9,
                    feasibility=POINT_MASS_ONLY)
    GaitPlanner(GaitParameters(), CipmParameters(), start_time=1e6,  # 1.2e-10 s apart: exact
                feasibility=POINT_MASS_ONLY)
