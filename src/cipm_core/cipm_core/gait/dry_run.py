"""Run-time changes of an online walk, tried first: would the planner take it, from which step?

A node that lets its users change a walk at run time (``ros2 param set``) must answer with the
truth: a change is accepted only if the planner will take it, and refused with the planner's
own reason otherwise. :func:`check_change` asks the walk's planner on a copy of its current
state (:meth:`GaitPlanner.copy <cipm_core.gait.pattern.GaitPlanner.copy>`, then
:meth:`~cipm_core.gait.pattern.GaitPlanner.change`): the check is the one the planner runs
when the change is made, and nothing of the walk changes. :func:`apply_change` then makes the
same change on the walk and says from which step it takes effect.

:func:`gait_keeping_step` is the gait a change of the walk parameters hands to a
velocity-mode walk: /cmd_vel sets its step (:meth:`OnlineWalk.command_velocity
<cipm_core.gait.online.OnlineWalk.command_velocity>`), so the speed and side speed it walks
at stay; only the other walk parameters change.

A velocity-mode set-off that /cmd_vel commanded and the planner has not planned yet sets off
with the command's walk parameters (a gait change made in between would be dropped, and a
model change never checked with it): until it is planned, within one step period, no change
is taken, and while a walk closes (a stop, or a reversal, which then sets off again) no gait
change is; the refusal says so.

Pure library code (no rclpy).
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass

from cipm_core.errors import ParameterError
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.online import MAX_SIDE_STEP_ACCELERATION, OnlineWalk
from cipm_core.gait.parameters import GaitParameters, ModelParameters
from cipm_core.gait.pattern import GaitPlanner
from cipm_core.gait.pendulum import PendulumModel
from cipm_core.robot.feasibility import RobotFeasibility


class Keep(enum.Enum):
    """The robot-true check a :class:`WalkChange` leaves as it is."""

    KEEP = "keep"


KEEP = Keep.KEEP

#: A velocity-mode walk's closing step index lies beyond this until a stop is asked for.
_ENDLESS = 2**40


@dataclass(frozen=True)
class WalkChange:
    """A run-time change of an online walk; None (or :data:`KEEP`): that part stays.

    Attributes:
        gait: New walk parameters.
        model: New pendulum model or its parameters.
        foot_rotation: New heel-strike and toe-off.
        feasibility: New robot-true check (None: the point-mass reach check only).
        steps_ahead: New planning horizon [step periods].
    """

    gait: GaitParameters | None = None
    model: PendulumModel | ModelParameters | None = None
    foot_rotation: FootRotationParameters | None = None
    feasibility: RobotFeasibility | None | Keep = KEEP
    steps_ahead: int | None = None

    @property
    def plans(self) -> bool:
        """Whether the change reaches the planner (anything but the horizon)."""
        return (
            self.gait is not None or self.model is not None or self.foot_rotation is not None
            or self.feasibility is not KEEP
        )


@dataclass(frozen=True)
class ChangeOutcome:
    """What the walk plans with after a change, and from which step.

    Attributes:
        from_step: The first step (chunk) planned with it.
        gait: Walk parameters from that step on.
        model: Pendulum model from that step on.
        foot_rotation: Heel-strike and toe-off from that step on.
        standing: A velocity-mode walk stands: ``from_step`` is a standing chunk, and the next
            set-off is the first step walked with the change.
    """

    from_step: int
    gait: GaitParameters
    model: PendulumModel
    foot_rotation: FootRotationParameters
    standing: bool


def gait_keeping_step(walk: OnlineWalk, gait: GaitParameters) -> GaitParameters:
    """The walk parameters a change hands to the walk: in velocity mode, with its own step.

    In velocity mode (``walk.continuous``) /cmd_vel sets the step: the result is ``gait`` with
    the speed and side speed the walk has (those of its next step, ``walk.planner.gait``: the
    commanded ones, or a ramp step towards them, and the ramp goes on), at ``gait``'s step
    period. A fixed walk's parameters set its step: ``gait`` is returned as it is.

    Args:
        walk: The walk.
        gait: The new walk parameters.

    Returns:
        The walk parameters to change to.

    Raises:
        ParameterError: The walk's side step is too wide for the new double support (the
            limit of :meth:`~cipm_core.gait.online.OnlineWalk.command_velocity`), or the step
            does not fit the new parameters.
    """
    if not walk.continuous:
        return gait
    current = walk.planner.gait
    length, side = current.step_length, current.lateral_step
    if gait.step_period != current.step_period:  # the same speeds over the new period
        scale = gait.step_period / current.step_period
        length, side = length * scale, side * scale
    limit = 0.5 * MAX_SIDE_STEP_ACCELERATION * gait.double_support_duration**2
    if abs(side) > limit + 1e-12:
        raise ParameterError(
            f"the walk's side step {side * 1e3:.1f} mm (cmd_vel linear.y "
            f"{side / gait.step_period:.4f} m/s) is wider than the {limit * 1e3:.1f} mm per step "
            f"a double support of {gait.double_support_duration:.3f} s allows: send a smaller "
            "linear.y first"
        )
    return dataclasses.replace(gait, step_length=length, lateral_step=side)


def _require_planning(walk: OnlineWalk) -> None:
    if walk.aborted:
        raise ParameterError(
            "the walk was aborted: nothing more is planned, so no change can take effect"
        )
    if walk.finished:
        raise ParameterError(
            f"the walk is over (its last chunk, step {walk.planner.next_step_index - 1}, is "
            "planned): nothing more is planned, so no change can take effect"
        )


def _require_no_set_off_pending(walk: OnlineWalk, change: WalkChange) -> None:
    """Refuse what a velocity-mode set-off commanded but not yet planned would drop.

    The planner sets off with the command's walk parameters, checked when the command came:
    a gait change made in between is dropped when it sets off, and a model, feet or check
    change is never checked together with that set-off. Standing, with a set-off coming,
    no change reaches the planner; closing a walk (a stop, or a reversal, which sets off
    again once it stands), no gait change does.
    """
    planner = walk.planner
    if not planner.continuous:
        return
    if planner.standing and planner.next_stance is not None and change.plans:
        raise ParameterError(
            f"a /cmd_vel set-off is pending (step {planner.next_step_index} sets off with the "
            "walk parameters of the command): the walk cannot change before it is planned, "
            "within one step period; set it again then"
        )
    closing = not planner.standing and planner.last_step_index < _ENDLESS
    if closing and change.gait is not None:
        raise ParameterError(
            f"the walk is closing (a /cmd_vel stop or reversal: step {planner.last_step_index}"
            " is its closing step), and a reversal sets off again with the walk parameters of "
            "its command: change the walk parameters once it stands or walks on"
        )


def _change(planner: GaitPlanner, change: WalkChange) -> None:
    """Make ``change`` on ``planner``; nothing changes if it is refused."""
    if not change.plans:
        return
    before = planner.feasibility
    if not isinstance(change.feasibility, Keep):
        planner.feasibility = change.feasibility
    try:
        planner.change(gait=change.gait, model=change.model, foot_rotation=change.foot_rotation)
    except Exception:
        planner.feasibility = before
        raise


def _outcome(planner: GaitPlanner) -> ChangeOutcome:
    return ChangeOutcome(
        from_step=planner.next_step_index,
        gait=planner.gait,
        model=planner.model,
        foot_rotation=planner.foot_rotation,
        standing=planner.continuous and planner.standing,
    )


def check_change(walk: OnlineWalk, change: WalkChange) -> ChangeOutcome:
    """Whether the walk would take ``change`` now, and from which step; nothing changes.

    The change is made on a copy of the walk's planner: the same checks as
    :func:`apply_change` (the model's reach, a reversal, the rotation windows, the template
    walk of the whole new combination, on the robot with a robot-true check), with the
    planner's own messages.

    Args:
        walk: The walk.
        change: The change.

    Returns:
        What the walk would plan with, from which step.

    Raises:
        ParameterError: The walk is over or aborted (nothing more is planned), a velocity-mode
            set-off is pending (no change, until it is planned) or the walk is closing (no
            gait change: a reversal sets off with its command's), ``steps_ahead`` < 1, or the
            planner refuses the change (:meth:`~cipm_core.gait.pattern.GaitPlanner.change`).
        InfeasibleStepError: The model or the robot cannot realise the new combination.
    """
    _require_planning(walk)
    _require_no_set_off_pending(walk, change)
    if change.steps_ahead is not None and change.steps_ahead < 1:
        raise ParameterError(f"steps_ahead {change.steps_ahead} must be >= 1")
    trial = walk.planner.copy()
    _change(trial, change)
    return _outcome(trial)


def apply_change(walk: OnlineWalk, change: WalkChange) -> ChangeOutcome:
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
    _require_planning(walk)
    _require_no_set_off_pending(walk, change)
    if change.steps_ahead is not None and change.steps_ahead < 1:
        raise ParameterError(f"steps_ahead {change.steps_ahead} must be >= 1")
    _change(walk.planner, change)
    if change.steps_ahead is not None:
        walk.steps_ahead = change.steps_ahead
    return _outcome(walk.planner)
