"""sim_bridge_node: the PyBullet simulator on the ROS graph, and the clock master.

Publishes:
    ``/clock`` (rosgraph_msgs/Clock) every ``clock_publish_every`` physics steps (default 5:
    10 ms), and every ``idle_clock_period`` wall seconds while the simulator waits (so that a
    late node learns the time); the node itself never uses sim time (its timers run on the
    steady clock);
    ``/robot_description`` (std_msgs/String, transient local): the URDF text;
    ``/joint_states`` (sensor_msgs/JointState, reliable, 5000 deep) on every physics step:
    the 12 joints, position, velocity and effort = the joint motor torque [N·m];
    ``/odom`` (nav_msgs/Odometry, frame ``odom``, child ``base_link``: pose in ``odom``, twist
    in ``base_link``), ``/com/measured`` and ``/zmp/measured`` (geometry_msgs/PointStamped,
    frame ``odom``; the ZMP is the centre of pressure of the ground contacts, not published
    while nothing touches the ground), every ``state_publish_every`` physics steps.
Subscribes:
    ``/joint_commands`` (trajectory_msgs/JointTrajectory: 12 named joints, header.stamp =
    chunk start, ``time_from_start`` per point): buffered by absolute time; a new chunk
    replaces the buffered points from its first point on. Physics step k (from ``t_k`` to
    ``t_{k+1}``) servos to the command at ``t_{k+1}``, linearly interpolated between points
    (before the first point, the first point);
    ``/gait/reference`` (trajectory_msgs/MultiDOFJointTrajectory): the planned feet, for the
    support phase the stabiliser needs (a foot whose reference is above the ground or moving
    swings; this is the plan's phase except for the first sample of each single support);
    ``/energy/totals`` (diagnostic_msgs/DiagnosticArray): only its stamp, the time of the last
    joint state the energy monitor integrated, for pacing (below).

Start: until the first command arrives there is no robot. The clock reads 0, then, after
``startup_wait`` wall seconds (time for the other nodes to connect), jumps once to
``startup_time`` and stays there: nodes on sim time need a clock reading above 0 to start, and
a single value makes their start (the planner's walk starts at its first reading plus its
``start_delay``) the same in every run. The robot is then created standing (feet flat on the
ground, pelvis at ``initial_base_x``, ``initial_base_y``) in the posture of the first point of
the first accepted command chunk, at that point's time (rounded up to the physics grid), not
at the time the message arrived, so the run does not depend on message timing.

Modes:
    * lockstep (``lockstep: true``, default): a physics step is taken only when the commands
      (and, with the stabiliser on, the support phase) cover its end time, in a tight loop
      while they do. Nothing depends on message timing, so two runs of one configuration are
      identical, and the run goes as fast as the machine allows.
    * real time (``lockstep: false``): sim time follows the wall clock times
      ``real_time_factor``; when the commands run out the last one is held and a throttled
      warning says so.

Pacing (lockstep, "no sample lost"): /joint_states is reliable with a 5000-sample history; a
subscriber more than 5000 samples behind would lose samples once the writer's history wraps.
The simulator itself can outrun a Python subscriber, and the commands arrive chunks ahead, so
nothing else bounds the lead. While an energy monitor publishes ``/energy/totals`` (whose stamp
is the last sample it integrated), the simulator does not step more than ``monitor_max_lag``
sim seconds (default 2 s = 1000 samples) ahead of it. Without a monitor there is no pacing.

Bad messages (NaN, wrong joint count or names, non-increasing point times, a chunk starting
before the current sim time minus ``past_tolerance``) are rejected, counted per topic and
logged (throttled); they never reach the simulator and never stop the node. Simulator
settings are read-only after start-up (the world is built once); the stabiliser gains and the
bridge settings can change at run time, and an invalid value is refused with its reason.

``main()`` exits 0 on SIGINT, SIGTERM, KeyboardInterrupt and ExternalShutdownException.
"""

from __future__ import annotations

import array
import math
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from cipm_core.errors import CipmError, MessageError, ParameterError, SimulationError
from cipm_core.gait.trajectory import SupportPhaseTimeline
from cipm_msgs_py import names
from cipm_msgs_py.arrays import (
    JointTrajectoryArrays,
    check_not_in_past,
    seconds_to_sec_nanosec,
)
from cipm_msgs_py.node_main import run_node
from cipm_sim_bridge.backend import (
    ExternalPush,
    FloatArray,
    JointCommand,
    Observation,
    SimulationConfig,
    quaternion_to_matrix,
)
from cipm_sim_bridge.stabilizer import StabilizerConfig

_TIME_EPSILON = 1e-9  # [s] sample times that differ by less are the same time


@dataclass(frozen=True)
class BridgeSettings:
    """How the bridge paces the simulator and publishes.

    Attributes:
        lockstep: Step only when commands cover the step (deterministic, as fast as
            possible); False follows the wall clock.
        real_time_factor: Sim seconds per wall second in real-time mode [-].
        state_publish_every: Publish /odom, /com/measured and /zmp/measured every this many
            physics steps [-] (/joint_states and /clock go out on every step).
        monitor_max_lag: Lockstep: most sim time the simulator runs ahead of the last sample
            the energy monitor reported [s]; 0 disables the pacing.
        idle_clock_period: Wall-clock period of the /clock republication while the
            simulator waits [s].
        past_tolerance: How far before the current sim time a command chunk may start [s].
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
        clock_publish_every: Publish /clock every this many physics steps [-] (every node on
            sim time processes each /clock message; the joint states carry their own stamps).
    """

    lockstep: bool = True
    real_time_factor: float = field(default=1.0, metadata={"range": (0.01, 100.0)})  # [-]
    state_publish_every: int = field(default=10, metadata={"range": (1, 1000)})  # [-]
    monitor_max_lag: float = field(default=2.0, metadata={"range": (0.0, 10.0)})  # [s]
    idle_clock_period: float = field(default=0.1, metadata={"range": (0.001, 10.0)})  # [s]
    past_tolerance: float = field(default=0.0, metadata={"range": (0.0, 10.0)})  # [s]
    max_steps_per_spin: int = field(default=50, metadata={"range": (1, 10000)})  # [-]
    initial_base_x: float = 0.0  # [m]
    initial_base_y: float = 0.0  # [m]
    startup_time: float = field(default=0.1, metadata={"range": (0.001, 100.0)})  # [s]
    startup_wait: float = field(default=0.5, metadata={"range": (0.0, 60.0)})  # [s]
    min_state_subscribers: int = field(default=0, metadata={"range": (0, 100)})  # [-]
    startup_timeout: float = field(default=30.0, metadata={"range": (0.0, 600.0)})  # [s]
    clock_publish_every: int = field(default=5, metadata={"range": (1, 1000)})  # [-]

    def __post_init__(self) -> None:
        for name in (
            "real_time_factor",
            "monitor_max_lag",
            "idle_clock_period",
            "past_tolerance",
            "initial_base_x",
            "initial_base_y",
            "startup_time",
            "startup_wait",
        ):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ParameterError(f"{name} is {value}; it must be finite")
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
        if self.monitor_max_lag < 0.0:
            raise ParameterError(f"monitor_max_lag {self.monitor_max_lag} s must be >= 0")
        if self.idle_clock_period <= 0.0:
            raise ParameterError(f"idle_clock_period {self.idle_clock_period} s must be > 0")
        if self.past_tolerance < 0.0:
            raise ParameterError(f"past_tolerance {self.past_tolerance} s must be >= 0")
        if self.state_publish_every < 1 or self.max_steps_per_spin < 1:
            raise ParameterError(
                f"state_publish_every {self.state_publish_every} and max_steps_per_spin"
                f" {self.max_steps_per_spin} must be >= 1"
            )


@dataclass(frozen=True)
class PushParameters:
    """One external push on a trunk link (the ROS-parameter form of an ExternalPush).

    Attributes:
        start_time: Sim time the push starts [s].
        duration: Length of the push [s]; 0 for no push.
        force: Force (fx, fy, fz) in the world frame [N].
        link: URDF link the force acts on, at its COM.
    """

    start_time: float = 0.0  # [s]
    duration: float = 0.0  # [s]
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [N]
    link: str = "torso"

    def __post_init__(self) -> None:
        if self.duration != 0.0:
            self.to_push()  # validates
        elif not all(math.isfinite(v) for v in (self.start_time, *self.force)):
            raise ParameterError(f"push parameters {self} must be finite")

    def to_push(self) -> ExternalPush:
        """The push as the backend takes it.

        Raises:
            ParameterError: Invalid timing, force or link name.
        """
        fx, fy, fz = (float(v) for v in self.force)
        return ExternalPush(self.start_time, self.duration, (fx, fy, fz), self.link)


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

    def __len__(self) -> int:
        return int(self._times.shape[0])

    @property
    def first_time(self) -> float:
        """Time of the earliest buffered point [s]; inf when empty."""
        return float(self._times[0]) if len(self) else math.inf

    @property
    def last_time(self) -> float:
        """Time of the latest buffered point [s]; -inf when empty."""
        return float(self._times[-1]) if len(self) else -math.inf

    def add(self, chunk: JointTrajectoryArrays) -> None:
        """Buffer a chunk; it replaces the buffered points from its first point on.

        Args:
            chunk: Validated command chunk (contract joint order).
        """
        times = chunk.times
        keep = self._times < times[0] - _TIME_EPSILON
        velocities = (
            chunk.velocities if chunk.velocities is not None else np.zeros_like(chunk.positions)
        )
        self._times = np.concatenate([self._times[keep], times])
        self._positions = np.concatenate([self._positions[keep], chunk.positions])
        self._velocities = np.concatenate([self._velocities[keep], velocities])

    def covers(self, time: float) -> bool:
        """Whether the buffer has commands up to ``time`` [s]."""
        return self.last_time >= time - _TIME_EPSILON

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
        k = int(np.searchsorted(self._times, time - _TIME_EPSILON))
        if k >= len(self):
            return self._positions[-1], self._velocities[-1]
        if k == 0 or abs(self._times[k] - time) <= _TIME_EPSILON:
            return self._positions[k], self._velocities[k]
        t0, t1 = self._times[k - 1], self._times[k]
        w = (time - t0) / (t1 - t0)
        return (
            (1.0 - w) * self._positions[k - 1] + w * self._positions[k],
            (1.0 - w) * self._velocities[k - 1] + w * self._velocities[k],
        )

    def discard_before(self, time: float) -> None:
        """Drop points no longer needed to answer :meth:`at` for times >= ``time``."""
        k = int(np.searchsorted(self._times, time - _TIME_EPSILON)) - 1
        if k > 0:
            self._times = self._times[k:]
            self._positions = self._positions[k:]
            self._velocities = self._velocities[k:]


def _doubles(values: FloatArray) -> array.array[float]:
    """A float64 array as the array.array a ROS sequence<double> field takes directly."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def _set_xyz(target: Any, values: FloatArray) -> None:
    """Copy a (3,) array into the x, y, z fields of a Point / Vector3 message."""
    target.x, target.y, target.z = values.tolist()


def base_twist_in_base(observation: Observation) -> tuple[FloatArray, FloatArray]:
    """Base linear and angular velocity in the ``base_link`` frame (the Odometry convention).

    Args:
        observation: Simulated state.

    Returns:
        Linear velocity (3,) [m/s] and angular velocity (3,) [rad/s], base frame.
    """
    rotation = quaternion_to_matrix(observation.base_orientation_in_world)
    return (
        rotation.T @ observation.base_linear_velocity_in_world,
        rotation.T @ observation.base_angular_velocity_in_world,
    )


SIM_EXCLUDE = ("pushes", "joint_damping")  # not ROS parameters (a tuple of objects, None)
SIM_RANGES = {
    "dt": (0.0001, 0.02),
    "solver_iterations": (1, 1000),
    "gravity": (0.0, 20.0),
    "position_gain": (0.001, 1.0),
    "velocity_gain": (0.0, 10.0),
    "effort_scale": (0.01, 10.0),
    "lateral_friction": (0.0, 10.0),
}
STABILIZER_RANGES = {"tilt_gain": (0.0, 5.0), "tilt_rate_gain": (0.0, 1.0)}


def _make_node_class() -> type:
    """Define the node class (deferred so that importing this module needs no rclpy)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped
    from nav_msgs.msg import Odometry
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock as ClockMsg
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

    from cipm_core.robot.description import load_robot_description
    from cipm_core.robot.kinematics import RobotKinematics
    from cipm_msgs_py import convert, fastcdr
    from cipm_msgs_py.params import declare_parameters_from_dataclass
    from cipm_msgs_py.qos import qos_for
    from cipm_sim_bridge.pybullet_backend import PyBulletBackend
    from cipm_sim_bridge.stabilizer import AnkleStabilizer

    class SimBridgeNode(Node):
        """The simulator bridge: a thin wrapper of :class:`PyBulletBackend`."""

        def __init__(self, **kwargs: Any) -> None:
            super().__init__(names.SIM_BRIDGE_NODE, **kwargs)
            self._sim_params = declare_parameters_from_dataclass(
                self,
                "",
                SimulationConfig(),
                ranges=SIM_RANGES,
                read_only=tuple(
                    f.name
                    for f in SimulationConfig.__dataclass_fields__.values()
                    if f.name not in SIM_EXCLUDE
                ),
                exclude=SIM_EXCLUDE,
            )
            self._push_params = declare_parameters_from_dataclass(
                self,
                "push",
                PushParameters(),
                read_only=("start_time", "duration", "force", "link"),
            )
            self._stabilizer_params = declare_parameters_from_dataclass(
                self,
                "stabilizer",
                StabilizerConfig(),
                ranges=STABILIZER_RANGES,
                on_change=self._on_stabilizer,
            )
            self._settings = declare_parameters_from_dataclass(self, "", BridgeSettings())
            push = self._push_params.value
            config = replace(
                self._sim_params.value,
                pushes=(push.to_push(),) if push.duration > 0.0 else (),
            )
            self._backend = PyBulletBackend(config)
            self._kinematics = RobotKinematics(load_robot_description(self._backend.urdf_path))
            self._stabilizer = AnkleStabilizer(
                self._stabilizer_params.value, self._backend.joint_names, self._kinematics
            )
            self._commands = CommandBuffer(len(self._backend.joint_names))
            self._phases = SupportPhaseTimeline()
            self._observation: Observation | None = None
            self._rejected = {
                names.JOINT_COMMANDS_TOPIC: 0,
                names.GAIT_REFERENCE_TOPIC: 0,
            }
            self._held_steps = 0
            self._monitor_time = -math.inf
            self._time_offset = 0.0  # sim time of the reset [s]
            self._startup_time = 0.0  # clock before the robot exists [s]
            self._node_wall_start = time.monotonic()
            self._wall_start = math.nan
            self._last_step_wall = time.monotonic()
            self._steps_at_last_idle = -1

            def publisher(msg_type: Any, topic: str) -> Any:
                return self.create_publisher(msg_type, topic, qos_for(topic))

            self._clock_pub = publisher(ClockMsg, names.CLOCK_TOPIC)
            self._description_pub = publisher(String, names.ROBOT_DESCRIPTION_TOPIC)
            self._joint_pub = publisher(JointState, names.JOINT_STATES_TOPIC)
            self._odom_pub = publisher(Odometry, names.ODOM_TOPIC)
            self._com_pub = publisher(PointStamped, names.COM_MEASURED_TOPIC)
            self._zmp_pub = publisher(PointStamped, names.ZMP_MEASURED_TOPIC)
            self._description_pub.publish(
                String(data=Path(self._backend.urdf_path).read_text(encoding="utf-8"))
            )
            self.create_subscription(
                JointTrajectory,
                names.JOINT_COMMANDS_TOPIC,
                self._on_commands,
                qos_for(names.JOINT_COMMANDS_TOPIC),
            )
            self.create_subscription(
                MultiDOFJointTrajectory,
                names.GAIT_REFERENCE_TOPIC,
                self._on_reference,
                qos_for(names.GAIT_REFERENCE_TOPIC),
                raw=True,  # serialized bytes, read with numpy (fastcdr)
            )
            self.create_subscription(
                DiagnosticArray,
                names.ENERGY_TOTALS_TOPIC,
                self._on_energy_totals,
                qos_for(names.ENERGY_TOTALS_TOPIC),
            )
            self._idle_timer = self.create_timer(
                self._settings.value.idle_clock_period,
                self._on_idle_timer,
                clock=Clock(clock_type=ClockType.STEADY_TIME),
            )
            self._convert = convert
            # One message object per topic, refilled on every publication: building a message
            # per step costs more than filling one (the subscribers get a serialised copy
            # either way, so reusing the object is safe).
            self._joint_state_msg = JointState()
            self._joint_state_msg.name = list(self._backend.joint_names)
            self._odometry_msg = Odometry()
            self._odometry_msg.header.frame_id = names.ODOM_FRAME
            self._odometry_msg.child_frame_id = names.BASE_FRAME
            self._com_msg = PointStamped()
            self._com_msg.header.frame_id = names.ODOM_FRAME
            self._zmp_msg = PointStamped()
            self._zmp_msg.header.frame_id = names.ODOM_FRAME
            self._clock_msg = ClockMsg()
            self._monitor_present = False
            self._clock_pub.publish(convert.clock_msg(0.0))
            self.get_logger().info(
                f"PyBullet ready ({'GUI' if config.gui else 'headless'}, dt {config.dt} s,"
                f" {config.solver_iterations} solver iterations,"
                f" {'lockstep' if self.settings.lockstep else 'real time'}); waiting for"
                f" {names.JOINT_COMMANDS_TOPIC}"
            )

        # -------------------------------------------------------------- state

        @property
        def settings(self) -> BridgeSettings:
            """Current bridge settings."""
            return self._settings.value

        @property
        def sim_time(self) -> float:
            """Current simulated time [s] (the clock before the robot exists)."""
            if self._observation is None:
                return self._startup_time
            return self._time_offset + self._backend.time

        @property
        def step_count(self) -> int:
            """Physics steps taken."""
            return self._backend.step_count if self._observation is not None else 0

        @property
        def rejected(self) -> dict[str, int]:
            """Rejected messages per topic."""
            return dict(self._rejected)

        @property
        def held_steps(self) -> int:
            """Real-time steps taken with the last command held (commands ran out)."""
            return self._held_steps

        def _reject(self, topic: str, error: CipmError) -> None:
            self._rejected[topic] += 1
            self.get_logger().warning(
                f"rejected {topic} message #{self._rejected[topic]}: {error}",
                throttle_duration_sec=1.0,
            )

        def _on_stabilizer(self, config: StabilizerConfig) -> None:
            self._stabilizer = AnkleStabilizer(config, self._backend.joint_names, self._kinematics)

        # -------------------------------------------------------------- inputs

        def _on_commands(self, msg: Any) -> None:
            try:
                chunk = self._convert.joint_trajectory_from_msg(msg)
                if self._observation is None:
                    self._start(chunk)  # a late first chunk still starts the run (warned)
                else:
                    check_not_in_past(
                        "joint command chunk",
                        chunk.start_time,
                        self.sim_time,
                        self.settings.past_tolerance,
                    )
            except (MessageError, SimulationError) as error:
                self._reject(names.JOINT_COMMANDS_TOPIC, error)
                return
            self._commands.add(chunk)

        def _on_reference(self, msg: Any) -> None:
            try:
                chunk = fastcdr.reference_chunk_from_wire(msg)
            except MessageError as error:
                self._reject(names.GAIT_REFERENCE_TOPIC, error)
                return
            self._phases.add(chunk.times, chunk.support_phase)

        def _on_energy_totals(self, msg: Any) -> None:
            stamp = msg.header.stamp
            self._monitor_time = stamp.sec + stamp.nanosec * 1e-9

        def _start(self, chunk: JointTrajectoryArrays) -> None:
            """Stand the robot in the chunk's first posture at the chunk's first point time.

            Starting at the command's own time, not at the time it arrived, keeps the run
            independent of message timing.
            """
            s = self.settings
            dt = self._backend.dt
            first = float(chunk.times[0])
            offset = math.ceil(first / dt - 1e-6) * dt
            if offset < self._startup_time:
                self.get_logger().warning(
                    f"first command ({first:.3f} s) arrived after the clock passed it"
                    f" ({self._startup_time:.3f} s); the run starts late and is not"
                    " reproducible"
                )
                offset = self._startup_time
            self._observation = self._backend.reset(
                chunk.positions[0], base_xy_in_world=(s.initial_base_x, s.initial_base_y)
            )
            self._time_offset = offset
            self._stabilizer.reset()
            self._wall_start = time.monotonic()
            self._publish(self._observation)
            self.get_logger().info(
                f"robot standing at sim time {offset:.3f} s; pelvis at"
                f" {np.round(self._observation.base_position_in_world, 4).tolist()} m"
            )

        def _advance_startup_clock(self) -> None:
            """Before the first command: one jump of the clock from 0 to ``startup_time``."""
            s = self.settings
            elapsed = time.monotonic() - self._node_wall_start
            if self._startup_time != 0.0 or elapsed < s.startup_wait:
                return
            matched = self._joint_pub.get_subscription_count()
            if matched < s.min_state_subscribers:
                if elapsed < s.startup_timeout:
                    self.get_logger().info(
                        f"waiting for {s.min_state_subscribers} /joint_states subscribers"
                        f" ({matched} matched)",
                        throttle_duration_sec=2.0,
                    )
                    return
                self.get_logger().warning(
                    f"starting after {elapsed:.1f} s with {matched} of"
                    f" {s.min_state_subscribers} /joint_states subscribers matched; the"
                    " missing ones will lose the first samples"
                )
            dt = self._backend.dt
            self._startup_time = math.ceil(s.startup_time / dt - 1e-6) * dt
            self._clock_pub.publish(self._convert.clock_msg(self._startup_time))

        def _on_idle_timer(self) -> None:
            steps = self.step_count
            if steps == self._steps_at_last_idle:
                self._clock_pub.publish(self._convert.clock_msg(self.sim_time))
            self._steps_at_last_idle = steps

        # -------------------------------------------------------------- stepping

        def _monitor_allows(self, next_time: float) -> bool:
            lag = self.settings.monitor_max_lag
            if lag <= 0.0 or not self._monitor_present:
                return True
            # Before the monitor's first report, count from the start of the run.
            return next_time - max(self._monitor_time, self._time_offset) <= lag + _TIME_EPSILON

        def ready_to_step(self) -> bool:
            """Whether a physics step may be taken now (lockstep: commands cover it)."""
            if self._observation is None:
                return False
            next_time = self.sim_time + self._backend.dt
            s = self.settings
            if not s.lockstep:
                elapsed = (time.monotonic() - self._wall_start) * s.real_time_factor
                return next_time <= elapsed + _TIME_EPSILON
            if not self._commands.covers(next_time):
                return False
            if self._stabilizer.config.enabled and not self._phases.covers(next_time):
                return False
            return self._monitor_allows(next_time)

        def advance(self) -> int:
            """Take the physics steps that are due, at most ``max_steps_per_spin``.

            Returns:
                Steps taken.
            """
            if self._observation is None:
                self._advance_startup_clock()
                return 0
            taken = 0
            limit = self.settings.max_steps_per_spin
            # Whether an energy monitor paces the run, looked up once per batch (a graph
            # query per step would cost as much as the step's own bookkeeping).
            self._monitor_present = self.count_publishers(names.ENERGY_TOTALS_TOPIC) > 0
            while taken < limit and self.ready_to_step():
                self._step()
                taken += 1
            if taken:
                self._commands.discard_before(self.sim_time)
                self._phases.discard_before(self.sim_time)
            return taken

        def _step(self) -> None:
            assert self._observation is not None
            next_time = self.sim_time + self._backend.dt
            if not self._commands.covers(next_time):
                self._held_steps += 1
                self.get_logger().warning(
                    f"commands ran out at sim time {self._commands.last_time:.3f} s; holding"
                    f" the last one ({self._held_steps} steps so far)",
                    throttle_duration_sec=1.0,
                )
            positions, velocities = self._commands.at(next_time)
            targets = self._stabilizer.correct(
                self._observation, positions, self._phases.at(next_time)
            )
            self._observation = self._backend.step(JointCommand(targets, velocities))
            self._publish(self._observation)

        def _publish(self, observation: Observation) -> None:
            t = self._time_offset + observation.time
            sec, nanosec = seconds_to_sec_nanosec(t)
            msg = self._joint_state_msg
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            msg.position = _doubles(observation.joint_positions)
            msg.velocity = _doubles(observation.joint_velocities)
            msg.effort = _doubles(observation.joint_torques)
            self._joint_pub.publish(msg)
            settings = self.settings
            if observation.step_count % settings.state_publish_every == 0:
                self._odom_pub.publish(self._odometry(observation, sec, nanosec))
                com_in_world = observation.com_position_in_world
                if not bool(np.all(np.isfinite(com_in_world))):
                    raise SimulationError(f"the simulated COM {com_in_world} is not finite")
                com = self._com_msg
                com.header.stamp.sec, com.header.stamp.nanosec = sec, nanosec
                _set_xyz(com.point, com_in_world)
                self._com_pub.publish(com)
                zmp_in_world = observation.zmp_in_world
                if bool(np.all(np.isfinite(zmp_in_world))):
                    zmp = self._zmp_msg
                    zmp.header.stamp.sec, zmp.header.stamp.nanosec = sec, nanosec
                    _set_xyz(zmp.point, zmp_in_world)
                    self._zmp_pub.publish(zmp)
            if observation.step_count % settings.clock_publish_every == 0:
                clock = self._clock_msg
                clock.clock.sec, clock.clock.nanosec = sec, nanosec
                self._clock_pub.publish(clock)

        def _odometry(self, observation: Observation, sec: int, nanosec: int) -> Any:
            """The reused /odom message filled with ``observation`` (stamp sec, nanosec)."""
            msg = self._odometry_msg
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            pose = msg.pose.pose
            _set_xyz(pose.position, observation.base_position_in_world)
            o = pose.orientation
            o.x, o.y, o.z, o.w = observation.base_orientation_in_world.tolist()
            linear, angular = base_twist_in_base(observation)
            twist = msg.twist.twist
            _set_xyz(twist.linear, linear)
            _set_xyz(twist.angular, angular)
            return msg

        def destroy_node(self) -> None:
            """Close the simulator, then destroy the node."""
            self._backend.close()
            super().destroy_node()

    return SimBridgeNode


def make_node(**node_options: Any) -> Any:
    """Create a sim bridge node (rclpy must be initialised).

    Args:
        **node_options: Passed to ``rclpy.node.Node`` (``context``, ``parameter_overrides``).

    Returns:
        The node.
    """
    return _make_node_class()(**node_options)


def spin_bridge(node: Any, executor: Any, stop: threading.Event) -> None:
    """Run the bridge: handle messages, and step whenever a step is due, until ``stop``.

    While steps are due the executor is only polled (timeout 0) between batches of at most
    ``max_steps_per_spin`` steps; otherwise it waits up to 5 ms for a message.

    Args:
        node: The bridge node.
        executor: An executor the node was added to.
        stop: Set to end the loop.
    """
    import rclpy

    while not stop.is_set() and rclpy.ok(context=node.context):
        executor.spin_once(timeout_sec=0.0 if node.ready_to_step() else 0.005)
        node.advance()


def main(args: list[str] | None = None) -> int:
    """Run the sim bridge until SIGINT/SIGTERM and exit 0.

    Args:
        args: Command-line arguments (ROS arguments such as ``--ros-args -p ...``).

    Returns:
        0 on a clean shutdown.
    """
    return run_node(make_node, args, spin=spin_bridge)

if __name__ == "__main__":
    raise SystemExit(main())
