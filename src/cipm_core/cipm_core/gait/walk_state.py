"""The online walk as one state machine: its states, its commands and the rule of each pair.

An :class:`~cipm_core.gait.online.OnlineWalk` is in exactly one :class:`WalkState`, read off
its planner by :func:`state_of`. Every command a running walk takes (a parameter change, a
velocity command, a stop, a downstream rejection of a planned step, a step adjustment from
the measured state) passes through :meth:`OnlineWalk.handle
<cipm_core.gait.online.OnlineWalk.handle>`, which looks the pair (state, command) up in
:data:`RULES`: the rule says from which step the command takes effect, or why it is refused.
A command the rule accepts is then checked whole (the model's reach, the template walk, the
robot check); if that check fails it is refused too, with the check's reason, and nothing
changes. The answer is a :class:`Decision`: accepted or not, the step it takes effect at, and
one line for the log (and for a ROS parameter service's ``reason``).

States (a fixed walk, ``continuous=False``: STARTING -> WALKING -> CLOSING -> ENDING -> STOPPED;
velocity mode adds STANDING, SETTING_OFF, STOPPING and REVERSING; ABORTED ends either):

* STARTING: a fixed walk before its first step is planned.
* STANDING: velocity mode, standing (standing chunks), no set-off pending.
* SETTING_OFF: velocity mode, standing with a set-off pending (planned after the standing
  chunk in progress).
* WALKING: steps are planned and the next unplanned step is an ordinary one.
* CLOSING: the next unplanned step is the closing one (the feet come together).
* ENDING: a fixed walk whose closing step is planned: only the stop to rest is left.
* STOPPING: velocity mode, the closing step planned: the walk comes to rest, then stands.
* REVERSING: velocity mode, closing with a set-off in the other direction pending.
* STOPPED: a fixed walk planned to its end at rest.
* ABORTED: nothing feasible was left; nothing more is planned.

The table of states x commands is in ``docs/state-machine.md``; a test checks it against
:data:`RULES`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from cipm_core.errors import CipmError
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.parameters import GaitParameters, ModelParameters
from cipm_core.gait.pattern import GaitPlanner
from cipm_core.gait.pendulum import FloatArray, PendulumModel


class WalkState(enum.Enum):
    """Where an online walk is (module docstring)."""

    STARTING = "starting"
    STANDING = "standing"
    SETTING_OFF = "setting off"
    WALKING = "walking"
    CLOSING = "closing"
    ENDING = "ending"
    STOPPING = "stopping"
    REVERSING = "reversing"
    STOPPED = "stopped"
    ABORTED = "aborted"


class CommandKind(enum.Enum):
    """The kinds of command an online walk takes."""

    CHANGE = "parameter change"
    VELOCITY = "velocity command"
    STOP = "stop"
    REJECTION = "step rejected downstream"
    ADJUSTMENT = "step adjustment"


class Effect(enum.Enum):
    """When an accepted command takes effect."""

    NEXT_STEP = "from the next unplanned step"
    SET_OFF = "at the next set-off"
    CLOSING_STEP = "the next unplanned step closes the walk"
    THIS_STEP = "on the named step, from now on"
    NOTHING = "accepted: nothing to change"
    REFUSED = "refused"


@dataclass(frozen=True)
class Rule:
    """What a command does in a state.

    Attributes:
        effect: When it takes effect (or that it is refused).
        text: The rule in words (the docs' table cell; a refusal's reason).
    """

    effect: Effect
    text: str


_OVER = "the walk is over (planned to its end at rest): start a new walk"
_ABORTED = "the walk was aborted (nothing feasible was left): start a new walk"
_ENDING = ("the closing step is planned: only the stop to rest is left, which no change, "
           "velocity command or adjustment can alter")

#: The rule of every (state, command) pair.
RULES: dict[tuple[WalkState, CommandKind], Rule] = {
    # A fixed walk before its first step.
    (WalkState.STARTING, CommandKind.CHANGE): Rule(
        Effect.NEXT_STEP, "from step 0 (the set-off)"),
    (WalkState.STARTING, CommandKind.VELOCITY): Rule(
        Effect.NEXT_STEP, "step length from step 0; 0 m/s closes the walk at step 1"),
    (WalkState.STARTING, CommandKind.STOP): Rule(
        Effect.CLOSING_STEP, "step 1 closes the walk (a walk has at least two steps)"),
    (WalkState.STARTING, CommandKind.REJECTION): Rule(
        Effect.THIS_STEP, "step 0 cannot be planned: the walk cannot start and aborts"),
    (WalkState.STARTING, CommandKind.ADJUSTMENT): Rule(
        Effect.REFUSED, "nothing is planned yet: there is no landing to move"),
    # Velocity mode, standing.
    (WalkState.STANDING, CommandKind.CHANGE): Rule(
        Effect.NEXT_STEP, "from the next standing chunk and the next set-off"),
    (WalkState.STANDING, CommandKind.VELOCITY): Rule(
        Effect.SET_OFF, "sets off after the standing chunk in progress; 0 m/s: nothing to do"),
    (WalkState.STANDING, CommandKind.STOP): Rule(Effect.NOTHING, "standing already"),
    (WalkState.STANDING, CommandKind.REJECTION): Rule(
        Effect.THIS_STEP, "a standing chunk cannot be replanned: the walk aborts"),
    (WalkState.STANDING, CommandKind.ADJUSTMENT): Rule(
        Effect.REFUSED, "standing: there is no landing to move"),
    (WalkState.SETTING_OFF, CommandKind.CHANGE): Rule(
        Effect.REFUSED, "a set-off is pending (within one step period): change the "
        "parameters once the walk is under way, or while standing"),
    (WalkState.SETTING_OFF, CommandKind.VELOCITY): Rule(
        Effect.SET_OFF, "replaces the pending set-off; 0 m/s cancels it"),
    (WalkState.SETTING_OFF, CommandKind.STOP): Rule(
        Effect.SET_OFF, "cancels the pending set-off: the robot goes on standing"),
    (WalkState.SETTING_OFF, CommandKind.REJECTION): Rule(
        Effect.THIS_STEP, "a set-off found infeasible is cancelled: the robot goes on standing"),
    (WalkState.SETTING_OFF, CommandKind.ADJUSTMENT): Rule(
        Effect.REFUSED, "standing: there is no landing to move"),
    # Walking.
    (WalkState.WALKING, CommandKind.CHANGE): Rule(
        Effect.NEXT_STEP, "from the next unplanned step (num_steps never closes the walk "
        "before it); a reversal is refused: stop first"),
    (WalkState.WALKING, CommandKind.VELOCITY): Rule(
        Effect.NEXT_STEP, "from the next unplanned step, ramped 0.02 m/s per step; 0 m/s "
        "closes the walk; the other direction closes it and sets off again (velocity mode) "
        "or is refused (fixed walk)"),
    (WalkState.WALKING, CommandKind.STOP): Rule(
        Effect.CLOSING_STEP, "the next unplanned step closes the walk"),
    (WalkState.WALKING, CommandKind.REJECTION): Rule(
        Effect.THIS_STEP, "the step is planned again: with the previous step's parameters, "
        "else as the closing step, else the walk aborts"),
    (WalkState.WALKING, CommandKind.ADJUSTMENT): Rule(
        Effect.THIS_STEP, "the step's landing moves from now on; the next step is planned "
        "from it"),
    (WalkState.CLOSING, CommandKind.CHANGE): Rule(
        Effect.NEXT_STEP, "from the closing step (a larger num_steps walks on)"),
    (WalkState.CLOSING, CommandKind.VELOCITY): Rule(
        Effect.NEXT_STEP, "a nonzero speed cancels a stop not yet planned (velocity mode) or "
        "sets the closing step's length; 0 m/s: closing already"),
    (WalkState.CLOSING, CommandKind.STOP): Rule(Effect.NOTHING, "closing already"),
    (WalkState.CLOSING, CommandKind.REJECTION): Rule(
        Effect.THIS_STEP, "the step is planned again (as for walking)"),
    (WalkState.CLOSING, CommandKind.ADJUSTMENT): Rule(
        Effect.THIS_STEP, "the step's landing moves from now on"),
    # After the closing step.
    (WalkState.ENDING, CommandKind.CHANGE): Rule(Effect.REFUSED, _ENDING),
    (WalkState.ENDING, CommandKind.VELOCITY): Rule(Effect.REFUSED, _ENDING),
    (WalkState.ENDING, CommandKind.STOP): Rule(Effect.NOTHING, "stopping already"),
    (WalkState.ENDING, CommandKind.REJECTION): Rule(
        Effect.THIS_STEP, "the step is planned again (as for walking); the stop itself "
        "cannot be: the walk aborts"),
    (WalkState.ENDING, CommandKind.ADJUSTMENT): Rule(
        Effect.THIS_STEP, "a landing of a step before the closing one moves from now on"),
    (WalkState.STOPPING, CommandKind.CHANGE): Rule(
        Effect.NEXT_STEP, "from the stop to rest, the standing chunks and the next set-off"),
    (WalkState.STOPPING, CommandKind.VELOCITY): Rule(
        Effect.SET_OFF, "sets off again after the stop; 0 m/s: stopping already"),
    (WalkState.STOPPING, CommandKind.STOP): Rule(Effect.NOTHING, "stopping already"),
    (WalkState.STOPPING, CommandKind.REJECTION): Rule(
        Effect.THIS_STEP, "the step is planned again (as for walking)"),
    (WalkState.STOPPING, CommandKind.ADJUSTMENT): Rule(
        Effect.THIS_STEP, "a landing of a step before the closing one moves from now on"),
    (WalkState.REVERSING, CommandKind.CHANGE): Rule(
        Effect.REFUSED, "the walk is turning round (closing, then setting off the other "
        "way): change the parameters once it walks again"),
    (WalkState.REVERSING, CommandKind.VELOCITY): Rule(
        Effect.SET_OFF, "replaces the pending set-off; 0 m/s cancels it"),
    (WalkState.REVERSING, CommandKind.STOP): Rule(
        Effect.SET_OFF, "cancels the pending set-off: the walk closes and stands"),
    (WalkState.REVERSING, CommandKind.REJECTION): Rule(
        Effect.THIS_STEP, "the step is planned again (as for walking)"),
    (WalkState.REVERSING, CommandKind.ADJUSTMENT): Rule(
        Effect.THIS_STEP, "the step's landing moves from now on"),
    # The end.
    (WalkState.STOPPED, CommandKind.CHANGE): Rule(Effect.REFUSED, _OVER),
    (WalkState.STOPPED, CommandKind.VELOCITY): Rule(Effect.REFUSED, _OVER),
    (WalkState.STOPPED, CommandKind.STOP): Rule(Effect.NOTHING, "stopped already"),
    (WalkState.STOPPED, CommandKind.REJECTION): Rule(
        Effect.THIS_STEP, "the step is planned again if it has not started, else the walk "
        "aborts"),
    (WalkState.STOPPED, CommandKind.ADJUSTMENT): Rule(Effect.REFUSED, _OVER),
    (WalkState.ABORTED, CommandKind.CHANGE): Rule(Effect.REFUSED, _ABORTED),
    (WalkState.ABORTED, CommandKind.VELOCITY): Rule(Effect.REFUSED, _ABORTED),
    (WalkState.ABORTED, CommandKind.STOP): Rule(Effect.NOTHING, "aborted already"),
    (WalkState.ABORTED, CommandKind.REJECTION): Rule(
        Effect.NOTHING, "aborted already: reported, nothing more is planned"),
    (WalkState.ABORTED, CommandKind.ADJUSTMENT): Rule(Effect.REFUSED, _ABORTED),
}

#: The states a fixed walk (``continuous=False``) and a velocity-mode walk can be in.
FIXED_WALK_STATES = (WalkState.STARTING, WalkState.WALKING, WalkState.CLOSING,
                     WalkState.ENDING, WalkState.STOPPED, WalkState.ABORTED)
VELOCITY_MODE_STATES = (WalkState.STANDING, WalkState.SETTING_OFF, WalkState.WALKING,
                        WalkState.CLOSING, WalkState.STOPPING, WalkState.REVERSING,
                        WalkState.ABORTED)


class _Keep(enum.Enum):
    KEEP = "keep"


#: "Leave the robot check as it is" (:class:`Change`'s default).
KEEP = _Keep.KEEP


@dataclass(frozen=True)
class Change:
    """New walk parameters, model, feet or robot check (None / KEEP: unchanged).

    Attributes:
        gait: The new walk parameters.
        model: The new model or its parameters.
        foot_rotation: The new heel-strike and toe-off (zero angles: flat feet).
        feasibility: The new robot-true check (:mod:`cipm_core.gait.robot_check`: ROBOT, a
            check of the caller's, or POINT_MASS_ONLY), or KEEP.
        steps_ahead: The new planning horizon [step periods], or None.
        dry_run: Only check it (on a copy of the planner): nothing changes.
    """

    gait: GaitParameters | None = None
    model: PendulumModel | ModelParameters | None = None
    foot_rotation: FootRotationParameters | None = None
    feasibility: object = KEEP
    steps_ahead: int | None = None
    dry_run: bool = False
    kind = CommandKind.CHANGE

    @property
    def plans(self) -> bool:
        """Whether the change reaches the planner (anything but the horizon)."""
        return (self.gait is not None or self.model is not None
                or self.foot_rotation is not None or self.feasibility is not KEEP)


@dataclass(frozen=True)
class ChangeOutcome:
    """What the walk plans with after a parameter change, and from which step.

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


@dataclass(frozen=True)
class Velocity:
    """A velocity command (/cmd_vel).

    Attributes:
        forward: Forward speed [m/s] (< 0 backward).
        lateral: Sideways speed, + to the left [m/s].
    """

    forward: float
    lateral: float = 0.0
    kind = CommandKind.VELOCITY


@dataclass(frozen=True)
class Stop:
    """Close the walk at the next unplanned step (velocity mode: then stand)."""

    kind = CommandKind.STOP


@dataclass(frozen=True)
class Rejection:
    """A planned step found infeasible downstream (the IK, or planning itself).

    Attributes:
        step: The step (chunk) index.
        reason: The rejecting stage's message.
    """

    step: int
    reason: str
    kind = CommandKind.REJECTION


@dataclass(frozen=True, eq=False)
class Adjustment:
    """Move a planned step's landing from now on (step adjustment from the measured state).

    Attributes:
        step: The step (its chunk kept, the swing not landed yet).
        landing: New landing, plan frame (3,) [m].
        touchdown: An earlier touchdown on the sample grid [s] (step timing), or None.
        dry_run: Only compute the chunks; nothing changes.
    """

    step: int
    landing: FloatArray = field(repr=False)
    touchdown: float | None = None
    dry_run: bool = False
    kind = CommandKind.ADJUSTMENT


Command = Change | Velocity | Stop | Rejection | Adjustment


@dataclass(frozen=True)
class Decision:
    """The answer to one command.

    Attributes:
        command: What was asked.
        state: The walk's state when it was asked.
        accepted: Whether it takes effect.
        effect: When (REFUSED if not accepted).
        step: The step it takes effect at (None: refused, or nothing to change).
        message: One line for the log and a parameter service's reason.
        error: The check that refused it, if one did (re-raised by the walk's
            exception-raising methods).
        result: What the command produced (the chunks of an adjustment, the recovery event
            of a rejection), if anything.
    """

    command: CommandKind
    state: WalkState
    accepted: bool
    effect: Effect
    step: int | None
    message: str
    error: CipmError | None = None
    result: object = None


def state_of(planner: GaitPlanner, aborted: bool) -> WalkState:
    """The state of a walk whose planner is ``planner`` (module docstring).

    Args:
        planner: The walk's planner.
        aborted: Whether the walk was aborted.

    Returns:
        The state.
    """
    if aborted:
        return WalkState.ABORTED
    nxt, last = planner.next_step_index, planner.last_step_index
    if not planner.continuous:
        if planner.finished:
            return WalkState.STOPPED
        if nxt > last:
            return WalkState.ENDING
        if nxt == last:
            return WalkState.CLOSING
        return WalkState.STARTING if nxt == 0 else WalkState.WALKING
    if planner.standing:
        return WalkState.SETTING_OFF if planner.start_pending else WalkState.STANDING
    if planner.start_pending:
        return WalkState.REVERSING
    if nxt > last:
        return WalkState.STOPPING
    if nxt == last or planner.stop_requested:
        return WalkState.CLOSING
    return WalkState.WALKING


def refusal(command: CommandKind, state: WalkState, why: str,
            error: CipmError | None = None) -> Decision:
    """A refused command's decision, its message naming the command, the state and why."""
    return Decision(command, state, False, Effect.REFUSED, None,
                    f"{command.value} refused ({state.value}): {why}", error)

