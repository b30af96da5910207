"""Online walking: keep a :class:`GaitPlanner` ahead of a clock and answer "where now?".

Pure library code for the planner node (no rclpy): :meth:`OnlineWalk.advance` plans the
chunks needed to stay ``steps_ahead`` step periods ahead of the given time and returns them
(to be published); :meth:`OnlineWalk.sample_at` returns the reference at a time from the
chunks kept; :meth:`OnlineWalk.command_velocity` turns a /cmd_vel request into the step
length of the next unplanned step, validated against the model's reach.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass

from cipm_core.errors import ParameterError
from cipm_core.gait.parameters import GaitParameters, ModelParameters
from cipm_core.gait.pattern import GaitPlanner, validate_reach
from cipm_core.gait.pendulum import FloatArray, PendulumModel
from cipm_core.gait.trajectory import Footstep, SupportPhase, WalkTrajectory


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


class OnlineWalk:
    """A walk planned incrementally against an external clock.

    Args:
        gait: Walk parameters.
        model: Pendulum model or its parameters.
        start_time: Time of the first sample [s].
        steps_ahead: Keep planned at least this many step periods beyond the clock.
        keep_chunks: How many past chunks to keep for :meth:`sample_at`.

    Raises:
        ParameterError: Invalid parameters (including ``steps_ahead < 1``).
        InfeasibleStepError: The model cannot realise the step.
    """

    def __init__(
        self,
        gait: GaitParameters,
        model: PendulumModel | ModelParameters,
        start_time: float,
        steps_ahead: int = 2,
        keep_chunks: int = 4,
    ) -> None:
        if steps_ahead < 1:
            raise ParameterError(f"steps_ahead {steps_ahead} must be >= 1")
        self.planner = GaitPlanner(gait, model, start_time, phase_history=16)
        self.steps_ahead = steps_ahead
        self._chunks: deque[WalkTrajectory] = deque(maxlen=max(keep_chunks, steps_ahead + 2))
        self.footsteps: list[Footstep] = []

    @property
    def finished(self) -> bool:
        """Whether every chunk, including the stop, has been planned."""
        return self.planner.finished

    @property
    def planned_until(self) -> float:
        """Time of the first sample not yet planned [s]."""
        return self.planner.next_chunk_start_time

    def advance(self, now: float) -> list[WalkTrajectory]:
        """Plan chunks until the plan reaches ``now + steps_ahead * step_period``.

        Args:
            now: Current clock time [s].

        Returns:
            The newly planned chunks, in time order (possibly none).
        """
        new: list[WalkTrajectory] = []
        horizon = now + self.steps_ahead * self.planner.gait.step_period
        while not self.planner.finished and self.planned_until <= horizon:
            chunk = self.planner.plan_next_chunk()
            self._chunks.append(chunk)
            self.footsteps.extend(chunk.footsteps)
            new.append(chunk)
        return new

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
        """Apply a velocity command from the next unplanned step on.

        The step length becomes ``forward * step_period``; a zero forward speed stops the walk
        (the next unplanned step closes it).

        Args:
            forward: Forward speed [m/s], >= 0.
            lateral: Sideways speed [m/s]; must be 0 (sideways steps are not implemented).

        Returns:
            The walk parameters now in effect for the next unplanned step.

        Raises:
            ParameterError: Negative, non-finite or sideways speed, or a step length the
                parameters do not allow.
            InfeasibleStepError: The model cannot realise the step (out of reach).
        """
        if not (math.isfinite(forward) and math.isfinite(lateral)):
            raise ParameterError(f"cmd_vel ({forward}, {lateral}) m/s must be finite")
        if lateral != 0.0:
            raise ParameterError(
                f"cmd_vel linear.y {lateral} m/s: sideways walking is not implemented; "
                "only linear.y = 0 is allowed"
            )
        if forward < 0.0:
            raise ParameterError(f"cmd_vel linear.x {forward} m/s: only forward walking (>= 0)")
        gait = self.planner.gait
        if forward == 0.0:
            self.planner.request_stop()
            return gait
        new = dataclasses.replace(gait, step_length=forward * gait.step_period)
        validate_reach(self.planner.model, new)  # raises before anything changes
        self.planner.set_gait(new)
        return new
