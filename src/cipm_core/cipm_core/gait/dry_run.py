"""Run-time changes of an online walk, tried first: would the walk take it, from which step?

A node that lets its users change a walk at run time (``ros2 param set``) must answer with the
truth: a change is accepted only if the walk will take it, and refused with the walk's own
reason otherwise. Both functions here pass the change through the walk's one transition
function, :meth:`OnlineWalk.handle <cipm_core.gait.online.OnlineWalk.handle>` (the rules of
:mod:`cipm_core.gait.walk_state`): :func:`check_change` as a dry run on a copy of the planner
(the same checks, nothing changes), :func:`apply_change` for real.

Pure library code (no rclpy).
"""

from __future__ import annotations

import dataclasses

from cipm_core.gait.online import OnlineWalk
from cipm_core.gait.parameters import GaitParameters
from cipm_core.gait.walk_state import KEEP, Change, ChangeOutcome

__all__ = ["KEEP", "ChangeOutcome", "WalkChange", "apply_change", "check_change",
           "gait_keeping_step"]

#: A run-time change: the state machine's :class:`~cipm_core.gait.walk_state.Change`.
WalkChange = Change


def _handled(walk: OnlineWalk, change: Change) -> ChangeOutcome:
    decision = walk.handle(change)
    if not decision.accepted:
        assert decision.error is not None
        raise decision.error
    assert isinstance(decision.result, ChangeOutcome)
    return decision.result


def check_change(walk: OnlineWalk, change: Change) -> ChangeOutcome:
    """Whether the walk would take ``change`` now, and from which step; nothing changes.

    Args:
        walk: The walk.
        change: The change.

    Returns:
        What the walk would plan with, from which step.

    Raises:
        ParameterError: The walk's state refuses a change (over, aborted, only the stop
            left, a set-off pending, turning round), ``steps_ahead`` < 1, or the planner
            refuses it (:meth:`~cipm_core.gait.pattern.GaitPlanner.change`).
        InfeasibleStepError: The model or the robot cannot realise the new combination.
    """
    return _handled(walk, dataclasses.replace(change, dry_run=True))


def apply_change(walk: OnlineWalk, change: Change) -> ChangeOutcome:
    """Make ``change`` on the walk, from its next unplanned step; nothing changes if refused.

    Args:
        walk: The walk.
        change: The change (checked as :func:`check_change` checks it).

    Returns:
        What the walk plans with, from which step.

    Raises:
        ParameterError: As :func:`check_change`.
        InfeasibleStepError: As :func:`check_change`.
    """
    return _handled(walk, dataclasses.replace(change, dry_run=False))


def gait_keeping_step(walk: OnlineWalk, gait: GaitParameters) -> GaitParameters:
    """:meth:`OnlineWalk.gait_keeping_step <cipm_core.gait.online.OnlineWalk.gait_keeping_step>`.

    Args:
        walk: The walk.
        gait: The new walk parameters.

    Returns:
        The walk parameters to change to (velocity mode: with the walk's own step).
    """
    return walk.gait_keeping_step(gait)
