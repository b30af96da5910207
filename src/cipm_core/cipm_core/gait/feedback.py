"""The closed loop around an online walk: measured state in, moved footsteps out.

:class:`FeedbackLoop` is what the planner node and the offline closed-loop runner
(:mod:`cipm_tools.closed_loop`) both call: :meth:`FeedbackLoop.observe` on every state
sample (the COM relative to the stance sole, the stance sole's pose in odom, from the
estimator or ground truth), :meth:`FeedbackLoop.control` every control period. In single
support the loop looks at the state through the :class:`~cipm_core.gait.step_adjustment.
StepAdjuster`; when it says the landing should move, the walk replans
(:meth:`~cipm_core.gait.online.OnlineWalk.adjust_landing`) and the new chunks come back to be
published (the current step's from now on, the next step's whole).

Bad input never moves a footstep: a sample that is not finite, has the COM further from the
stance sole than ``max_com_distance`` or moving faster than ``max_com_speed``, comes from the
other foot than the plan's stance, or is older than ``max_state_age`` at a control tick,
puts the loop in *fallback* (the nominal plan goes on, :attr:`FeedbackLoop.fallback` says
why) until ``velocity_window`` of sane samples is in again.

Pure library code: time and measurements are passed in.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from cipm_core.errors import CipmError, ParameterError
from cipm_core.gait.online import OnlineWalk
from cipm_core.gait.step_adjustment import (
    MeasuredState,
    StepAdjuster,
    StepAdjustmentSettings,
)
from cipm_core.gait.trajectory import SupportPhase, WalkTrajectory
from cipm_core.robot.support import SoleGeometry
from cipm_core.types import FloatArray
from cipm_core.validation import real

#: Where the loop's state comes from: ``estimator`` (joint encoders + pelvis IMU through
#: :class:`~cipm_core.robot.estimation.StateEstimator`, what a robot has) or ``ground_truth``
#: (the simulator's pose, the opt-in source).
StateSource = Literal["estimator", "ground_truth"]
STATE_SOURCES: tuple[StateSource, ...] = get_args(StateSource)


@dataclass(frozen=True)
class FeedbackSettings:
    """Settings of the closed loop.

    Attributes:
        control_period: Time between two looks at the state [s].
        velocity_window: The COM velocity is the mean over this window [s] (the
            sample-to-sample difference is noisy at contact events).
        max_state_age: A state sample older than this at a control tick is stale [s].
        max_com_speed: A COM faster than this is not physical: fallback [m/s].
        max_com_distance: A COM further from the stance sole than this is not physical
            (beyond the leg): fallback [m].
        adjustment: Thresholds, gains and limits of the step adjustment.
    """

    control_period: float = field(default=0.01, metadata={"range": (0.001, 1.0)})  # [s]
    velocity_window: float = field(default=0.02, metadata={"range": (0.002, 0.5)})  # [s]
    max_state_age: float = field(default=0.05, metadata={"range": (0.001, 5.0)})  # [s]
    max_com_speed: float = field(default=1.5, metadata={"range": (0.1, 20.0)})  # [m/s]
    max_com_distance: float = field(default=0.3, metadata={"range": (0.05, 2.0)})  # [m]
    adjustment: StepAdjustmentSettings = field(default_factory=StepAdjustmentSettings)

    def __post_init__(self) -> None:
        for name in ("control_period", "velocity_window", "max_state_age", "max_com_speed",
                     "max_com_distance"):
            value = real(name, getattr(self, name))
            if not value > 0.0:
                raise ParameterError(f"{name} {value} must be finite and > 0")


@dataclass(frozen=True)
class AdjustmentRecord:
    """One landing moved.

    Attributes:
        time: When [s].
        step_index: The step whose landing moved.
        landing: The new landing, plan frame (3,) [m].
        change: New minus previous landing (2,) [m].
        capture: The capture part of the wanted change (2,) [m].
        path: The path part of the wanted change (2,) [m].
        clamped: The step limits cut the wanted change.
        touchdown: The earlier touchdown (step timing) [s]; None: as planned.
    """

    time: float
    step_index: int
    landing: FloatArray
    change: FloatArray
    capture: FloatArray
    path: FloatArray
    clamped: bool
    touchdown: float | None = None


@dataclass(frozen=True)
class _Sample:
    time: float
    stance: SupportPhase
    com: FloatArray  # COM - stance sole, world-aligned (3,) [m]
    sole: FloatArray  # stance sole in odom (3,) [m]
    yaw: float  # stance sole yaw [rad]


#: ``check(chunks)`` raises a :class:`CipmError` when a stage downstream (the IK) cannot do
#: the replanned chunks; the loop then tries a smaller change.
ChunkCheck = Callable[[list[WalkTrajectory]], object]


class FeedbackLoop:
    """Step adjustment and path following from measured states (module docstring).

    Args:
        settings: Loop settings.
        sole: The sole rectangle (the ankle's share); the URDF's if None.
    """

    def __init__(self, settings: FeedbackSettings | None = None,
                 sole: SoleGeometry | None = None) -> None:
        self.settings = settings or FeedbackSettings()
        if not isinstance(self.settings, FeedbackSettings):
            raise ParameterError(f"settings {settings!r} must be FeedbackSettings")
        self.adjuster = StepAdjuster(self.settings.adjustment, sole)
        self._samples: deque[_Sample] = deque()
        self.fallback: str = "no state yet"
        self.adjustments: list[AdjustmentRecord] = []
        self.events: list[str] = []  # refused adjustments, fallbacks: for the log
        self._fallback_kind = ""  # the kind of bad input the fallback is for (logged once)

    def reset(self) -> None:
        """Forget the samples (a new walk)."""
        self._samples.clear()
        self.fallback = "no state yet"
        self._fallback_kind = ""

    def _refuse(self, why: str, kind: str) -> None:
        # one event per stretch of the same bad input (``why`` has the time in it)
        if kind != self._fallback_kind:
            self.events.append(f"state refused: {why}; the nominal plan goes on")
        self._fallback_kind = kind
        self.fallback = why
        self._samples.clear()

    def observe(
        self,
        time: float,
        stance: SupportPhase,
        com_position_in_stance_sole: FloatArray,
        stance_sole_in_odom: FloatArray,
        stance_sole_yaw: float,
    ) -> None:
        """Take one state sample (every sample: the velocity window needs them all).

        Args:
            time: Sample time [s].
            stance: The foot the measurement refers the COM to.
            com_position_in_stance_sole: COM minus that sole, world-aligned (3,) [m].
            stance_sole_in_odom: That sole's position in odom (3,) [m].
            stance_sole_yaw: That sole's yaw in odom [rad].
        """
        com = np.asarray(com_position_in_stance_sole, dtype=float).reshape(-1)
        sole = np.asarray(stance_sole_in_odom, dtype=float).reshape(-1)
        s = self.settings
        if com.shape != (3,) or sole.shape != (3,) or not (
            np.all(np.isfinite(com)) and np.all(np.isfinite(sole))
            and math.isfinite(stance_sole_yaw) and math.isfinite(time)
        ):
            self._refuse(f"a state sample at t = {time} s is not finite", "not finite")
            return
        if float(np.linalg.norm(com)) > s.max_com_distance:
            self._refuse(f"COM {np.linalg.norm(com):.3f} m from the stance sole at t = "
                         f"{time:.3f} s, beyond {s.max_com_distance} m", "too far")
            return
        if self._samples:
            last = self._samples[-1]
            if not time > last.time:
                self._refuse(f"state sample at {time} s is not after the last ({last.time} s)",
                             "not after")
                return
            if last.stance == stance:
                speed = float(np.linalg.norm(com - last.com)) / (time - last.time)
                if speed > s.max_com_speed:
                    self._refuse(f"COM speed {speed:.2f} m/s at t = {time:.3f} s beyond "
                                 f"{s.max_com_speed} m/s", "too fast")
                    return
            else:
                self._samples.clear()  # a new stance foot: a new window
        self._samples.append(_Sample(float(time), stance, com.copy(), sole.copy(),
                                     float(stance_sole_yaw)))
        while self._samples and time - self._samples[0].time > s.velocity_window + 1e-9:
            self._samples.popleft()
        # Sane again once the window has filled with good samples (in any support phase).
        if self.fallback and self._fallback_kind and \
                time - self._samples[0].time >= 0.5 * s.velocity_window - 1e-9:
            self.fallback = ""
            self._fallback_kind = ""

    def state(self, now: float, stance: SupportPhase) -> MeasuredState | None:
        """The measured state for the plan's stance foot, or None (fallback says why).

        Args:
            now: Current time [s].
            stance: The plan's stance foot now.

        Returns:
            The state with the windowed COM velocity, or None.
        """
        s = self.settings
        if len(self._samples) < 2:
            return None
        last, first = self._samples[-1], self._samples[0]
        if now - last.time > s.max_state_age:
            self._refuse(f"the last state sample ({last.time:.3f} s) is "
                         f"{now - last.time:.3f} s old at {now:.3f} s (stale)", "stale")
            return None
        if last.stance != stance:
            return None  # the estimator sees the other foot: not this step's state
        if last.time - first.time < 0.5 * s.velocity_window:
            return None  # the window is filling
        self.fallback = ""
        self._fallback_kind = ""
        velocity = (last.com - first.com) / (last.time - first.time)
        velocity[2] = 0.0
        return MeasuredState(last.time, stance, last.com, velocity, last.sole, last.yaw)

    def control(
        self, walk: OnlineWalk, now: float, check: ChunkCheck | None = None,
        change_from: float | None = None,
    ) -> list[WalkTrajectory]:
        """One control tick: move the current step's landing if the state asks for it.

        Args:
            walk: The walk (replanned in place).
            now: Current time [s] (the reference is compared with the state at it).
            check: Downstream check of the replanned chunks (the IK); a refused change is
                halved up to three times, then dropped (said in :attr:`events`).
            change_from: The swing foot's path changes only after this time [s] (a robot
                that runs ahead of the loop by up to that much); ``now`` if None.

        Returns:
            The replanned chunks to publish (none if nothing moved).
        """
        chunk = walk.chunk_at(now)
        if chunk is None:
            return []
        j = min(int(round((now - float(chunk.time[0])) / chunk.dt)), len(chunk) - 1)
        phase = SupportPhase(int(chunk.support_phase[j]))
        if phase == SupportPhase.DOUBLE:
            return []
        measured = self.state(now, phase)
        if measured is None:
            return []
        step = int(chunk.step_index[j])
        own = [f for f in chunk.footsteps if f.index == step]
        nominal = walk.nominal_landings.get(step)
        path_stance = walk.path_stance(step)
        pivot = walk.stance_pivot(step)
        if not own or nominal is None or path_stance is None or pivot is None:
            return []
        adjuster = self.adjuster
        gait_after = walk.gait_after(step)  # its double support carries the side step
        own_gait = walk.gait_of(step)
        side_stepping = gait_after.lateral_step != 0.0 or (
            own_gait is not None and own_gait.lateral_step != 0.0)
        path = adjuster.path_correction(measured, step, path_stance, nominal[:2] - pivot[:2],
                                        gait_after.double_support_duration, side_stepping)
        deviates = adjuster.deviates(measured, chunk, j, pivot)
        try:
            adjustment = adjuster.adjust(
                walk.planner.model, gait_after, measured, chunk, j, pivot, nominal,
                own[0].position_in_world, path, capture=deviates,
            )
        except CipmError as error:
            self.events.append(f"t = {now:.3f} s: step {step}: no capture ({error})")
            return []
        if adjustment is None:
            return []
        current = own[0].position_in_world
        start = now if change_from is None else max(now, change_from)
        touchdown = adjustment.touchdown
        if touchdown is not None and (not walk.planner.foot_rotation.flat
                                      or touchdown <= start + chunk.dt):
            touchdown = None  # no step timing with foot rotation, or too soon to retime
        # The wanted change, then halved, with the earlier touchdown; then without it.
        timings = (touchdown, None) if touchdown is not None else (None,)
        tries = [(current + f * (adjustment.landing - current), when)
                 for when in timings for f in (1.0, 0.5, 0.25)]
        why = ""
        for landing, when in tries:
            try:
                preview = walk.adjust_landing(step, start, landing, dry_run=True,
                                              touchdown=when)
                if check is not None:
                    check(preview)
            except CipmError as error:  # beyond the model or the robot: a smaller change
                why = str(error)
                continue
            new = walk.adjust_landing(step, start, landing, touchdown=when)
            self.adjustments.append(AdjustmentRecord(
                now, step, landing.copy(), (landing - current)[:2], adjustment.capture,
                adjustment.path, adjustment.clamped, when))
            return new
        self.events.append(f"t = {now:.3f} s: step {step} landing not moved: {why}")
        return []
