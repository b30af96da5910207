"""cipm_msgs_py.fastcdr: the one codec of /gait/reference chunks (no DDS needed).

The oracle is rclpy: messages are built field by field and serialized with
``serialize_message``, and bytes are read back with ``deserialize_message`` and then field by
field (:func:`_fields_chunk`, the element-wise reader the codec replaced, kept here as the
reference).
"""

from __future__ import annotations

import struct
from collections.abc import Callable

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Transform, Twist
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from cipm_core.errors import MessageError
from cipm_core.gait import POINT_MASS_ONLY, GaitParameters, LipmParameters
from cipm_core.gait.online import OnlineWalk
from cipm_msgs_py import fastcdr
from cipm_msgs_py.arrays import (
    ReferenceChunk,
    joint_order,
    sec_nanosec_to_seconds,
    seconds_to_sec_nanosec,
)
from cipm_msgs_py.names import REFERENCE_POINT_NAMES

RNG = np.random.default_rng(5)
FIELDS = (
    "time_from_start", "position", "velocity", "acceleration", "foot_pitch", "foot_pitch_rate"
)
FEET = (1, 2)  # left_foot, right_foot along axis 1
M = len(REFERENCE_POINT_NAMES)


def _random_chunk(n: int, start: float = 1.234) -> ReferenceChunk:
    shape = (n, M, 3)
    return ReferenceChunk(
        start, 0.002 * np.arange(n), RNG.normal(size=shape), RNG.normal(size=shape),
        RNG.normal(size=shape), RNG.uniform(-1.5, 1.5, size=(n, 2)), RNG.normal(size=(n, 2)),
    )


def _planner_chunks() -> list[ReferenceChunk]:
    """Chunks exactly as the planner node cuts them from an online walk."""
    walk = OnlineWalk(GaitParameters(num_steps=3), LipmParameters(), start_time=0.6,
                      feasibility=POINT_MASS_ONLY)
    return [ReferenceChunk.from_walk_trajectory(c) for c in walk.advance(100.0)]


def _fields_msg(chunk: ReferenceChunk, frame_id: str = "odom") -> MultiDOFJointTrajectory:
    """The message of a chunk, built field by field with rclpy message objects."""
    msg = MultiDOFJointTrajectory()
    msg.header.stamp.sec, msg.header.stamp.nanosec = seconds_to_sec_nanosec(chunk.start_time)
    msg.header.frame_id = frame_id
    msg.joint_names = list(REFERENCE_POINT_NAMES)
    points = []
    for k in range(len(chunk)):
        point = MultiDOFJointTrajectoryPoint()
        for j in range(M):
            transform = Transform()
            p = chunk.position[k, j].tolist()
            transform.translation.x, transform.translation.y, transform.translation.z = p
            if j in FEET and not chunk.flat_feet:
                pitch = float(chunk.foot_pitch[k, FEET.index(j)])
                transform.rotation.y, transform.rotation.w = np.sin(pitch / 2), np.cos(pitch / 2)
            point.transforms.append(transform)
            for field, values in (("velocities", chunk.velocity), ("accelerations",
                                                                    chunk.acceleration)):
                twist = Twist()
                twist.linear.x, twist.linear.y, twist.linear.z = values[k, j].tolist()
                if field == "velocities" and j in FEET and not chunk.flat_feet:
                    twist.angular.y = float(chunk.foot_pitch_rate[k, FEET.index(j)])
                getattr(point, field).append(twist)
        sec, nanosec = seconds_to_sec_nanosec(float(chunk.time_from_start[k]))
        point.time_from_start = Duration(sec=sec, nanosec=nanosec)
        points.append(point)
    msg.points = points
    return msg


def _fields_chunk(msg: MultiDOFJointTrajectory) -> ReferenceChunk:
    """The chunk of a message read field by field, with the checks in the contract's order."""
    order = joint_order(msg.joint_names, REFERENCE_POINT_NAMES)
    n = len(msg.points)
    if n == 0:
        raise MessageError("reference chunk has no points")
    arrays = np.empty((3, n, M, 3))
    quaternions = np.empty((n, M, 4))
    rates = np.empty((n, M))
    tfs = np.empty(n)
    for k, point in enumerate(msg.points):
        if not (len(point.transforms) == len(point.velocities) == len(point.accelerations) == M):
            raise MessageError(
                f"reference point {k} has {len(point.transforms)} transforms,"
                f" {len(point.velocities)} velocities, {len(point.accelerations)} accelerations;"
                f" expected {M} of each"
            )
        for j in range(M):
            t = point.transforms[j].translation
            v = point.velocities[j].linear
            a = point.accelerations[j].linear
            arrays[:, k, j] = ((t.x, t.y, t.z), (v.x, v.y, v.z), (a.x, a.y, a.z))
            q = point.transforms[j].rotation
            quaternions[k, j] = (q.x, q.y, q.z, q.w)
            rates[k, j] = point.velocities[j].angular.y
        tfs[k] = sec_nanosec_to_seconds(point.time_from_start.sec, point.time_from_start.nanosec)
    if order is not None:
        arrays, quaternions, rates = arrays[:, :, order], quaternions[:, order], rates[:, order]
    feet, rate = quaternions[:, FEET[0]:FEET[1] + 1], rates[:, FEET[0]:FEET[1] + 1]
    pitch = None
    if np.any(feet[..., :3]) or np.any(rate) or not np.all(feet[..., 3] == 1.0):
        for k in range(n):
            for foot in range(2):
                x, y, z, w = feet[k, foot].tolist()
                if not (abs(x) <= 1e-6 and abs(z) <= 1e-6
                        and abs(np.linalg.norm(feet[k, foot]) - 1.0) <= 1e-6):
                    raise MessageError(
                        f"reference point {k}: {REFERENCE_POINT_NAMES[FEET[foot]]} orientation "
                        f"(x {x:.6g}, y {y:.6g}, z {z:.6g}, w {w:.6g}) is not a unit rotation "
                        "about y; a sole may only pitch (the leg has no hip yaw and its sole "
                        "does not roll)"
                    )
        sign = np.where(feet[..., 3] < 0.0, -1.0, 1.0)
        pitch = 2.0 * np.arctan2(sign * feet[..., 1], sign * feet[..., 3])
    return ReferenceChunk(
        sec_nanosec_to_seconds(msg.header.stamp.sec, msg.header.stamp.nanosec),
        tfs, arrays[0], arrays[1], arrays[2], pitch, None if pitch is None else rate.copy(),  # type: ignore[arg-type]
    )


def _rclpy_chunk(data: bytes) -> ReferenceChunk:
    """The chunk rclpy's deserialize_message and the field reader give for the bytes."""
    return _fields_chunk(deserialize_message(data, MultiDOFJointTrajectory))


def _assert_same_chunk(a: ReferenceChunk, b: ReferenceChunk) -> None:
    assert a.start_time == b.start_time
    for field in FIELDS:
        x, y = getattr(a, field), getattr(b, field)
        assert x.dtype == y.dtype and x.shape == y.shape
        assert x.tobytes() == y.tobytes()  # bitwise, NaN payloads and -0.0 included


def test_planner_chunks_decode_bitwise_equal_to_rclpy() -> None:
    """Real planner chunks read from serialize_message bytes equal rclpy's fields bit for bit."""
    chunks = _planner_chunks()
    assert len(chunks) >= 3
    for chunk in chunks:
        data = serialize_message(_fields_msg(chunk))
        _assert_same_chunk(fastcdr.reference_chunk_from_cdr(data), _rclpy_chunk(data))


@pytest.mark.parametrize("frame_id", ["odom", "", "abc", "abcdefg", "world_frame_1"])
@pytest.mark.parametrize("n", [1, 2, 3, 400])
def test_decode_handles_every_alignment(n: int, frame_id: str) -> None:
    """Frame ids of every length mod 8 and any point count shift the padding; decode follows."""
    data = serialize_message(_fields_msg(_random_chunk(n), frame_id))
    _assert_same_chunk(fastcdr.reference_chunk_from_cdr(data), _rclpy_chunk(data))


@pytest.mark.parametrize("order", [[2, 0, 3, 1], [3, 2, 1, 0], [0, 1, 3, 2]])
def test_decode_reorders_joint_names_sent_in_any_order(order: list[int]) -> None:
    """Joint names and their elements in another order come back in the contract order."""
    chunk = _random_chunk(6)
    msg = _fields_msg(chunk, "abcde")
    msg.joint_names = [msg.joint_names[i] for i in order]
    for point in msg.points:
        point.transforms = [point.transforms[i] for i in order]
        point.velocities = [point.velocities[i] for i in order]
        point.accelerations = [point.accelerations[i] for i in order]
    data = serialize_message(msg)
    decoded = fastcdr.reference_chunk_from_cdr(data)
    _assert_same_chunk(decoded, _rclpy_chunk(data))
    np.testing.assert_array_equal(decoded.position, chunk.position)


@pytest.mark.parametrize("frame_id", ["odom", "", "abc", "abcdefg"])
@pytest.mark.parametrize("n", [1, 2, 400])
def test_encoded_bytes_deserialize_to_the_message(n: int, frame_id: str) -> None:
    """reference_chunk_to_cdr gives the field-by-field message, at serialize_message's length."""
    chunk = _random_chunk(n)
    msg = _fields_msg(chunk, frame_id)
    data = fastcdr.reference_chunk_to_cdr(chunk, frame_id)
    assert len(data) == len(serialize_message(msg))
    assert deserialize_message(data, MultiDOFJointTrajectory) == msg


def test_encoded_planner_chunks_round_trip_bitwise() -> None:
    """Planner chunks encoded with numpy decode to rclpy's reading of the same bytes."""
    for chunk in _planner_chunks():
        data = fastcdr.reference_chunk_to_cdr(chunk)
        _assert_same_chunk(fastcdr.reference_chunk_from_cdr(data), _rclpy_chunk(data))


def test_encoded_padding_is_zero() -> None:
    """The encoder's bytes equal rmw's except that padding is zero (rmw leaves it unset)."""
    chunk = _random_chunk(3)
    data = fastcdr.reference_chunk_to_cdr(chunk, "abc")
    ours = serialize_message(deserialize_message(data, MultiDOFJointTrajectory))
    differ = [k for k in range(len(data)) if data[k] != ours[k]]
    assert all(data[k] == 0 for k in differ)


def _fifth_name(msg: MultiDOFJointTrajectory) -> None:
    msg.joint_names = [*msg.joint_names, "head"]


def _five_of_everything(msg: MultiDOFJointTrajectory) -> None:
    msg.joint_names = [*msg.joint_names, "head"]
    for point in msg.points:
        point.transforms = [*point.transforms, point.transforms[0]]
        point.velocities = [*point.velocities, point.velocities[0]]
        point.accelerations = [*point.accelerations, point.accelerations[0]]


def _wrong_name(msg: MultiDOFJointTrajectory) -> None:
    msg.joint_names = ["com", "left_foot", "right_foot", "cop"]


def _no_names(msg: MultiDOFJointTrajectory) -> None:
    msg.joint_names = []


def _no_accelerations(msg: MultiDOFJointTrajectory) -> None:
    msg.points[1].accelerations = []


def _no_transforms(msg: MultiDOFJointTrajectory) -> None:
    msg.points[0].transforms = []


def _extra_velocity(msg: MultiDOFJointTrajectory) -> None:
    msg.points[2].velocities = [*msg.points[2].velocities, msg.points[2].velocities[0]]


def _no_points(msg: MultiDOFJointTrajectory) -> None:
    msg.points = []


def _nan_position(msg: MultiDOFJointTrajectory) -> None:
    msg.points[3].transforms[1].translation.y = float("nan")


def _inf_acceleration(msg: MultiDOFJointTrajectory) -> None:
    msg.points[5].accelerations[3].linear.z = float("inf")


def _time_not_increasing(msg: MultiDOFJointTrajectory) -> None:
    msg.points[4].time_from_start = msg.points[3].time_from_start


def _negative_duration(msg: MultiDOFJointTrajectory) -> None:
    msg.points[0].time_from_start.sec = -1


def _bad_duration_nanosec(msg: MultiDOFJointTrajectory) -> None:
    msg.points[4].time_from_start.nanosec = 1_500_000_000


def _bad_nanosec_before_bad_count(msg: MultiDOFJointTrajectory) -> None:
    msg.points[2].time_from_start.nanosec = 1_500_000_000
    msg.points[5].velocities = []


def _bad_count_before_bad_nanosec(msg: MultiDOFJointTrajectory) -> None:
    msg.points[2].velocities = []
    msg.points[5].time_from_start.nanosec = 1_500_000_000


def _bad_stamp_nanosec(msg: MultiDOFJointTrajectory) -> None:
    msg.header.stamp.nanosec = 2_000_000_000


def _negative_stamp(msg: MultiDOFJointTrajectory) -> None:
    msg.header.stamp.sec = -3


def _huge_durations(msg: MultiDOFJointTrajectory) -> None:
    for k, point in enumerate(msg.points):  # beyond 2^53 ns: exact integer division needed
        point.time_from_start = Duration(sec=2**31 - 10 + k, nanosec=123_456_789)


def _rotated_frame(msg: MultiDOFJointTrajectory) -> None:
    msg.points[0].transforms[0].rotation.z = 0.5  # ignored by both readers
    msg.points[0].velocities[2].angular.x = 3.0
    msg.header.frame_id = "base_link_longer_name"


def _unicode_names(msg: MultiDOFJointTrajectory) -> None:
    msg.header.frame_id = "odöm✓"
    msg.joint_names = ["cöm", "left_foot", "right_foot", "zmp"]


ODD_MESSAGES: list[Callable[[MultiDOFJointTrajectory], None]] = [
    _fifth_name, _five_of_everything, _wrong_name, _no_names, _no_accelerations,
    _no_transforms, _extra_velocity, _no_points, _nan_position, _inf_acceleration,
    _time_not_increasing, _negative_duration, _bad_duration_nanosec,
    _bad_nanosec_before_bad_count, _bad_count_before_bad_nanosec, _bad_stamp_nanosec,
    _negative_stamp, _huge_durations, _rotated_frame, _unicode_names,
]


@pytest.mark.parametrize("spoil", ODD_MESSAGES, ids=lambda f: f.__name__)
def test_odd_messages_give_the_field_reader_result_or_error(
    spoil: Callable[[MultiDOFJointTrajectory], None],
) -> None:
    """Any odd layout or content gives the field reader's chunk, or its error word for word."""
    msg = _fields_msg(_random_chunk(8))
    spoil(msg)
    data = serialize_message(msg)
    try:
        expected = _fields_chunk(deserialize_message(data, MultiDOFJointTrajectory))
    except MessageError as error:
        with pytest.raises(MessageError) as raised:
            fastcdr.reference_chunk_from_cdr(data)
        assert str(raised.value) == str(error)
        return
    _assert_same_chunk(fastcdr.reference_chunk_from_cdr(data), expected)


def test_corrupted_bytes_give_rclpy_result_or_message_error() -> None:
    """Random byte corruptions give rclpy's reading, its error, or MessageError where it fails."""
    data = serialize_message(_fields_msg(_random_chunk(4), "abc"))
    rng = np.random.default_rng(11)
    for _ in range(300):
        spoilt = bytearray(data)
        spoilt[int(rng.integers(4, len(data)))] = int(rng.integers(0, 256))
        try:
            msg = deserialize_message(bytes(spoilt), MultiDOFJointTrajectory)
        except Exception:  # rclpy raises plain exceptions for undecodable bytes
            with pytest.raises(MessageError):
                fastcdr.reference_chunk_from_cdr(bytes(spoilt))
            continue
        try:
            expected = _fields_chunk(msg)
        except MessageError as error:
            with pytest.raises(MessageError) as raised:
                fastcdr.reference_chunk_from_cdr(bytes(spoilt))
            # rclpy logs "sequence size exceeds remaining buffer" for a count beyond the end
            # and returns the points read so far: the decoder says what the bytes are.
            truncated = "not a serialized MultiDOFJointTrajectory" in str(raised.value)
            assert truncated or str(raised.value) == str(error)
            continue
        _assert_same_chunk(fastcdr.reference_chunk_from_cdr(bytes(spoilt)), expected)


@pytest.mark.parametrize(
    "data",
    [b"", b"\x00\x01\x00\x00", b"\x00\x01\x00\x00" + b"\xff" * 40, b"garbage bytes here!!"],
    ids=["empty", "header-only", "huge-counts", "no-header"],
)
def test_undecodable_bytes_raise_message_error(data: bytes) -> None:
    """Bytes that are no MultiDOFJointTrajectory raise MessageError, never anything else."""
    with pytest.raises(MessageError):
        fastcdr.reference_chunk_from_cdr(data)


def test_every_truncation_raises_message_error() -> None:
    """A chunk cut short anywhere on the wire is rejected, not read past its end."""
    data = serialize_message(_fields_msg(_random_chunk(2), "abc"))
    for end in range(len(data)):
        with pytest.raises(MessageError):
            fastcdr.reference_chunk_from_cdr(data[:end])


def test_trailing_bytes_are_ignored() -> None:
    """Bytes after the message are ignored, as rclpy's deserialize_message ignores them."""
    data = serialize_message(_fields_msg(_random_chunk(3)))
    longer = data + b"\xff" * 13
    _assert_same_chunk(fastcdr.reference_chunk_from_cdr(longer), _rclpy_chunk(longer))


def test_big_endian_bytes_are_refused() -> None:
    """A big-endian encapsulation is a MessageError (rclpy refuses it too)."""
    data = serialize_message(_fields_msg(_random_chunk(3)))
    with pytest.raises(MessageError, match="encapsulation"):
        fastcdr.reference_chunk_from_cdr(b"\x00\x00" + data[2:])


def test_encapsulation_options_are_ignored() -> None:
    """The two option bytes of the encapsulation header do not change the reading."""
    data = serialize_message(_fields_msg(_random_chunk(3)))
    optioned = data[:2] + b"\x00\x03" + data[4:]
    _assert_same_chunk(fastcdr.reference_chunk_from_cdr(optioned), _rclpy_chunk(optioned))


def test_string_of_length_zero_is_read_as_empty() -> None:
    """A frame id sent with length 0 (no NUL), which rmw reads as empty, is read as empty."""
    full = serialize_message(_fields_msg(_random_chunk(2), "abcd"))
    # Body: stamp (8 bytes), length 5, "abcd" NUL, 3 padding bytes, the joint names at 20.
    # Length 0 puts the joint names at 12: 8 bytes earlier, so every alignment stays.
    data = full[:12] + struct.pack("<I", 0) + full[24:]
    assert deserialize_message(data, MultiDOFJointTrajectory).header.frame_id == ""
    _assert_same_chunk(fastcdr.reference_chunk_from_cdr(data), _rclpy_chunk(data))


def test_from_wire_accepts_bytes_and_message_objects() -> None:
    """reference_chunk_from_wire reads serialized bytes and message objects alike."""
    msg = _fields_msg(_random_chunk(5))
    data = serialize_message(msg)
    expected = _rclpy_chunk(data)
    _assert_same_chunk(fastcdr.reference_chunk_from_wire(msg), expected)
    _assert_same_chunk(fastcdr.reference_chunk_from_wire(data), expected)
    _assert_same_chunk(fastcdr.reference_chunk_from_wire(memoryview(data)), expected)


def test_encode_rejects_unrepresentable_start_time() -> None:
    """A start time that cannot be a stamp is an error."""
    with pytest.raises(MessageError):
        fastcdr.reference_chunk_to_cdr(_random_chunk(3, start=2.0**31))


def test_encode_rejects_unrepresentable_point_time() -> None:
    """A time_from_start that cannot be a duration (>= 2^31 s) is an error."""
    chunk = _random_chunk(3)
    late = ReferenceChunk(0.0, np.array([0.0, 1.0, 2.0**31]), chunk.position, chunk.velocity,
                          chunk.acceleration)
    with pytest.raises(MessageError, match="cannot be a stamp"):
        fastcdr.reference_chunk_to_cdr(late)


def test_foot_pitch_round_trips_through_the_wire() -> None:
    """Foot pitches and pitch rates travel as quaternions about y and angular y, to 1e-15."""
    chunk = _random_chunk(50)
    back = fastcdr.reference_chunk_from_cdr(fastcdr.reference_chunk_to_cdr(chunk))
    assert np.max(np.abs(back.foot_pitch - chunk.foot_pitch)) < 1e-15
    assert back.foot_pitch_rate.tobytes() == chunk.foot_pitch_rate.tobytes()
    assert back.position.tobytes() == chunk.position.tobytes()


def test_foot_rotation_that_is_not_a_pitch_is_refused() -> None:
    """A sole that rolls or yaws (the leg cannot) is a MessageError naming point and foot."""
    msg = _fields_msg(_random_chunk(3))
    msg.points[2].transforms[2].rotation.x = 0.1
    with pytest.raises(MessageError, match="point 2: right_foot orientation"):
        fastcdr.reference_chunk_from_cdr(serialize_message(msg))
