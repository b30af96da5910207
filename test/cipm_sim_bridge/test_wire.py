"""The bridge's serialized /joint_states and /clock decode to the messages they stand for."""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from cipm_core.errors import MessageError
from cipm_msgs_py import names
from cipm_msgs_py.fastcdr import stamp_from_cdr
from cipm_sim_bridge.sim_bridge_node import ODOMETRY_FIELDS
from cipm_sim_bridge.wire import JointStateWire, StampedDoublesWire, clock_wire


def test_joint_state_bytes_decode_to_the_values_written() -> None:
    """Every field rclpy reads back is the value written, for many random samples."""
    wire = JointStateWire(names.JOINT_NAMES)
    rng = np.random.default_rng(3)
    for k in range(50):
        p, v, e = rng.normal(size=(3, 12)) * 10.0 ** rng.integers(-300, 300, size=(3, 12))
        msg = deserialize_message(wire.encode(k, 2_000_000 * k, p, v, e), JointState)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (k, 2_000_000 * k)
        assert msg.header.frame_id == ""
        assert tuple(msg.name) == names.JOINT_NAMES
        for field, values in ((msg.position, p), (msg.velocity, v), (msg.effort, e)):
            assert np.array_equal(np.array(field), values)  # bit for bit


def test_joint_state_bytes_have_rclpys_size_and_layout() -> None:
    """Same length as rclpy's bytes; they differ at most in the padding CDR leaves open."""
    wire = JointStateWire(names.JOINT_NAMES)
    p, v, e = np.arange(36.0).reshape(3, 12)
    msg = JointState()
    msg.name = list(names.JOINT_NAMES)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 5
    msg.position, msg.velocity, msg.effort = p.tolist(), v.tolist(), e.tolist()
    ours, theirs = wire.encode(7, 5, p, v, e), bytes(serialize_message(msg))
    assert len(ours) == len(theirs)
    assert deserialize_message(ours, JointState) == deserialize_message(theirs, JointState)


def _set_field(msg: object, path: str, value: float) -> None:
    *parents, name = path.split(".")
    for parent in parents:
        msg = getattr(msg, parent)
    setattr(msg, name, value)


def test_stamped_doubles_bytes_decode_to_the_message_filled_field_by_field() -> None:
    """/odom, the COM/ZMP points, /imu/data: the bytes are the message rclpy would send."""
    from geometry_msgs.msg import PointStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu

    from cipm_msgs_py import convert

    def odometry() -> Odometry:
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = names.ODOM_FRAME, names.BASE_FRAME
        return msg

    def point() -> PointStamped:
        msg = PointStamped()
        msg.header.frame_id = names.ODOM_FRAME
        return msg

    def imu() -> Imu:  # the covariances are part of the template
        return convert.imu_template((4e-6, 1e-4, 2.5e-3), names.BASE_FRAME)

    rng = np.random.default_rng(5)
    cases = (
        (odometry, ODOMETRY_FIELDS, Odometry),
        (point, ("point.x", "point.y", "point.z"), PointStamped),
        (imu, convert.IMU_FIELDS, Imu),
    )
    for make, fields, msg_type in cases:
        wire = StampedDoublesWire(make(), fields)
        for k in range(30):
            values = (rng.normal(size=len(fields)) * 10.0 ** rng.integers(-300, 300)).tolist()
            expected = make()
            expected.header.stamp.sec, expected.header.stamp.nanosec = k, 1_000_000 * k
            for path, value in zip(fields, values, strict=True):
                _set_field(expected, path, value)
            ours = wire.encode(k, 1_000_000 * k, values)
            theirs = bytes(serialize_message(expected))
            assert len(ours) == len(theirs)
            assert deserialize_message(ours, msg_type) == expected


def test_clock_bytes_are_rclpys() -> None:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = 12, 345_000_000
    assert clock_wire(12, 345_000_000) == bytes(serialize_message(msg))


def test_stamp_is_read_from_a_serialized_diagnostic_array() -> None:
    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 250_000_000
    assert stamp_from_cdr(bytes(serialize_message(msg))) == (3, 250_000_000)
    with pytest.raises(MessageError, match="too short"):
        stamp_from_cdr(b"\x00\x01\x00\x00")
    with pytest.raises(MessageError, match="not plain CDR"):
        stamp_from_cdr(b"\x00\x07\x00\x00" + bytes(8))


def test_decode_batch_reads_the_bridge_messages_exactly_and_leaves_the_others() -> None:
    """Bridge bytes decode to the written values; other names, NaN, a bad stamp are left."""
    import math

    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from cipm_msgs_py import names

    wire = JointStateWire(names.JOINT_NAMES)
    rng = np.random.default_rng(3)
    values = rng.normal(size=(4, 3, 12))
    good = [wire.encode(k, 2_000_000 * k, *values[k]) for k in range(4)]
    nan = wire.encode(9, 0, values[0, 0], values[0, 1] * math.nan, values[0, 2])
    other = JointState(name=list(reversed(names.JOINT_NAMES)))
    other.position = other.velocity = other.effort = [0.0] * 12
    bad_stamp = bytearray(good[0])
    bad_stamp[8:12] = (1_500_000_000).to_bytes(4, "little")  # nanosec >= 1e9
    batch = [good[0], nan, bytes(serialize_message(other)), good[1], bytes(bad_stamp), *good[2:]]
    decoded = wire.decode_batch(batch)
    assert decoded.read.tolist() == [True, False, False, True, False, True, True]
    np.testing.assert_array_equal(decoded.sec, [0, 1, 2, 3])
    np.testing.assert_array_equal(decoded.nanosec, [0, 2_000_000, 4_000_000, 6_000_000])
    np.testing.assert_array_equal(decoded.position, values[:, 0])
    np.testing.assert_array_equal(decoded.velocity, values[:, 1])
    np.testing.assert_array_equal(decoded.effort, values[:, 2])


def test_decode_batch_ignores_the_padding_bytes() -> None:
    """Alignment padding (left open by CDR, garbage in rclpy's buffers) does not matter."""
    from cipm_sim_bridge.wire import _significant_bytes

    wire = JointStateWire(names.JOINT_NAMES)
    message = bytearray(wire.encode(4, 5, np.ones(12), np.full(12, 2.0), np.full(12, 3.0)))
    padding = np.flatnonzero(~_significant_bytes(bytes(message), 12))
    assert padding.size > 0
    for k in padding:
        message[k] = 0xAB
    decoded = wire.decode_batch([bytes(message)])
    assert decoded.read.tolist() == [True]
    np.testing.assert_array_equal(decoded.effort, np.full((1, 12), 3.0))
