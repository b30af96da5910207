"""Online walking: keep a :class:`GaitPlanner` ahead of a clock and answer "where now?".

Pure library code for the planner node (no rclpy): :meth:`OnlineWalk.advance` plans the
chunks needed to stay ``steps_ahead`` step periods ahead of the given time and returns them
(to be published); :meth:`OnlineWalk.sample_at` returns the reference at a time from the
chunks kept; :meth:`OnlineWalk.command_velocity` turns a /cmd_vel request into the step
length of the next unplanned step, validated against the model's reach.

When a step already planned turns out infeasible downstream (the IK node rejects its chunk:
out of reach, beyond a joint limit) or at planning time, :meth:`OnlineWalk.reject` plans it
again from the state the walk had before it, with the first recovery not tried yet for that
step (:class:`Recovery`):

1. ``REPLANNED``: the step with the parameters (gait and model) of the step before it, which
   was feasible; a change that made the step infeasible (a /cmd_vel, a parameter) is undone;
2. ``STOPPING``: the step as the closing one (the feet come together, the walk ends at rest);
3. ``ABORTED``: nothing feasible is left (the first step, the closing step or the stop itself
   is infeasible, or the step already started): nothing more is planned; the walk ends where
   the last feasible chunk ends, and whoever runs it must be told.

Velocity mode (``OnlineWalk(..., continuous=True)``): the walk stands (standing chunks) until a
command asks it to walk, stops when the command goes to zero and sets off again on the next
one (:meth:`GaitPlanner.command <cipm_core.gait.pattern.GaitPlanner.command>`); it never
finishes on its own. A set-off found infeasible is cancelled: the robot goes on standing
(``STOPPING``).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections import deque
from dataclasses import dataclass

from cipm_core.errors import CipmError, InfeasibleStepError, ParameterError
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.limits import SPEED_RESOLUTION, largest_accepted
from cipm_core.gait.parameters import MIN_STEP_LENGTH, GaitParameters, ModelParameters
from cipm_core.gait.pattern import GaitPlanner, validate_reach
from cipm_core.gait.pendulum import PendulumModel
from cipm_core.gait.robot_check import ROBOT, FeasibilityChoice, resolve_feasibility
from cipm_core.gait.step_adjustment import move_landing
from cipm_core.gait.trajectory import Footstep, SupportPhase, WalkTrajectory
from cipm_core.gait.walk_state import (
    KEEP,
    RULES,
    Adjustment,
    Change,
    ChangeOutcome,
    Command,
    Decision,
    Effect,
    Rejection,
    Stop,
    Velocity,
    WalkState,
    refusal,
    state_of,
)
from cipm_core.types import FloatArray

#: Largest extra sideways acceleration a side step may ask of the double support that follows
#: a wide step, ``2 |delta| / T_dsp^2`` [m/s^2] (see command_velocity; measured).
MAX_SIDE_STEP_ACCELERATION = 0.4

#: Largest change of the forward speed from one step to the next [m/s]: a /cmd_vel change is
#: ramped over as many steps as it needs. Measured open loop at T = 0.6 s, 0.125 <-> 0.2 m/s:
#: one 0.075 m/s step topples LIPM; steps of 0.04 m/s walk but turn the robot (the feet slip:
#: LIPM -13 deg at the speed-up, -4 deg at the slow-down, CIPM 1.5 deg, at 200 solver
#: iterations); steps of 0.02 m/s turn no model (yaw within 0.3 deg of a constant-speed walk).
MAX_SPEED_CHANGE_PER_STEP = 0.02

#: Footsteps kept in :attr:`OnlineWalk.footsteps` (the latest ones): a velocity-mode walk
#: runs for hours, and its footstep plan must not grow with it.
KEPT_FOOTSTEPS = 256


@dataclass(frozen=True)
class ReferenceSample:
    """The reference at one sample time.

    Attributes:
        time: Sample time [s].
        com_position: Shape (3,) [m].
        zmp: Shape (3,) [m].
        support_phase: Support phase.
        step_index: Step (chunk) index.
    """

    time: float
    com_position: FloatArray
    zmp: FloatArray
    support_phase: SupportPhase
    step_index: int


class Recovery(enum.Enum):
    """What :meth:`OnlineWalk.reject` did with an infeasible step."""

    REPLANNED = "replanned with the previous step's parameters"
    STOPPING = "replanned as the closing step: the walk stops"
    ABORTED = "aborted: nothing more is planned"


@dataclass(frozen=True)
class RecoveryEvent:
    """One infeasible step and what the walk did about it.

    Attributes:
        step_index: The step (chunk) found infeasible.
        start_time: Time of the step's first sample [s].
        recovery: What was done.
        reason: Why the step was infeasible (the rejecting stage's message).
        message: One line for the log and the diagnostics: step, reason, recovery.
    """

    step_index: int
    start_time: float
    recovery: Recovery
    reason: str
    message: str


class OnlineWalk:
    """A walk planned incrementally against an external clock.

    Args:
        gait: Walk parameters.
        model: Pendulum model or its parameters.
        start_time: Time of the first sample [s].
        steps_ahead: Keep planned at least this many step periods beyond the clock.
        keep_chunks: How many past chunks to keep for :meth:`sample_at`.
        foot_rotation: Heel-strike and toe-off; flat feet if None.
        feasibility: The robot-true check of every gait and chunk (:class:`GaitPlanner`):
            the project's robot by default (ROBOT), none with POINT_MASS_ONLY.
        continuous: Velocity mode (module docstring): stand until a command, walk, stop,
            stand, walk again.

    Raises:
        ParameterError: Invalid parameters (including ``steps_ahead < 1``), or
            ``feasibility=ROBOT`` with no robot check registered (import
            :mod:`cipm_core.wholebody`).
        InfeasibleStepError: The model cannot realise the step, or the robot the gait.
    """

    def __init__(
        self,
        gait: GaitParameters,
        model: PendulumModel | ModelParameters,
        start_time: float,
        steps_ahead: int = 2,
        keep_chunks: int = 4,
        foot_rotation: FootRotationParameters | None = None,
        feasibility: FeasibilityChoice = ROBOT,
        continuous: bool = False,
    ) -> None:
        if steps_ahead < 1:
            raise ParameterError(f"steps_ahead {steps_ahead} must be >= 1")
        self.planner = GaitPlanner(
            gait, model, start_time, phase_history=16, foot_rotation=foot_rotation,
            feasibility=feasibility, continuous=continuous,
        )
        self.continuous = bool(continuous)
        self.command_outcome = ""  # what the last command_velocity did (for the log)
        self._last_command: tuple[float, float] | None = None
        self._target: GaitParameters | None = None  # a commanded speed not reached yet
        self.messages: list[str] = []  # what the speed ramp could not do (for the log)
        self.steps_ahead = steps_ahead
        self._chunks: deque[WalkTrajectory] = deque(maxlen=max(keep_chunks, steps_ahead + 2))
        self.footsteps: list[Footstep] = []  # the latest KEPT_FOOTSTEPS, in time order
        # step -> the planner before that step was planned, and the parameters it used
        self._before: dict[int, GaitPlanner] = {}
        self._used: dict[int, tuple[GaitParameters, PendulumModel]] = {}
        self._tried: dict[int, set[Recovery]] = {}
        self._keep_states = max(keep_chunks, steps_ahead + 2) + 1
        self.events: list[RecoveryEvent] = []
        self.aborted = False
        self.footstep_revision = 0  # changes whenever :attr:`footsteps` does
        # step -> its landing as the planner first chose it (before any step adjustment),
        # and where the commanded path puts that landing (odom = the plan frame at start)
        self.nominal_landings: dict[int, FloatArray] = {}
        self.path_landings: dict[int, FloatArray] = {}
        # side -> (step, path landing) of its latest landing: kept however long the robot
        # stands (standing chunks take step indices; path_landings keeps only recent steps)
        self._last_path_landing: dict[SupportPhase, tuple[int, FloatArray]] = {}
        self._start_feet = {s: self.planner.standing_foot(s)
                            for s in (SupportPhase.LEFT, SupportPhase.RIGHT)}
        self.adjustments = 0  # landings moved by :meth:`adjust_landing`

    @property
    def finished(self) -> bool:
        """Whether nothing more will be planned: every chunk including the stop, or aborted."""
        return self.planner.finished or self.aborted

    @property
    def planned_until(self) -> float:
        """Time of the first sample not yet planned [s]."""
        return self.planner.next_chunk_start_time

    @property
    def state(self) -> WalkState:
        """Where the walk is (:mod:`cipm_core.gait.walk_state`)."""
        return state_of(self.planner, self.aborted)

    def handle(self, command: Command, now: float = math.nan) -> Decision:
        """The one transition function: every command a running walk takes passes here.

        The rule of the pair (state, command) (:data:`~cipm_core.gait.walk_state.RULES`)
        says when the command takes effect or why it is refused; an accepted command is then
        checked whole, and refused with the check's reason if that fails. A refused command
        changes nothing.

        Args:
            command: The command.
            now: Current clock time [s] (rejections and adjustments need it).

        Returns:
            The decision: accepted or not, from which step, and a line for the log.
        """
        state = self.state
        rule = RULES[(state, command.kind)]
        if rule.effect is Effect.REFUSED:
            return refusal(command.kind, state, rule.text, ParameterError(rule.text))
        result: object = None
        try:
            if isinstance(command, Change):
                step, message, result = self._change(command)
            elif isinstance(command, Velocity):
                step, message, result = self._velocity(command)
            elif isinstance(command, Stop):
                step, message = self._stop()
            elif isinstance(command, Rejection):
                event = self._reject(command.step, now, command.reason)
                step, message, result = command.step, event.message, event
            else:
                result = self._adjust(command, now)
                step, message = command.step, f"step {command.step}: landing moved"
        except CipmError as error:
            return refusal(command.kind, state, str(error), error)
        if rule.effect is Effect.NOTHING:
            step = None
        effect = rule.effect if step is not None else Effect.NOTHING
        return Decision(command.kind, state, True, effect, step,
                        f"{command.kind.value} ({state.value}): {message}", None, result)

    def _change(self, command: Change) -> tuple[int | None, str, ChangeOutcome | None]:
        """Make a parameter change from the next unplanned step (checked whole first).

        A dry run makes it on a copy of the planner: the same checks, nothing changes.
        """
        if command.steps_ahead is not None and not command.steps_ahead >= 1:
            raise ParameterError(f"steps_ahead {command.steps_ahead} must be >= 1")
        gait = None if command.gait is None else self.gait_keeping_step(command.gait)
        planner = self.planner.copy() if command.dry_run else self.planner
        if command.plans:
            before = planner.feasibility
            if command.feasibility is not KEEP:
                planner.feasibility = resolve_feasibility(command.feasibility)
            try:  # change() is all or nothing; the robot check is put back if it refuses
                planner.change(gait=gait, model=command.model,
                               foot_rotation=command.foot_rotation)
            except CipmError:
                planner.feasibility = before
                raise
        outcome = ChangeOutcome(planner.next_step_index, planner.gait, planner.model,
                                planner.foot_rotation, planner.continuous and planner.standing)
        if not command.plans and command.steps_ahead is None:
            return None, "nothing to change", outcome  # the walk as it is
        if command.dry_run:
            return outcome.from_step, "would take effect", outcome
        if self._target is not None and gait is not None:
            target = self._target  # the commanded speeds, over the new step period
            scale = gait.step_period / target.step_period
            self._target = dataclasses.replace(
                gait, step_length=target.step_length * scale,
                lateral_step=target.lateral_step * scale)
        if command.steps_ahead is not None:
            self.steps_ahead = command.steps_ahead
        new = planner.gait
        return outcome.from_step, (
            f"from step {outcome.from_step}: model {planner.model.name}, step_length "
            f"{new.step_length:.4f} m, step_period {new.step_period} s, feet "
            f"{'flat' if planner.foot_rotation.flat else 'heel-toe'}"
        ), outcome

    def gait_keeping_step(self, gait: GaitParameters) -> GaitParameters:
        """The walk parameters a change hands to the walk: in velocity mode, with its own step.

        In velocity mode /cmd_vel sets the step: the result is ``gait`` with the speed and
        side speed of the walk's next step (the commanded ones, or a ramp step towards them,
        and the ramp goes on), at ``gait``'s step period. A fixed walk's parameters set its
        step: ``gait`` is returned as it is.

        Args:
            gait: The new walk parameters.

        Returns:
            The walk parameters to change to.

        Raises:
            ParameterError: The walk's side step is too wide for the new double support (the
                limit of :meth:`command_velocity`), or the step does not fit the new
                parameters.
        """
        if not self.continuous:
            return gait
        current = self.planner.gait
        length, side = current.step_length, current.lateral_step
        if gait.step_period != current.step_period:  # the same speeds over the new period
            scale = gait.step_period / current.step_period
            length, side = length * scale, side * scale
        limit = 0.5 * MAX_SIDE_STEP_ACCELERATION * gait.double_support_duration**2
        if abs(side) > limit + 1e-12:
            raise ParameterError(
                f"the walk's side step {side * 1e3:.1f} mm (cmd_vel linear.y "
                f"{side / gait.step_period:.4f} m/s) is wider than the {limit * 1e3:.1f} mm per "
                f"step a double support of {gait.double_support_duration:.3f} s allows: send a "
                "smaller linear.y first"
            )
        return dataclasses.replace(gait, step_length=length, lateral_step=side)

    def _stop(self) -> tuple[int | None, str]:
        planner = self.planner
        if self.continuous:
            outcome = planner.command(None)
            self._target = None
            self._last_command = (0.0, 0.0)
            if outcome == "standing":
                return None, "standing"
            return planner.last_step_index, f"step {planner.last_step_index} closes the walk"
        planner.request_stop()
        self._target = None
        return planner.last_step_index, f"step {planner.last_step_index} closes the walk"

    def advance(self, now: float) -> list[WalkTrajectory]:
        """Plan chunks until the plan reaches ``now + steps_ahead * step_period``.

        Args:
            now: Current clock time [s].

        Returns:
            The newly planned chunks, in time order (possibly none).
        """
        new: list[WalkTrajectory] = []
        while not self.finished and (
            self.planned_until <= now + self.steps_ahead * self.planner.gait.step_period
        ):
            self._ramp()
            i = self.planner.next_step_index
            self._before[i] = self.planner.copy()
            self._used[i] = (self.planner.gait, self.planner.model)
            self._before.pop(i - self._keep_states, None)
            self._used.pop(i - self._keep_states, None)
            try:
                chunk = self.planner.plan_next_chunk()
            except CipmError as error:  # the planner state is unchanged
                self.reject(i, now, str(error))
                new = [c for c in new if int(c.step_index[0]) < i]
                continue
            self._commit(chunk)
            new.append(chunk)
        return new

    def _commit(self, chunk: WalkTrajectory) -> None:
        """Keep a newly planned chunk, its footsteps and its nominal and path landings."""
        self._chunks.append(chunk)
        step = int(chunk.step_index[0])
        for footstep in chunk.footsteps:
            if footstep.index != step:
                continue
            left = footstep.side == SupportPhase.LEFT
            stance = SupportPhase.RIGHT if left else SupportPhase.LEFT
            before = self._before.get(step)
            path_stance = self.path_stance(step)
            self.nominal_landings[step] = footstep.position_in_world.copy()
            if before is not None and path_stance is not None:
                pivot = before.standing_foot(stance)
                self.path_landings[step] = path_stance + (footstep.position_in_world - pivot)
                self._last_path_landing[footstep.side] = (step, self.path_landings[step])
            for old in [k for k in self.nominal_landings if k < step - self._keep_states]:
                self.nominal_landings.pop(old, None)
                self.path_landings.pop(old, None)
        if chunk.footsteps:
            self.footsteps.extend(chunk.footsteps)
            del self.footsteps[:-KEPT_FOOTSTEPS]
            self.footstep_revision += 1

    def path_stance(self, step_index: int) -> FloatArray | None:
        """Where the commanded path puts the stance sole of a step (odom) [m], if known."""
        if step_index == 0:
            return self._path_start(SupportPhase.LEFT)
        if step_index - 1 in self.path_landings:
            return self.path_landings[step_index - 1]
        before = self._before.get(step_index)
        stance = before.next_stance if before is not None else None
        if stance is None:
            return None
        # Setting off after standing: the stance foot's last landing on the path.
        last = self._last_path_landing.get(stance)
        if last is not None and last[0] < step_index:
            return last[1].copy()
        return self._path_start(stance)

    def _path_start(self, side: SupportPhase) -> FloatArray:
        return self._start_feet[side].copy()

    def chunk_at(self, now: float) -> WalkTrajectory | None:
        """The kept chunk whose samples span ``now``, or None."""
        return next(
            (c for c in self._chunks if c.time[0] - 1e-9 <= now <= c.time[-1] + 1e-9), None
        )

    def stance_pivot(self, step_index: int) -> FloatArray | None:
        """The stance sole of a kept step, plan frame (3,) [m], or None if not kept."""
        before = self._before.get(step_index)
        stance = before.next_stance if before is not None else None
        if before is None or stance is None:
            return None
        return before.standing_foot(stance)

    def gait_of(self, step_index: int) -> GaitParameters | None:
        """The walk parameters a kept step was planned with, or None if not kept."""
        used = self._used.get(step_index)
        return used[0] if used is not None else None

    def gait_after(self, step_index: int) -> GaitParameters:
        """The walk parameters of the step after ``step_index`` (as planned now)."""
        after = self._before.get(step_index + 1)
        return after.gait if after is not None else self.planner.gait

    def chunk_of(self, step_index: int) -> WalkTrajectory | None:
        """The kept chunk of a step, or None."""
        return next((c for c in self._chunks if int(c.step_index[0]) == step_index), None)

    def adjust_landing(
        self, step_index: int, now: float, landing: FloatArray, *, dry_run: bool = False,
        touchdown: float | None = None,
    ) -> list[WalkTrajectory]:
        """Move a step's landing from ``now`` on, and plan the next step from it.

        The step's chunk is replaced by :func:`~cipm_core.gait.step_adjustment.move_landing`
        (unchanged before ``now``); every later chunk is dropped and the next one planned
        from the moved foot at once (so that an adjustment it cannot follow is refused with
        nothing changed); :meth:`advance` plans the rest as usual.

        Args:
            step_index: The step (its chunk must be kept, the swing not landed yet).
            now: Current time [s]; the swing foot's path changes after it.
            landing: New landing position, plan frame (3,) [m].
            dry_run: Only return the chunks (nothing changes): to check them downstream
                (the IK) before committing.
            touchdown: An earlier touchdown (step timing, flat feet), on the sample grid [s];
                None keeps the planned one. The step's chunk ends before it and every later
                step comes earlier.

        Returns:
            The replacement chunk, then the next step's chunk (to be published).

        Through :meth:`handle` (:class:`~cipm_core.gait.walk_state.Adjustment`).

        Raises:
            ParameterError: The state refuses adjustments, the step is not kept, or it is
                the closing chunk.
            InfeasibleStepError: The next step cannot be planned from the new landing
                (nothing changed).
        """
        decision = self.handle(Adjustment(step_index, landing, touchdown, dry_run), now)
        if not decision.accepted:
            assert decision.error is not None
            raise decision.error
        return decision.result  # type: ignore[return-value]

    def _adjust(self, command: Adjustment, now: float) -> list[WalkTrajectory]:
        """What :meth:`adjust_landing` does, once the state allows it."""
        step_index, landing, dry_run = command.step, command.landing, command.dry_run
        touchdown = command.touchdown
        chunk = self.chunk_of(step_index)
        if chunk is None:
            raise ParameterError(f"step {step_index} is not one of the kept chunks")
        moved = move_landing(chunk, landing, now, touchdown)
        own = next(f for f in moved.footsteps if f.index == step_index)
        after = self._before.get(step_index + 1)
        base = after.copy() if after is not None else self.planner.copy()
        if base.next_step_index != step_index + 1:
            raise ParameterError(f"step {step_index} is not the last one planned before")
        if len(moved) < len(chunk):
            base.land_early(moved, own.side, own.position_in_world)
        else:
            base.move_foot(own.side, own.position_in_world)
        trial = base.copy()
        # The commands given since ``after`` was taken that take effect at the next step (a
        # stop installed by a rejection, say) are in place before it is planned.
        trial.carry_commands_from(self.planner, up_to_step=trial.next_step_index)
        following = None if trial.finished else trial.plan_next_chunk()  # raises: unchanged
        if dry_run:
            return [moved] if following is None else [moved, following]
        nominal = self.nominal_landings.get(step_index)
        path = self.path_landings.get(step_index)
        trial.carry_commands_from(self.planner)  # the commands given since ``after`` was taken
        self._drop_from(step_index)
        self._chunks.append(moved)
        self.footsteps.extend(f for f in moved.footsteps if f.index >= step_index)
        if nominal is not None:
            self.nominal_landings[step_index] = nominal
        if path is not None:
            self.path_landings[step_index] = path
        out = [moved]
        if following is not None:
            self._before[step_index + 1] = base
            self._used[step_index + 1] = (base.gait, base.model)
            self._commit(following)
            out.append(following)
        self.planner = trial
        self.adjustments += 1
        self.footstep_revision += 1
        return out

    def _ramp(self) -> None:
        """Move the next step's speed towards the commanded one, by one ramp step at most."""
        target = self._target
        planner = self.planner
        if target is None:
            return
        if not planner.walking or planner.next_step_index > planner.last_step_index or (
            (target.step_length < 0.0) != (planner.gait.step_length < 0.0)
        ):
            self._target = None  # stopping, standing or reversing: command() has it
            return
        # The walk parameters in effect (a change since the command keeps its own) with the
        # commanded speeds, over the step period in effect.
        in_effect = planner.gait
        goal, side = target.step_length, target.lateral_step
        if in_effect.step_period != target.step_period:
            scale = in_effect.step_period / target.step_period
            goal, side = goal * scale, side * scale
        last = self._used.get(planner.next_step_index - 1)  # the last step planned
        current = last[0].step_length if last is not None else in_effect.step_length
        if last is not None and last[0].step_period != in_effect.step_period:
            current = last[0].step_length * in_effect.step_period / last[0].step_period
        most = MAX_SPEED_CHANGE_PER_STEP * in_effect.step_period
        step = current + max(-most, min(most, goal - current))
        reached = abs(step - goal) < 1e-12
        gait = dataclasses.replace(
            in_effect, step_length=goal if reached else step, lateral_step=side
        )
        if gait == planner.gait:  # this ramp step is in place already
            if reached:
                self._target = None
            return
        try:
            planner.change(gait=gait)
        except CipmError as error:
            self._target = None
            self._last_command = None
            self.messages.append(
                f"cmd_vel speed {target.speed:.4f} m/s not reached: the ramp step to "
                f"{gait.speed:.4f} m/s was refused ({error}); walking on at "
                f"{planner.gait.speed:.4f} m/s"
            )
            return
        if reached:
            self._target = None

    def reject(self, step_index: int, now: float, reason: str) -> RecoveryEvent:
        """Plan an infeasible step again with the next recovery (through :meth:`handle`).

        Args:
            step_index: The infeasible step.
            now: Current clock time [s]; a step that started before it cannot be replanned.
            reason: Why it is infeasible (for the event's message).

        Returns:
            What was done (also appended to :attr:`events`).
        """
        decision = self.handle(Rejection(step_index, reason), now)
        assert isinstance(decision.result, RecoveryEvent), decision
        return decision.result

    def _reject(self, step_index: int, now: float, reason: str) -> RecoveryEvent:
        """Plan an infeasible step again with the next recovery (see the module docstring).

        The chunks of that step and of every later one are dropped; :meth:`advance` plans
        them again (with the same sample times). The event is also appended to
        :attr:`events`.

        Args:
            step_index: The infeasible step.
            now: Current clock time [s]; a step that started before it cannot be replanned.
            reason: Why it is infeasible (for the event's message).

        Returns:
            What was done.
        """
        before = self._before.get(step_index)
        start = before.next_chunk_start_time if before is not None else math.nan
        tried = self._tried.setdefault(step_index, set())
        recovery = Recovery.ABORTED
        why_not = ""
        if self.aborted:
            why_not = "the walk was aborted already"
        elif before is None:
            why_not = f"step {step_index} is not one of the steps kept for replanning"
        elif start < now - 1e-9:
            why_not = f"it started at {start:.3f} s, before the current time {now:.3f} s"
        elif before.standing and Recovery.STOPPING not in tried:
            planner = before.copy()
            recovery = self._install(planner, None, stop=True, step=step_index)
            why_not = "it sets off from standing: the robot goes on standing"
        elif step_index == 0:
            why_not = "it is the first step: the walk cannot start"
        else:
            planner = before.copy()
            previous = self._used.get(step_index - 1)
            if (
                Recovery.REPLANNED not in tried
                and previous is not None
                and self._differ(previous, self._used[step_index])
            ):
                recovery = self._install(planner, previous, stop=False, step=step_index)
            if recovery is Recovery.ABORTED and Recovery.STOPPING not in tried:
                if step_index >= before.last_step_index + 1 or before.finished:
                    why_not = "the stop itself is infeasible"
                else:
                    planner = before.copy()
                    recovery = self._install(planner, previous, stop=True, step=step_index)
            if recovery is Recovery.ABORTED and not why_not:
                why_not = "no recovery is left for it"
        tried.add(recovery)
        if recovery is not Recovery.ABORTED:
            self._last_command = None  # the command was undone: sent again, it is retried
        if recovery is Recovery.ABORTED:
            self.aborted = True
            self._drop_from(step_index)
        what = recovery.value + (f" ({why_not})" if why_not else "")
        gait = self.planner.gait
        if recovery is Recovery.REPLANNED:
            what += f": step_length {gait.step_length:.4f} m, step_period {gait.step_period} s"
        event = RecoveryEvent(
            step_index=step_index,
            start_time=start,
            recovery=recovery,
            reason=reason,
            message=f"step {step_index} (from {start:.3f} s) is infeasible: {reason}; {what}",
        )
        self.events.append(event)
        return event

    @staticmethod
    def _differ(
        a: tuple[GaitParameters, PendulumModel], b: tuple[GaitParameters, PendulumModel]
    ) -> bool:
        return a[0] != b[0] or (a[1].name, a[1].size) != (b[1].name, b[1].size)

    def _install(
        self,
        planner: GaitPlanner,
        parameters: tuple[GaitParameters, PendulumModel] | None,
        *,
        stop: bool,
        step: int,
    ) -> Recovery:
        """Make ``planner`` (the state before ``step``) the walk's, with a recovery."""
        try:
            if parameters is not None:
                planner.change(gait=parameters[0], model=parameters[1])
            if stop:
                planner.request_stop()
        except CipmError:
            return Recovery.ABORTED
        self.planner = planner
        self._drop_from(step)
        return Recovery.STOPPING if stop else Recovery.REPLANNED

    def _drop_from(self, step: int) -> None:
        """Forget the chunks and footsteps of ``step`` and later (they are planned again)."""
        kept = [c for c in self._chunks if int(c.step_index[0]) < step]
        self._chunks.clear()
        self._chunks.extend(kept)
        self.footsteps = [f for f in self.footsteps if f.index < step]
        self.footstep_revision += 1
        for k in [k for k in self._before if k > step]:
            del self._before[k]
            self._used.pop(k, None)

    def sample_at(self, now: float) -> ReferenceSample | None:
        """Reference at the last sample at or before ``now``.

        Before the walk starts this is the first sample; after it ends, the last one.

        Args:
            now: Clock time [s].

        Returns:
            The sample, or None when nothing is planned or ``now`` lies in a chunk no longer
            kept.
        """
        if not self._chunks:
            return None
        first, last = self._chunks[0], self._chunks[-1]
        if now >= last.time[-1]:
            chunk, k = last, len(last) - 1
        elif now < first.time[0]:
            if first.time[0] > self.planner.start_time:
                return None
            chunk, k = first, 0
        else:
            chunk = next(c for c in self._chunks if c.time[0] <= now <= c.time[-1] + c.dt)
            k = min(int(math.floor((now - chunk.time[0]) / chunk.dt + 1e-9)), len(chunk) - 1)
        return ReferenceSample(
            time=float(chunk.time[k]),
            com_position=chunk.com_position[k].copy(),
            zmp=chunk.zmp_reference[k].copy(),
            support_phase=SupportPhase(int(chunk.support_phase[k])),
            step_index=int(chunk.step_index[k]),
        )

    def command_velocity(self, forward: float, lateral: float) -> GaitParameters:
        """Apply a velocity command from the next unplanned step on (through :meth:`handle`).

        See :meth:`_command_velocity`; a refused command raises its reason.

        Args:
            forward: Forward speed [m/s] (< 0 backward).
            lateral: Sideways speed, + to the left [m/s].

        Returns:
            The walk parameters now in effect for the next unplanned step (or to set off
            with).

        Raises:
            ParameterError: The state refuses it, or as :meth:`_command_velocity`.
            InfeasibleStepError: The model or the robot cannot realise the step.
        """
        decision = self.handle(Velocity(forward, lateral))
        if not decision.accepted:
            assert decision.error is not None
            raise decision.error
        return decision.result  # type: ignore[return-value]

    def _velocity(self, command: Velocity) -> tuple[int | None, str, GaitParameters]:
        try:
            gait = self._command_velocity(command.forward, command.lateral)
        except InfeasibleStepError as error:
            raise InfeasibleStepError(
                f"{error}; {self._fastest_note(command.forward, command.lateral)}"
            ) from None
        outcome = self.command_outcome
        planner = self.planner
        if outcome in ("unchanged", "standing"):
            return None, outcome, gait
        if outcome in ("setting off", "reversing"):
            step = planner.next_step_index if planner.standing else planner.last_step_index + 2
        elif outcome == "stopping":
            step = planner.last_step_index
        else:
            step = planner.next_step_index
        return step, (
            f"{outcome}: from step {step} step_length {gait.step_length:.4f} m, lateral_step "
            f"{gait.lateral_step:.4f} m"
        ), gait

    def _command_velocity(self, forward: float, lateral: float) -> GaitParameters:
        """Apply a velocity command from the next unplanned step on.

        The step length becomes ``forward * step_period`` (< 0: backward) and the side step
        ``lateral * step_period`` (:func:`cipm_core.gait.pattern.side_step_widening`). The
        double support after a wide step carries the extra ``2 |delta|`` sideways, so a side
        step is limited to ``|delta| <= MAX_SIDE_STEP_ACCELERATION * T_dsp^2 / 2`` (measured,
        open loop, every model: 5 mm per step walks and 10 mm topples at T_dsp = 0.16 s;
        2.8 mm walks and 4.8 mm topples at 0.12 s: 5.1 and 2.9 mm allowed); a faster request
        is refused, naming the limit. Side steps need a forward or backward speed (stepping
        in place is not implemented).

        A fixed walk (the experiment's) stops when ``forward`` is 0 (the next unplanned step
        closes it) and cannot reverse. In velocity mode (``continuous``) a nonzero command
        sets off from standing, a zero one (both speeds 0) closes the walk and stands, and
        one in the other direction closes the walk and sets off the other way
        (:meth:`GaitPlanner.command <cipm_core.gait.pattern.GaitPlanner.command>`);
        :attr:`command_outcome` says which.

        Args:
            forward: Forward speed [m/s] (< 0 backward).
            lateral: Sideways speed, + to the left [m/s].

        Returns:
            The walk parameters now in effect for the next unplanned step (or to set off
            with).

        Raises:
            ParameterError: Non-finite or too fast a sideways speed, a side step without a
                forward speed, a reversal of a fixed walk, or a step length the parameters
                do not allow.
            InfeasibleStepError: The model or the robot cannot realise the step.
        """
        if not (math.isfinite(forward) and math.isfinite(lateral)):
            raise ParameterError(f"cmd_vel ({forward}, {lateral}) m/s must be finite")
        gait = self.planner.gait
        if (forward, lateral) == self._last_command:
            self.command_outcome = "unchanged"  # a teleop stream repeats its command
            return gait
        if forward == 0.0 and (lateral == 0.0 or not self.continuous):
            if self.continuous:
                self.command_outcome = self.planner.command(None)
            else:
                self.planner.request_stop()
                self.command_outcome = "stopping"
            self._last_command = (forward, lateral)
            return gait
        new = self._velocity_gait(forward, lateral)
        if self.continuous:
            self.command_outcome = self.planner.command(new)
        else:
            self.planner.set_gait(new)  # checked whole first: refused with nothing changed
            self.command_outcome = "changed"
        self._target = None
        if self.command_outcome == "changed":
            # A speed change is ramped, MAX_SPEED_CHANGE_PER_STEP per step, from the last
            # step planned (the new gait was checked whole; each ramp step is checked too).
            self._target = new
            self._ramp()
        self._last_command = (forward, lateral)
        return new

    def _velocity_gait(self, forward: float, lateral: float) -> GaitParameters:
        """The step of a nonzero velocity command, within the side-step and reach limits."""
        gait = self.planner.gait
        if forward == 0.0:
            raise ParameterError(
                f"cmd_vel linear.y {lateral} m/s with linear.x 0: side steps need a forward or "
                "backward speed (stepping in place is not implemented); send linear.x != 0"
            )
        side = lateral * gait.step_period
        limit = 0.5 * MAX_SIDE_STEP_ACCELERATION * gait.double_support_duration**2
        if abs(side) > limit + 1e-12:
            raise ParameterError(
                f"cmd_vel linear.y {lateral} m/s asks for {side * 1e3:.1f} mm per step; at most "
                f"{limit * 1e3:.1f} mm per step ({limit / gait.step_period:.4f} m/s at T = "
                f"{gait.step_period} s, double support {gait.double_support_duration:.3f} s) is "
                "allowed: wider side steps toppled every model in simulation"
            )
        new = dataclasses.replace(gait, step_length=forward * gait.step_period,
                                  lateral_step=side)
        validate_reach(self.planner.model, new)
        return new

    def _speed_accepted(self, forward: float, lateral: float) -> bool:
        """Whether the walk would take the velocity command now (tried on a copy)."""
        try:
            new = self._velocity_gait(forward, lateral)
            planner = self.planner.copy()
            if self.continuous:
                planner.command(new)
            else:
                planner.set_gait(new)
        except CipmError:
            return False
        return True

    def fastest_speed(self, forward: float, lateral: float) -> float | None:
        """The fastest speed in the direction of ``forward`` the walk accepts now [m/s].

        The largest ``|linear.x|`` up to ``|forward|``, with the same ``lateral``, on a
        :data:`SPEED_RESOLUTION` grid, that the walk's own checks (side step, reach, the robot
        check of the new gait) accept from the walk's current state; found by bisection from
        the speed in effect. Nothing changes.

        Args:
            forward: The requested forward speed [m/s], nonzero.
            lateral: The requested sideways speed [m/s].

        Returns:
            The speed, >= 0 (the direction is that of ``forward``), or None if not even
            :data:`SPEED_RESOLUTION` is accepted.
        """
        sign = 1.0 if forward > 0.0 else -1.0
        gait = self.planner.gait
        return largest_accepted(
            lambda speed: self._speed_accepted(sign * speed, lateral),
            min(abs(gait.speed), abs(forward)),  # the speed in effect, either way round
            abs(forward),
            SPEED_RESOLUTION,
            minimum=MIN_STEP_LENGTH / gait.step_period,  # shorter steps are refused as such
        )

    def _fastest_note(self, forward: float, lateral: float) -> str:
        if forward == 0.0:
            return "no forward speed was asked for"
        speed = self.fastest_speed(forward, lateral)
        what = "linear.x" if forward > 0.0 else "backward linear.x"
        if speed is None:
            return (f"no {what} with linear.y {lateral} m/s is accepted now (none down to "
                    f"{SPEED_RESOLUTION} m/s)")
        return (f"the fastest {what} accepted now is {math.copysign(speed, forward):.3f} m/s "
                f"(with linear.y {lateral} m/s; checked to {SPEED_RESOLUTION} m/s)")
