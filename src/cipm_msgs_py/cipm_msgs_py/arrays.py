"""Pure array containers and checks behind the message conversions (no rclpy import).

The containers hold exactly what one message carries, as numpy arrays, and validate their
contents on construction: a malformed message raises :class:`~cipm_core.errors.MessageError`
at the ROS boundary and never reaches the library.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cipm_core.errors import MessageError
from cipm_core.gait.trajectory import WalkTrajectory, plan_ends_at_rest
from cipm_core.robot.support import foot_contact_states, support_phase_of_contacts
from cipm_core.types import FloatArray
from cipm_msgs_py.names import JOINT_NAMES, NUM_JOINTS, REFERENCE_POINT_NAMES

NANOSECONDS_PER_SECOND = 1_000_000_000
_INT32_MAX = 2**31 - 1


def seconds_to_sec_nanosec(time: float) -> tuple[int, int]:
    """Split a time into the (sec, nanosec) pair of a builtin_interfaces stamp.

    The time is rounded to the nearest nanosecond, so ``k * 0.002`` maps to exactly
    ``k * 2_000_000`` ns.

    Args:
        time: Time [s], finite, >= 0 and below 2^31 s.

    Returns:
        ``(sec, nanosec)`` with ``0 <= nanosec < 1e9``.

    Raises:
        MessageError: If the time is not finite, negative or too large for an int32 second.
    """
    if not math.isfinite(time) or time < 0.0 or time >= _INT32_MAX:
        raise MessageError(f"time {time} s cannot be a stamp; allowed: finite, 0 <= t < 2^31 s")
    total = round(time * NANOSECONDS_PER_SECOND)
    sec, nanosec = divmod(total, NANOSECONDS_PER_SECOND)
    return int(sec), int(nanosec)


def sec_nanosec_to_seconds(sec: int, nanosec: int) -> float:
    """Join a (sec, nanosec) stamp into seconds.

    Args:
        sec: Whole seconds.
        nanosec: Nanoseconds, ``0 <= nanosec < 1e9``.

    Returns:
        The time [s].

    Raises:
        MessageError: If nanosec is out of range.
    """
    if not 0 <= nanosec < NANOSECONDS_PER_SECOND:
        raise MessageError(f"nanosec {nanosec} out of range; allowed: 0 <= nanosec < 1e9")
    # One division of the exact integer count: the double nearest to the stamp (sec +
    # nanosec * 1e-9 would add a rounding error, 0.6000000000000001 for 0.6 s).
    return (sec * NANOSECONDS_PER_SECOND + nanosec) / NANOSECONDS_PER_SECOND


def check_finite(name: str, values: ArrayLike) -> FloatArray:
    """Return values as a float64 array, rejecting NaN and infinity.

    Args:
        name: What the values are, for the error message.
        values: Array-like of numbers.

    Returns:
        The values as a float64 array (a copy only if a conversion was needed).

    Raises:
        MessageError: If any value is NaN or infinite.
    """
    array = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array)))
        raise MessageError(
            f"{name} has {bad} non-finite value(s) (NaN or inf); all must be finite"
        )
    return array


def joint_order(
    received: Sequence[str], expected: Sequence[str] = JOINT_NAMES
) -> NDArray[np.intp] | None:
    """Map received joint names onto the expected order.

    Args:
        received: Joint names as they arrived.
        expected: The required names in the required order.

    Returns:
        ``None`` if the names are already in the expected order, else the index array
        ``idx`` such that ``values[idx]`` is in the expected order.

    Raises:
        MessageError: If the names are not a permutation of the expected ones (wrong count,
            unknown, missing or repeated names).
    """
    received = list(received)
    expected = list(expected)
    if received == expected:
        return None
    if len(received) != len(expected):
        raise MessageError(
            f"{len(received)} joint names received; expected {len(expected)}: {expected}"
        )
    if len(set(received)) != len(received):
        raise MessageError(f"repeated joint names in {received}")
    unknown = sorted(set(received) - set(expected))
    if unknown:
        missing = sorted(set(expected) - set(received))
        raise MessageError(
            f"unknown joint names {unknown} (missing {missing}); expected {expected}"
        )
    position = {joint: k for k, joint in enumerate(received)}
    return np.array([position[joint] for joint in expected], dtype=np.intp)


def check_not_in_past(name: str, time: float, now: float, tolerance: float = 0.0) -> None:
    """Reject a reference whose time lies in the past.

    Args:
        name: What is checked, for the error message.
        time: Time the reference applies from [s].
        now: Current (sim) time [s].
        tolerance: How far in the past is still accepted [s], >= 0.

    Raises:
        MessageError: If ``time < now - tolerance``.
    """
    if time < now - tolerance:
        raise MessageError(
            f"{name} starts at {time:.6f} s, {now - time:.6f} s in the past (now {now:.6f} s,"
            f" tolerance {tolerance:.6f} s)"
        )


@dataclass(frozen=True)
class ChunkRejection:
    """One status of /gait/reference_rejections: a reference chunk the IK node cannot follow.

    Attributes:
        key: ``(length, CRC-32)`` of the chunk's serialized bytes
            (:func:`cipm_msgs_py.fastcdr.chunk_key`): which chunk.
        start_ns: The chunk's start [ns] (the status's ``start_time`` [s], to the
            microsecond), None if it has none or it is not a finite number.
        message: Why the IK node rejected it.
    """

    key: tuple[int, int]
    start_ns: int | None
    message: str


@dataclass(frozen=True)
class ImuReading:
    """One sensor_msgs/Imu, validated (REP-145 conventions).

    Attributes:
        time: Header stamp [s].
        frame_id: The IMU's frame (``base_link`` for the bridge's pelvis IMU).
        orientation: Rotation of the IMU frame in the world frame, unit quaternion
            (x, y, z, w), shape (4,) (normalised; within 1e-3 of unit norm on construction).
        angular_velocity: In the IMU frame, shape (3,) [rad/s].
        linear_acceleration: Specific force (acceleration minus gravity) in the IMU frame,
            shape (3,) [m/s^2].
        orientation_variance: Diagonal of the orientation covariance, shape (3,) [rad^2].
        angular_velocity_variance: Diagonal of its covariance, shape (3,) [(rad/s)^2].
        linear_acceleration_variance: Diagonal of its covariance, shape (3,) [(m/s^2)^2].
    """

    time: float
    frame_id: str
    orientation: FloatArray
    angular_velocity: FloatArray  # [rad/s]
    linear_acceleration: FloatArray  # [m/s^2]
    orientation_variance: FloatArray  # [rad^2]
    angular_velocity_variance: FloatArray  # [(rad/s)^2]
    linear_acceleration_variance: FloatArray  # [(m/s^2)^2]

    def __post_init__(self) -> None:
        if not math.isfinite(self.time):
            raise MessageError(f"IMU stamp {self.time} is not finite")
        for name, size in (
            ("orientation", 4),
            ("angular_velocity", 3),
            ("linear_acceleration", 3),
            ("orientation_variance", 3),
            ("angular_velocity_variance", 3),
            ("linear_acceleration_variance", 3),
        ):
            array = check_finite(f"IMU {name}", getattr(self, name))
            if array.shape != (size,):
                raise MessageError(f"IMU {name} has shape {array.shape}; expected ({size},)")
            object.__setattr__(self, name, array)
        norm = float(np.linalg.norm(self.orientation))
        if not abs(norm - 1.0) <= 1e-3:
            raise MessageError(
                f"IMU orientation {self.orientation.tolist()} has norm {norm:.6g}; a rotation"
                " needs a unit quaternion (within 1e-3)"
            )
        object.__setattr__(self, "orientation", self.orientation / norm)


@dataclass(frozen=True)
class JointStateSample:
    """One sensor_msgs/JointState in the project's joint order.

    Attributes:
        time: Header stamp [s].
        position: Joint angles, shape (12,) [rad], or shape (0,) if not sent.
        velocity: Joint velocities, shape (12,) [rad/s], or shape (0,) if not sent.
        effort: Joint torques, shape (12,) [N·m], or shape (0,) if not sent.
    """

    time: float
    position: FloatArray
    velocity: FloatArray
    effort: FloatArray

    def __post_init__(self) -> None:
        if not math.isfinite(self.time):
            raise MessageError(f"joint state stamp {self.time} is not finite")
        for name in ("position", "velocity", "effort"):
            array = check_finite(f"joint state {name}", getattr(self, name))
            if array.shape not in ((NUM_JOINTS,), (0,)):
                raise MessageError(
                    f"joint state {name} has shape {array.shape}; expected ({NUM_JOINTS},)"
                    " or empty"
                )
            object.__setattr__(self, name, array)

    def require(self, *fields: str) -> None:
        """Raise if any of the named arrays is empty.

        Args:
            *fields: Any of ``"position"``, ``"velocity"``, ``"effort"``.

        Raises:
            MessageError: If a required array was not sent.
        """
        for name in fields:
            if getattr(self, name).shape[0] != NUM_JOINTS:
                raise MessageError(f"joint state has no {name}; {NUM_JOINTS} values required")


@dataclass(frozen=True)
class JointTrajectoryArrays:
    """One trajectory_msgs/JointTrajectory chunk in the project's joint order.

    Attributes:
        start_time: Header stamp: the time the chunk's ``time_from_start`` counts from [s].
        time_from_start: Point times relative to ``start_time``, shape (N,) [s], strictly
            increasing, >= 0.
        positions: Joint angles, shape (N, 12) [rad].
        velocities: Joint velocities, shape (N, 12) [rad/s], or ``None`` if not sent.
    """

    start_time: float
    time_from_start: FloatArray
    positions: FloatArray
    velocities: FloatArray | None = None

    def __post_init__(self) -> None:
        if not math.isfinite(self.start_time) or self.start_time < 0.0:
            raise MessageError(f"chunk start {self.start_time} s must be finite and >= 0")
        tfs = check_finite("time_from_start", self.time_from_start)
        n = tfs.shape[0] if tfs.ndim == 1 else -1
        if n < 1:
            raise MessageError(f"time_from_start has shape {tfs.shape}; expected (N,), N >= 1")
        if tfs[0] < 0.0 or np.any(np.diff(tfs) <= 0.0):
            raise MessageError("time_from_start must be >= 0 and strictly increasing")
        object.__setattr__(self, "time_from_start", tfs)
        positions = check_finite("joint trajectory positions", self.positions)
        if positions.shape != (n, NUM_JOINTS):
            raise MessageError(
                f"joint trajectory positions have shape {positions.shape};"
                f" expected ({n}, {NUM_JOINTS})"
            )
        object.__setattr__(self, "positions", positions)
        if self.velocities is not None:
            velocities = check_finite("joint trajectory velocities", self.velocities)
            if velocities.shape != (n, NUM_JOINTS):
                raise MessageError(
                    f"joint trajectory velocities have shape {velocities.shape};"
                    f" expected ({n}, {NUM_JOINTS})"
                )
            object.__setattr__(self, "velocities", velocities)

    def __len__(self) -> int:
        return int(self.time_from_start.shape[0])

    @property
    def times(self) -> FloatArray:
        """Absolute point times ``start_time + time_from_start``, shape (N,) [s]."""
        return self.start_time + self.time_from_start

    @property
    def end_time(self) -> float:
        """Absolute time of the last point [s]."""
        return float(self.start_time + self.time_from_start[-1])


# Index of each reference point along axis 1 of ReferenceChunk arrays.
COM, LEFT_FOOT, RIGHT_FOOT, ZMP = range(len(REFERENCE_POINT_NAMES))


@dataclass(frozen=True)
class ReferenceChunk:
    """One /gait/reference chunk: COM, both feet and ZMP sampled every dt, world frame.

    Axis 1 of the arrays follows ``REFERENCE_POINT_NAMES`` (``com, left_foot, right_foot,
    zmp``; indices ``COM, LEFT_FOOT, RIGHT_FOOT, ZMP``). The COM and ZMP carry no orientation
    (identity on the wire); a foot may pitch about the world y axis (heel-strike, toe-off) and
    never rolls or yaws (the leg has no hip yaw), so its orientation travels as its pitch.

    Attributes:
        start_time: Header stamp, the time of the first point minus its time_from_start [s].
        time_from_start: Point times relative to ``start_time``, shape (N,) [s].
        position: Positions, shape (N, 4, 3) [m].
        velocity: Velocities, shape (N, 4, 3) [m/s].
        acceleration: Accelerations, shape (N, 4, 3) [m/s^2].
        foot_pitch: Sole pitch about the world y axis, shape (N, 2) [rad], columns left and
            right; + toe down (on the toe edge). Zeros (flat feet) if None.
        foot_pitch_rate: Its rate, shape (N, 2) [rad/s]. Zeros if None.
    """

    start_time: float
    time_from_start: FloatArray
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    foot_pitch: FloatArray = None  # type: ignore[assignment]
    foot_pitch_rate: FloatArray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if not math.isfinite(self.start_time) or self.start_time < 0.0:
            raise MessageError(f"chunk start {self.start_time} s must be finite and >= 0")
        tfs = check_finite("time_from_start", self.time_from_start)
        n = tfs.shape[0] if tfs.ndim == 1 else -1
        if n < 1:
            raise MessageError(f"time_from_start has shape {tfs.shape}; expected (N,), N >= 1")
        if tfs[0] < 0.0 or np.any(np.diff(tfs) <= 0.0):
            raise MessageError("time_from_start must be >= 0 and strictly increasing")
        object.__setattr__(self, "time_from_start", tfs)
        shape = (n, len(REFERENCE_POINT_NAMES), 3)
        for name in ("position", "velocity", "acceleration"):
            array = check_finite(f"reference {name}", getattr(self, name))
            if array.shape != shape:
                raise MessageError(f"reference {name} has shape {array.shape}; expected {shape}")
            object.__setattr__(self, name, array)
        for name in ("foot_pitch", "foot_pitch_rate"):
            value = getattr(self, name)
            array = np.zeros((n, 2)) if value is None else check_finite(f"reference {name}", value)
            if array.shape != (n, 2):
                raise MessageError(f"reference {name} has shape {array.shape}; expected ({n}, 2)")
            object.__setattr__(self, name, array)
        if np.any(np.abs(self.foot_pitch) >= 0.5 * math.pi):
            raise MessageError(
                f"reference foot_pitch reaches {np.max(np.abs(self.foot_pitch)):.4f} rad; a sole "
                "pitch must lie in (-pi/2, pi/2)"
            )

    def __len__(self) -> int:
        return int(self.time_from_start.shape[0])

    @property
    def times(self) -> FloatArray:
        """Absolute point times, shape (N,) [s]."""
        return self.start_time + self.time_from_start

    @property
    def end_time(self) -> float:
        """Absolute time of the last point [s]."""
        return float(self.start_time + self.time_from_start[-1])

    @property
    def com_position(self) -> FloatArray:
        """COM position, shape (N, 3) [m]."""
        return self.position[:, COM]

    @property
    def com_velocity(self) -> FloatArray:
        """COM velocity, shape (N, 3) [m/s]."""
        return self.velocity[:, COM]

    @property
    def com_acceleration(self) -> FloatArray:
        """COM acceleration, shape (N, 3) [m/s^2]."""
        return self.acceleration[:, COM]

    @property
    def left_foot_position(self) -> FloatArray:
        """Left sole-frame origin, shape (N, 3) [m]."""
        return self.position[:, LEFT_FOOT]

    @property
    def left_foot_velocity(self) -> FloatArray:
        """Left sole-frame origin velocity, shape (N, 3) [m/s]."""
        return self.velocity[:, LEFT_FOOT]

    @property
    def right_foot_position(self) -> FloatArray:
        """Right sole-frame origin, shape (N, 3) [m]."""
        return self.position[:, RIGHT_FOOT]

    @property
    def right_foot_velocity(self) -> FloatArray:
        """Right sole-frame origin velocity, shape (N, 3) [m/s]."""
        return self.velocity[:, RIGHT_FOOT]

    @property
    def flat_feet(self) -> bool:
        """Whether both soles stay flat (zero pitch) over the whole chunk."""
        return not np.any(self.foot_pitch)

    @property
    def left_contact(self) -> NDArray[np.int8]:
        """``ContactState`` of the left foot per point (the one rule, ``foot_contact_states``)."""
        return self._contact(LEFT_FOOT, 0, slice(None))

    @property
    def right_contact(self) -> NDArray[np.int8]:
        """``ContactState`` of the right foot per point."""
        return self._contact(RIGHT_FOOT, 1, slice(None))

    def _contact(self, point: int, column: int, rows: slice) -> NDArray[np.int8]:
        return foot_contact_states(
            self.position[rows, point], self.velocity[rows, point],
            self.foot_pitch[rows, column], self.foot_pitch_rate[rows, column],
        )

    @property
    def support_phase(self) -> NDArray[np.int8]:
        """``SupportPhase`` of each point from both feet's contact states.

        The one support rule (``foot_contact_states``, ``support_phase_of_contacts``): a foot
        supports when its sole, or the toe or heel edge of a pitched one, is on the ground
        and at rest.
        """
        return support_phase_of_contacts(self.left_contact, self.right_contact)

    @property
    def ends_at_rest(self) -> bool:
        """Whether the chunk ends the way a planned walk ends: on both feet, COM at rest."""
        last = slice(-1, None)
        phase = support_phase_of_contacts(
            self._contact(LEFT_FOOT, 0, last), self._contact(RIGHT_FOOT, 1, last)
        )
        return plan_ends_at_rest(int(phase[0]), self.velocity[-1, COM])

    @property
    def zmp_position(self) -> FloatArray:
        """Reference ZMP on the ground, shape (N, 3) [m]."""
        return self.position[:, ZMP]

    @classmethod
    def from_walk_trajectory(
        cls, trajectory: WalkTrajectory, start: int = 0, stop: int | None = None
    ) -> ReferenceChunk:
        """Cut samples ``[start, stop)`` of a walk into a chunk.

        COM position, velocity and acceleration, foot positions, velocities, pitches and
        pitch rates and the ZMP are copied. The trajectory has no foot accelerations and no
        ZMP derivatives: those are central differences (``numpy.gradient``, one-sided at the
        chunk's ends) of the foot velocities and of the ZMP, over the chunk, with the
        trajectory's dt.

        Args:
            trajectory: The walk.
            start: First sample index (inclusive).
            stop: Last sample index (exclusive); ``None`` for the end of the walk.

        Returns:
            The chunk, ``start_time = trajectory.time[start]``, ``time_from_start[0] = 0``.

        Raises:
            MessageError: If the slice is empty or the samples are not finite.
        """
        stop = len(trajectory) if stop is None else stop
        sl = slice(start, stop)
        time = trajectory.time[sl]
        if time.shape[0] < 1:
            raise MessageError(f"empty chunk [{start}, {stop}) of a {len(trajectory)}-sample walk")
        n = time.shape[0]
        position = np.empty((n, len(REFERENCE_POINT_NAMES), 3))
        velocity = np.empty_like(position)
        acceleration = np.empty_like(position)
        position[:, COM] = trajectory.com_position[sl]
        velocity[:, COM] = trajectory.com_velocity[sl]
        acceleration[:, COM] = trajectory.com_acceleration[sl]
        position[:, LEFT_FOOT] = trajectory.left_foot_position[sl]
        velocity[:, LEFT_FOOT] = trajectory.left_foot_velocity[sl]
        position[:, RIGHT_FOOT] = trajectory.right_foot_position[sl]
        velocity[:, RIGHT_FOOT] = trajectory.right_foot_velocity[sl]
        position[:, ZMP] = trajectory.zmp_reference[sl]
        if n >= 2:
            acceleration[:, LEFT_FOOT] = np.gradient(velocity[:, LEFT_FOOT], trajectory.dt, axis=0)
            acceleration[:, RIGHT_FOOT] = np.gradient(
                velocity[:, RIGHT_FOOT], trajectory.dt, axis=0
            )
            velocity[:, ZMP] = np.gradient(position[:, ZMP], trajectory.dt, axis=0)
            acceleration[:, ZMP] = np.gradient(velocity[:, ZMP], trajectory.dt, axis=0)
        else:
            acceleration[:, LEFT_FOOT] = 0.0
            acceleration[:, RIGHT_FOOT] = 0.0
            velocity[:, ZMP] = 0.0
            acceleration[:, ZMP] = 0.0
        start_time = float(time[0])
        return cls(
            start_time=start_time,
            time_from_start=time - start_time,
            position=position,
            velocity=velocity,
            acceleration=acceleration,
            foot_pitch=np.stack(
                [trajectory.left_foot_pitch[sl], trajectory.right_foot_pitch[sl]], axis=1
            ),
            foot_pitch_rate=np.stack(
                [trajectory.left_foot_pitch_rate[sl], trajectory.right_foot_pitch_rate[sl]],
                axis=1,
            ),
        )
