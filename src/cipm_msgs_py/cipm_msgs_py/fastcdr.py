"""The one codec of the /gait/reference chunk: CDR bytes to and from arrays, with numpy.

A 400-point trajectory_msgs/MultiDOFJointTrajectory is 4 800 small Python message objects;
building or reading them costs tens of milliseconds per chunk in every node. The chunk's wire
form is fixed by the message definition, so the arrays are read from (and written into) the
bytes directly. This module is the only encoder and the only decoder of the chunk:
:func:`cipm_msgs_py.convert.reference_chunk_to_msg` and
:func:`cipm_msgs_py.convert.reference_chunk_from_msg` are rclpy's ``deserialize_message`` /
``serialize_message`` around these two functions, and the experiment writes the encoder's
bytes into its bags as they are.

Wire form (XCDR1, little endian, as rmw serializes it): a 4-byte encapsulation header
``00 01 xx xx`` (the two option bytes are ignored, as rmw ignores them), then the fields in
definition order, each primitive aligned to its own size counted from the end of the header;
strings are a uint32 length (with the NUL) and the NUL terminated bytes; sequences a uint32
count and the elements (the first element aligned to its first primitive, nothing for an
empty sequence). Per point: transforms (translation xyz + rotation xyzw, 7 doubles each),
velocities and accelerations (linear xyz + angular xyz, 6 doubles each), time_from_start
(int32 sec, uint32 nanosec).

A valid chunk has 4 transforms, 4 velocities and 4 accelerations in every point, so once the
first point's transforms are 8-byte aligned every point is 640 bytes long and every field of
every point sits at a fixed stride: the decoder reads each field with one strided numpy view,
whatever the frame id, the joint-name lengths and their order. Bytes that do not have that
layout are walked element by element only to find which error to raise, in the order of the
checks below.

Checks, in order (each a :class:`~cipm_core.errors.MessageError`): the bytes must be a
complete MultiDOFJointTrajectory (trailing bytes are ignored, as rmw ignores them); the joint
names must be ``com, left_foot, right_foot, zmp`` in any order (the arrays are reordered to
that order); there must be points; each point must have 4 transforms, velocities and
accelerations, and valid nanoseconds; then :class:`~cipm_msgs_py.arrays.ReferenceChunk`
checks the header stamp, finite values and strictly increasing times.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory

from cipm_core.errors import MessageError
from cipm_msgs_py.arrays import (
    LEFT_FOOT,
    NANOSECONDS_PER_SECOND,
    RIGHT_FOOT,
    ReferenceChunk,
    joint_order,
    sec_nanosec_to_seconds,
    seconds_to_sec_nanosec,
)
from cipm_msgs_py.names import ODOM_FRAME, REFERENCE_POINT_NAMES

CDR_LE_HEADER = b"\x00\x01\x00\x00"
_ENCAPSULATION_CDR_LE = b"\x00\x01"
_ENCAPSULATION_CDR_BE = b"\x00\x00"
#: builtin_interfaces Time (a header stamp) and Duration: int32 sec, uint32 nanosec.
STAMP = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")
_HEADER_SIZE = len(CDR_LE_HEADER)  # [bytes]
_M = len(REFERENCE_POINT_NAMES)
_TRANSFORM_SIZE = 7 * 8  # [bytes] translation xyz, rotation xyzw
_TWIST_SIZE = 6 * 8  # [bytes] linear xyz, angular xyz
_DURATION_SIZE = 8  # [bytes] int32 sec, uint32 nanosec
# Body offsets [bytes] of a valid point's fields after its first transform, and its stride.
_VELOCITIES = _M * _TRANSFORM_SIZE + 8  # uint32 count, then aligned to 8 again
_ACCELERATIONS = _VELOCITIES + _M * _TWIST_SIZE + 8
_DURATION = _ACCELERATIONS + _M * _TWIST_SIZE
_POINT_STRIDE = _DURATION + _DURATION_SIZE + 8  # next point: transforms count + padding
_ROTATION_W = 6 * 8  # [bytes] from a transform's start
_ROTATION_Y = 4 * 8  # [bytes] from a transform's start
_ANGULAR_Y = 4 * 8  # [bytes] from a twist's start
_FEET = LEFT_FOOT * _TRANSFORM_SIZE  # [bytes] the left then the right foot's transform
_FEET_TWIST = LEFT_FOOT * _TWIST_SIZE  # [bytes] the left then the right foot's twist
_QUATERNION_TOLERANCE = 1e-6  # [-] a foot rotation this close to a unit pitch is one
# Integer nanosecond counts below this convert to float64 exactly, so numpy's division is the
# same correctly rounded division as Python's int / int in sec_nanosec_to_seconds.
_EXACT_INT = 2**53


def _align(offset: int, size: int) -> int:
    """Round a body offset up to a multiple of size (a power of two)."""
    return (offset + size - 1) & -size


class _TruncatedError(Exception):
    """The bytes end (or a count points) before the message does."""


@dataclass(frozen=True)
class _Head:
    """Everything before the first point.

    Attributes:
        sec: header.stamp.sec.
        nanosec: header.stamp.nanosec.
        joint_names: The joint names as sent.
        points: Number of points.
        end: Body offset just past the points count [bytes].
    """

    sec: int
    nanosec: int
    joint_names: list[str]
    points: int
    end: int


def _read_u32(data: bytes, offset: int) -> tuple[int, int]:
    """A uint32 at a body offset (aligned to 4 first); returns it and the offset after it."""
    offset = _align(offset, 4)
    if _HEADER_SIZE + offset + 4 > len(data):
        raise _TruncatedError
    (value,) = struct.unpack_from("<I", data, _HEADER_SIZE + offset)
    return value, offset + 4


def _read_string(data: bytes, offset: int) -> tuple[str, int]:
    """A CDR string at a body offset; returns it and the offset after it.

    As rmw and rosidl read it: a length of 0 is the empty string, the text ends at the first
    NUL, invalid UTF-8 is replaced.
    """
    length, offset = _read_u32(data, offset)
    start = _HEADER_SIZE + offset
    if start + length > len(data):
        raise _TruncatedError
    text = data[start : start + length].split(b"\x00", 1)[0]
    return text.decode("utf-8", errors="replace"), offset + length


def _read_head(data: bytes) -> _Head:
    """Header, joint names and the points count."""
    if _HEADER_SIZE + 8 > len(data):
        raise _TruncatedError
    sec, nanosec = STAMP.unpack_from(data, _HEADER_SIZE)
    _, offset = _read_string(data, 8)
    name_count, offset = _read_u32(data, offset)
    if name_count > len(data):  # each name takes at least 4 bytes: cannot fit
        raise _TruncatedError
    joint_names = []
    for _ in range(name_count):
        name, offset = _read_string(data, offset)
        joint_names.append(name)
    points, offset = _read_u32(data, offset)
    return _Head(sec, nanosec, joint_names, points, offset)


def _not_a_message(data: bytes, why: str) -> MessageError:
    return MessageError(f"{len(data)} bytes are not a serialized MultiDOFJointTrajectory: {why}")


def _strided(
    data: bytes, dtype: str, body_offset: int, shape: tuple[int, ...], strides: tuple[int, ...]
) -> NDArray[np.generic]:
    """A read-only view of the body at a byte offset with the given shape and byte strides."""
    return np.ndarray(shape, dtype, data, _HEADER_SIZE + body_offset, strides)


def _walk_points(data: bytes, head: _Head) -> list[tuple[int, int, int, int]]:
    """Counts and time_from_start offset of every point, element by element.

    Returns:
        Per point ``(transforms, velocities, accelerations, duration body offset)``.

    Raises:
        _TruncatedError: If the points do not fit in the bytes.
    """
    points = []
    offset = head.end
    for _ in range(head.points):
        counts = []
        for size in (_TRANSFORM_SIZE, _TWIST_SIZE, _TWIST_SIZE):
            count, offset = _read_u32(data, offset)
            if count:
                offset = _align(offset, 8) + count * size
            counts.append(count)
        offset = _align(offset, 4)
        if _HEADER_SIZE + offset + _DURATION_SIZE > len(data):
            raise _TruncatedError
        points.append((counts[0], counts[1], counts[2], offset))
        offset += _DURATION_SIZE
    return points


def _point_error(data: bytes, head: _Head) -> MessageError:
    """The error of bytes whose points are not all 4 + 4 + 4 elements, in the checks' order."""
    try:
        points = _walk_points(data, head)
    except _TruncatedError:
        return _not_a_message(data, "it ends inside the points")
    joint_order(head.joint_names, REFERENCE_POINT_NAMES)  # raises first on wrong names
    for k, (transforms, velocities, accelerations, duration) in enumerate(points):
        if not transforms == velocities == accelerations == _M:
            return MessageError(
                f"reference point {k} has {transforms} transforms, {velocities} velocities,"
                f" {accelerations} accelerations; expected {_M} of each"
            )
        sec, nanosec = STAMP.unpack_from(data, _HEADER_SIZE + duration)
        sec_nanosec_to_seconds(sec, nanosec)  # raises on bad nanoseconds
    raise AssertionError("a point layout error without a bad point")  # pragma: no cover


def _seconds(secs: NDArray[np.int64], nanosecs: NDArray[np.int64]) -> NDArray[np.float64]:
    """Durations [s] of (sec, nanosec) arrays, exactly as sec_nanosec_to_seconds gives them."""
    bad = np.flatnonzero(nanosecs >= NANOSECONDS_PER_SECOND)
    if bad.size:
        sec_nanosec_to_seconds(int(secs[bad[0]]), int(nanosecs[bad[0]]))  # raises
    total = secs * NANOSECONDS_PER_SECOND + nanosecs
    seconds = total.astype(np.float64) / NANOSECONDS_PER_SECOND
    for k in np.flatnonzero(np.abs(total) >= _EXACT_INT).tolist():
        seconds[k] = sec_nanosec_to_seconds(int(secs[k]), int(nanosecs[k]))
    return seconds


def reference_chunk_from_cdr(data: bytes | bytearray | memoryview) -> ReferenceChunk:
    """Read a serialized /gait/reference trajectory_msgs/MultiDOFJointTrajectory.

    Every layout rclpy serializes is read (any frame id and joint-name lengths, joint names in
    any order); the result equals, bit for bit, the chunk built from the fields
    ``deserialize_message`` gives.

    Args:
        data: The serialized message (CDR with its encapsulation header), as a subscription
            created with ``raw=True`` delivers it or a bag stores it.

    Returns:
        The chunk, axis 1 in the order ``com, left_foot, right_foot, zmp``.

    Raises:
        MessageError: If the bytes are not a complete little-endian CDR
            MultiDOFJointTrajectory, the joint names are not ``com, left_foot, right_foot,
            zmp`` (in any order), there are no points, a point lacks transforms, velocities or
            accelerations or has more, a nanosecond count is out of range, times do not
            increase, or values are not finite.
    """
    data = bytes(data)
    if data[:2] != _ENCAPSULATION_CDR_LE or len(data) < _HEADER_SIZE:
        raise _not_a_message(data, f"encapsulation {data[:4].hex(' ')!r} is not CDR_LE 00 01")
    try:
        head = _read_head(data)
    except _TruncatedError:
        raise _not_a_message(data, "it ends before the first point") from None
    n = head.points
    body_size = len(data) - _HEADER_SIZE
    if n:
        first = _align(head.end + 4, 8)  # body offset of the first transform
        end = first + (n - 1) * _POINT_STRIDE + _DURATION + _DURATION_SIZE
        if end > body_size:
            raise _point_error(data, head)
        # The first transforms count sits 4 or 8 bytes before the first transform, every other
        # count 8 bytes before its elements.
        counts = [
            _strided(data, "<u4", first + offset - 8, (n - k,), (_POINT_STRIDE,))
            for k, offset in ((1, _POINT_STRIDE), (0, _VELOCITIES), (0, _ACCELERATIONS))
            if n - k
        ]
        (first_count,) = struct.unpack_from("<I", data, _HEADER_SIZE + head.end)
        if first_count != _M or any(np.any(c != _M) for c in counts):
            raise _point_error(data, head)
    order = joint_order(head.joint_names, REFERENCE_POINT_NAMES)
    if n == 0:
        raise MessageError("reference chunk has no points")
    step = (_POINT_STRIDE,)
    secs = _strided(data, "<i4", first + _DURATION, (n,), step).astype(np.int64)
    nanosecs = _strided(data, "<u4", first + _DURATION + 4, (n,), step).astype(np.int64)
    time_from_start = _seconds(secs, nanosecs)
    fields = []
    for offset, size in ((0, _TRANSFORM_SIZE), (_VELOCITIES, _TWIST_SIZE),
                         (_ACCELERATIONS, _TWIST_SIZE)):
        view = _strided(data, "<f8", first + offset, (n, _M, 3), (_POINT_STRIDE, size, 8))
        fields.append(np.array(view if order is None else view[:, order], dtype=np.float64))
    rotations = _strided(data, "<f8", first + _ROTATION_W - 3 * 8, (n, _M, 4),
                         (_POINT_STRIDE, _TRANSFORM_SIZE, 8))
    angular = _strided(data, "<f8", first + _VELOCITIES + 3 * 8, (n, _M, 3),
                       (_POINT_STRIDE, _TWIST_SIZE, 8))
    if order is not None:
        rotations, angular = rotations[:, order], angular[:, order]
    pitch, pitch_rate = _foot_pitches(rotations, angular)
    return ReferenceChunk(
        start_time=sec_nanosec_to_seconds(head.sec, head.nanosec),
        time_from_start=time_from_start,
        position=fields[0],
        velocity=fields[1],
        acceleration=fields[2],
        foot_pitch=pitch,
        foot_pitch_rate=pitch_rate,
    )


def _foot_pitches(
    rotations: NDArray[np.generic], angular: NDArray[np.generic]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Foot pitch and pitch rate (N, 2) from the points' rotations and angular velocities.

    Rotations are quaternions (N, 4, 4) (x, y, z, w), angular velocities (N, 4, 3). Flat feet
    (identity, zero rate) give zeros.
    """
    feet = np.asarray(rotations[:, LEFT_FOOT:RIGHT_FOOT + 1], dtype=np.float64)
    rate = np.asarray(angular[:, LEFT_FOOT:RIGHT_FOOT + 1, 1], dtype=np.float64)
    if not (np.any(feet[..., :3]) or np.any(rate)) and np.all(feet[..., 3] == 1.0):
        return np.zeros(rate.shape), np.zeros(rate.shape)
    norm = np.linalg.norm(feet, axis=-1)
    bad = (np.abs(feet[..., 0]) > _QUATERNION_TOLERANCE) | (
        np.abs(feet[..., 2]) > _QUATERNION_TOLERANCE
    ) | ~(np.abs(norm - 1.0) <= _QUATERNION_TOLERANCE)
    if np.any(bad):
        k, foot = (int(i) for i in np.argwhere(bad)[0])
        x, y, z, w = (float(v) for v in feet[k, foot])
        raise MessageError(
            f"reference point {k}: {REFERENCE_POINT_NAMES[LEFT_FOOT + foot]} orientation "
            f"(x {x:.6g}, y {y:.6g}, z {z:.6g}, w {w:.6g}) is not a unit rotation about y; a "
            "sole may only pitch (the leg has no hip yaw and its sole does not roll)"
        )
    sign = np.where(feet[..., 3] < 0.0, -1.0, 1.0)
    pitch = 2.0 * np.arctan2(sign * feet[..., 1], sign * feet[..., 3])
    return pitch, np.array(rate, dtype=np.float64)


def reference_chunk_from_wire(msg: bytes | MultiDOFJointTrajectory) -> ReferenceChunk:
    """Read a /gait/reference chunk given as serialized bytes or as a message object.

    A message object is serialized and read by :func:`reference_chunk_from_cdr`, so both give
    the same chunk and the same errors.

    Args:
        msg: The serialized message (``raw=True`` subscription) or the message.

    Returns:
        The chunk.

    Raises:
        MessageError: As :func:`reference_chunk_from_cdr`.
    """
    if isinstance(msg, (bytes, bytearray, memoryview)):
        return reference_chunk_from_cdr(msg)
    return reference_chunk_from_cdr(serialize_message(msg))


def _string_bytes(text: str) -> bytes:
    """A CDR string without the leading alignment: uint32 length with the NUL, bytes, NUL."""
    raw = text.encode("utf-8") + b"\x00"
    return struct.pack("<I", len(raw)) + raw


def _durations(time_from_start: NDArray[np.float64]) -> tuple[NDArray[np.int64], ...]:
    """(sec, nanosec) arrays of times [s], as seconds_to_sec_nanosec splits each one."""
    ok = np.isfinite(time_from_start) & (time_from_start >= 0.0)
    ok &= time_from_start < 2**31 - 1
    if not np.all(ok):
        seconds_to_sec_nanosec(float(time_from_start[np.flatnonzero(~ok)[0]]))  # raises
    # np.rint rounds the product half to even, as Python's round does: the same integer.
    total = np.rint(time_from_start * NANOSECONDS_PER_SECOND).astype(np.int64)
    return np.divmod(total, NANOSECONDS_PER_SECOND)


def reference_chunk_to_cdr(chunk: ReferenceChunk, frame_id: str = ODOM_FRAME) -> bytes:
    """Serialize a chunk as the /gait/reference MultiDOFJointTrajectory.

    The message: header.stamp = chunk start, header.frame_id = frame_id, joint_names ``com,
    left_foot, right_foot, zmp``, per point the translations (identity rotations), linear
    velocities and linear accelerations (zero angular parts) and time_from_start, each time
    rounded to the nearest nanosecond. The bytes equal ``serialize_message`` of that message
    except in the alignment padding (zero here, left unset by rmw), so a publisher of that
    type sends them as they are and a bag stores them as they are.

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
    first = _align(len(head) + 4, 8)
    end = first + (n - 1) * _POINT_STRIDE + _DURATION + _DURATION_SIZE
    body = np.zeros(end, dtype=np.uint8)
    body[: len(head)] = np.frombuffer(bytes(head), dtype=np.uint8)
    buffer = body.data

    def view(
        dtype: str, offset: int, shape: tuple[int, ...], strides: tuple[int, ...]
    ) -> NDArray[np.generic]:
        return np.ndarray(shape, dtype, buffer, offset, strides)

    step = (_POINT_STRIDE,)
    view("<u4", len(head), (1,), step)[:] = _M
    if n > 1:
        view("<u4", first - 8 + _POINT_STRIDE, (n - 1,), step)[:] = _M
    view("<u4", first + _VELOCITIES - 8, (n,), step)[:] = _M
    view("<u4", first + _ACCELERATIONS - 8, (n,), step)[:] = _M
    secs, nanosecs = _durations(chunk.time_from_start)
    view("<i4", first + _DURATION, (n,), step)[:] = secs
    view("<u4", first + _DURATION + 4, (n,), step)[:] = nanosecs
    view("<f8", first + _ROTATION_W, (n, _M), (_POINT_STRIDE, _TRANSFORM_SIZE))[:] = 1.0
    if not chunk.flat_feet:
        # A foot's pitch p about y is the quaternion (0, sin p/2, 0, cos p/2), its rate the
        # angular velocity about y.
        feet = (_POINT_STRIDE, _TRANSFORM_SIZE)
        half = 0.5 * chunk.foot_pitch
        view("<f8", first + _FEET + _ROTATION_Y, (n, 2), feet)[:] = np.sin(half)
        view("<f8", first + _FEET + _ROTATION_W, (n, 2), feet)[:] = np.cos(half)
        view("<f8", first + _VELOCITIES + _FEET_TWIST + _ANGULAR_Y, (n, 2),
             (_POINT_STRIDE, _TWIST_SIZE))[:] = chunk.foot_pitch_rate
    for offset, size, values in (
        (0, _TRANSFORM_SIZE, chunk.position),
        (_VELOCITIES, _TWIST_SIZE, chunk.velocity),
        (_ACCELERATIONS, _TWIST_SIZE, chunk.acceleration),
    ):
        view("<f8", first + offset, (n, _M, 3), (_POINT_STRIDE, size, 8))[:] = values
    return CDR_LE_HEADER + body.tobytes()


def chunk_key(data: bytes) -> tuple[int, int]:
    """How a rejection names a chunk: (length, CRC-32) of its serialized message.

    Args:
        data: The chunk's serialized (CDR) bytes as published.

    Returns:
        ``(len(data), zlib.crc32(data))``.
    """
    return len(data), zlib.crc32(data)


def stamp_from_cdr(data: bytes | bytearray | memoryview) -> tuple[int, int]:
    """Header stamp (sec, nanosec) of a serialized message whose first field is a Header.

    Args:
        data: Serialized CDR bytes (either byte order).

    Raises:
        MessageError: Too short, or not plain CDR.
    """
    if len(data) < _HEADER_SIZE + STAMP.size:
        raise MessageError(f"serialized message of {len(data)} bytes is too short for a stamp")
    kind = bytes(data[:2])
    if kind == _ENCAPSULATION_CDR_LE:
        sec, nanosec = STAMP.unpack_from(data, _HEADER_SIZE)
    elif kind == _ENCAPSULATION_CDR_BE:
        sec, nanosec = _STAMP_BE.unpack_from(data, _HEADER_SIZE)
    else:
        raise MessageError(f"encapsulation {kind.hex()} is not plain CDR (0000 or 0001)")
    return int(sec), int(nanosec)
