"""cipm_msgs_py.fastcdr: /gait/reference chunks to and from serialized CDR (no DDS needed)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory

from cipm_core.errors import MessageError
from cipm_core.gait import GaitParameters, LipmParameters
from cipm_core.gait.online import OnlineWalk
from cipm_msgs_py import convert, fastcdr
from cipm_msgs_py.arrays import ReferenceChunk
from cipm_msgs_py.names import REFERENCE_POINT_NAMES

RNG = np.random.default_rng(5)
FIELDS = ("time_from_start", "position", "velocity", "acceleration")


def _random_chunk(n: int, start: float = 1.234) -> ReferenceChunk:
    shape = (n, len(REFERENCE_POINT_NAMES), 3)
    return ReferenceChunk(
        start, 0.002 * np.arange(n), RNG.normal(size=shape), RNG.normal(size=shape),
        RNG.normal(size=shape),
    )


def _planner_chunks() -> list[ReferenceChunk]:
    """Chunks exactly as the planner node cuts them from an online walk."""
    walk = OnlineWalk(GaitParameters(num_steps=3), LipmParameters(), start_time=0.6)
    return [ReferenceChunk.from_walk_trajectory(c) for c in walk.advance(100.0)]


def _assert_same_chunk(a: ReferenceChunk, b: ReferenceChunk) -> None:
    assert a.start_time == b.start_time
    for field in FIELDS:
        x, y = getattr(a, field), getattr(b, field)
        assert x.dtype == y.dtype and x.shape == y.shape
        assert x.tobytes() == y.tobytes()  # bitwise, NaN payloads and -0.0 included


def _no_deserialize(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the rclpy fallback fail loudly so a test proves the numpy path was taken."""

    def refuse(*_: Any) -> None:
        raise AssertionError("fell back to deserialize_message")

    monkeypatch.setattr(fastcdr, "deserialize_message", refuse)


def test_planner_chunks_decode_bitwise_equal_to_rclpy(monkeypatch: pytest.MonkeyPatch) -> None:
    """Real planner chunks read from serialize_message bytes equal the rclpy route bit for bit."""
    chunks = _planner_chunks()
    assert len(chunks) >= 3
    wire = [serialize_message(convert.reference_chunk_to_msg(c)) for c in chunks]
    expected = [
        convert.reference_chunk_from_msg(deserialize_message(w, MultiDOFJointTrajectory))
        for w in wire
    ]
    _no_deserialize(monkeypatch)
    for data, chunk in zip(wire, expected, strict=True):
        _assert_same_chunk(fastcdr.reference_chunk_from_cdr(data), chunk)


@pytest.mark.parametrize("frame_id", ["odom", "", "abc", "abcdefg", "world_frame_1"])
@pytest.mark.parametrize("n", [1, 2, 3, 400])
def test_decode_handles_every_alignment(
    n: int, frame_id: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Frame ids of every length mod 8 and any point count shift the padding; decode follows."""
    data = serialize_message(convert.reference_chunk_to_msg(_random_chunk(n), frame_id))
    expected = convert.reference_chunk_from_msg(deserialize_message(data, MultiDOFJointTrajectory))
    _no_deserialize(monkeypatch)
    _assert_same_chunk(fastcdr.reference_chunk_from_cdr(data), expected)


@pytest.mark.parametrize("frame_id", ["odom", "", "abc", "abcdefg"])
@pytest.mark.parametrize("n", [1, 2, 400])
def test_encoded_bytes_deserialize_to_the_message(n: int, frame_id: str) -> None:
    """reference_chunk_to_cdr gives the message reference_chunk_to_msg builds, same length."""
    chunk = _random_chunk(n)
    msg = convert.reference_chunk_to_msg(chunk, frame_id)
    data = fastcdr.reference_chunk_to_cdr(chunk, frame_id)
    assert len(data) == len(serialize_message(msg))
    assert deserialize_message(data, MultiDOFJointTrajectory) == msg


def test_encoded_planner_chunks_round_trip_bitwise() -> None:
    """Planner chunks encoded with numpy decode (both routes) to the same arrays bit for bit."""
    for chunk in _planner_chunks():
        data = fastcdr.reference_chunk_to_cdr(chunk)
        msg = convert.reference_chunk_to_msg(chunk)
        expected = convert.reference_chunk_from_msg(msg)  # the old route, message objects only
        _assert_same_chunk(fastcdr.reference_chunk_from_cdr(data), expected)
        back = convert.reference_chunk_from_msg(deserialize_message(data, MultiDOFJointTrajectory))
        _assert_same_chunk(back, expected)


def _permuted_names(msg: MultiDOFJointTrajectory) -> None:
    order = [2, 0, 3, 1]
    msg.joint_names = [msg.joint_names[i] for i in order]
    for point in msg.points:
        point.transforms = [point.transforms[i] for i in order]
        point.velocities = [point.velocities[i] for i in order]
        point.accelerations = [point.accelerations[i] for i in order]


def _fifth_name(msg: MultiDOFJointTrajectory) -> None:
    msg.joint_names = [*msg.joint_names, "head"]


def _wrong_name(msg: MultiDOFJointTrajectory) -> None:
    msg.joint_names = ["com", "left_foot", "right_foot", "cop"]


def _no_accelerations(msg: MultiDOFJointTrajectory) -> None:
    msg.points[1].accelerations = []


def _extra_velocity(msg: MultiDOFJointTrajectory) -> None:
    msg.points[2].velocities = [*msg.points[2].velocities, msg.points[2].velocities[0]]


def _no_points(msg: MultiDOFJointTrajectory) -> None:
    msg.points = []


def _nan_position(msg: MultiDOFJointTrajectory) -> None:
    msg.points[3].transforms[1].translation.y = float("nan")


def _time_not_increasing(msg: MultiDOFJointTrajectory) -> None:
    msg.points[4].time_from_start = msg.points[3].time_from_start


def _rotated_frame(msg: MultiDOFJointTrajectory) -> None:
    msg.points[0].transforms[0].rotation.z = 0.5  # ignored by both readers
    msg.points[0].velocities[2].angular.x = 3.0
    msg.header.frame_id = "base_link_longer_name"


ODD_MESSAGES: list[Callable[[MultiDOFJointTrajectory], None]] = [
    _permuted_names, _fifth_name, _wrong_name, _no_accelerations, _extra_velocity,
    _no_points, _nan_position, _time_not_increasing, _rotated_frame,
]


@pytest.mark.parametrize("spoil", ODD_MESSAGES, ids=lambda f: f.__name__)
def test_odd_messages_give_the_rclpy_result_or_error(
    spoil: Callable[[MultiDOFJointTrajectory], None],
) -> None:
    """Any layout or content the fast path does not take gives exactly the rclpy route's answer."""
    msg = convert.reference_chunk_to_msg(_random_chunk(8))
    spoil(msg)
    data = serialize_message(msg)
    try:
        expected = convert.reference_chunk_from_msg(msg)
    except MessageError as error:
        with pytest.raises(MessageError) as raised:
            fastcdr.reference_chunk_from_cdr(data)
        assert str(raised.value) == str(error)
        return
    _assert_same_chunk(fastcdr.reference_chunk_from_cdr(data), expected)


@pytest.mark.parametrize(
    "data",
    [b"", b"\x00\x01\x00\x00", b"\x00\x01\x00\x00" + b"\xff" * 40, b"garbage bytes here!!"],
    ids=["empty", "header-only", "huge-counts", "no-header"],
)
def test_undecodable_bytes_raise_message_error(data: bytes) -> None:
    """Bytes that are no MultiDOFJointTrajectory raise MessageError, never anything else."""
    with pytest.raises(MessageError):
        fastcdr.reference_chunk_from_cdr(data)


def test_truncated_chunk_raises_message_error() -> None:
    """A chunk cut short on the wire is rejected, not read past its end."""
    data = serialize_message(convert.reference_chunk_to_msg(_random_chunk(20)))
    with pytest.raises(MessageError):
        fastcdr.reference_chunk_from_cdr(data[:-100])


def test_from_wire_accepts_bytes_and_message_objects() -> None:
    """reference_chunk_from_wire reads serialized bytes and message objects alike."""
    msg = convert.reference_chunk_to_msg(_random_chunk(5))
    expected = convert.reference_chunk_from_msg(msg)
    _assert_same_chunk(fastcdr.reference_chunk_from_wire(msg), expected)
    _assert_same_chunk(fastcdr.reference_chunk_from_wire(serialize_message(msg)), expected)


def test_encode_rejects_unrepresentable_start_time() -> None:
    """A start time that cannot be a stamp is an error, as in reference_chunk_to_msg."""
    with pytest.raises(MessageError):
        fastcdr.reference_chunk_to_cdr(_random_chunk(3, start=2.0**31))
