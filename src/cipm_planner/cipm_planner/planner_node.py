"""planner_node: plans the walk online, one step ahead at a time, and publishes references.

Publishes (docs/contract.md):
    ``/gait/reference`` (trajectory_msgs/MultiDOFJointTrajectory): one chunk per step, at
    least ``steps_ahead`` step periods ahead of the clock; joint_names ``com, left_foot,
    right_foot, zmp``; header.stamp = chunk start.
    ``/gait/com_reference``, ``/gait/zmp_reference`` (geometry_msgs/PointStamped): the
    reference at the current time, every ``update_period``.
    ``/gait/support_phase`` (std_msgs/UInt8): on change (0 double, 1 left, 2 right).
    ``/gait/footsteps`` (visualization_msgs/MarkerArray) and ``/gait/footstep_plan``
    (nav_msgs/Path, stamps = landing times): the footholds planned so far, on change.
    ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): what it did about a step found
    infeasible (WARN replanned or stopping, ERROR aborted).
Subscribes:
    ``/cmd_vel`` (geometry_msgs/Twist): linear.x sets the step length (v T) of the next
    unplanned step; 0 stops the walk; out-of-range or sideways requests are refused with a
    warning.
    ``/gait/reference_rejections`` (diagnostic_msgs/DiagnosticArray): chunks the IK node
    cannot follow, named by the CRC-32 of their bytes. The planner plans that step again
    (:meth:`cipm_core.gait.online.OnlineWalk.reject`): with the previous step's parameters
    (undoing the /cmd_vel or parameter change that made it infeasible), else as the closing
    step, else it aborts the walk; each outcome is logged and put on ``/diagnostics``, never
    silent. A rejection of a chunk that is not one of its current ones (replaced already, or
    someone else's) is ignored.

Parameters: ``urdf_path`` (read-only; empty: the project's URDF), ``model`` (lipm, cipm,
ipm), ``steps_ahead``, ``start_delay``, ``update_period``, ``gait.*`` (GaitParameters but its
robot facts), ``lipm.com_height``, ``cipm.radius``, ``cipm.linearized``, ``ipm.radius``. The
robot facts of the walk (point mass, leg reach, foot separation = hip width, sole size) come
from the URDF at ``urdf_path``, not from parameters. Changes at run time take effect from
the next unplanned step; an invalid or infeasible value is refused with the reason and the
node keeps the old one. The library does the work
(:class:`cipm_core.gait.online.OnlineWalk`); this node only converts. Runs on sim time with
``use_sim_time:=true`` (/clock from the sim bridge).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, PoseStamped, Twist
from nav_msgs.msg import Path
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from std_msgs.msg import UInt8
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from cipm_core.errors import CipmError, InfeasibleStepError, ParameterError
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.online import OnlineWalk, Recovery, RecoveryEvent
from cipm_core.gait.parameters import (
    ROBOT_FACT_FIELDS,
    CipmParameters,
    GaitParameters,
    IpmParameters,
    LipmParameters,
    ModelParameters,
)
from cipm_core.gait.pattern import GaitPlanner, validate_reach
from cipm_core.gait.registry import MODEL_NAMES, make_model
from cipm_core.gait.trajectory import Footstep, SupportPhase
from cipm_core.robot.description import load_robot_description, load_robot_dimensions
from cipm_core.robot.feasibility import KNEE_MARGIN, RobotFeasibility
from cipm_core.robot.kinematics import RobotKinematics
from cipm_msgs_py import convert, fastcdr, names
from cipm_msgs_py.arrays import ReferenceChunk
from cipm_msgs_py.fastcdr import chunk_key
from cipm_msgs_py.node_main import run_node
from cipm_msgs_py.params import declare_parameters_from_dataclass
from cipm_msgs_py.qos import qos_for

# gait.* fields that are robot facts: read from the URDF (urdf_path), never parameters.
ROBOT_FACT_PARAMETERS = tuple(f"gait.{name}" for name in ROBOT_FACT_FIELDS)


@dataclass(frozen=True)
class PlannerRobotSource:
    """Where the planner node reads the robot from.

    Attributes:
        urdf_path: URDF of the robot; empty for the project's own (read at start-up). Its
            total mass is the point mass (gait.mass), thigh + shank the reach
            (gait.max_leg_length), the hip width the foot separation, the sole box the foot
            size.
    """

    urdf_path: str = ""


@dataclass(frozen=True)
class PlannerNodeParameters:
    """Parameters of the planner node.

    Attributes:
        model: Single-support pendulum model: lipm, cipm or ipm.
        steps_ahead: Step periods planned beyond the current time (>= 1).
        start_delay: Time from the first valid clock reading to the walk start [s].
        update_period: Period of the planning / current-reference timer [s].
        gait: Walk parameters (step length, period, double-support share, ...).
        lipm: LIPM parameters.
        cipm: CIPM parameters.
        ipm: IPM parameters.
        foot_rotation: Heel-strike and toe-off (angles [rad], windows [s]); zero angles, the
            default, are the flat-foot gait of the paper.
        knee_margin: Smallest knee bend the robot-true check allows, any leg, any instant
            [rad] (the fairness rule's 15 degrees by default).
        robot_check: Check every gait (at start-up, ``ros2 param set`` and ``/cmd_vel``) and
            every planned step on the robot's whole-body IK within its joint limits and the
            knee margin (about 60-180 ms per gait, 10-20 ms per step). Off: only the
            point-mass reach check; the IK node's rejections then catch what it cannot do.
    """

    model: str = "cipm"
    steps_ahead: int = field(default=2, metadata={"range": (1, 20)})
    start_delay: float = field(default=0.5, metadata={"range": (0.0, 60.0)})  # [s]
    update_period: float = field(default=0.01, metadata={"range": (0.001, 1.0)})  # [s]
    gait: GaitParameters = field(default_factory=GaitParameters)
    lipm: LipmParameters = field(default_factory=LipmParameters)
    cipm: CipmParameters = field(default_factory=CipmParameters)
    ipm: IpmParameters = field(default_factory=IpmParameters)
    foot_rotation: FootRotationParameters = field(default_factory=FootRotationParameters)
    knee_margin: float = field(  # [rad]
        default=KNEE_MARGIN, metadata={"range": (0.0, math.pi / 2)}
    )
    robot_check: bool = True

    def __post_init__(self) -> None:
        if self.model not in MODEL_NAMES:
            raise ParameterError(f"model {self.model!r} is not one of {', '.join(MODEL_NAMES)}")
        if self.steps_ahead < 1:
            raise ParameterError(f"steps_ahead {self.steps_ahead} must be >= 1")
        if not 0.0 < self.knee_margin < math.pi / 2:
            raise ParameterError(
                f"knee_margin {self.knee_margin} rad is not allowed; it must lie in (0, pi/2)"
            )
        for name in ("start_delay", "update_period"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0 or (name == "update_period"
                                                            and value == 0.0):
                raise ParameterError(f"{name} {value} s must be finite and > 0 (>= 0 for delay)")
        try:
            validate_reach(make_model(self.model_parameters, self.gait.gravity), self.gait)
        except InfeasibleStepError as error:
            raise ParameterError(str(error)) from error
        try:
            # Plans a short heel-toe template walk: the refusals planning would give, now.
            GaitPlanner(self.gait, self.model_parameters, foot_rotation=self.foot_rotation)
        except InfeasibleStepError as error:
            raise ParameterError(str(error)) from error

    @property
    def model_parameters(self) -> ModelParameters:
        """Parameters of the selected model."""
        parameters: ModelParameters = getattr(self, self.model)  # one field per registry entry
        return parameters


def footstep_times_and_positions(
    footsteps: list[Footstep],
) -> list[tuple[int, SupportPhase, float, tuple[float, float, float]]]:
    """Plain tuples (index, side, time, position) of footsteps, for message building.

    Args:
        footsteps: Footsteps in time order.

    Returns:
        One tuple per footstep.
    """
    return [
        (f.index, f.side, f.time, tuple(float(v) for v in f.position_in_world))  # type: ignore[misc]
        for f in footsteps
    ]


class PlannerNode(Node):
    """The planner node (see the module docstring).

    Args:
        context: rclpy context; the default one if None.
        parameter_overrides: Start-up parameter values (besides the command line's).
    """

    def __init__(
        self,
        *,
        context: Context | None = None,
        parameter_overrides: list[Parameter] | None = None,
    ) -> None:
        super().__init__(
            names.PLANNER_NODE, context=context, parameter_overrides=parameter_overrides
        )
        self._robot_source = declare_parameters_from_dataclass(
            self, "", PlannerRobotSource(), read_only=("urdf_path",)
        )
        urdf_path = self._robot_source.value.urdf_path
        self.robot = load_robot_dimensions(urdf_path)
        self._kinematics = RobotKinematics(load_robot_description(urdf_path or None))
        self._settings = declare_parameters_from_dataclass(
            self,
            "",
            PlannerNodeParameters(gait=GaitParameters.for_robot(self.robot)),
            read_only=("gait.dt", "gait.gravity", "update_period"),
            on_change=self._on_parameters,
            exclude=ROBOT_FACT_PARAMETERS,
            validator=self._check_on_robot,
        )
        self.walk: OnlineWalk | None = None
        self.chunks_published = 0
        self._last_phase: int | None = None
        self._footsteps_published = 0  # footstep revision published
        self._reference_pub = self._publisher(
            MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC
        )
        self._com_pub = self._publisher(PointStamped, names.COM_REFERENCE_TOPIC)
        self._zmp_pub = self._publisher(PointStamped, names.ZMP_REFERENCE_TOPIC)
        self._phase_pub = self._publisher(UInt8, names.SUPPORT_PHASE_TOPIC)
        self._markers_pub = self._publisher(MarkerArray, names.FOOTSTEPS_TOPIC)
        self._path_pub = self._publisher(Path, names.FOOTSTEP_PLAN_TOPIC)
        self._diagnostics_pub = self._publisher(DiagnosticArray, names.DIAGNOSTICS_TOPIC)
        self._cmd_sub = self.create_subscription(
            Twist, names.CMD_VEL_TOPIC, self.on_cmd_vel, qos_for(names.CMD_VEL_TOPIC)
        )
        self._rejections_sub = self.create_subscription(
            DiagnosticArray,
            names.REFERENCE_REJECTIONS_TOPIC,
            self.on_rejections,
            qos_for(names.REFERENCE_REJECTIONS_TOPIC),
        )
        # (length, CRC-32) of each current chunk's bytes -> its step index
        self._chunk_steps: dict[tuple[int, int], int] = {}
        self.recoveries: list[RecoveryEvent] = []
        self._timer = self.create_timer(self.parameters.update_period, self.on_timer)
        p = self.parameters
        r = self.robot
        self.get_logger().info(
            f"planner: model {p.model}, S = {p.gait.step_length} m, T = "
            f"{p.gait.step_period} s, {p.gait.num_steps} steps, {p.steps_ahead} ahead; robot "
            f"(URDF) m = {r.mass} kg, leg {r.leg_length} m, hip width {r.hip_width} m, "
            f"sole {r.foot_length} x {r.foot_width} m"
        )

    def _publisher(self, msg_type: type, topic: str) -> Publisher:
        return self.create_publisher(msg_type, topic, qos_for(topic))

    @property
    def parameters(self) -> PlannerNodeParameters:
        """The current, valid parameters."""
        return self._settings.value

    def _now(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    def feasibility(self, p: PlannerNodeParameters | None = None) -> RobotFeasibility | None:
        """The robot-true check with the parameters' knee margin (the URDF's robot), if on."""
        p = p or self.parameters
        if not p.robot_check:
            return None
        return RobotFeasibility(self._kinematics, knee_margin=p.knee_margin)

    def _check_on_robot(self, p: PlannerNodeParameters) -> None:
        """Refuse parameters whose gait the robot cannot walk (start-up or a change)."""
        check = self.feasibility(p)
        if check is None:
            return
        try:
            check.require_gait(p.gait, p.model_parameters, p.foot_rotation)
        except InfeasibleStepError as error:
            raise ParameterError(f"the robot cannot walk this gait: {error}") from error

    def _on_parameters(self, new: PlannerNodeParameters) -> None:
        """Accepted parameter change: hand it to the planner for the next step."""
        if self.walk is None:
            return
        try:
            self.walk.planner.feasibility = self.feasibility(new)
            # One check of the whole new combination (set_model then set_gait would check
            # an intermediate mixing the new model with the old gait, three templates).
            self.walk.planner.change(
                gait=new.gait, model=new.model_parameters, foot_rotation=new.foot_rotation
            )
            self.walk.steps_ahead = new.steps_ahead
        except CipmError as error:  # validated already; kept for safety
            self.get_logger().error(f"parameter change not applied: {error}")
            return
        self.get_logger().info(
            f"from step {self.walk.planner.next_step_index}: model {new.model}, "
            f"S = {new.gait.step_length} m, T = {new.gait.step_period} s"
        )

    def on_cmd_vel(self, msg: Twist) -> None:
        """Velocity command: step length of the next unplanned step, or stop."""
        if self.walk is None or self.walk.finished:
            self.get_logger().warning(
                "cmd_vel ignored: no walk in progress", throttle_duration_sec=1.0
            )
            return
        before = self.walk.planner.gait.step_length
        try:
            gait = self.walk.command_velocity(float(msg.linear.x), float(msg.linear.y))
        except CipmError as error:
            self.get_logger().warning(f"cmd_vel refused: {error}", throttle_duration_sec=1.0)
            return
        if gait.step_length == before and msg.linear.x != 0.0:
            return  # a teleop stream repeats its command: said once, when it changed
        self.get_logger().info(
            f"cmd_vel: from step {self.walk.planner.next_step_index} step_length "
            f"{gait.step_length:.4f} m"
            + (" (stopping)" if msg.linear.x == 0.0 else "")
        )

    def on_timer(self) -> None:
        """Plan ahead, publish new chunks, the current references and the phase."""
        now = self._now()
        if self.walk is None:
            if now <= 0.0:
                return  # sim time not received yet
            p = self.parameters
            self.walk = OnlineWalk(p.gait, p.model_parameters, now + p.start_delay,
                                   p.steps_ahead, foot_rotation=p.foot_rotation,
                                   feasibility=self.feasibility(p))
            self.get_logger().info(f"walk starts at t = {self.walk.planner.start_time:.3f} s")
        self._plan_and_publish(now)
        sample = self.walk.sample_at(now)
        if sample is None:
            return
        self._com_pub.publish(convert.point_stamped_to_msg(now, sample.com_position))
        self._zmp_pub.publish(convert.point_stamped_to_msg(now, sample.zmp))
        if sample.support_phase != self._last_phase:
            self._phase_pub.publish(UInt8(data=int(sample.support_phase)))
            self._last_phase = int(sample.support_phase)

    def _plan_and_publish(self, now: float) -> None:
        """Plan up to the horizon, publish the new chunks, report recoveries, footsteps."""
        assert self.walk is not None
        for chunk in self.walk.advance(now):
            reference = ReferenceChunk.from_walk_trajectory(chunk)
            # Pre-serialized: the same message, without building 4 800 message objects.
            data = fastcdr.reference_chunk_to_cdr(reference)
            self._reference_pub.publish(data)
            self._chunk_steps[chunk_key(data)] = int(chunk.step_index[0])
            self.chunks_published += 1
        self._report_recoveries()
        if self.walk.footstep_revision != self._footsteps_published:
            self._publish_footsteps()

    def on_rejections(self, msg: DiagnosticArray) -> None:
        """The IK node cannot follow some chunks: plan those steps again (or stop, abort)."""
        if self.walk is None:
            return
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            try:
                key = (int(values["bytes"]), int(values["crc32"]))
            except (KeyError, ValueError):
                self.get_logger().warning(
                    f"{names.REFERENCE_REJECTIONS_TOPIC}: a status without bytes/crc32 ignored",
                    throttle_duration_sec=1.0,
                )
                continue
            step = self._chunk_steps.get(key)
            if step is None:
                self.get_logger().debug("rejection of a chunk that is not a current one")
                continue
            self.walk.reject(step, self._now(), status.message)
            # That step's chunks and every later one are replaced: forget them.
            self._chunk_steps = {k: i for k, i in self._chunk_steps.items() if i < step}
        # At once, not at the next timer tick: in lockstep the clock waits for these chunks.
        self._plan_and_publish(self._now())

    def _report_recoveries(self) -> None:
        """Log and put on /diagnostics every recovery the walk made since the last call."""
        assert self.walk is not None
        events, self.walk.events = self.walk.events, []
        for event in events:
            self.recoveries.append(event)
            aborted = event.recovery is Recovery.ABORTED
            if aborted:
                self.get_logger().error(event.message)
            else:
                self.get_logger().warning(event.message)
            self._diagnostics_pub.publish(convert.diagnostic_report(
                self.get_clock().now().to_msg(),
                DiagnosticStatus.ERROR if aborted else DiagnosticStatus.WARN,
                f"{names.PLANNER_NODE}: walk",
                event.message,
                {
                    "step": str(event.step_index),
                    "start_time": f"{event.start_time:.6f}",
                    "recovery": event.recovery.name.lower(),
                },
            ))

    def _publish_footsteps(self) -> None:
        assert self.walk is not None
        gait = self.walk.planner.gait
        path = Path()
        path.header.frame_id = names.ODOM_FRAME
        path.header.stamp = convert.seconds_to_time_msg(self._now())
        markers = MarkerArray()
        for index, side, time, position in footstep_times_and_positions(self.walk.footsteps):
            pose = PoseStamped()
            pose.header.frame_id = names.ODOM_FRAME
            pose.header.stamp = convert.seconds_to_time_msg(time)
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = position
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
            marker = Marker()
            marker.header = pose.header
            marker.ns = "footsteps"
            marker.id = index + 2
            marker.type = Marker.CUBE
            marker.action = Marker.ADD
            marker.pose = pose.pose
            marker.scale.x, marker.scale.y, marker.scale.z = (
                gait.foot_length, gait.foot_width, 0.005)
            left = side == SupportPhase.LEFT
            marker.color.r, marker.color.g, marker.color.b = (
                (0.2, 0.4, 1.0) if left else (1.0, 0.3, 0.2))
            marker.color.a = 0.8
            markers.markers.append(marker)
        self._path_pub.publish(path)
        self._markers_pub.publish(markers)
        self._footsteps_published = self.walk.footstep_revision


def make_node(
    *,
    context: Context | None = None,
    parameter_overrides: list[Parameter] | None = None,
) -> PlannerNode:
    """Create a planner node (rclpy must be initialised).

    Args:
        context: rclpy context; the default one if None.
        parameter_overrides: Start-up parameter values (besides the command line's).

    Returns:
        The node.
    """
    return PlannerNode(context=context, parameter_overrides=parameter_overrides)


def main(args: list[str] | None = None) -> int:
    """Run the planner node until SIGINT/SIGTERM or an external shutdown, then exit 0.

    Args:
        args: Command-line arguments (ROS arguments such as ``--ros-args -p ...``).

    Returns:
        0 on a clean shutdown.
    """
    return run_node(make_node, args)

if __name__ == "__main__":
    raise SystemExit(main())
