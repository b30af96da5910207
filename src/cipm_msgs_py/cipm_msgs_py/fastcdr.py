"""The /gait/reference chunk straight to and from its serialized CDR bytes, with numpy.

A 400-point trajectory_msgs/MultiDOFJointTrajectory is 4 800 small Python message objects;
building or reading them costs tens of milliseconds per chunk in every node. The chunk's wire
form is fixed by the message definition, so the arrays are read from (and written into) the
bytes directly.

Wire form (XCDR1, little endian, as rmw serializes it): a 4-byte encapsulation header
``00 01 00 00``, then the fields in definition order, each primitive aligned to its own size
counted from the end of the header; strings are a uint32 length (with the NUL) and the NUL
terminated bytes; sequences a uint32 count and the elements. Per point: transforms
(translation xyz + rotation xyzw, 7 doubles each), velocities and accelerations (linear xyz +
angular xyz, 6 doubles each), time_from_start (int32 sec, uint32 nanosec).

Decoding takes the fast path only for the exact layout the planner publishes (joint names
``com, left_foot, right_foot, zmp`` in this order, every point with 4 transforms, 4
velocities and 4 accelerations, valid nanoseconds, no trailing bytes); anything else is
deserialized with rclpy and read by :func:`cipm_msgs_py.convert.reference_chunk_from_msg`, so
every message gives the same chunk or the same error as that function.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from rclpy.serialization import deserialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory

from cipm_core.errors import MessageError
from cipm_msgs_py import convert
from cipm_msgs_py.arrays import (
    NANOSECONDS_PER_SECOND,
    ReferenceChunk,
    sec_nanosec_to_seconds,
    seconds_to_sec_nanosec,
)
from cipm_msgs_py.names import ODOM_FRAME, REFERENCE_POINT_NAMES

IndexArray = NDArray[np.intp]

CDR_LE_HEADER = b"\x00\x01\x00\x00"
_HEADER_SIZE = len(CDR_LE_HEADER)  # [bytes]
_TRANSFORM_DOUBLES = 7
_TWIST_DOUBLES = 6
_M = len(REFERENCE_POINT_NAMES)
# Integer nanosecond counts below this convert to float64 exactly, so numpy's division is the
# same correctly rounded division as Python's int / int in sec_nanosec_to_seconds.
_EXACT_INT = 2**53


def _align(offset: int, size: int) -> int:
    """Round a body offset up to a multiple of size (a power of two)."""
    return (offset + size - 1) & -size


@dataclass(frozen=True)
class _PointLayout:
    """Body offsets [bytes] of each point's fields, shape (N,) each."""

    counts: IndexArray  # the three uint32 counts per point, shape (N, 3)
    transforms: IndexArray  # first double of the 4 transforms
    velocities: IndexArray  # first double of the 4 twists
    accelerations: IndexArray  # first double of the 4 accelerations
    durations: IndexArray  # time_from_start.sec (nanosec follows)
    end: int  # body offset just past the last point


def _point_layout(start: int, n: int) -> _PointLayout:
    """Offsets of n points of 4+4+4 elements whose sequence count ends at body offset start."""
    counts = np.empty((n, 3), dtype=np.intp)
    fields = np.empty((4, n), dtype=np.intp)
    offset = start
    sizes = (8 * _M * _TRANSFORM_DOUBLES, 8 * _M * _TWIST_DOUBLES, 8 * _M * _TWIST_DOUBLES)
    for k in range(n):
        for f, size in enumerate(sizes):
            offset = _align(offset, 4)
            counts[k, f] = offset
            offset = _align(offset + 4, 8)
            fields[f, k] = offset
            offset += size
        offset = _align(offset, 4)
        fields[3, k] = offset
        offset += 8
    return _PointLayout(counts, fields[0], fields[1], fields[2], fields[3], offset)


def _read_string(data: bytes, offset: int) -> tuple[str, int]:
    """Read a CDR string at a body offset; returns it and the offset after it."""
    offset = _align(offset, 4)
    (length,) = struct.unpack_from("<I", data, _HEADER_SIZE + offset)
    start = _HEADER_SIZE + offset + 4
    end = start + length
    if length == 0 or end > len(data) or data[end - 1] != 0:
        raise ValueError("bad CDR string")
    return data[start : end - 1].decode("utf-8"), offset + 4 + length


def _element_index(first: IndexArray, stride: int) -> IndexArray:
    """Double indices of the xyz of 4 elements of stride doubles, shape (N, 4, 3)."""
    return (
        (first // 8)[:, np.newaxis, np.newaxis]
        + stride * np.arange(_M)[np.newaxis, :, np.newaxis]
        + np.arange(3)[np.newaxis, np.newaxis, :]
    )


def _decode_fast(data: bytes) -> ReferenceChunk | None:
    """The chunk of a message in the planner's exact layout, else ``None``."""
    if data[:_HEADER_SIZE] != CDR_LE_HEADER:
        return None
    body_size = len(data) - _HEADER_SIZE
    try:
        sec, nanosec = struct.unpack_from("<iI", data, _HEADER_SIZE)
        _, offset = _read_string(data, 8)
        offset = _align(offset, 4)
        (name_count,) = struct.unpack_from("<I", data, _HEADER_SIZE + offset)
        offset += 4
        if name_count != _M:
            return None
        joint_names = []
        for _ in range(_M):
            name, offset = _read_string(data, offset)
            joint_names.append(name)
        offset = _align(offset, 4)
        (n,) = struct.unpack_from("<I", data, _HEADER_SIZE + offset)
    except (struct.error, ValueError):
        return None
    if joint_names != list(REFERENCE_POINT_NAMES) or n == 0:
        return None
    if not 0 <= nanosec < NANOSECONDS_PER_SECOND:
        return None
    # Each point takes at least 632 bytes: a count above what fits is not worth laying out.
    if n * 632 > body_size:
        return None
    layout = _point_layout(offset + 4, n)
    if layout.end != body_size:
        return None
    words = np.frombuffer(data, dtype="<u4", offset=_HEADER_SIZE, count=body_size // 4)
    if np.any(words[layout.counts // 4] != _M):
        return None
    nanosecs = words[layout.durations // 4 + 1].astype(np.int64)
    if np.any(nanosecs >= NANOSECONDS_PER_SECOND):
        return None
    secs = words[layout.durations // 4].view(np.int32).astype(np.int64)
    total = secs * NANOSECONDS_PER_SECOND + nanosecs
    if np.any(np.abs(total) >= _EXACT_INT):
        return None
    doubles = np.frombuffer(data, dtype="<f8", offset=_HEADER_SIZE, count=body_size // 8)
    position = doubles[_element_index(layout.transforms, _TRANSFORM_DOUBLES)]
    velocity = doubles[_element_index(layout.velocities, _TWIST_DOUBLES)]
    acceleration = doubles[_element_index(layout.accelerations, _TWIST_DOUBLES)]
    return ReferenceChunk(
        start_time=sec_nanosec_to_seconds(sec, nanosec),
        time_from_start=total.astype(np.float64) / NANOSECONDS_PER_SECOND,
        position=position,
        velocity=velocity,
        acceleration=acceleration,
    )


def reference_chunk_from_cdr(data: bytes) -> ReferenceChunk:
    """Read a serialized /gait/reference trajectory_msgs/MultiDOFJointTrajectory.

    Same result, bit for bit, and same errors as
    ``convert.reference_chunk_from_msg(deserialize_message(data, MultiDOFJointTrajectory))``.

    Args:
        data: The serialized message (CDR with its encapsulation header), as a subscription
            created with ``raw=True`` delivers it.

    Returns:
        The chunk.

    Raises:
        MessageError: If the bytes are not a MultiDOFJointTrajectory, or for every reason
            :func:`cipm_msgs_py.convert.reference_chunk_from_msg` gives.
    """
    chunk = _decode_fast(bytes(data))
    if chunk is not None:
        return chunk
    try:
        msg = deserialize_message(bytes(data), MultiDOFJointTrajectory)
    except Exception as error:  # rclpy raises plain exceptions for undecodable bytes
        raise MessageError(
            f"{len(data)} bytes are not a serialized MultiDOFJointTrajectory: {error}"
        ) from error
    return convert.reference_chunk_from_msg(msg)


def reference_chunk_from_wire(msg: bytes | MultiDOFJointTrajectory) -> ReferenceChunk:
    """Read a /gait/reference chunk given as serialized bytes or as a message object.

    Args:
        msg: The serialized message (``raw=True`` subscription) or the message.

    Returns:
        The chunk.

    Raises:
        MessageError: As :func:`reference_chunk_from_cdr` or
            :func:`cipm_msgs_py.convert.reference_chunk_from_msg`.
    """
    if isinstance(msg, (bytes, bytearray, memoryview)):
        return reference_chunk_from_cdr(bytes(msg))
    return convert.reference_chunk_from_msg(msg)


def _string_bytes(text: str) -> bytes:
    """A CDR string without the leading alignment: uint32 length with the NUL, bytes, NUL."""
    raw = text.encode("utf-8") + b"\x00"
    return struct.pack("<I", len(raw)) + raw


def reference_chunk_to_cdr(chunk: ReferenceChunk, frame_id: str = ODOM_FRAME) -> bytes:
    """Serialize a chunk as the /gait/reference MultiDOFJointTrajectory.

    The bytes deserialize to ``convert.reference_chunk_to_msg(chunk, frame_id)`` (identity
    rotations, zero angular parts) and equal ``serialize_message`` of it except in the
    alignment padding (zero here, left unset by rmw), so a publisher of that type sends them
    as they are.

    Args:
        chunk: The chunk (validated on construction).
        frame_id: Frame of the positions (``odom``).

    Returns:
        The serialized message with its CDR encapsulation header.

    Raises:
        MessageError: If a time cannot be a stamp (negative or >= 2^31 s).
    """
    n = len(chunk)
    sec, nanosec = seconds_to_sec_nanosec(chunk.start_time)
    head = bytearray(struct.pack("<iI", sec, nanosec))
    head += _string_bytes(frame_id)
    for name in [None, *REFERENCE_POINT_NAMES]:
        head += b"\x00" * (_align(len(head), 4) - len(head))
        head += struct.pack("<I", _M) if name is None else _string_bytes(name)
    head += b"\x00" * (_align(len(head), 4) - len(head))
    head += struct.pack("<I", n)
    layout = _point_layout(len(head), n)
    body = np.zeros(layout.end, dtype=np.uint8)
    body[: len(head)] = np.frombuffer(bytes(head), dtype=np.uint8)
    words = body[: layout.end // 4 * 4].view("<u4")
    words[layout.counts // 4] = _M
    split = [seconds_to_sec_nanosec(t) for t in chunk.time_from_start.tolist()]
    durations = np.array(split, dtype=np.int64).reshape(n, 2)
    words[layout.durations // 4] = durations[:, 0].astype(np.int32).view(np.uint32)
    words[layout.durations // 4 + 1] = durations[:, 1].astype(np.uint32)
    doubles = body[: layout.end // 8 * 8].view("<f8")
    doubles[_element_index(layout.transforms, _TRANSFORM_DOUBLES)] = chunk.position
    doubles[(layout.transforms // 8)[:, np.newaxis] + _TRANSFORM_DOUBLES * np.arange(_M) + 6] = 1.0
    doubles[_element_index(layout.velocities, _TWIST_DOUBLES)] = chunk.velocity
    doubles[_element_index(layout.accelerations, _TWIST_DOUBLES)] = chunk.acceleration
    return CDR_LE_HEADER + body.tobytes()
