"""The sim bridge's stepping policy: when the simulator may take its next physics step.

Pure bookkeeping, no ROS and no clock: every time (sim or wall) and every count comes in as an
argument, so the policy is tested without DDS (test/cipm_sim_bridge/test_stepping.py) and the node
(:mod:`cipm_sim_bridge.sim_bridge_node`) only converts messages, asks the policy and calls the
backend.

The rules (the node's docstring gives them from the outside):

* Start-up clock. Before the first command there is no robot; the clock reads 0, then, once
  ``startup_wait`` wall seconds have passed and ``min_state_subscribers`` /joint_states
  subscribers have matched (or ``startup_timeout`` has passed), it jumps once to
  ``startup_time`` rounded up to the physics grid.
* Start. The robot is created at the time of the first command point rounded up to the physics
  grid (never before the clock's reading); sim time is then ``offset + steps * dt``.
* Lockstep. Physics step k (from ``t_k`` to ``t_{k+1}``) is taken only when the buffered
  commands cover ``t_{k+1}``, with the stabiliser on the support phase covers it too, and,
  while an energy monitor reports, ``t_{k+1}`` is at most ``monitor_max_lag`` past the last
  sample it integrated (before its first report: past the start).
* Closed loop. While a planner with feedback publishes ``/gait/feedback_stamp`` (the last
  state sample it acted on), lockstep takes step k only when ``t_{k+1}`` is at most
  ``feedback_max_lag`` past that stamp (before its first stamp: past the start), so the
  simulator never runs ahead of the loop that corrects it.
* Real time. Step k is due when ``t_{k+1} <= (wall - wall_start) * real_time_factor``; when the
  commands run out the last one is held (the step is flagged ``held``).
* After the walk (:meth:`SteppingPolicy.end_walk`, once the simulation reached the end of a walk
  the planner planned to its stop): lockstep pacing ends with the walk. The world goes on in
  real time from that instant (``t_{k+1} - t_end <= (wall - wall_end) * real_time_factor``),
  the robot standing under its servos on the last command; those steps are counted as
  :attr:`SteppingPolicy.standing_steps`, not as held ones.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from cipm_core.errors import ParameterError, SimulationError
from cipm_core.gait.trajectory import ContactState, SupportPhase, SupportPhaseTimeline
from cipm_core.types import FloatArray
from cipm_msgs_py.arrays import JointTrajectoryArrays

TIME_EPSILON = 1e-9  # [s] sample times that differ by less are the same time
_GRID_ROUNDING = 1e-6  # [steps] a time this close above a grid point rounds down to it


@dataclass(frozen=True)
class BridgeSettings:
    """How the bridge paces the simulator and publishes.

    Attributes:
        lockstep: Step only when commands cover the step (deterministic, as fast as
            possible); False follows the wall clock.
        real_time_factor: Sim seconds per wall second in real-time mode [-].
        state_publish_every: Publish /odom, /com/measured and /zmp/measured every this many
            physics steps [-] (/joint_states goes out on every step).
        monitor_max_lag: Lockstep: most sim time the simulator runs ahead of the last sample
            the energy monitor reported [s]; 0 disables the pacing.
        idle_clock_period: Wall-clock period of the /clock republication while the
            simulator waits [s].
        past_tolerance: How far before the current sim time a command chunk may start [s].
        feedback_max_lag: Lockstep: most sim time the simulator runs ahead of the last state
            sample the planner's closed loop acted on (``/gait/feedback_stamp``) [s]; 0
            disables the pacing. Keep it <= the planner's ``feedback.replan_delay``.
        max_steps_per_spin: Physics steps between two checks for new messages [-].
        initial_base_x: Pelvis x at the start [m].
        initial_base_y: Pelvis y at the start [m].
        startup_time: The clock's reading before the first command (no robot yet) [s].
        startup_wait: Least wall time from start-up to the clock's jump from 0 to
            ``startup_time`` [s].
        min_state_subscribers: The clock jump also waits until /joint_states has this many
            matched subscribers (the energy monitor, a recorder) [-]: /joint_states is
            volatile, so a subscriber that matches late misses the first samples. 0: no wait.
        startup_timeout: Most wall time the clock jump waits for those subscribers; then the
            run starts anyway, with a warning [s].
        stall_report_after: Wall time without a physics step after which the bridge reports
            on /diagnostics and in its log what it waits for, and since when [s].
        clock_publish_every: Publish /clock every this many physics steps [-] (every node on
            sim time processes each /clock message; the joint states carry their own stamps).
        imu_publish_every: Publish /imu/data every this many physics steps [-] (1: every
            step, alongside /joint_states, as a real IMU sampled with the encoders).
        exit_after_walk: At the walk's end take no more steps and end the node (exit 0) once
            the energy monitor has the last sample; False: the simulation goes on in real
            time with the robot standing.
        exit_wait: exit_after_walk: most wall time to wait for the energy monitor's report of
            the last sample before ending anyway [s].
        standing_publish_every: After the walk, publish /joint_states and /imu/data every
            this many steps [-] (10: 50 Hz at the 2 ms step, enough for /tf and a viewer).
    """

    lockstep: bool = True
    real_time_factor: float = field(default=1.0, metadata={"range": (0.01, 100.0)})  # [-]
    state_publish_every: int = field(default=10, metadata={"range": (1, 1000)})  # [-]
    monitor_max_lag: float = field(default=2.0, metadata={"range": (0.0, 10.0)})  # [s]
    idle_clock_period: float = field(default=0.1, metadata={"range": (0.001, 10.0)})  # [s]
    past_tolerance: float = field(default=0.0, metadata={"range": (0.0, 10.0)})  # [s]
    feedback_max_lag: float = field(default=0.01, metadata={"range": (0.0, 1.0)})  # [s]
    max_steps_per_spin: int = field(default=50, metadata={"range": (1, 10000)})  # [-]
    initial_base_x: float = field(default=0.0, metadata={"range": (-1000.0, 1000.0)})  # [m]
    initial_base_y: float = field(default=0.0, metadata={"range": (-1000.0, 1000.0)})  # [m]
    startup_time: float = field(default=0.1, metadata={"range": (0.001, 100.0)})  # [s]
    startup_wait: float = field(default=0.5, metadata={"range": (0.0, 60.0)})  # [s]
    min_state_subscribers: int = field(default=0, metadata={"range": (0, 100)})  # [-]
    startup_timeout: float = field(default=30.0, metadata={"range": (0.0, 600.0)})  # [s]
    stall_report_after: float = field(default=2.0, metadata={"range": (0.1, 600.0)})  # [s]
    clock_publish_every: int = field(default=25, metadata={"range": (1, 1000)})  # [-] 50 ms
    imu_publish_every: int = field(default=1, metadata={"range": (1, 1000)})  # [-]
    exit_after_walk: bool = False
    exit_wait: float = field(default=10.0, metadata={"range": (0.0, 600.0)})  # [s]
    standing_publish_every: int = field(default=10, metadata={"range": (1, 1000)})  # [-]

    def __post_init__(self) -> None:
        for name in (
            "real_time_factor",
            "monitor_max_lag",
            "idle_clock_period",
            "past_tolerance",
            "feedback_max_lag",
            "initial_base_x",
            "initial_base_y",
            "startup_time",
            "startup_wait",
            "stall_report_after",
            "exit_wait",
        ):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ParameterError(f"{name} is {value}; it must be finite")
        if max(abs(self.initial_base_x), abs(self.initial_base_y)) > 1000.0:
            raise ParameterError(
                f"initial_base_x {self.initial_base_x} m, initial_base_y {self.initial_base_y} m:"
                " each must lie in [-1000, 1000] m"
            )
        if not self.stall_report_after > 0.0:
            raise ParameterError(f"stall_report_after {self.stall_report_after} s must be > 0")
        if not 0.01 <= self.real_time_factor <= 100.0:
            raise ParameterError(
                f"real_time_factor {self.real_time_factor} is outside the allowed 0.01 .. 100"
            )
        if self.startup_time <= 0.0 or self.startup_wait < 0.0:
            raise ParameterError(
                f"startup_time {self.startup_time} s must be > 0 and startup_wait"
                f" {self.startup_wait} s >= 0"
            )
        if self.clock_publish_every < 1:
            raise ParameterError(f"clock_publish_every {self.clock_publish_every} must be >= 1")
        if self.standing_publish_every < 1:
            raise ParameterError(
                f"standing_publish_every {self.standing_publish_every} must be >= 1"
            )
        if self.imu_publish_every < 1:
            raise ParameterError(f"imu_publish_every {self.imu_publish_every} must be >= 1")
        if self.monitor_max_lag < 0.0:
            raise ParameterError(f"monitor_max_lag {self.monitor_max_lag} s must be >= 0")
        if self.feedback_max_lag < 0.0:
            raise ParameterError(f"feedback_max_lag {self.feedback_max_lag} s must be >= 0")
        if self.idle_clock_period <= 0.0:
            raise ParameterError(f"idle_clock_period {self.idle_clock_period} s must be > 0")
        if self.exit_wait < 0.0:
            raise ParameterError(f"exit_wait {self.exit_wait} s must be >= 0")
        if self.past_tolerance < 0.0:
            raise ParameterError(f"past_tolerance {self.past_tolerance} s must be >= 0")
        if self.state_publish_every < 1 or self.max_steps_per_spin < 1:
            raise ParameterError(
                f"state_publish_every {self.state_publish_every} and max_steps_per_spin"
                f" {self.max_steps_per_spin} must be >= 1"
            )


class CommandBuffer:
    """Joint targets by absolute time, filled chunk by chunk, read by interpolation.

    Args:
        n_joints: Joints per command.
    """

    def __init__(self, n_joints: int) -> None:
        self._n = n_joints
        self._times = np.empty(0)
        self._positions = np.empty((0, n_joints))
        self._velocities = np.empty((0, n_joints))
        self._last_time = -math.inf
        self._spacing = math.inf  # [s] smallest point spacing seen inside a chunk

    def __len__(self) -> int:
        return int(self._times.shape[0])

    @property
    def first_time(self) -> float:
        """Time of the earliest buffered point [s]; inf when empty."""
        return float(self._times[0]) if len(self) else math.inf

    @property
    def last_time(self) -> float:
        """Time of the latest buffered point [s]; -inf when empty."""
        return self._last_time

    def add(self, chunk: JointTrajectoryArrays) -> None:
        """Buffer a chunk; it replaces the buffered points from its first point on.

        Args:
            chunk: Validated command chunk (contract joint order).

        Raises:
            SimulationError: The chunk has another joint count than the buffer.
        """
        if chunk.positions.shape[1:] != (self._n,):
            raise SimulationError(
                f"command chunk has positions of shape {chunk.positions.shape}; the buffer"
                f" holds {self._n} joints"
            )
        times = chunk.times
        keep = self._times < times[0] - TIME_EPSILON
        velocities = (
            chunk.velocities if chunk.velocities is not None else np.zeros_like(chunk.positions)
        )
        self._times = np.concatenate([self._times[keep], times])
        self._positions = np.concatenate([self._positions[keep], chunk.positions])
        self._velocities = np.concatenate([self._velocities[keep], velocities])
        self._last_time = float(self._times[-1])
        if len(times) > 1:
            self._spacing = min(self._spacing, float(np.min(np.diff(times))))

    def hole_around(self, time: float) -> tuple[float, float] | None:
        """The hole in the commands that ``time`` falls into, if any.

        A hole is an interval between two buffered points longer than 1.5 times the point
        spacing of the chunks (a lost or skipped chunk): interpolating across it would
        command a motion nobody planned.

        Returns:
            ``(start, end)`` of the hole [s], or None.
        """
        k = int(self._times.searchsorted(time - TIME_EPSILON))
        if 0 < k < len(self):
            start, end = float(self._times[k - 1]), float(self._times[k])
            if end - start > 1.5 * self._spacing + TIME_EPSILON:
                return start, end
        return None

    def covers(self, time: float) -> bool:
        """Whether the buffer has commands up to ``time`` [s], with no hole at ``time``."""
        return self._last_time >= time - TIME_EPSILON and self.hole_around(time) is None

    def at(self, time: float) -> tuple[FloatArray, FloatArray]:
        """Command at ``time``: interpolated, the first point before it, the last after it.

        Args:
            time: Absolute time [s].

        Returns:
            Positions (n_joints,) [rad] and velocities (n_joints,) [rad/s].

        Raises:
            SimulationError: The buffer is empty.
        """
        if not len(self):
            raise SimulationError("no joint command received yet")
        k = int(self._times.searchsorted(time - TIME_EPSILON))
        if k >= len(self):
            return self._positions[-1], self._velocities[-1]
        if k == 0 or abs(self._times[k] - time) <= TIME_EPSILON:
            return self._positions[k], self._velocities[k]
        t0, t1 = self._times[k - 1], self._times[k]
        w = (time - t0) / (t1 - t0)
        return (
            (1.0 - w) * self._positions[k - 1] + w * self._positions[k],
            (1.0 - w) * self._velocities[k - 1] + w * self._velocities[k],
        )

    def discard_before(self, time: float) -> None:
        """Drop points no longer needed to answer :meth:`at` for times >= ``time``."""
        k = int(self._times.searchsorted(time - TIME_EPSILON)) - 1
        if k > 0:
            self._times = self._times[k:]
            self._positions = self._positions[k:]
            self._velocities = self._velocities[k:]


class StepBlock(enum.Enum):
    """Why the next physics step is not taken now (``READY``: it is)."""

    READY = "ready"
    NO_ROBOT = "no robot yet (no command received)"
    COMMANDS = "the commands do not cover the step"
    SUPPORT_PHASE = "the support phase does not cover the step"
    MONITOR = "the energy monitor is more than monitor_max_lag behind"
    FEEDBACK = "the planner's closed loop is more than feedback_max_lag behind"
    WALL_CLOCK = "real time: the step is not due yet"
    WALK_OVER = "the walk is over and the bridge ends with it (exit_after_walk)"


class StartupClock(enum.Enum):
    """What the start-up clock does on a check before the first command."""

    WAIT = "wait (startup_wait not over, or the clock already jumped)"
    WAIT_FOR_SUBSCRIBERS = "wait for min_state_subscribers /joint_states subscribers"
    JUMP = "jump to startup_time"
    JUMP_WITHOUT_SUBSCRIBERS = "jump after startup_timeout without all subscribers"


@dataclass(frozen=True)
class StepCommand:
    """What physics step k servos to.

    Attributes:
        end_time: Sim time at the end of the step, ``t_{k+1}`` [s].
        positions: Joint targets at ``end_time``, shape (n_joints,) [rad].
        velocities: Joint velocity targets at ``end_time``, shape (n_joints,) [rad/s].
        support_phase: Planned support phase at ``end_time`` (a ``SupportPhase`` value).
        held: The commands end before ``end_time`` (real time): the last one is held.
        contacts: Planned ``ContactState`` of the (left, right) foot at ``end_time``, from the
            same reference sample as ``support_phase`` (FLAT, FLAT before any).
        foot_pitch: Planned sole pitch of the (left, right) foot then [rad].
    """

    end_time: float
    positions: FloatArray
    velocities: FloatArray
    support_phase: int
    held: bool
    contacts: tuple[int, int] = (int(ContactState.FLAT), int(ContactState.FLAT))
    foot_pitch: tuple[float, float] = (0.0, 0.0)


class FootReferenceTimeline:
    """Both feet's planned contact state and sole pitch by absolute time.

    Filled from the reference chunks alongside the support phase
    (:class:`~cipm_core.gait.trajectory.SupportPhaseTimeline`, the same times and the same
    rule: a chunk replaces the samples from its first time on, a query returns the latest
    sample at or before the time); read by the stabiliser, which gives ankle feedback only to
    a FLAT stance foot and keeps a pitched swing foot's orientation.
    """

    _TIME_EPSILON = 1e-9  # [s] as SupportPhaseTimeline

    def __init__(self) -> None:
        self._times = np.empty(0)
        self._contacts: NDArray[np.int8] = np.empty((0, 2), dtype=np.int8)
        self._pitch = np.empty((0, 2))

    def add(self, times: FloatArray, contacts: NDArray[np.int8], pitch: FloatArray) -> None:
        """Buffer a chunk's feet; they replace the samples from its first time on.

        Args:
            times: Absolute sample times, increasing, shape (N,) [s].
            contacts: ``ContactState`` of the left and right foot, shape (N, 2).
            pitch: Sole pitch of the left and right foot, shape (N, 2) [rad].

        Raises:
            ParameterError: Shapes that do not match, or no sample.
        """
        times = np.asarray(times, dtype=float)
        contacts = np.asarray(contacts, dtype=np.int8)
        pitch = np.asarray(pitch, dtype=float)
        n = times.shape[0] if times.ndim == 1 else -1
        if n < 1 or contacts.shape != (n, 2) or pitch.shape != (n, 2):
            raise ParameterError(
                f"foot references need non-empty times (N,) with contacts and pitch (N, 2);"
                f" got shapes {times.shape}, {contacts.shape} and {pitch.shape}"
            )
        keep = self._times < times[0] - self._TIME_EPSILON
        self._times = np.concatenate([self._times[keep], times])
        self._contacts = np.concatenate([self._contacts[keep], contacts])
        self._pitch = np.concatenate([self._pitch[keep], pitch])

    def at(self, time: float) -> tuple[tuple[int, int], tuple[float, float]]:
        """(left, right) contact states and pitches of the latest sample at or before ``time``.

        Before any sample: both feet FLAT with zero pitch (the robot stands).
        """
        k = int(self._times.searchsorted(time + self._TIME_EPSILON)) - 1
        if k < 0:
            return (int(ContactState.FLAT), int(ContactState.FLAT)), (0.0, 0.0)
        left, right = self._contacts[k].tolist()
        left_pitch, right_pitch = self._pitch[k].tolist()
        return (left, right), (left_pitch, right_pitch)

    def discard_before(self, time: float) -> None:
        """Drop samples no longer needed for times >= ``time``."""
        k = int(self._times.searchsorted(time + self._TIME_EPSILON)) - 2
        if k > 0:
            self._times = self._times[k:]
            self._contacts = self._contacts[k:]
            self._pitch = self._pitch[k:]


class SteppingPolicy:
    """The start-up clock, the start time, the lockstep and real-time rules, the buffers.

    Args:
        settings: Bridge settings (pacing, start-up).
        dt: Physics step [s]; the backend's, so that ``offset + steps * dt`` is the sim time
            of the backend's step count.
        n_joints: Joints per command.

    Raises:
        ParameterError: ``dt`` is not a positive finite number or ``n_joints`` < 1.
    """

    def __init__(self, settings: BridgeSettings, dt: float, n_joints: int) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ParameterError(f"dt {dt} s must be finite and > 0")
        if n_joints < 1:
            raise ParameterError(f"n_joints {n_joints} must be >= 1")
        self._settings = settings
        self._dt = dt
        self.commands = CommandBuffer(n_joints)
        self.phases = SupportPhaseTimeline()
        self.feet = FootReferenceTimeline()
        self._clock_before_start = 0.0  # [s]
        self._offset: float | None = None  # [s] sim time of the robot's creation
        self._wall_start = math.nan  # [s] wall time of the start (real time)
        self._monitor_time = -math.inf  # [s] the pacing counts from here
        self._monitor_stamp = -math.inf  # [s] the stamp of the monitor's latest report
        self._feedback_time = -math.inf  # [s] the closed loop acted on states up to here
        self._held_steps = 0
        self._walk_end: tuple[float, float] | None = None  # (sim [s], wall [s]) of end_walk
        self._standing_steps = 0

    # ------------------------------------------------------------------ state

    @property
    def settings(self) -> BridgeSettings:
        """Current settings."""
        return self._settings

    @settings.setter
    def settings(self, settings: BridgeSettings) -> None:
        self._settings = settings

    @property
    def dt(self) -> float:
        """Physics step [s]."""
        return self._dt

    @property
    def started(self) -> bool:
        """Whether the robot exists (the first command was accepted)."""
        return self._offset is not None

    @property
    def time_offset(self) -> float:
        """Sim time of the robot's creation [s]; 0 before the start."""
        return self._offset if self._offset is not None else 0.0

    @property
    def clock_before_start(self) -> float:
        """The clock's reading before the robot exists: 0, then ``startup_time`` [s]."""
        return self._clock_before_start

    @property
    def monitor_time(self) -> float:
        """Sim time the monitor pacing counts from [s]: its last report, or a restart."""
        return self._monitor_time

    @property
    def held_steps(self) -> int:
        """Real-time steps taken with the last command held (commands ran out)."""
        return self._held_steps

    @property
    def walk_over(self) -> bool:
        """Whether :meth:`end_walk` was called: lockstep pacing has ended with the walk."""
        return self._walk_end is not None

    @property
    def walk_end_time(self) -> float:
        """Sim time at which the walk was over [s] (NaN before)."""
        return self._walk_end[0] if self._walk_end is not None else math.nan

    @property
    def standing_steps(self) -> int:
        """Steps taken after the walk, the robot standing under its servos."""
        return self._standing_steps

    def end_walk(self, steps: int, wall_time: float) -> None:
        """The walk is over after ``steps`` steps: from now on sim time follows the wall clock.

        Args:
            steps: Physics steps taken (the simulation stands at the walk's end).
            wall_time: Wall time now [s].

        Raises:
            SimulationError: No robot yet.
        """
        if self._offset is None:
            raise SimulationError("no robot yet: a walk that has not started cannot end")
        if self._walk_end is None:
            self._walk_end = (self.sim_time(steps), wall_time)

    def wall_until_due(self, steps: int, wall_time: float, batch: int = 1) -> float:
        """Real time (or after the walk): wall seconds until ``batch`` more steps are due.

        Returns:
            Seconds >= 0 (0: due now); ``inf`` in lockstep during the walk (no wall rule).
        """
        anchor = self._real_time_anchor()
        if anchor is None:
            return math.inf
        sim_anchor, wall_anchor = anchor
        target = self.sim_time(steps) + batch * self._dt - sim_anchor
        return max(0.0, target / self._settings.real_time_factor - (wall_time - wall_anchor))

    def _real_time_anchor(self) -> tuple[float, float] | None:
        """(sim time, wall time) the wall-clock rule counts from; None in lockstep's walk."""
        if self._offset is None:
            return None
        if self._walk_end is not None:
            return self._walk_end
        if not self._settings.lockstep:
            return 0.0, self._wall_start  # sim time itself, as in the rule above
        return None

    def sim_time(self, steps: int) -> float:
        """Sim time after ``steps`` physics steps [s] (the clock before the start).

        Args:
            steps: Physics steps since the robot's creation.
        """
        if self._offset is None:
            return self._clock_before_start
        return self._offset + steps * self._dt

    def on_grid(self, time: float) -> float:
        """``time`` rounded up to the physics grid [s] (a hair above a point rounds down)."""
        return math.ceil(time / self._dt - _GRID_ROUNDING) * self._dt

    # ------------------------------------------------------------------ start-up

    def startup_clock(self, elapsed_wall: float, matched_subscribers: int) -> StartupClock:
        """One check of the start-up clock (before the first command).

        Args:
            elapsed_wall: Wall time since the node started [s].
            matched_subscribers: /joint_states subscribers matched now.

        Returns:
            What happened; after a ``JUMP*``, :attr:`clock_before_start` is the new reading
            (to publish). ``WAIT`` once the clock has jumped or the robot exists.
        """
        s = self._settings
        if self.started or self._clock_before_start != 0.0 or elapsed_wall < s.startup_wait:
            return StartupClock.WAIT
        action = StartupClock.JUMP
        if matched_subscribers < s.min_state_subscribers:
            if elapsed_wall < s.startup_timeout:
                return StartupClock.WAIT_FOR_SUBSCRIBERS
            action = StartupClock.JUMP_WITHOUT_SUBSCRIBERS
        self._clock_before_start = self.on_grid(s.startup_time)
        return action

    def start(self, first_command_time: float, wall_time: float) -> bool:
        """Create the robot at the first command's time (rounded up to the physics grid).

        Args:
            first_command_time: Time of the first point of the first accepted chunk [s].
            wall_time: Wall time now [s] (real-time mode counts from it).

        Returns:
            True when the command came too late (before the clock's reading): the run then
            starts at the clock's reading and is not reproducible.

        Raises:
            SimulationError: The robot exists already.
        """
        if self._offset is not None:
            raise SimulationError("the run has started already; start() is called once")
        offset = self.on_grid(first_command_time)
        late = offset < self._clock_before_start
        self._offset = self._clock_before_start if late else offset
        self._wall_start = wall_time
        return late

    # ------------------------------------------------------------------ inputs

    def add_commands(self, chunk: JointTrajectoryArrays) -> None:
        """Buffer a validated command chunk (see :meth:`CommandBuffer.add`)."""
        self.commands.add(chunk)

    def add_phases(
        self,
        times: FloatArray,
        phases: NDArray[np.int8],
        contacts: NDArray[np.int8] | None = None,
        foot_pitch: FloatArray | None = None,
    ) -> None:
        """Buffer the planned support phase (and the feet) of a reference chunk.

        Args:
            times: Sample times (M,) [s].
            phases: ``SupportPhase`` per sample (M,).
            contacts: ``ContactState`` of the left and right foot per sample (M, 2); None:
                FLAT for a supporting foot, SWING for the swing foot (the flat-foot gait).
            foot_pitch: Sole pitch of the left and right foot (M, 2) [rad]; None: zero.
        """
        self.phases.add(times, phases)
        if contacts is None:
            phases = np.asarray(phases)
            contacts = np.full((phases.shape[0], 2), int(ContactState.FLAT), dtype=np.int8)
            contacts[phases == SupportPhase.RIGHT, 0] = int(ContactState.SWING)
            contacts[phases == SupportPhase.LEFT, 1] = int(ContactState.SWING)
        if foot_pitch is None:
            foot_pitch = np.zeros((np.asarray(times).shape[0], 2))
        self.feet.add(times, contacts, foot_pitch)

    def monitor_reported(self, stamp_time: float, sim_time: float) -> bool:
        """The energy monitor integrated samples up to ``stamp_time`` [s].

        A report earlier than the previous one comes from a monitor that started again (a
        restart, or a reset of its totals): it sees /joint_states only from now on, so the
        pacing counts from ``sim_time`` instead of waiting for a stamp it can never reach
        (waiting would freeze the run: no step, no sample, no new report), until the new
        monitor's own stamps pass that time.

        Args:
            stamp_time: The report's stamp, the last sample the monitor integrated [s].
            sim_time: The simulator's time now [s].

        Returns:
            True when the report went back in time (the caller says so in its log).
        """
        previous, self._monitor_stamp = self._monitor_stamp, stamp_time
        if stamp_time < previous - TIME_EPSILON:
            self._monitor_time = max(stamp_time, sim_time)
            return True
        if stamp_time > previous + TIME_EPSILON or not math.isfinite(self._monitor_time):
            # (A repeated stamp, e.g. a new monitor announcing itself with no sample yet,
            # leaves the pacing where the restart put it.)
            self._monitor_time = max(stamp_time, self._monitor_time)
        return False

    def feedback_reported(self, stamp_time: float) -> None:
        """The planner's closed loop acted on the state sampled at ``stamp_time`` [s].

        The pacing takes the latest stamp (a planner that restarted counts from its own
        stamps, which come from the current /joint_states).
        """
        self._feedback_time = float(stamp_time)

    @property
    def feedback_time(self) -> float:
        """The last state sample the planner's closed loop acted on [s] (-inf: none yet)."""
        return self._feedback_time

    # ------------------------------------------------------------------ stepping

    def block(
        self,
        steps: int,
        wall_time: float,
        *,
        stabilizer_enabled: bool,
        monitor_present: bool,
        feedback_present: bool = False,
    ) -> StepBlock:
        """Whether physics step ``steps`` (to ``t_{steps+1}``) may be taken now, or why not.

        Args:
            steps: Physics steps taken so far.
            wall_time: Wall time now [s] (used in real-time mode only).
            stabilizer_enabled: The stabiliser is on (lockstep then waits for the phase).
            monitor_present: An energy monitor publishes /energy/totals (lockstep pacing).
            feedback_present: A planner publishes /gait/feedback_stamp (lockstep pacing).
        """
        if self._offset is None:
            return StepBlock.NO_ROBOT
        s = self._settings
        next_time = self._offset + steps * self._dt + self._dt
        anchor = self._real_time_anchor()
        if anchor is not None:
            elapsed = (wall_time - anchor[1]) * s.real_time_factor
            due = next_time - anchor[0] <= elapsed + TIME_EPSILON
            return StepBlock.READY if due else StepBlock.WALL_CLOCK
        if not self.commands.covers(next_time):
            return StepBlock.COMMANDS
        if stabilizer_enabled and not self.phases.covers(next_time):
            return StepBlock.SUPPORT_PHASE
        lag = s.monitor_max_lag
        if lag > 0.0 and monitor_present:
            # Before the monitor's first report, count from the start of the run.
            if next_time - max(self._monitor_time, self._offset) > lag + TIME_EPSILON:
                return StepBlock.MONITOR
        feedback_lag = s.feedback_max_lag
        if feedback_lag > 0.0 and feedback_present:
            if next_time - max(self._feedback_time, self._offset) > feedback_lag + TIME_EPSILON:
                return StepBlock.FEEDBACK
        return StepBlock.READY

    def command(self, steps: int) -> StepCommand:
        """The targets of physics step ``steps`` (the command at its end time).

        Args:
            steps: Physics steps taken so far.

        Raises:
            SimulationError: No robot yet, or no command buffered.
        """
        if self._offset is None:
            raise SimulationError("no robot yet: the first command starts the run")
        next_time = self._offset + steps * self._dt + self._dt
        held = not self.commands.covers(next_time)
        if self._walk_end is not None:
            self._standing_steps += 1
            held = False  # standing after the walk is what the end of the commands means
        elif held:
            self._held_steps += 1
        positions, velocities = self.commands.at(next_time)
        contacts, foot_pitch = self.feet.at(next_time)
        return StepCommand(
            next_time, positions, velocities, self.phases.at(next_time), held, contacts,
            foot_pitch,
        )

    def discard_done(self, steps: int) -> None:
        """Drop the buffered commands and phases that steps from ``steps`` on no longer need."""
        now = self.sim_time(steps)
        self.commands.discard_before(now)
        self.phases.discard_before(now)
        self.feet.discard_before(now)
