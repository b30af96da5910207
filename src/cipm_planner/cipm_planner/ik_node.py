"""ik_node: turns /gait/reference chunks into /joint_commands with the whole-body walk IK.

Subscribes:
    ``/gait/reference`` (trajectory_msgs/MultiDOFJointTrajectory, joint_names ``com,
    left_foot, right_foot, zmp``, one chunk per step, points every dt).
Publishes:
    ``/joint_commands`` (trajectory_msgs/JointTrajectory): the 12 joints in contract order,
    positions and velocities, header.stamp = chunk start, the chunk's time_from_start.
    ``/gait/reference_rejections`` (diagnostic_msgs/DiagnosticArray): one ERROR status per
    chunk it cannot follow, naming the chunk by the CRC-32 of its serialized bytes, so that
    the planner replans that step (docs/contract.md); the same status on ``/diagnostics``.

Each chunk is solved in one library call (:func:`solve_reference_chunk`, which wraps
:func:`cipm_core.wholebody.walk_ik.solve_walk_ik`: pelvis placed so the whole-body COM
follows the reference, analytic leg IK, velocities by differentiation, URDF limits checked).
A pitched foot (the chunk's foot pitch, heel-strike and toe-off) is solved with its pitch,
turned by the foot yaw its leg needs about the edge it stands on or turns about.

With ``multibody_zmp_tracking`` on (default off), the chunk's COM reference is corrected
first (:func:`track_reference_chunk`, :mod:`cipm_core.wholebody.zmp_tracking`) so that the
multibody ZMP of the IK motion follows the planned ZMP; the correction of one chunk hands over
to the next one that starts one dt after it (docs/design.md section 11).
A malformed chunk (NaN, wrong names or counts, uneven sampling, start in the past) or one
the robot cannot follow (unreachable, joint limit) is rejected, logged and counted per
reason; the node keeps running. A well-formed chunk the robot cannot follow is reported
upstream on ``/gait/reference_rejections`` (each one: the planner replans); malformed ones,
which may come from anyone, only on ``/diagnostics``, at most once a second (a flood of bad
messages is not amplified). Chunks that ended before the current time (history replayed to
a restarted node) are skipped quietly. Runs on sim time when started with ``use_sim_time:=true``
(the launch file does; /clock comes from the sim bridge).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field, replace
from time import monotonic as now_wall

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from cipm_core.errors import (
    CipmError,
    JointLimitError,
    MessageError,
    ParameterError,
    UnreachableError,
)
from cipm_core.robot.description import load_robot_description
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.wholebody.walk_ik import solve_walk_ik
from cipm_core.wholebody.zmp_tracking import (
    ZmpTrackingParameters,
    ZmpTrackingResult,
    track_multibody_zmp,
)
from cipm_msgs_py import convert, fastcdr, names
from cipm_msgs_py.arrays import COM, ReferenceChunk, check_not_in_past
from cipm_msgs_py.arrays import JointTrajectoryArrays as JointCommandChunk
from cipm_msgs_py.fastcdr import chunk_key
from cipm_msgs_py.log_throttle import LogThrottle
from cipm_msgs_py.node_main import run_node
from cipm_msgs_py.params import declare_parameters_from_dataclass
from cipm_msgs_py.qos import qos_for
from cipm_msgs_py.subscriptions import subscribe_input

_UNIFORM_SAMPLING = 1e-6  # relative spread of point spacings accepted as "every dt"


@dataclass(frozen=True)
class IkNodeParameters:
    """Parameters of the IK node.

    Attributes:
        com_tolerance: Largest whole-body COM error accepted from the COM placement [m].
        max_iterations: COM placement iterations before a chunk is rejected.
        past_tolerance: How far before the current (sim) time a chunk may start [s].
        check_velocity_limits: Reject chunks whose joint velocities exceed the URDF limits.
        trunk_pitch: Commanded trunk pitch, applied at the waist pitch joint [rad].
        trunk_roll: Commanded trunk roll, applied at the waist roll joint [rad].
        urdf_path: URDF of the robot; empty for the project's own (read at start-up).
        multibody_zmp_tracking: Correct each chunk's COM reference so that the multibody ZMP
            of the IK motion follows the planned ZMP (off: the paper's flat-foot results).
        zmp_tracking: Settings of that correction.
    """

    com_tolerance: float = field(default=1e-9, metadata={"range": (1e-12, 1e-3)})  # [m]
    max_iterations: int = field(default=30, metadata={"range": (1, 200)})
    past_tolerance: float = field(default=0.0, metadata={"range": (0.0, 10.0)})  # [s]
    check_velocity_limits: bool = True
    trunk_pitch: float = field(default=0.0, metadata={"range": (-1.5, 1.5)})  # [rad]
    trunk_roll: float = field(default=0.0, metadata={"range": (-1.5, 1.5)})  # [rad]
    urdf_path: str = ""
    multibody_zmp_tracking: bool = False
    zmp_tracking: ZmpTrackingParameters = field(default_factory=ZmpTrackingParameters)

    def __post_init__(self) -> None:
        for name in ("com_tolerance", "past_tolerance", "trunk_pitch", "trunk_roll"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ParameterError(f"{name} = {value}; it must be finite")
        if self.com_tolerance <= 0.0:
            raise ParameterError(f"com_tolerance = {self.com_tolerance} m; it must be > 0")
        if self.max_iterations < 1:
            raise ParameterError(f"max_iterations = {self.max_iterations}; it must be >= 1")
        if self.past_tolerance < 0.0:
            raise ParameterError(f"past_tolerance = {self.past_tolerance} s; it must be >= 0")


def chunk_period(chunk: ReferenceChunk) -> float:
    """Sample period of a reference chunk, checked to be uniform.

    Args:
        chunk: A reference chunk.

    Returns:
        dt [s].

    Raises:
        MessageError: If the chunk has fewer than 3 points or uneven spacing.
    """
    if len(chunk) < 3:
        raise MessageError(f"reference chunk has {len(chunk)} points; at least 3 are needed")
    spacing = np.diff(chunk.time_from_start)
    dt = float(np.mean(spacing))
    if np.max(np.abs(spacing - dt)) > _UNIFORM_SAMPLING * dt:
        raise MessageError(
            f"reference points are not evenly spaced (spacing {spacing.min():.6f} s to "
            f"{spacing.max():.6f} s); they must come every dt"
        )
    return dt


def solve_reference_chunk(
    model: RobotKinematics, chunk: ReferenceChunk, parameters: IkNodeParameters
) -> JointCommandChunk:
    """Joint commands for one reference chunk (the node's one library call).

    Args:
        model: Robot kinematics.
        chunk: COM and foot references (a pitched foot is solved with its pitch).
        parameters: Tolerances, limit checks and trunk attitude.

    Returns:
        The joint command chunk: same start time and time_from_start, positions and
        velocities in contract order.

    Raises:
        MessageError: Uneven sampling or too few points.
        UnreachableError: A foot out of reach (which leg, by how much, when).
        JointLimitError: A joint beyond its URDF limit (joint, value, limit).
    """
    dt = chunk_period(chunk)
    n = len(chunk)
    flat = chunk.flat_feet  # flat feet: the flat-foot code path, bit for bit
    solution = solve_walk_ik(
        model,
        chunk.com_position,
        chunk.left_foot_position,
        chunk.right_foot_position,
        dt,
        time=chunk.times,
        trunk_pitch=np.full(n, parameters.trunk_pitch) if parameters.trunk_pitch else None,
        trunk_roll=np.full(n, parameters.trunk_roll) if parameters.trunk_roll else None,
        com_tolerance=parameters.com_tolerance,
        max_iterations=parameters.max_iterations,
        check_velocity_limits=parameters.check_velocity_limits,
        left_foot_pitch=None if flat else chunk.foot_pitch[:, 0],
        right_foot_pitch=None if flat else chunk.foot_pitch[:, 1],
    )
    return JointCommandChunk(
        start_time=chunk.start_time,
        time_from_start=chunk.time_from_start,
        positions=solution.positions,
        velocities=solution.velocities,
    )


def track_reference_chunk(
    model: RobotKinematics,
    chunk: ReferenceChunk,
    parameters: IkNodeParameters,
    handover: np.ndarray | None = None,
) -> tuple[ReferenceChunk, ZmpTrackingResult]:
    """The chunk with its COM reference corrected for multibody ZMP tracking.

    Args:
        model: Robot kinematics.
        chunk: COM, foot and ZMP references.
        parameters: The tracking settings and trunk attitude.
        handover: ``handover`` of the tracking of the chunk that ends one dt before this
            one starts; None if there is none (the correction starts from zero).

    Returns:
        The chunk with the corrected COM position, velocity and acceleration, and the
        tracking record (its ``handover`` goes to the next chunk).

    Raises:
        MessageError: Uneven sampling or too few points.
        ParameterError: Fewer points than the tracking needs.
        UnreachableError: A corrected COM the legs cannot reach.
    """
    dt = chunk_period(chunk)
    n = len(chunk)
    result = track_multibody_zmp(
        model,
        chunk.com_position,
        chunk.com_velocity,
        chunk.com_acceleration,
        chunk.zmp_position,
        chunk.left_foot_position,
        chunk.right_foot_position,
        chunk.support_phase,
        dt,
        params=parameters.zmp_tracking,
        handover=handover,
        ends_at_rest=chunk.ends_at_rest,
        trunk_pitch=np.full(n, parameters.trunk_pitch) if parameters.trunk_pitch else None,
        trunk_roll=np.full(n, parameters.trunk_roll) if parameters.trunk_roll else None,
        left_foot_pitch=None if chunk.flat_feet else chunk.foot_pitch[:, 0],
        right_foot_pitch=None if chunk.flat_feet else chunk.foot_pitch[:, 1],
    )
    arrays = {}
    for name, com in (
        ("position", result.com_position),
        ("velocity", result.com_velocity),
        ("acceleration", result.com_acceleration),
    ):
        values = getattr(chunk, name).copy()
        values[:, COM] = com
        arrays[name] = values
    return replace(chunk, **arrays), result


def _rejection_reason(error: CipmError) -> str:
    if isinstance(error, UnreachableError):
        return "unreachable"
    if isinstance(error, JointLimitError):
        return "joint_limit"
    if isinstance(error, MessageError):
        return "malformed"
    return "invalid"


class IkNode(Node):
    """The IK node (see the module docstring).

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
        super().__init__(names.IK_NODE, context=context, parameter_overrides=parameter_overrides)
        self._throttle = LogThrottle()  # throttled lines: decided before they are built
        self._settings = declare_parameters_from_dataclass(
            self, "", IkNodeParameters(), read_only=("urdf_path",)
        )
        path = self._settings.value.urdf_path or None
        self.model = RobotKinematics(load_robot_description(path))
        self.solved = 0
        self.rejected: Counter[str] = Counter()
        self._last_malformed_report = -math.inf  # [s] wall clock (monotonic)
        self._zmp_handovers: dict[float, np.ndarray] = {}  # chunk end time [s] -> handover
        self._publisher = self.create_publisher(
            JointTrajectory,
            names.JOINT_COMMANDS_TOPIC,
            qos_for(names.JOINT_COMMANDS_TOPIC),
        )
        self._rejections_pub = self.create_publisher(
            DiagnosticArray,
            names.REFERENCE_REJECTIONS_TOPIC,
            qos_for(names.REFERENCE_REJECTIONS_TOPIC),
        )
        self._diagnostics_pub = self.create_publisher(
            DiagnosticArray, names.DIAGNOSTICS_TOPIC, qos_for(names.DIAGNOSTICS_TOPIC)
        )
        # Latched input that also takes volatile publishers (ros2 topic pub): subscriptions.py.
        self._reference_subscriptions = subscribe_input(
            self,
            MultiDOFJointTrajectory,
            names.GAIT_REFERENCE_TOPIC,
            self.on_reference,
            raw=True,  # serialized bytes, read with numpy (fastcdr)
        )
        self.get_logger().info(
            f"IK for {self.model.description.name}: {names.GAIT_REFERENCE_TOPIC} -> "
            f"{names.JOINT_COMMANDS_TOPIC}"
        )

    @property
    def parameters(self) -> IkNodeParameters:
        """The current, valid parameters."""
        return self._settings.value

    def on_reference(self, msg: bytes | MultiDOFJointTrajectory) -> None:
        """Solve one chunk and publish its joint commands, or reject and count it.

        Args:
            msg: The serialized chunk (the subscription is raw), or a message object.
        """
        chunk: ReferenceChunk | None = None
        try:
            chunk = fastcdr.reference_chunk_from_wire(msg)
            now = self.get_clock().now().nanoseconds * 1e-9
            if chunk.end_time < now:
                # Wholly in the past: history that the transient-local topic hands a node
                # that (re)started mid-walk, not a bad chunk. Counted, said once a second.
                self.rejected["stale"] += 1
                if self._throttle.ready("stale", 1.0):
                    self.get_logger().info(
                        f"skipped {self.rejected['stale']} /gait/reference chunks that ended "
                        f"before the current time {now:.3f} s (history replayed to a late or "
                        "restarted node)"
                    )
                return
            check_not_in_past(
                "reference chunk", float(chunk.times[0]), now, self.parameters.past_tolerance
            )
            tracking = None
            if self.parameters.multibody_zmp_tracking:
                chunk, tracking = track_reference_chunk(
                    self.model, chunk, self.parameters, self._zmp_handover_before(chunk)
                )
            commands = solve_reference_chunk(self.model, chunk, self.parameters)
        except CipmError as error:
            reason = _rejection_reason(error)
            self.rejected[reason] += 1
            if self._throttle.ready("rejected", 1.0):
                self.get_logger().error(
                    f"rejected /gait/reference chunk ({reason}, {self.rejected[reason]} so far):"
                    f" {error}"
                )
            if reason != "malformed":
                self._report_rejection(msg, chunk, reason, error, upstream=True)
            elif (wall := now_wall()) - self._last_malformed_report >= 1.0:
                self._last_malformed_report = wall
                self._report_rejection(msg, chunk, reason, error, upstream=False)
            return
        self._publisher.publish(convert.joint_trajectory_to_msg(commands))
        self.solved += 1
        if tracking is not None:
            self._zmp_handovers[chunk.end_time] = tracking.handover
            while len(self._zmp_handovers) > 8:
                del self._zmp_handovers[next(iter(self._zmp_handovers))]
            self.get_logger().debug(
                f"multibody ZMP tracking: largest single-support error "
                f"{tracking.errors[0] * 1e3:.2f} -> {tracking.errors[-1] * 1e3:.3f} mm in "
                f"{tracking.iterations} passes"
            )
        self.get_logger().debug(
            f"chunk {commands.times[0]:.3f}..{commands.end_time:.3f} s: {len(commands)} points"
        )

    def _zmp_handover_before(self, chunk: ReferenceChunk) -> np.ndarray | None:
        """Handover of the solved chunk that ends one dt before ``chunk`` starts, if any."""
        dt = float(chunk.time_from_start[1] - chunk.time_from_start[0])
        start = float(chunk.times[0])
        for end, handover in self._zmp_handovers.items():
            if abs(end + dt - start) < 0.25 * dt:
                return handover
        return None

    def _report_rejection(
        self,
        msg: bytes | MultiDOFJointTrajectory,
        chunk: ReferenceChunk | None,
        reason: str,
        error: CipmError,
        *,
        upstream: bool,
    ) -> None:
        """Say on /diagnostics (and to the planner if ``upstream``) which chunk was rejected.

        Args:
            msg: The chunk as received (its bytes name it: :func:`fastcdr.chunk_key`).
            chunk: The decoded chunk, None if it could not be decoded (no times then).
            reason: Rejection reason (unreachable, joint_limit, malformed, invalid).
            error: What was wrong.
            upstream: Also publish on /gait/reference_rejections.
        """
        length, crc = chunk_key(msg if isinstance(msg, bytes) else serialize_message(msg))
        values = {"reason": reason, "rejected_so_far": str(self.rejected[reason])}
        if chunk is not None:
            values["start_time"] = f"{chunk.start_time:.6f}"
            values["end_time"] = f"{chunk.end_time:.6f}"
        values["bytes"], values["crc32"] = str(length), str(crc)
        report = convert.diagnostic_report(
            self.get_clock().now().to_msg(), DiagnosticStatus.ERROR,
            f"{names.IK_NODE}: {names.GAIT_REFERENCE_TOPIC}", str(error), values,
        )
        if upstream:
            self._rejections_pub.publish(report)
        self._diagnostics_pub.publish(report)

def main(args: list[str] | None = None) -> int:
    """Run the IK node until SIGINT/SIGTERM or an external shutdown, then exit 0.

    Args:
        args: Command-line arguments (ROS arguments such as ``--ros-args -p ...``).

    Returns:
        0 on a clean shutdown.
    """
    return run_node(IkNode, args)

if __name__ == "__main__":
    raise SystemExit(main())
