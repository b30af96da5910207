"""OnlineWalk: planning ahead of a clock, sampling the current reference, cmd_vel rules."""

from __future__ import annotations

import numpy as np
import pytest

from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.gait import GaitParameters, LipmParameters, SupportPhase, plan_walk
from cipm_core.gait.online import OnlineWalk

GAIT = GaitParameters(num_steps=6)


def test_advance_keeps_plan_ahead_of_clock() -> None:
    """After advance(now) the plan reaches beyond now + steps_ahead * T (or the walk is done)."""
    walk = OnlineWalk(GAIT, LipmParameters(), start_time=2.0, steps_ahead=2)
    for now in np.arange(0.0, 10.0, 0.05):
        walk.advance(float(now))
        assert walk.finished or walk.planned_until > now + 2 * GAIT.step_period


def test_sample_at_matches_offline_walk() -> None:
    """sample_at(t) returns the offline plan's sample at t."""
    offline = plan_walk(GAIT, LipmParameters(), start_time=1.0)
    walk = OnlineWalk(GAIT, LipmParameters(), start_time=1.0, keep_chunks=100)
    walk.advance(100.0)
    for k in (0, 137, 555, len(offline) - 1):
        sample = walk.sample_at(float(offline.time[k]) + 1e-4)
        assert sample is not None
        np.testing.assert_array_equal(sample.com_position, offline.com_position[k])
        assert sample.support_phase == SupportPhase(int(offline.support_phase[k]))


def test_command_velocity_rules() -> None:
    """cmd_vel: v T becomes the step length; sideways, backward and unreachable are refused."""
    walk = OnlineWalk(GAIT, LipmParameters(), start_time=0.0)
    assert walk.command_velocity(0.1, 0.0).step_length == pytest.approx(0.08)
    with pytest.raises(ParameterError, match="linear.y"):
        walk.command_velocity(0.1, 0.05)
    with pytest.raises(ParameterError, match="linear.x"):
        walk.command_velocity(-0.1, 0.0)
    with pytest.raises(InfeasibleStepError, match="step_length"):
        walk.command_velocity(0.4, 0.0)
    assert walk.planner.gait.step_length == pytest.approx(0.08)


def test_zero_speed_stops_the_walk() -> None:
    """cmd_vel 0 closes the walk at the next unplanned step; it ends at rest."""
    walk = OnlineWalk(GaitParameters(num_steps=50), LipmParameters(), start_time=0.0)
    walk.advance(0.0)
    walk.command_velocity(0.0, 0.0)
    walk.advance(1000.0)
    assert walk.finished
    assert walk.planner.last_step_index < 10
