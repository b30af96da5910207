"""Velocity mode in PyBullet: stand, walk backward, reverse, stop, set off again (open loop).

The library calls of the planner node's ``walk_mode: velocity`` (through
:func:`cipm_tools.closed_loop.run_closed_loop_walk` with a /cmd_vel script), at the fast
preset's period; about 4 s of wall time.
"""

from __future__ import annotations

import numpy as np
import pytest

from cipm_core.errors import ParameterError
from cipm_core.gait import GaitParameters, LipmParameters
from cipm_tools.closed_loop import ClosedLoopSettings, VelocityCommand, run_closed_loop_walk

GAIT = GaitParameters(step_length=0.075, step_period=0.6)
SCRIPT = (
    VelocityCommand(1.0, -0.1),  # set off backward from standing
    VelocityCommand(5.0, 0.125),  # reverse: close the walk, set off forward
    VelocityCommand(9.0, 0.0),  # stop: feet side by side, then stand
)


@pytest.fixture(scope="module")
def walk():  # type: ignore[no-untyped-def]
    """The scripted velocity-mode walk (LIPM, open loop), run once."""
    return run_closed_loop_walk(
        GAIT, LipmParameters(com_height=0.205), settings=ClosedLoopSettings(feedback=False),
        cmd_vel=SCRIPT, continuous=True, duration=12.0, steps_ahead=1,
    )


def test_scripted_velocity_walk_stays_up_and_ends_standing(walk) -> None:  # type: ignore[no-untyped-def]
    """No fall; the robot stood still before the first command and after the stop."""
    assert walk.survived, walk.failure
    before = walk.time < 1.0
    after = walk.time > 11.0
    for part in (before, after):
        assert np.ptp(walk.com_position[part, 0]) < 0.01
    assert [e.split(": ")[-1] for e in walk.events if "cmd_vel" in e] == [
        "setting off", "reversing", "stopping"]


def test_backward_then_forward_moves_the_robot_back_then_on(walk) -> None:  # type: ignore[no-untyped-def]
    """The COM goes behind its start walking backward, then ahead of that walking forward."""
    x = walk.com_position[:, 0] - walk.com_position[0, 0]
    lowest = int(np.argmin(x))
    assert x[lowest] < -0.15
    assert 4.5 < walk.time[lowest] < 7.5  # the reversal's stop and set-off
    assert x[-1] > x[lowest] + 0.2


def test_velocity_walk_needs_a_duration() -> None:
    """A velocity-mode walk never ends by itself: a duration is required."""
    with pytest.raises(ParameterError, match="duration"):
        run_closed_loop_walk(GAIT, LipmParameters(), continuous=True)
