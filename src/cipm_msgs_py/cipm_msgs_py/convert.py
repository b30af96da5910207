"""Conversions between standard ROS 2 messages and the project's array types.

This module is the ROS boundary: it imports message types, but no node machinery. Every
``*_from_msg`` function validates what it reads and raises
:class:`~cipm_core.errors.MessageError` on a malformed message (NaN, wrong joint count or
names, bad shapes), so a node can count and drop the message instead of crashing.
"""

from __future__ import annotations

import array
from collections.abc import Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from numpy.typing import ArrayLike
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory

from cipm_core.errors import MessageError
from cipm_core.types import FloatArray
from cipm_msgs_py import fastcdr
from cipm_msgs_py.arrays import (
    ChunkRejection,
    ImuReading,
    JointStateSample,
    JointTrajectoryArrays,
    ReferenceChunk,
    check_finite,
    joint_order,
    sec_nanosec_to_seconds,
    seconds_to_sec_nanosec,
)
from cipm_msgs_py.names import BASE_FRAME, JOINT_NAMES, NUM_JOINTS, ODOM_FRAME


def _double_array(values: ArrayLike) -> array.array[float]:
    """Copy values into the ``array.array('d')`` that rosidl sequence<double> fields hold."""
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def _numpy(values: Sequence[float]) -> FloatArray:
    """Copy a rosidl sequence<double> field into a float64 array."""
    if isinstance(values, array.array):
        return np.frombuffer(values, dtype=np.float64).copy()
    return np.asarray(values, dtype=np.float64)


def seconds_to_time_msg(time: float) -> Time:
    """Build a builtin_interfaces/Time stamp.

    Args:
        time: Time [s], finite and >= 0 (rounded to the nearest nanosecond).

    Returns:
        The stamp.

    Raises:
        MessageError: If the time is not finite or negative.
    """
    sec, nanosec = seconds_to_sec_nanosec(time)
    return Time(sec=sec, nanosec=nanosec)


def time_msg_to_seconds(stamp: Time) -> float:
    """Read a builtin_interfaces/Time stamp.

    Args:
        stamp: The stamp.

    Returns:
        The time [s].
    """
    return sec_nanosec_to_seconds(stamp.sec, stamp.nanosec)


def seconds_to_duration_msg(duration: float) -> Duration:
    """Build a builtin_interfaces/Duration.

    Args:
        duration: Duration [s], finite and >= 0 (rounded to the nearest nanosecond).

    Returns:
        The duration message.

    Raises:
        MessageError: If the duration is not finite or negative.
    """
    sec, nanosec = seconds_to_sec_nanosec(duration)
    return Duration(sec=sec, nanosec=nanosec)


def duration_msg_to_seconds(duration: Duration) -> float:
    """Read a builtin_interfaces/Duration.

    Args:
        duration: The duration message.

    Returns:
        The duration [s].
    """
    return sec_nanosec_to_seconds(duration.sec, duration.nanosec)


def clock_msg(time: float) -> Clock:
    """Build the rosgraph_msgs/Clock message for a sim time.

    Args:
        time: Sim time [s], >= 0.

    Returns:
        The /clock message.
    """
    return Clock(clock=seconds_to_time_msg(time))


def joint_state_to_msg(
    time: float,
    position: ArrayLike,
    velocity: ArrayLike | None = None,
    effort: ArrayLike | None = None,
    names: Sequence[str] = JOINT_NAMES,
) -> JointState:
    """Build a sensor_msgs/JointState.

    Args:
        time: Header stamp [s].
        position: Joint angles, shape (12,) [rad].
        velocity: Joint velocities, shape (12,) [rad/s], or ``None`` to leave it empty.
        effort: Joint torques, shape (12,) [N·m], or ``None`` to leave it empty.
        names: Joint names, in the order of the arrays.

    Returns:
        The message, with an empty frame_id (joint states have no frame).

    Raises:
        MessageError: If an array has the wrong length or is not finite.
    """
    msg = JointState()
    msg.header.stamp = seconds_to_time_msg(time)
    msg.name = list(names)
    for field, values in (("position", position), ("velocity", velocity), ("effort", effort)):
        if values is None:
            continue
        checked = check_finite(f"joint state {field}", values)
        if checked.shape != (len(names),):
            raise MessageError(
                f"joint state {field} has shape {checked.shape}; expected ({len(names)},)"
            )
        setattr(msg, field, _double_array(checked))
    return msg


def joint_state_from_msg(msg: JointState) -> JointStateSample:
    """Read a sensor_msgs/JointState into the project's joint order.

    The joints may arrive in any order; they are reordered by name. Empty position,
    velocity or effort arrays stay empty (``JointStateSample.require`` checks for them).

    Args:
        msg: The message.

    Returns:
        The sample.

    Raises:
        MessageError: On wrong joint names or count, array lengths that differ from the
            number of names, or non-finite values.
    """
    order = joint_order(msg.name, JOINT_NAMES)
    arrays = {}
    for field in ("position", "velocity", "effort"):
        values = _numpy(getattr(msg, field))
        if values.shape[0] not in (0, NUM_JOINTS):
            raise MessageError(
                f"joint state has {values.shape[0]} {field} values for {len(msg.name)} names"
            )
        if order is not None and values.shape[0]:
            values = values[order]
        arrays[field] = values
    return JointStateSample(
        time=time_msg_to_seconds(msg.header.stamp),
        position=arrays["position"],
        velocity=arrays["velocity"],
        effort=arrays["effort"],
    )


def joint_trajectory_to_msg(chunk: JointTrajectoryArrays, frame_id: str = "") -> JointTrajectory:
    """Build a trajectory_msgs/JointTrajectory in the shape joint_trajectory_controller takes.

    Args:
        chunk: The chunk (validated on construction).
        frame_id: Header frame id (empty for joint space).

    Returns:
        The message: header.stamp = chunk start, one point per row.
    """
    msg = JointTrajectory()
    msg.header.stamp = seconds_to_time_msg(chunk.start_time)
    msg.header.frame_id = frame_id
    msg.joint_names = list(JOINT_NAMES)
    points = []
    for k in range(len(chunk)):
        point = JointTrajectoryPoint()
        point.positions = _double_array(chunk.positions[k])
        if chunk.velocities is not None:
            point.velocities = _double_array(chunk.velocities[k])
        point.time_from_start = seconds_to_duration_msg(float(chunk.time_from_start[k]))
        points.append(point)
    msg.points = points
    return msg


def joint_trajectory_from_msg(msg: JointTrajectory) -> JointTrajectoryArrays:
    """Read a trajectory_msgs/JointTrajectory into the project's joint order.

    Velocities are returned only if every point carries them.

    Args:
        msg: The message.

    Returns:
        The chunk.

    Raises:
        MessageError: On wrong joint names, no points, points of the wrong length,
            non-increasing times or non-finite values.
    """
    order = joint_order(msg.joint_names, JOINT_NAMES)
    n = len(msg.points)
    if n == 0:
        raise MessageError("joint trajectory has no points")
    positions = np.empty((n, NUM_JOINTS))
    velocities: FloatArray | None = np.empty((n, NUM_JOINTS))
    tfs = np.empty(n)
    for k, point in enumerate(msg.points):
        row = _numpy(point.positions)
        if row.shape != (NUM_JOINTS,):
            raise MessageError(
                f"point {k} has {row.shape[0]} positions; expected {NUM_JOINTS}"
            )
        positions[k] = row
        if velocities is not None:
            vel = _numpy(point.velocities)
            if vel.shape[0] == 0:
                velocities = None
            elif vel.shape != (NUM_JOINTS,):
                raise MessageError(
                    f"point {k} has {vel.shape[0]} velocities; expected {NUM_JOINTS} or none"
                )
            else:
                velocities[k] = vel
        tfs[k] = duration_msg_to_seconds(point.time_from_start)
    if order is not None:
        positions = positions[:, order]
        if velocities is not None:
            velocities = velocities[:, order]
    return JointTrajectoryArrays(
        start_time=time_msg_to_seconds(msg.header.stamp),
        time_from_start=tfs,
        positions=positions,
        velocities=velocities,
    )


def reference_chunk_to_msg(
    chunk: ReferenceChunk, frame_id: str = ODOM_FRAME
) -> MultiDOFJointTrajectory:
    """Build the /gait/reference trajectory_msgs/MultiDOFJointTrajectory.

    The message is ``deserialize_message`` of the one encoder's bytes
    (:func:`cipm_msgs_py.fastcdr.reference_chunk_to_cdr`), so it is exactly what the planner
    publishes.

    Args:
        chunk: The chunk (validated on construction).
        frame_id: Frame of the positions (``odom``).

    Returns:
        The message: joint_names ``com, left_foot, right_foot, zmp``, header.stamp = chunk
        start, per point the translations (identity rotations), linear velocities and linear
        accelerations.

    Raises:
        MessageError: If a time cannot be a stamp (negative or >= 2^31 s).
    """
    return deserialize_message(
        fastcdr.reference_chunk_to_cdr(chunk, frame_id), MultiDOFJointTrajectory
    )


def reference_chunk_from_msg(msg: MultiDOFJointTrajectory) -> ReferenceChunk:
    """Read a /gait/reference trajectory_msgs/MultiDOFJointTrajectory.

    The message is serialized and read by the one decoder
    (:func:`cipm_msgs_py.fastcdr.reference_chunk_from_cdr`), so a message object and its
    bytes give the same chunk and the same errors.

    Args:
        msg: The message.

    Returns:
        The chunk.

    Raises:
        MessageError: If the joint names are not ``com, left_foot, right_foot, zmp`` (in any
            order), there are no points, a point lacks transforms, velocities or
            accelerations, times do not increase, or values are not finite.
    """
    return fastcdr.reference_chunk_from_cdr(serialize_message(msg))


def point_stamped_to_msg(
    time: float, point: ArrayLike, frame_id: str = ODOM_FRAME
) -> PointStamped:
    """Build a geometry_msgs/PointStamped.

    Args:
        time: Header stamp [s].
        point: Position, shape (3,) [m].
        frame_id: Frame of the point.

    Returns:
        The message.

    Raises:
        MessageError: If the point is not three finite numbers.
    """
    xyz = check_finite("point", point)
    if xyz.shape != (3,):
        raise MessageError(f"point has shape {xyz.shape}; expected (3,)")
    msg = PointStamped()
    msg.header.stamp = seconds_to_time_msg(time)
    msg.header.frame_id = frame_id
    msg.point.x, msg.point.y, msg.point.z = (float(v) for v in xyz)
    return msg


def point_stamped_from_msg(msg: PointStamped) -> tuple[float, FloatArray, str]:
    """Read a geometry_msgs/PointStamped.

    Args:
        msg: The message.

    Returns:
        ``(time [s], position shape (3,) [m], frame_id)``.

    Raises:
        MessageError: If a coordinate is not finite.
    """
    xyz = check_finite("point", (msg.point.x, msg.point.y, msg.point.z))
    return time_msg_to_seconds(msg.header.stamp), xyz, msg.header.frame_id


#: The sensor_msgs/Imu fields that change per sample, in the order of :func:`imu_values`.
IMU_FIELDS: tuple[str, ...] = (
    "orientation.x", "orientation.y", "orientation.z", "orientation.w",
    "angular_velocity.x", "angular_velocity.y", "angular_velocity.z",
    "linear_acceleration.x", "linear_acceleration.y", "linear_acceleration.z",
)


def imu_template(
    variances: tuple[float, float, float] = (0.0, 0.0, 0.0), frame_id: str = BASE_FRAME
) -> Imu:
    """A sensor_msgs/Imu with its frame and diagonal covariances set, the values zero.

    Args:
        variances: Variance per axis of the orientation [rad^2], the angular velocity
            [(rad/s)^2] and the linear acceleration [(m/s^2)^2], written on the diagonals
            (REP-145; all zeros is what the message reads as "covariance unknown").
        frame_id: The IMU's frame.

    Returns:
        The message (orientation zero: set every value before use).

    Raises:
        MessageError: A variance that is negative or not finite.
    """
    check = check_finite("IMU variances", variances)
    if check.shape != (3,) or bool(np.any(check < 0.0)):
        raise MessageError(f"IMU variances {variances} must be three finite values >= 0")
    msg = Imu()
    msg.header.frame_id = frame_id
    for name, variance in zip(
        ("orientation_covariance", "angular_velocity_covariance",
         "linear_acceleration_covariance"),
        check.tolist(),
        strict=True,
    ):
        setattr(msg, name, [variance, 0.0, 0.0, 0.0, variance, 0.0, 0.0, 0.0, variance])
    return msg


def imu_values(
    orientation: FloatArray, angular_velocity: FloatArray, linear_acceleration: FloatArray
) -> list[float]:
    """The per-sample Imu values as floats, in the order of :data:`IMU_FIELDS`."""
    return [*orientation.tolist(), *angular_velocity.tolist(), *linear_acceleration.tolist()]


def imu_to_msg(
    time: float,
    orientation: ArrayLike,
    angular_velocity: ArrayLike,
    linear_acceleration: ArrayLike,
    variances: tuple[float, float, float] = (0.0, 0.0, 0.0),
    frame_id: str = BASE_FRAME,
) -> Imu:
    """Build a sensor_msgs/Imu.

    Args:
        time: Header stamp [s].
        orientation: Unit quaternion (x, y, z, w) of the IMU frame in the world, shape (4,).
        angular_velocity: In the IMU frame, shape (3,) [rad/s].
        linear_acceleration: Specific force in the IMU frame, shape (3,) [m/s^2].
        variances: See :func:`imu_template`.
        frame_id: The IMU's frame.

    Returns:
        The message.

    Raises:
        MessageError: Wrong shapes, non-finite values or a quaternion far from unit norm.
    """
    reading = ImuReading(
        time, frame_id, np.asarray(orientation, dtype=np.float64),
        np.asarray(angular_velocity, dtype=np.float64),
        np.asarray(linear_acceleration, dtype=np.float64),
        *(np.full(3, v, dtype=np.float64) for v in variances),
    )
    msg = imu_template(variances, frame_id)
    msg.header.stamp = seconds_to_time_msg(reading.time)
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    o.x, o.y, o.z, o.w = reading.orientation.tolist()
    w.x, w.y, w.z = reading.angular_velocity.tolist()
    a.x, a.y, a.z = reading.linear_acceleration.tolist()
    return msg


def imu_from_msg(msg: Imu) -> ImuReading:
    """Read a sensor_msgs/Imu.

    Args:
        msg: The message.

    Returns:
        The reading (orientation normalised, covariance diagonals).

    Raises:
        MessageError: Non-finite values or an orientation far from a unit quaternion (also
            an IMU without orientation: REP-145's zero quaternion with covariance -1).
    """
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    diagonal = [0, 4, 8]
    return ImuReading(
        time=time_msg_to_seconds(msg.header.stamp),
        frame_id=msg.header.frame_id,
        orientation=np.array([o.x, o.y, o.z, o.w]),
        angular_velocity=np.array([w.x, w.y, w.z]),
        linear_acceleration=np.array([a.x, a.y, a.z]),
        orientation_variance=_numpy(msg.orientation_covariance)[diagonal],
        angular_velocity_variance=_numpy(msg.angular_velocity_covariance)[diagonal],
        linear_acceleration_variance=_numpy(msg.linear_acceleration_covariance)[diagonal],
    )


def diagnostic_report(
    stamp: Time,
    level: bytes,
    name: str,
    message: str,
    values: Mapping[str, str],
    hardware_id: str = "",
) -> DiagnosticArray:
    """One status as a /diagnostics message (REP-107 DiagnosticArray).

    Args:
        stamp: Header stamp (the node's clock now).
        level: ``DiagnosticStatus.OK``, ``WARN``, ``ERROR`` or ``STALE``.
        name: ``"<node>: <what>"``.
        message: One line for humans (cut to 500 characters).
        values: Key -> value strings, in order.
        hardware_id: What the status is about, if anything.

    Returns:
        The message.
    """
    report = DiagnosticArray()
    report.header.stamp = stamp
    report.status = [
        DiagnosticStatus(
            level=level,
            name=name,
            message=message[:500],
            hardware_id=hardware_id,
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
    ]
    return report


def chunk_rejection_from_status(status: DiagnosticStatus) -> ChunkRejection:
    """Read one status of /gait/reference_rejections (the IK node's rejection of a chunk).

    Args:
        status: The status: values ``bytes`` and ``crc32`` name the chunk, ``start_time``
            [s] (optional) is its start.

    Returns:
        The rejection.

    Raises:
        MessageError: If ``bytes`` or ``crc32`` is missing or not an integer.
    """
    values = {kv.key: kv.value for kv in status.values}
    try:
        key = (int(values["bytes"]), int(values["crc32"]))
    except (KeyError, ValueError) as error:
        raise MessageError(f"a status without bytes/crc32 ({error})") from error
    try:
        start_ns: int | None = int(round(float(values.get("start_time", "nan")) * 1e9))
    except (ValueError, OverflowError):  # not a number, NaN or infinite: nothing to match
        start_ns = None
    return ChunkRejection(key=key, start_ns=start_ns, message=status.message)
