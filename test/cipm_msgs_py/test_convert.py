"""Message <-> array conversions of cipm_msgs_py.convert (no DDS needed)."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from hypothesis import given
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory

from cipm_core.errors import MessageError
from cipm_msgs_py import convert, fastcdr
from cipm_msgs_py.arrays import JointTrajectoryArrays, ReferenceChunk
from cipm_msgs_py.names import JOINT_NAMES, NUM_JOINTS, REFERENCE_POINT_NAMES

RNG = np.random.default_rng(7)


def test_time_msg_round_trip() -> None:
    """A stamp built from seconds reads back the same seconds."""
    stamp = convert.seconds_to_time_msg(12.346)
    assert (stamp.sec, stamp.nanosec) == (12, 346_000_000)
    assert convert.time_msg_to_seconds(stamp) == pytest.approx(12.346, abs=1e-12)


def test_clock_msg_carries_the_time() -> None:
    """The /clock message holds the sim time."""
    assert convert.time_msg_to_seconds(convert.clock_msg(0.004).clock) == pytest.approx(0.004)


def test_joint_state_round_trip() -> None:
    """Position, velocity and effort survive a JointState round trip bit for bit."""
    q, dq, tau = RNG.normal(size=(3, NUM_JOINTS))
    msg = convert.joint_state_to_msg(0.5, q, dq, tau)
    assert list(msg.name) == list(JOINT_NAMES)
    sample = convert.joint_state_from_msg(msg)
    assert sample.time == pytest.approx(0.5)
    np.testing.assert_array_equal(sample.position, q)
    np.testing.assert_array_equal(sample.velocity, dq)
    np.testing.assert_array_equal(sample.effort, tau)


def test_joint_state_from_msg_reorders_by_name() -> None:
    """Joints sent in another order come back in the contract order."""
    q = np.arange(NUM_JOINTS, dtype=float)
    reversed_names = list(reversed(JOINT_NAMES))
    msg = convert.joint_state_to_msg(0.0, q[::-1], names=reversed_names)
    np.testing.assert_array_equal(convert.joint_state_from_msg(msg).position, q)


def test_joint_state_from_msg_rejects_nan_effort() -> None:
    """A NaN effort in a received JointState raises MessageError."""
    msg = convert.joint_state_to_msg(0.0, np.zeros(NUM_JOINTS))
    msg.effort = [0.0] * (NUM_JOINTS - 1) + [float("nan")]
    with pytest.raises(MessageError):
        convert.joint_state_from_msg(msg)


def test_joint_state_from_msg_rejects_wrong_count() -> None:
    """Eleven names, or twelve names with eleven values, are rejected."""
    msg = convert.joint_state_to_msg(0.0, np.zeros(NUM_JOINTS))
    msg.name = list(JOINT_NAMES[:-1])
    with pytest.raises(MessageError):
        convert.joint_state_from_msg(msg)
    msg = convert.joint_state_to_msg(0.0, np.zeros(NUM_JOINTS))
    msg.velocity = [0.0] * (NUM_JOINTS - 1)
    with pytest.raises(MessageError):
        convert.joint_state_from_msg(msg)


def test_joint_trajectory_round_trip() -> None:
    """A JointTrajectory chunk survives the round trip; times to 1 ns."""
    n = 40
    chunk = JointTrajectoryArrays(
        2.0, 0.002 * np.arange(n), RNG.normal(size=(n, NUM_JOINTS)), RNG.normal(size=(n, 12))
    )
    msg = convert.joint_trajectory_to_msg(chunk)
    assert convert.time_msg_to_seconds(msg.header.stamp) == 2.0
    back = convert.joint_trajectory_from_msg(msg)
    np.testing.assert_array_equal(back.positions, chunk.positions)
    assert back.velocities is not None
    np.testing.assert_array_equal(back.velocities, chunk.velocities)
    np.testing.assert_allclose(back.time_from_start, chunk.time_from_start, atol=1e-9)


def test_joint_trajectory_without_velocities() -> None:
    """A chunk without velocities reads back with velocities None."""
    chunk = JointTrajectoryArrays(0.0, np.array([0.0, 0.01]), np.zeros((2, NUM_JOINTS)))
    back = convert.joint_trajectory_from_msg(convert.joint_trajectory_to_msg(chunk))
    assert back.velocities is None


def test_joint_trajectory_from_msg_rejects_nan_and_short_points() -> None:
    """NaN positions and points with 11 positions are rejected."""
    chunk = JointTrajectoryArrays(0.0, np.array([0.0, 0.01]), np.zeros((2, NUM_JOINTS)))
    msg = convert.joint_trajectory_to_msg(chunk)
    msg.points[1].positions = [0.0] * (NUM_JOINTS - 1) + [float("nan")]
    with pytest.raises(MessageError):
        convert.joint_trajectory_from_msg(msg)
    msg.points[1].positions = [0.0] * (NUM_JOINTS - 1)
    with pytest.raises(MessageError):
        convert.joint_trajectory_from_msg(msg)


def test_reference_chunk_round_trip() -> None:
    """A /gait/reference chunk survives the MultiDOFJointTrajectory round trip."""
    n = 25
    shape = (n, len(REFERENCE_POINT_NAMES), 3)
    chunk = ReferenceChunk(
        1.5, 0.002 * np.arange(n), RNG.normal(size=shape), RNG.normal(size=shape),
        RNG.normal(size=shape),
    )
    msg = convert.reference_chunk_to_msg(chunk)
    assert list(msg.joint_names) == list(REFERENCE_POINT_NAMES)
    assert msg.header.frame_id == "odom"
    back = convert.reference_chunk_from_msg(msg)
    assert back.start_time == 1.5
    np.testing.assert_array_equal(back.position, chunk.position)
    np.testing.assert_array_equal(back.velocity, chunk.velocity)
    np.testing.assert_array_equal(back.acceleration, chunk.acceleration)


def test_reference_chunk_from_msg_rejects_missing_accelerations() -> None:
    """A reference point without accelerations is malformed."""
    shape = (2, len(REFERENCE_POINT_NAMES), 3)
    chunk = ReferenceChunk(0.0, np.array([0.0, 0.002]), *np.zeros((3, *shape)))
    msg = convert.reference_chunk_to_msg(chunk)
    msg.points[0].accelerations = []
    with pytest.raises(MessageError):
        convert.reference_chunk_from_msg(msg)


def test_reference_chunk_to_msg_is_the_encoders_message() -> None:
    """reference_chunk_to_msg is deserialize_message of the one encoder's bytes."""
    shape = (7, len(REFERENCE_POINT_NAMES), 3)
    chunk = ReferenceChunk(0.5, 0.002 * np.arange(7), *RNG.normal(size=(3, *shape)))
    expected = deserialize_message(
        fastcdr.reference_chunk_to_cdr(chunk, "abc"), MultiDOFJointTrajectory
    )
    assert convert.reference_chunk_to_msg(chunk, "abc") == expected


def test_reference_chunk_from_msg_is_the_decoder_on_its_bytes() -> None:
    """reference_chunk_from_msg gives the one decoder's chunk of the serialized message."""
    shape = (7, len(REFERENCE_POINT_NAMES), 3)
    chunk = ReferenceChunk(0.5, 0.002 * np.arange(7), *RNG.normal(size=(3, *shape)))
    msg = convert.reference_chunk_to_msg(chunk)
    msg.joint_names = list(reversed(msg.joint_names))  # the decoder reorders: same either way
    back = convert.reference_chunk_from_msg(msg)
    expected = fastcdr.reference_chunk_from_cdr(serialize_message(msg))
    for field in ("time_from_start", "position", "velocity", "acceleration"):
        assert getattr(back, field).tobytes() == getattr(expected, field).tobytes()


def test_point_stamped_round_trip_and_nan() -> None:
    """A PointStamped round-trips; a NaN coordinate is rejected on both ways."""
    msg = convert.point_stamped_to_msg(0.2, [0.1, -0.02, 0.21])
    t, xyz, frame = convert.point_stamped_from_msg(msg)
    assert (t, frame) == (pytest.approx(0.2), "odom")
    np.testing.assert_array_equal(xyz, [0.1, -0.02, 0.21])
    with pytest.raises(MessageError):
        convert.point_stamped_to_msg(0.2, [0.1, float("nan"), 0.2])
    msg.point.y = float("nan")
    with pytest.raises(MessageError):
        convert.point_stamped_from_msg(msg)


def test_imu_round_trip_with_covariance_diagonals() -> None:
    """imu_to_msg / imu_from_msg: values, frame, diagonal covariances; normalised quaternion."""
    q = np.array([0.1, -0.2, 0.05, 1.0])
    q /= np.linalg.norm(q)
    msg = convert.imu_to_msg(
        1.25, q, [0.1, 0.2, -0.3], [0.4, -0.5, 9.8], variances=(4e-6, 1e-4, 0.01)
    )
    assert msg.header.frame_id == "base_link"
    np.testing.assert_array_equal(
        np.array(msg.angular_velocity_covariance).reshape(3, 3), np.diag([1e-4] * 3)
    )
    reading = convert.imu_from_msg(msg)
    assert reading.time == pytest.approx(1.25) and reading.frame_id == "base_link"
    np.testing.assert_allclose(reading.orientation, q, atol=1e-15)
    np.testing.assert_array_equal(reading.angular_velocity, [0.1, 0.2, -0.3])
    np.testing.assert_array_equal(reading.linear_acceleration, [0.4, -0.5, 9.8])
    np.testing.assert_array_equal(reading.orientation_variance, [4e-6] * 3)
    np.testing.assert_array_equal(reading.linear_acceleration_variance, [0.01] * 3)
    assert convert.IMU_FIELDS[:4] == (
        "orientation.x", "orientation.y", "orientation.z", "orientation.w"
    )
    assert convert.imu_values(q, np.zeros(3), np.ones(3)) == [*q.tolist(), 0, 0, 0, 1, 1, 1]


def test_imu_from_msg_rejects_nan_and_no_orientation() -> None:
    """NaN, and REP-145's "no orientation" (zero quaternion), are MessageErrors."""
    msg = convert.imu_to_msg(0.0, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    msg.linear_acceleration.y = float("nan")
    with pytest.raises(MessageError, match="linear_acceleration"):
        convert.imu_from_msg(msg)
    msg = convert.imu_to_msg(0.0, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    msg.orientation.w = 0.0
    with pytest.raises(MessageError, match="norm"):
        convert.imu_from_msg(msg)
    with pytest.raises(MessageError, match="shape"):
        convert.imu_to_msg(0.0, [0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    with pytest.raises(MessageError, match="variances"):
        convert.imu_template((-1.0, 0.0, 0.0))


def _rejection_status(values: dict[str, str], message: str = "unreachable") -> DiagnosticStatus:
    """A /gait/reference_rejections status as the IK node builds it."""
    report = convert.diagnostic_report(Time(), DiagnosticStatus.ERROR, "ik: ref", message, values)
    status: DiagnosticStatus = report.status[0]
    return status


def test_a_rejection_names_its_chunk_start_and_reason() -> None:
    """bytes/crc32 are the chunk key, start_time [s] the start [ns], the message the reason."""
    status = _rejection_status(
        {"reason": "unreachable", "start_time": "1.234000", "end_time": "1.834000",
         "bytes": "4711", "crc32": "3735928559"},
        message="leg too short",
    )
    rejection = convert.chunk_rejection_from_status(status)
    assert rejection.key == (4711, 3735928559)
    assert rejection.start_ns == 1_234_000_000
    assert rejection.message == "leg too short"


@pytest.mark.parametrize("values", [
    {"crc32": "1"}, {"bytes": "1"}, {"bytes": "x", "crc32": "1"}, {"bytes": "1", "crc32": "1.5"},
])
def test_a_rejection_without_an_integer_key_is_refused(values: dict[str, str]) -> None:
    """Missing or non-integer bytes/crc32: MessageError (the chunk cannot be named)."""
    with pytest.raises(MessageError, match="bytes/crc32"):
        convert.chunk_rejection_from_status(_rejection_status(values))


@pytest.mark.parametrize("start_time", [None, "nan", "inf", "-inf", "soon"])
def test_a_rejection_without_a_usable_start_has_none(start_time: str | None) -> None:
    """No start_time, or one that is not a finite number: start_ns is None, the key stays."""
    values = {"bytes": "10", "crc32": "20"}
    if start_time is not None:
        values["start_time"] = start_time
    rejection = convert.chunk_rejection_from_status(_rejection_status(values))
    assert (rejection.key, rejection.start_ns) == ((10, 20), None)


@given(
    length=st.integers(0, 2**31), crc=st.integers(0, 2**32 - 1),
    start_ns=st.integers(0, 10**13),
)
def test_a_rejection_reads_back_what_the_ik_node_writes(length: int, crc: int,
                                                        start_ns: int) -> None:
    """Key exact; start to the microsecond the IK node writes it with (%.6f s)."""
    values = {"start_time": f"{start_ns * 1e-9:.6f}", "bytes": str(length), "crc32": str(crc)}
    rejection = convert.chunk_rejection_from_status(_rejection_status(values))
    assert rejection.key == (length, crc)
    assert rejection.start_ns is not None
    assert abs(rejection.start_ns - start_ns) <= 501
