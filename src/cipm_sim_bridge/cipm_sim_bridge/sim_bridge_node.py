"""sim_bridge_node: the PyBullet simulator on the ROS graph, and the clock master.

Publishes:
    ``/clock`` (rosgraph_msgs/Clock) every ``clock_publish_every`` physics steps (default 25:
    10 ms), and every ``idle_clock_period`` wall seconds while the simulator waits (so that a
    late node learns the time); the node itself never uses sim time (its timers run on the
    steady clock);
    ``/robot_description`` (std_msgs/String, transient local): the URDF text;
    ``/joint_states`` (sensor_msgs/JointState, reliable, 5000 deep) on every physics step:
    the 12 joints, position, velocity and effort = the joint motor torque [N·m];
    ``/odom`` (nav_msgs/Odometry, frame ``odom``, child ``base_link``: pose in ``odom``, twist
    in ``base_link``), ``/com/measured`` and ``/zmp/measured`` (geometry_msgs/PointStamped,
    frame ``odom``; the ZMP is the centre of pressure of the ground contacts, not published
    while nothing touches the ground), every ``state_publish_every`` physics steps;
    ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): the walk status (``walk_status``),
    stamped with sim time like every other output;
    ``/imu/data`` (sensor_msgs/Imu, frame ``base_link``, reliable, 5000 deep) every
    ``imu_publish_every`` physics steps (default 1: every step, stamped like that step's
    /joint_states): the pelvis IMU (:mod:`cipm_sim_bridge.imu`), orientation of ``base_link``
    in ``odom``, angular velocity and specific force (+g up at rest) in ``base_link``, through
    the noise of the ``imu.*`` parameters (read-only; all zero by default: the truth); the
    covariance diagonals are the noise standard deviations squared (REP-145; all zero, which
    the message reads as "unknown", for the perfect default).
Subscribes:
    ``/joint_commands`` (trajectory_msgs/JointTrajectory: 12 named joints, header.stamp =
    chunk start, ``time_from_start`` per point): buffered by absolute time; a new chunk
    replaces the buffered points from its first point on. Physics step k (from ``t_k`` to
    ``t_{k+1}``) servos to the command at ``t_{k+1}``, linearly interpolated between points
    (before the first point, the first point);
    ``/gait/reference`` (trajectory_msgs/MultiDOFJointTrajectory): the planned feet, for the
    support phase and the per-foot contact states the stabiliser needs, by the one rule of
    :func:`cipm_core.robot.support.foot_contact_states` on the feet's poses (their pitch
    travels as the orientation): a flat foot on the ground and at rest is FLAT, a pitched
    foot whose toe or heel edge is on the ground and at rest is TOE or HEEL, any other foot
    swings (this is the plan's phase except for the first sample of each single support);
    the stabiliser gives ankle feedback to FLAT stance feet only and keeps a pitched swing
    foot's planned orientation (:mod:`cipm_sim_bridge.stabilizer`);
    ``/energy/totals`` (diagnostic_msgs/DiagnosticArray): only its stamp, the time of the last
    joint state the energy monitor integrated, for pacing (below);
    ``/gait/walk_end`` (std_msgs/Header): where the planner's walk ends. ``/diagnostics`` says
    "walk over" once the simulation reached the end of a plan at rest there, never for a plan
    that ends standing but goes on (a velocity-mode planner's standing chunks).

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

After the walk: once the planner has said on ``/gait/walk_end`` that its walk is planned to its
stop (the stamp: the walk's last sample) and the simulation reached the end of that plan,
standing at rest, the walk is over ("walk over" in the log and on
/diagnostics). Then, with ``exit_after_walk: false`` (default), the world goes on: lockstep
pacing ends with the walk and the simulation runs in real time (times ``real_time_factor``),
the robot standing under its servos on the last command; /clock and /odom are published as
before, /joint_states and /imu/data every ``standing_publish_every`` steps (50 Hz), the node
waking about every 20 ms for the steps due. Once the robot is at rest (every joint and the
pelvis slower than ``REST_SPEED`` for ``REST_STEPS`` steps) its physics sleeps, as a physics
engine deactivates a resting body: the resting state is published at the step times, sim time
goes on, and a command past the walk's end wakes the physics. With
``exit_after_walk: true`` the bridge takes no step after the walk's end: it waits (at most
``exit_wait`` wall seconds) until the energy monitor has reported the last sample, publishes
the final /clock, waits until the reliable readers acknowledged its messages and exits 0 (the
launch file then ends the launch).

Pacing (lockstep, "no sample lost"): /joint_states is reliable with a 5000-sample history; a
subscriber more than 5000 samples behind would lose samples once the writer's history wraps.
The simulator itself can outrun a Python subscriber, and the commands arrive chunks ahead, so
nothing else bounds the lead. While an energy monitor publishes ``/energy/totals`` (whose stamp
is the last sample it integrated), the simulator does not step more than ``monitor_max_lag``
sim seconds (default 2 s = 1000 samples) ahead of it. Without a monitor there is no pacing.
While a planner with its closed loop on publishes ``/gait/feedback_stamp`` (the last state
sample it acted on), the simulator does not step more than ``feedback_max_lag`` (default
10 ms) past it either: a push the robot feels is answered before the robot has moved on.

Bad messages (NaN, wrong joint count or names, non-increasing point times, a chunk starting
before the current sim time minus ``past_tolerance``) are rejected, counted per topic and
logged (throttled); they never reach the simulator and never stop the node. Simulator
settings are read-only after start-up (the world is built once); the stabiliser gains and the
bridge settings can change at run time, and an invalid value is refused with its reason.

Structure: the node converts messages and calls two objects it owns. The stepping policy
(:class:`cipm_sim_bridge.stepping.SteppingPolicy`: start-up clock, start time, lockstep,
pacing, real time, the command and support-phase buffers) decides when a step is due; the
backend (any :class:`cipm_sim_bridge.backend.Backend`, ``SimBridgeNode(backend_factory=...)``,
by default :func:`cipm_sim_bridge.engines.make_backend`: PyBullet, or MuJoCo with the
read-only parameter ``engine`` = ``mujoco``) takes it. /joint_states,
/clock, /odom and the COM and ZMP points are published as serialized bytes written straight
from the arrays (:mod:`cipm_sim_bridge.wire`), /energy/totals is taken serialized and only its
stamp is read. The messages of a batch of steps (at most ``max_steps_per_spin``, between two
checks for incoming messages) are queued and published together, in step order, when the batch
ends: every sample is still published, up to one batch later in wall time; back to back they
wake each subscriber once per batch instead of once per sample, the largest cost of a
publication (about 0.2 ms of the bridge's CPU per wake-up on the 2-core benchmark machine).
At shutdown the node logs how many steps it took (during and after the walk) and how often
a batch of steps ended early, for which reason.

``main()`` exits 0 on SIGINT, SIGTERM, KeyboardInterrupt and ExternalShutdownException.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Header, String
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from cipm_core.errors import CipmError, MessageError, ParameterError, SimulationError
from cipm_core.robot.description import load_robot_description
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.robot.support import support_phase_of_contacts
from cipm_core.rotations import quaternion_to_matrix
from cipm_core.types import FloatArray
from cipm_msgs_py import convert, fastcdr, names
from cipm_msgs_py.arrays import (
    JointTrajectoryArrays,
    check_not_in_past,
    seconds_to_sec_nanosec,
)
from cipm_msgs_py.convert import seconds_to_time_msg
from cipm_msgs_py.fastcdr import stamp_from_cdr
from cipm_msgs_py.log_throttle import LogThrottle
from cipm_msgs_py.node_main import run_node
from cipm_msgs_py.params import declare_parameters_from_dataclass
from cipm_msgs_py.qos import qos_for
from cipm_msgs_py.subscriptions import subscribe_input
from cipm_sim_bridge.backend import (
    Backend,
    ExternalPush,
    JointCommand,
    Observation,
    SimulationConfig,
)
from cipm_sim_bridge.engines import make_backend
from cipm_sim_bridge.imu import ImuModel, ImuNoise
from cipm_sim_bridge.pybullet_backend import PyBulletBackend
from cipm_sim_bridge.stabilizer import STABILIZER_LIMITS, AnkleStabilizer, StabilizerConfig
from cipm_sim_bridge.stepping import (
    BridgeSettings,
    CommandBuffer,
    StartupClock,
    StepBlock,
    SteppingPolicy,
)
from cipm_sim_bridge.wire import JointStateWire, StampedDoublesWire, clock_wire

__all__ = [
    "BackendFactory",
    "BridgeSettings",
    "CommandBuffer",
    "ODOMETRY_FIELDS",
    "PushParameters",
    "SimBridgeNode",
    "base_twist_in_base",
    "main",
    "odometry_values",
    "spin_bridge",
]

#: Builds the simulator from the (read-only) simulator parameters.
BackendFactory = Callable[[SimulationConfig], Backend]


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


def odometry_values(observation: Observation) -> list[float]:
    """The /odom fields of an observation, in the order of :data:`ODOMETRY_FIELDS`.

    Pose of ``base_link`` in ``odom`` (position [m], orientation quaternion x, y, z, w), twist
    in ``base_link`` (linear [m/s], angular [rad/s]).
    """
    linear, angular = base_twist_in_base(observation)
    return [
        *observation.base_position_in_world.tolist(),
        *observation.base_orientation_in_world.tolist(),
        *linear.tolist(),
        *angular.tolist(),
    ]


def _backend_label(backend: Backend) -> str:
    """The simulator's name in the log ("PyBullet" for the default backend, "MuJoCo")."""
    if isinstance(backend, PyBulletBackend):
        return "PyBullet"
    if type(backend).__name__ == "MujocoBackend":
        return "MuJoCo"
    return type(backend).__name__


SIM_EXCLUDE = ("pushes", "joint_damping")  # not ROS parameters (a tuple of objects, None)
SIM_RANGES = {
    "dt": (0.0001, 0.02),
    "solver_iterations": (1, 1000),
    "gravity": (0.0, 20.0),
    "position_gain": (0.001, 1.0),
    "velocity_gain": (0.0, 10.0),
    "effort_scale": (0.01, 10.0),
    "lateral_friction": (0.0, 10.0),
    "foot_spinning_friction": (0.0, 0.1),
}
STABILIZER_RANGES = {name: (0.0, upper) for name, upper in STABILIZER_LIMITS.items()}
#: The /odom fields written per publication, in the order of :func:`odometry_values`.
ODOMETRY_FIELDS = (
    "pose.pose.position.x", "pose.pose.position.y", "pose.pose.position.z",
    "pose.pose.orientation.x", "pose.pose.orientation.y", "pose.pose.orientation.z",
    "pose.pose.orientation.w",
    "twist.twist.linear.x", "twist.twist.linear.y", "twist.twist.linear.z",
    "twist.twist.angular.x", "twist.twist.angular.y", "twist.twist.angular.z",
)


class SimBridgeNode(Node):
    """The simulator bridge: ROS messages in and out, a stepping policy, a backend.

    Args:
        backend_factory: Builds the simulator from the simulator parameters (default
            :func:`cipm_sim_bridge.engines.make_backend`: the engine the ``engine``
            parameter names, PyBullet by default; tests pass a
            :class:`cipm_sim_bridge.mock_backend.MockBackend`).
        context: rclpy context; the default one if None.
        parameter_overrides: Start-up parameter values (besides the command line's).

    Raises:
        ParameterError: An invalid start-up parameter.
        SimulationError: The backend cannot be built.
    """

    def __init__(
        self,
        *,
        backend_factory: BackendFactory = make_backend,
        context: Context | None = None,
        parameter_overrides: list[Parameter] | None = None,
    ) -> None:
        super().__init__(
            names.SIM_BRIDGE_NODE, context=context, parameter_overrides=parameter_overrides
        )
        self._throttle = LogThrottle()  # throttled lines: decided before they are built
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
        self._settings = declare_parameters_from_dataclass(
            self, "", BridgeSettings(), on_change=self._on_settings
        )
        self._imu_params = declare_parameters_from_dataclass(
            self,
            "imu",
            ImuNoise(),
            read_only=tuple(ImuNoise.__dataclass_fields__),
        )
        self._imu = ImuModel(self._imu_params.value)
        push = self._push_params.value
        config = replace(
            self._sim_params.value,
            pushes=(push.to_push(),) if push.duration > 0.0 else (),
        )
        self._config = config
        self._backend = backend_factory(config)
        self._kinematics = RobotKinematics(load_robot_description(self._backend.urdf_path))
        self._stabilizer = AnkleStabilizer(
            self._stabilizer_params.value, self._backend.joint_names, self._kinematics
        )
        self._policy = SteppingPolicy(
            self._settings.value, self._backend.dt, len(self._backend.joint_names)
        )
        self._observation: Observation | None = None
        self._rejected = {
            names.JOINT_COMMANDS_TOPIC: 0,
            names.GAIT_REFERENCE_TOPIC: 0,
            names.ENERGY_TOTALS_TOPIC: 0,
        }
        self._node_wall_start = time.monotonic()
        self._steps_at_last_idle = -1
        self._monitor_present = False
        self._batches = 0
        self._waits: dict[StepBlock, int] = {b: 0 for b in StepBlock if b is not StepBlock.READY}

        def publisher(msg_type: type, topic: str) -> Publisher:
            return self.create_publisher(msg_type, topic, qos_for(topic))

        self._clock_pub = publisher(ClockMsg, names.CLOCK_TOPIC)
        self._description_pub = publisher(String, names.ROBOT_DESCRIPTION_TOPIC)
        self._joint_pub = publisher(JointState, names.JOINT_STATES_TOPIC)
        self._odom_pub = publisher(Odometry, names.ODOM_TOPIC)
        self._com_pub = publisher(PointStamped, names.COM_MEASURED_TOPIC)
        self._zmp_pub = publisher(PointStamped, names.ZMP_MEASURED_TOPIC)
        self._imu_pub = publisher(Imu, names.IMU_TOPIC)
        self._description_pub.publish(
            String(data=Path(self._backend.urdf_path).read_text(encoding="utf-8"))
        )
        # Latched inputs also take volatile publishers (ros2 topic pub): subscriptions.py.
        # Every message taken is counted, so that spin_bridge drains the queues each wake-up.
        self.inputs_taken = 0
        # The walk's chunks taken (commands and references, good or bad) [messages]: on
        # /diagnostics, so that a runner sees a bridge working through a backlog of them (a
        # flood) as progress, and a pipeline whose chunks stopped coming as frozen.
        self.chunks_taken = 0
        subscribe_input(
            self, JointTrajectory, names.JOINT_COMMANDS_TOPIC, self._on_commands,
            on_take=self._count_chunk,
        )
        subscribe_input(
            self,
            MultiDOFJointTrajectory,
            names.GAIT_REFERENCE_TOPIC,
            self._on_reference,
            raw=True,  # serialized bytes, read with numpy (fastcdr)
            on_take=self._count_chunk,
        )
        subscribe_input(
            self,
            DiagnosticArray,
            names.ENERGY_TOTALS_TOPIC,
            self._on_energy_totals,
            raw=True,  # only the stamp is read
            on_take=self._count_input,
        )
        self.create_subscription(
            Header, names.FEEDBACK_STAMP_TOPIC, self._on_feedback_stamp,
            qos_for(names.FEEDBACK_STAMP_TOPIC),
        )
        subscribe_input(
            self, Header, names.WALK_END_TOPIC, self._on_walk_end, on_take=self._count_input
        )
        self._feedback_present = False
        self._diagnostics_pub = publisher(DiagnosticArray, names.DIAGNOSTICS_TOPIC)
        self._plan_end = math.nan  # [s] last reference sample
        self._plan_at_rest = False  # whether that sample is the planned walk's standing end
        self._walk_end = math.nan  # [s] the walk's end as the planner announced it
        self._finishing_since = math.nan  # [s] wall time exit_after_walk's wait began
        self.done = False  # exit_after_walk: the walk is over and the node has finished
        self._at_rest_steps = 0  # consecutive steps after the walk with the robot at rest
        self._slept_steps = 0  # steps after the walk without a physics step (asleep)
        self._asleep = False
        self._last_step_wall = time.monotonic()
        self._reported: tuple[bytes, str] | None = None  # (level, message) last on /diagnostics
        self._last_report_wall = -math.inf
        self._idle_timer = self.create_timer(
            self._settings.value.idle_clock_period,
            self._on_idle_timer,
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )
        # Every per-step stream goes out as bytes written from the arrays (wire.py), and the
        # messages of one batch of steps are queued and published together at its end
        # (_flush): each publication that finds a subscriber asleep wakes it, which costs the
        # publisher ~0.2 ms on a 2-core VM; back to back, one wake-up serves many samples.
        self._joint_wire = JointStateWire(self._backend.joint_names)
        odometry = Odometry()
        odometry.header.frame_id = names.ODOM_FRAME
        odometry.child_frame_id = names.BASE_FRAME
        self._odometry_wire = StampedDoublesWire(odometry, ODOMETRY_FIELDS)
        point = PointStamped()
        point.header.frame_id = names.ODOM_FRAME
        self._point_wire = StampedDoublesWire(point, ("point.x", "point.y", "point.z"))
        self._imu_wire = StampedDoublesWire(
            convert.imu_template(self._imu.noise.covariance_diagonals, names.BASE_FRAME),
            convert.IMU_FIELDS,
        )
        self._outbox: list[tuple[Publisher, bytes]] = []
        self._publish_clock(0.0)
        self.get_logger().info(
            f"{_backend_label(self._backend)} ready ({'GUI' if config.gui else 'headless'}, dt"
            f" {self._backend.dt} s, {config.solver_iterations} solver iterations,"
            f" {'lockstep' if self.settings.lockstep else 'real time'}); waiting for"
            f" {names.JOINT_COMMANDS_TOPIC}"
        )

    # ------------------------------------------------------------------ state

    @property
    def settings(self) -> BridgeSettings:
        """Current bridge settings."""
        return self._settings.value

    @property
    def imu_noise(self) -> ImuNoise:
        """The simulated IMU's errors (the ``imu.*`` parameters)."""
        return self._imu.noise

    @property
    def backend(self) -> Backend:
        """The simulator this node steps."""
        return self._backend

    @property
    def policy(self) -> SteppingPolicy:
        """The stepping policy (start-up clock, lockstep, pacing, buffers)."""
        return self._policy

    @property
    def sim_time(self) -> float:
        """Current simulated time [s] (the clock before the robot exists)."""
        return self._policy.sim_time(self.step_count)

    @property
    def step_count(self) -> int:
        """Steps of the simulation: physics steps, plus those the robot slept at rest."""
        if self._observation is None:
            return 0
        return self._observation.step_count + self._slept_steps

    @property
    def asleep(self) -> bool:
        """After the walk: the robot is at rest and its physics sleeps (see the module doc)."""
        return self._asleep

    @property
    def rejected(self) -> dict[str, int]:
        """Rejected messages per topic."""
        return dict(self._rejected)

    @property
    def held_steps(self) -> int:
        """Real-time steps taken with the last command held (commands ran out)."""
        return self._policy.held_steps

    @property
    def waits(self) -> dict[StepBlock, int]:
        """How often a batch of steps ended for each reason other than its size limit."""
        return dict(self._waits)

    def _reject(self, topic: str, error: CipmError) -> None:
        self._rejected[topic] += 1
        if self._throttle.ready(f"rejected {topic}", 1.0):
            self.get_logger().warning(
                f"rejected {topic} message #{self._rejected[topic]}: {error}"
            )

    def _on_stabilizer(self, config: StabilizerConfig) -> None:
        self._stabilizer = AnkleStabilizer(config, self._backend.joint_names, self._kinematics)

    def _on_settings(self, settings: BridgeSettings) -> None:
        self._policy.settings = settings

    def _count_input(self) -> None:
        self.inputs_taken += 1

    def _count_chunk(self) -> None:
        self.inputs_taken += 1
        self.chunks_taken += 1

    # ------------------------------------------------------------------ inputs

    def _on_commands(self, msg: JointTrajectory) -> None:
        try:
            chunk = convert.joint_trajectory_from_msg(msg)
            if self._observation is None:
                self._start(chunk)  # a late first chunk still starts the run (warned)
            else:
                check_not_in_past(
                    "joint command chunk",
                    chunk.start_time,
                    self.sim_time,
                    self.settings.past_tolerance,
                )
            self._policy.add_commands(chunk)
        except (MessageError, SimulationError) as error:
            self._reject(names.JOINT_COMMANDS_TOPIC, error)

    def _on_reference(self, msg: bytes | MultiDOFJointTrajectory) -> None:
        try:
            chunk = fastcdr.reference_chunk_from_wire(msg)
        except MessageError as error:
            self._reject(names.GAIT_REFERENCE_TOPIC, error)
            return
        left, right = chunk.left_contact, chunk.right_contact
        self._policy.add_phases(
            chunk.times,
            support_phase_of_contacts(left, right),  # = chunk.support_phase
            np.stack([left, right], axis=1),
            chunk.foot_pitch,
        )
        # The latest chunk wins: it replaces the plan from its start on (a replanned step).
        self._plan_end = chunk.end_time
        self._plan_at_rest = chunk.ends_at_rest

    def _on_energy_totals(self, msg: bytes | DiagnosticArray) -> None:
        try:
            if isinstance(msg, bytes):
                sec, nanosec = stamp_from_cdr(msg)
            else:
                sec, nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec
        except MessageError as error:
            self._reject(names.ENERGY_TOTALS_TOPIC, error)
            return
        stamp = sec + nanosec * 1e-9
        previous = self._policy.monitor_time
        if self._policy.monitor_reported(stamp, self.sim_time):
            if self._throttle.ready("monitor went back", 5.0):
                self.get_logger().warning(
                    f"{names.ENERGY_TOTALS_TOPIC} went back from {previous:.3f} s to "
                    f"{stamp:.3f} s: the energy monitor restarted (or was reset); pacing now "
                    f"counts from {self.sim_time:.3f} s, and its totals lack the samples before "
                    "its first one"
                )

    def _on_walk_end(self, msg: Header) -> None:
        """The planner planned its walk's last chunk, which ends at the stamp."""
        self._walk_end = msg.stamp.sec + msg.stamp.nanosec * 1e-9

    def _on_feedback_stamp(self, msg: Header) -> None:
        """The planner's closed loop acted on the state up to the stamp (lockstep pacing)."""
        self._policy.feedback_reported(msg.stamp.sec + msg.stamp.nanosec * 1e-9)

    def _start(self, chunk: JointTrajectoryArrays) -> None:
        """Stand the robot in the chunk's first posture at the chunk's first point time.

        Starting at the command's own time, not at the time it arrived, keeps the run
        independent of message timing.

        Raises:
            SimulationError: The backend refuses the posture (the run does not start).
        """
        s = self.settings
        before = self._policy.clock_before_start
        first_time = float(chunk.times[0])
        observation = self._backend.reset(
            chunk.positions[0], base_xy_in_world=(s.initial_base_x, s.initial_base_y)
        )
        if self._policy.start(first_time, time.monotonic()):
            self.get_logger().warning(
                f"first command ({first_time:.3f} s) arrived after the clock passed it"
                f" ({before:.3f} s); the run starts late and is not reproducible"
            )
        self._observation = observation
        self._last_step_wall = time.monotonic()  # the stall clock starts with the robot
        self._stabilizer.reset()
        self._publish(observation)
        self._flush()
        self.get_logger().info(
            f"robot standing at sim time {self._policy.time_offset:.3f} s; pelvis at"
            f" {np.round(observation.base_position_in_world, 4).tolist()} m"
        )

    def _advance_startup_clock(self) -> None:
        """Before the first command: one jump of the clock from 0 to ``startup_time``."""
        s = self.settings
        elapsed = time.monotonic() - self._node_wall_start
        matched = self._joint_pub.get_subscription_count() if elapsed >= s.startup_wait else 0
        action = self._policy.startup_clock(elapsed, matched)
        if action is StartupClock.WAIT_FOR_SUBSCRIBERS:
            if self._throttle.ready("waiting for subscribers", 2.0):
                self.get_logger().info(
                    f"waiting for {s.min_state_subscribers} /joint_states subscribers"
                    f" ({matched} matched)"
                )
        elif action is StartupClock.JUMP_WITHOUT_SUBSCRIBERS:
            self.get_logger().warning(
                f"starting after {elapsed:.1f} s with {matched} of"
                f" {s.min_state_subscribers} /joint_states subscribers matched; the"
                " missing ones will lose the first samples"
            )
        if action in (StartupClock.JUMP, StartupClock.JUMP_WITHOUT_SUBSCRIBERS):
            self._publish_clock(self._policy.clock_before_start)

    def _on_idle_timer(self) -> None:
        steps = self.step_count
        now = time.monotonic()
        if steps == self._steps_at_last_idle:
            self._publish_clock(self.sim_time)
        else:
            self._last_step_wall = now
        self._steps_at_last_idle = steps
        self._report_progress(now)

    @property
    def walk_over(self) -> bool:
        """Whether the simulation reached, at rest, the walk's end /gait/walk_end announced."""
        return (
            self._observation is not None
            and abs(self._plan_end - self._walk_end) <= 1e-6  # False while either is NaN
            and self._plan_at_rest
            and self.sim_time >= self._plan_end - 1e-6
        )

    def _check_walk_over(self, wall_time: float) -> None:
        """At the walk's end: go on standing in real time, or (exit_after_walk) finish."""
        if self._policy.walk_over or not math.isnan(self._finishing_since):
            return
        if not self.walk_over:
            return
        if self.settings.exit_after_walk:
            self._finishing_since = wall_time
            self.get_logger().info(
                f"walk over at sim time {self.sim_time:.3f} s; exit_after_walk is true: the"
                " bridge takes no more steps and ends once the energy monitor has the last"
                " sample"
            )
        else:
            self._policy.end_walk(self.step_count, wall_time)
            self.get_logger().info(
                f"walk over at sim time {self.sim_time:.3f} s; the simulation goes on in real"
                " time, the robot standing under its servos (exit_after_walk:=true ends the"
                " bridge at the walk's end instead)"
            )

    def _finish_when_reported(self, wall_time: float) -> None:
        """exit_after_walk: end once the monitor reported the last sample (or after exit_wait)."""
        end = self.sim_time
        reported = not self._monitor_present or self._policy.monitor_time >= end - 1e-6
        waited = wall_time - self._finishing_since
        if not reported and waited < self.settings.exit_wait:
            return
        if not reported:
            self.get_logger().warning(
                f"the energy monitor reported samples up to {self._policy.monitor_time:.3f} s"
                f" only, {waited:.1f} s after the walk's end at {end:.3f} s; ending anyway"
                " (exit_wait)"
            )
        self._publish_clock(end)
        self._report_progress(wall_time, force=True)
        self._wait_for_acknowledgements()
        self.get_logger().info(
            f"the walk is over at sim time {end:.3f} s: sim_bridge_node ends (exit code 0)"
        )
        self.done = True

    def _wait_for_acknowledgements(self, timeout: float = 5.0) -> None:
        """Wait until the reliable readers have every message (the last samples included)."""
        for pub in (self._joint_pub, self._imu_pub, self._odom_pub, self._clock_pub,
                    self._com_pub, self._zmp_pub, self._diagnostics_pub):
            if not pub.wait_for_all_acked(Duration(seconds=timeout)):
                self.get_logger().warning(
                    f"{pub.topic_name}: not every reader acknowledged the last messages within"
                    f" {timeout} s"
                )

    def walk_status(self, wall_time: float) -> tuple[bytes, str]:
        """The bridge's state for /diagnostics: (DiagnosticStatus level, message).

        OK while it steps and once the simulation reached the end of a plan that ends at
        rest where the planner said its walk ends (/gait/walk_end: the walk is over; a plan
        that ends standing but goes on, a velocity-mode planner's, is not the end); WARN when
        no physics step was taken for ``stall_report_after`` wall seconds, saying what the
        next step waits for since when.
        """
        t = self.sim_time
        if self._observation is None:
            return DiagnosticStatus.OK, f"waiting for the first {names.JOINT_COMMANDS_TOPIC} chunk"
        if self.walk_over:
            after = (
                "; the simulation goes on in real time, the robot standing"
                if self._policy.walk_over else ""
            )
            return DiagnosticStatus.OK, (
                f"walk over: the simulation reached the end of the plan, standing at rest,"
                f" at {self._plan_end:.3f} s{after}"
            )
        stalled = wall_time - self._last_step_wall
        if stalled < self.settings.stall_report_after:
            return DiagnosticStatus.OK, "stepping"
        block = self._block()
        if block is StepBlock.READY:
            return DiagnosticStatus.OK, "stepping"  # due now: nothing is waited for
        hole = self._policy.commands.hole_around(t + self._backend.dt)
        detail = {
            StepBlock.COMMANDS: (
                f" (a hole in the commands from {hole[0]:.3f} s to {hole[1]:.3f} s: a chunk is"
                " missing)"
                if hole
                else f" (commands end at {self._policy.commands.last_time:.3f} s)"
            ),
            StepBlock.SUPPORT_PHASE: f" (reference ends at {self._policy.phases.last_time:.3f} s)",
            StepBlock.MONITOR: f" (its last report: {self._policy.monitor_time:.3f} s)",
            StepBlock.FEEDBACK: f" (its last stamp: {self._policy.feedback_time:.3f} s)",
        }.get(block, "")
        return DiagnosticStatus.WARN, (
            f"stalled at sim time {t:.3f} s for {stalled:.1f} s: {block.value}{detail}"
        )

    def _report_progress(self, wall_time: float, force: bool = False) -> None:
        """Publish the walk status on a change and every second; log a change (a stall: each time).

        The repetition lets a subscriber that joins late (``ros2 topic echo /diagnostics``
        after the walk, a tool whose subscription matched after the change) learn the state.
        """
        level, message = self.walk_status(wall_time)
        changed = self._reported is None or (level, message.split(" for ")[0]) != (
            self._reported[0], self._reported[1].split(" for ")[0]
        )
        stalled = level != DiagnosticStatus.OK
        if not (changed or force) and wall_time - self._last_report_wall < 1.0:
            return
        self._reported, self._last_report_wall = (level, message), wall_time
        if stalled:
            self.get_logger().warning(message)
        elif changed and message.startswith("walk over"):
            self.get_logger().info(message)
        self._diagnostics_pub.publish(convert.diagnostic_report(
            seconds_to_time_msg(self.sim_time), level, f"{names.SIM_BRIDGE_NODE}: walk", message,
            {
                "sim_time [s]": f"{self.sim_time:.6f}",
                "plan_end [s]": f"{self._plan_end:.6f}",
                "commands_end [s]": f"{self._policy.commands.last_time:.6f}",
                "monitor [s]": f"{self._policy.monitor_time:.6f}",
                "chunks_taken": f"{self.chunks_taken}",
            },
            hardware_id="pybullet",
        ))

    # ------------------------------------------------------------------ stepping

    def _block(self) -> StepBlock:
        if not math.isnan(self._finishing_since):
            return StepBlock.WALK_OVER
        steps = self.step_count
        return self._policy.block(
            steps,
            time.monotonic(),
            stabilizer_enabled=self._stabilizer.config.enabled,
            monitor_present=self._monitor_present,
            feedback_present=self._feedback_present,
        )

    def ready_to_step(self) -> bool:
        """Whether a physics step may be taken now (lockstep: commands cover it)."""
        return self._block() is StepBlock.READY

    def wait_time(self) -> float:
        """How long the spin loop may wait for a message before the next batch [s].

        0 when a step is due; in real time and after the walk, until about 20 ms of steps are
        due (one wake-up per batch, not per 5 ms); else 5 ms.
        """
        if self.ready_to_step():
            return 0.0
        if self._observation is None or not math.isnan(self._finishing_since):
            return 0.005
        batch = min(self.settings.max_steps_per_spin, max(1, round(0.02 / self._backend.dt)))
        wait = self._policy.wall_until_due(self.step_count, time.monotonic(), batch)
        return 0.005 if math.isinf(wait) else min(max(wait, 0.001), 0.1)

    def advance(self) -> int:
        """Take the physics steps that are due, at most ``max_steps_per_spin``, then publish.

        The messages of the steps are queued while stepping and published together at the
        end, in step order (also when a step raises).

        Returns:
            Steps taken.
        """
        if self._observation is None:
            self._advance_startup_clock()
            return 0
        now = time.monotonic()
        self._check_walk_over(now)
        if not math.isnan(self._finishing_since):
            if not self.done:
                self._finish_when_reported(now)
            return 0
        if not self._policy.walk_over:
            # Whether an energy monitor paces the run, looked up once per batch (a graph
            # query per step would cost as much as the step's own bookkeeping); after the
            # walk nothing paces the simulation but the wall clock.
            self._monitor_present = self.count_publishers(names.ENERGY_TOTALS_TOPIC) > 0
            self._feedback_present = self.count_publishers(names.FEEDBACK_STAMP_TOPIC) > 0
        limit = self.settings.max_steps_per_spin
        taken = 0
        try:
            while taken < limit:
                block = self._block()
                if block is not StepBlock.READY:
                    self._waits[block] += 1
                    break
                self._step()
                taken += 1
        finally:
            self._flush()
        if taken:
            self._batches += 1
            self._policy.discard_done(self.step_count)
        return taken

    def _step(self) -> None:
        observation = self._observation
        assert observation is not None
        steps = self.step_count
        if self._policy.walk_over and self._sleeps(observation, self.sim_time + self._backend.dt):
            self._slept_steps += 1  # nothing to compute: the resting state, one step later
            self._publish(observation)
            return
        command = self._policy.command(steps)
        if command.held:  # never after the walk: standing on the last command is its end
            if self._throttle.ready("commands ran out", 1.0):
                self.get_logger().warning(
                    f"commands ran out at sim time {self._policy.commands.last_time:.3f} s;"
                    f" holding the last one ({self._policy.held_steps} steps so far)"
                )
        targets = self._stabilizer.correct(
            observation,
            command.positions,
            command.support_phase,
            command.contacts,
            command.foot_pitch,
        )
        self._observation = self._backend.step(JointCommand(targets, command.velocities))
        self._publish(self._observation)

    def _sleeps(self, observation: Observation, end_time: float) -> bool:
        """After the walk: whether this step's physics sleeps (the robot at rest, no new plan).

        The robot is at rest when every joint and the pelvis move slower than
        :data:`REST_SPEED` for :data:`REST_STEPS` steps in a row; a command past the walk's
        end (a new plan) wakes it.
        """
        if self._policy.commands.last_time > self._policy.walk_end_time + 1e-9:
            if self._asleep:
                self._asleep, self._at_rest_steps = False, 0
                self.get_logger().info(f"new commands at sim time {end_time:.3f} s: awake")
            return False
        if self._asleep:
            return True
        speed = max(
            float(np.max(np.abs(observation.joint_velocities))),
            float(np.max(np.abs(observation.base_linear_velocity_in_world))),
            float(np.max(np.abs(observation.base_angular_velocity_in_world))),
        )
        self._at_rest_steps = self._at_rest_steps + 1 if speed < REST_SPEED else 0
        if self._at_rest_steps >= REST_STEPS:
            self._asleep = True
            self.get_logger().info(
                f"at rest since sim time {end_time - REST_STEPS * self._backend.dt:.3f} s"
                f" (every joint and the pelvis slower than {REST_SPEED} rad/s or m/s): the"
                " physics sleeps, the resting state is published at every step time"
            )
        return False

    # ------------------------------------------------------------------ outputs

    def _publish_clock(self, sim_time: float) -> None:
        self._flush()
        self._clock_pub.publish(clock_wire(*seconds_to_sec_nanosec(sim_time)))

    def _flush(self) -> None:
        """Publish the queued messages, in the order they were queued."""
        outbox, self._outbox = self._outbox, []
        for publisher, data in outbox:
            publisher.publish(data)

    def _publish(self, observation: Observation, steps: int | None = None) -> None:
        """Queue the messages of one observation at step ``steps`` (sent by :meth:`_flush`).

        ``steps`` defaults to :attr:`step_count` (the step just taken or slept).

        After the walk /joint_states and /imu/data go out every ``standing_publish_every``
        steps only.
        """
        if steps is None:
            steps = self.step_count
        sec, nanosec = seconds_to_sec_nanosec(self._policy.sim_time(steps))
        outbox = self._outbox
        settings = self.settings
        if self._policy.walk_over and steps % settings.standing_publish_every:
            if steps % settings.clock_publish_every == 0:
                outbox.append((self._clock_pub, clock_wire(sec, nanosec)))
            if steps % settings.state_publish_every == 0:
                self._publish_state(observation, sec, nanosec)
            return
        outbox.append(
            (
                self._joint_pub,
                self._joint_wire.encode(
                    sec,
                    nanosec,
                    observation.joint_positions,
                    observation.joint_velocities,
                    observation.joint_torques,
                ),
            )
        )
        if steps % settings.state_publish_every == 0:
            self._publish_state(observation, sec, nanosec)
        if steps % settings.imu_publish_every == 0:
            imu = self._imu.measure(observation.imu)
            values = convert.imu_values(
                imu.orientation, imu.angular_velocity, imu.linear_acceleration
            )
            outbox.append((self._imu_pub, self._imu_wire.encode(sec, nanosec, values)))
        if steps % settings.clock_publish_every == 0:
            outbox.append((self._clock_pub, clock_wire(sec, nanosec)))

    def _publish_state(self, observation: Observation, sec: int, nanosec: int) -> None:
        """Queue /odom, /com/measured and /zmp/measured (the ZMP only while a foot touches)."""
        outbox = self._outbox
        odometry = self._odometry_wire.encode(sec, nanosec, odometry_values(observation))
        outbox.append((self._odom_pub, odometry))
        com_in_world = observation.com_position_in_world.tolist()
        if not all(math.isfinite(v) for v in com_in_world):
            raise SimulationError(f"the simulated COM {com_in_world} is not finite")
        outbox.append((self._com_pub, self._point_wire.encode(sec, nanosec, com_in_world)))
        zmp_in_world = observation.zmp_in_world.tolist()
        if all(math.isfinite(v) for v in zmp_in_world):
            outbox.append((self._zmp_pub, self._point_wire.encode(sec, nanosec, zmp_in_world)))

    def stepping_summary(self) -> str:
        """What the node logs at shutdown: the steps it took and why batches ended early."""
        walk = self.step_count
        if self._policy.walk_over:
            walk = round((self._policy.walk_end_time - self._policy.time_offset)
                         / self._backend.dt)
        standing = self.step_count - walk
        after = (
            f" and {standing} after it ({standing * self._backend.dt:.3f} s standing in real"
            " time)"
            if self._policy.walk_over else ""
        )
        waits = "; ".join(
            f"{'once' if n == 1 else f'{n} times'} because {block.value}"
            for block, n in self._waits.items() if n
        )
        return (
            f"took {walk} physics steps during the walk{after}, in {self._batches} batches"
            f" of at most {self.settings.max_steps_per_spin} steps; a batch ended before that"
            f" limit {waits or 'never'}"
        )

    def destroy_node(self) -> None:
        """Log the stepping summary, close the simulator, then destroy the node."""
        self.get_logger().info(self.stepping_summary())
        self._backend.close()
        super().destroy_node()


#: After the walk, a robot whose joints and pelvis all move slower than this [rad/s, m/s] for
#: REST_STEPS steps in a row is at rest: its physics sleeps (as a physics engine deactivates a
#: resting body) until a command past the walk's end wakes it.
REST_SPEED = 1e-3
REST_STEPS = 250  # 0.5 s at the 2 ms step

# Input messages taken per wake-up at most, then the batch runs: a flood the bridge cannot keep
# up with waits in the keep-all chunk readers (nothing is lost) but cannot stop the physics.
_DRAIN_LIMIT = 256


def spin_bridge(node: SimBridgeNode, executor: Executor, stop: threading.Event) -> None:
    """Run the bridge: handle messages, and step whenever a step is due, until ``stop``.

    While steps are due the executor is only polled (timeout 0) between batches of at most
    ``max_steps_per_spin`` steps; otherwise it waits up to 5 ms for a message (in real time and
    after the walk: until about 20 ms of steps are due). Each wake-up takes the queued input
    messages (at most ``_DRAIN_LIMIT``) before the next batch. It also ends when the node is
    done (``exit_after_walk``: the walk is over).

    Args:
        node: The bridge node.
        executor: An executor the node was added to.
        stop: Set to end the loop.
    """
    while not stop.is_set() and not node.done and rclpy.ok(context=node.context):
        executor.spin_once(timeout_sec=node.wait_time())
        # Drain: take the queued inputs before stepping on, so that a batch of steps never
        # leaves a backlog behind it (qos.py: the chunk readers keep all).
        for _ in range(_DRAIN_LIMIT):
            taken = node.inputs_taken
            executor.spin_once(timeout_sec=0.0)
            if node.inputs_taken == taken:
                break
        node.advance()


def main(args: list[str] | None = None) -> int:
    """Run the sim bridge until SIGINT/SIGTERM and exit 0.

    Args:
        args: Command-line arguments (ROS arguments such as ``--ros-args -p ...``).

    Returns:
        0 on a clean shutdown.
    """
    return run_node(SimBridgeNode, args, spin=spin_bridge)


if __name__ == "__main__":
    raise SystemExit(main())
