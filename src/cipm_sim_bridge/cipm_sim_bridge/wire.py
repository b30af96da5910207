"""The bridge's per-step messages as serialized CDR bytes, written without message objects.

/joint_states goes out on every physics step; converting a ``sensor_msgs/JointState`` object
(12 names, three 12-double arrays) to its C form costs more than the publication itself. Its
wire form is fixed once the joint names are known: only the stamp and the 36 doubles change.
:class:`JointStateWire` serializes one message with rclpy once, locates the stamp and the three
arrays in the bytes (by planting distinct marker values) and from then on writes the values
into a copy of that template; :func:`clock_wire` does the same for ``rosgraph_msgs/Clock``
(the stamp of a serialized message is read by :func:`cipm_msgs_py.fastcdr.stamp_from_cdr`).
Published bytes are exactly those rclpy would produce for the same message, up to the padding
bytes, whose value CDR leaves open (test/cipm_sim_bridge/test_wire.py).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from cipm_core.errors import MessageError
from cipm_core.types import FloatArray
from cipm_msgs_py.fastcdr import CDR_LE_HEADER, STAMP

_CDR_LE = CDR_LE_HEADER[:2]  # encapsulation kind: CDR, little endian
_HEADER_SIZE = len(CDR_LE_HEADER)  # [bytes] encapsulation header
_MARK_SEC, _MARK_NANOSEC = 0x3A5C_1E27, 0x2B6D_0F39  # marker stamp, unlikely in the rest


@dataclass(frozen=True)
class DecodedJointStates:
    """Joint states read by :meth:`JointStateWire.decode_batch`.

    Attributes:
        read: Which of the given messages were read, shape (M,).
        sec: Stamp seconds of those, shape (K,).
        nanosec: Stamp nanoseconds, shape (K,).
        position: Joint positions, shape (K, n) [rad].
        velocity: Joint velocities, shape (K, n) [rad/s].
        effort: Joint efforts, shape (K, n) [N·m].
    """

    read: NDArray[np.bool_]
    sec: NDArray[np.int64]
    nanosec: NDArray[np.int64]
    position: FloatArray
    velocity: FloatArray
    effort: FloatArray


class JointStateWire:
    """Serialized ``sensor_msgs/JointState`` with fixed names (empty frame_id).

    Args:
        joint_names: The names every message carries.

    Raises:
        MessageError: The marker values cannot be located unambiguously in rclpy's bytes
            (an unexpected wire format).
    """

    def __init__(self, joint_names: Sequence[str]) -> None:
        n = len(joint_names)
        self._n = n
        msg = JointState()
        msg.name = list(joint_names)
        msg.header.stamp.sec, msg.header.stamp.nanosec = _MARK_SEC, _MARK_NANOSEC
        base = np.arange(n, dtype=np.float64)
        marks = [base + (1.0e5 * (k + 1) + 0.123456789) for k in range(3)]
        msg.position, msg.velocity, msg.effort = (m.tolist() for m in marks)
        template = bytes(serialize_message(msg))
        if template[:2] != _CDR_LE:
            raise MessageError(
                f"rclpy serialized JointState with encapsulation {template[:2].hex()};"
                " only little-endian CDR (0001) is written directly"
            )
        self._stamp_at = self._locate(template, STAMP.pack(_MARK_SEC, _MARK_NANOSEC), "stamp")
        self._array_at = [self._locate(template, m.tobytes(), "array") for m in marks]
        # CDR aligns doubles to 8 bytes counted from the end of the encapsulation header.
        for offset in self._array_at:
            if (offset - _HEADER_SIZE) % 8:
                raise MessageError(f"JointState array at byte {offset} is not 8-byte aligned")
        self._buffer = bytearray(template)
        self._doubles = np.frombuffer(
            self._buffer,
            dtype=np.float64,
            count=(len(template) - _HEADER_SIZE) // 8,
            offset=_HEADER_SIZE,
        )
        first = [(offset - _HEADER_SIZE) // 8 for offset in self._array_at]
        self._slices = [slice(k, k + n) for k in first]
        # Every byte but the stamp, the doubles and the alignment padding (whose value CDR
        # leaves open: rclpy leaves whatever was in its buffer) is the same in every message
        # of these names: decode_batch compares those.
        self._template = np.frombuffer(template, dtype=np.uint8)
        fixed = _significant_bytes(template, n)
        fixed[self._stamp_at : self._stamp_at + STAMP.size] = False
        for offset in self._array_at:
            fixed[offset : offset + 8 * n] = False
        self._fixed = fixed

    @staticmethod
    def _locate(data: bytes, needle: bytes, what: str) -> int:
        offset = data.find(needle)
        if offset < 0 or data.find(needle, offset + 1) >= 0:
            raise MessageError(f"the JointState {what} marker is not found exactly once")
        return offset

    def encode(
        self,
        sec: int,
        nanosec: int,
        positions: FloatArray,
        velocities: FloatArray,
        efforts: FloatArray,
    ) -> bytes:
        """The serialized message with this stamp and these values.

        Args:
            sec: Stamp seconds.
            nanosec: Stamp nanoseconds, 0 .. 999 999 999.
            positions: Joint positions, shape (n,) [rad].
            velocities: Joint velocities, shape (n,) [rad/s].
            efforts: Joint efforts, shape (n,) [N·m].

        Returns:
            What rclpy's ``serialize_message`` gives for the same message (padding aside).
        """
        STAMP.pack_into(self._buffer, self._stamp_at, sec, nanosec)
        doubles = self._doubles
        p, v, e = self._slices
        doubles[p] = positions
        doubles[v] = velocities
        doubles[e] = efforts
        return bytes(self._buffer)

    def decode_batch(self, messages: Sequence[bytes]) -> DecodedJointStates:
        """Read the messages that have exactly this wire form, in one numpy pass.

        A message is read here when it has the template's length and every byte outside the
        stamp and the three arrays equals the template's (same names, empty frame_id, all
        three arrays of n values, little-endian), its nanoseconds are below 1e9 and its values
        are finite. Every other message is left to rclpy's ``deserialize_message`` and the
        full checks of :func:`cipm_msgs_py.convert.joint_state_from_msg` (which then says what
        is wrong with it).

        Args:
            messages: Serialized /joint_states messages.

        Returns:
            Which messages were read and, for those, their stamps and values.
        """
        size = len(self._template)
        same_size = np.array([len(m) == size for m in messages], dtype=bool)
        read = same_size.copy()
        if same_size.any():
            rows = np.frombuffer(
                b"".join(m for m, ok in zip(messages, same_size, strict=True) if ok),
                dtype=np.uint8,
            ).reshape(-1, size)
            fits = np.all(rows[:, self._fixed] == self._template[self._fixed], axis=1)
            stamps = rows[:, self._stamp_at : self._stamp_at + STAMP.size].copy()
            sec = stamps[:, :4].view("<i4").ravel().astype(np.int64)
            nanosec = stamps[:, 4:].view("<u4").ravel().astype(np.int64)
            values = [
                rows[:, o : o + 8 * self._n].copy().view("<f8") for o in self._array_at
            ]
            fits &= nanosec < 1_000_000_000
            for array in values:
                fits &= np.all(np.isfinite(array), axis=1)
            read[same_size] = fits
            position, velocity, effort = (v[fits] for v in values)
            return DecodedJointStates(read, sec[fits], nanosec[fits], position, velocity, effort)
        empty = np.zeros((0, self._n))
        none = np.zeros(0, dtype=np.int64)
        return DecodedJointStates(read, none, none, empty, empty, empty)


class StampedDoublesWire:
    """Serialized message whose only changing fields are its header stamp and some doubles.

    For the bridge's slower state streams (``nav_msgs/Odometry``, ``geometry_msgs/PointStamped``):
    everything else (frame ids, covariances) is fixed by the ``template`` message. Like
    :class:`JointStateWire`, the wire form is found once by serializing the template with
    distinct marker values planted in the stamp and in the named fields; :meth:`encode` then
    writes the stamp and the values into a copy of those bytes.

    Args:
        template: A message with a ``header`` (its frame_id and every other field are kept).
            It is modified (the markers are planted) and should not be used afterwards.
        fields: Dotted attribute paths of the float64 fields that change, e.g.
            ``("point.x", "point.y", "point.z")``; :meth:`encode` takes the values in this
            order.

    Raises:
        MessageError: rclpy's bytes are not little-endian CDR, or a marker is not found
            exactly once (an unexpected wire format).
    """

    def __init__(self, template: Any, fields: Sequence[str]) -> None:
        header = template.header
        header.stamp.sec, header.stamp.nanosec = _MARK_SEC, _MARK_NANOSEC
        marks = [1.0e5 * (k + 1) + 0.123456789 for k in range(len(fields))]
        for path, mark in zip(fields, marks, strict=True):
            *parents, name = path.split(".")
            owner = template
            for parent in parents:
                owner = getattr(owner, parent)
            setattr(owner, name, mark)
        data = bytes(serialize_message(template))
        if data[:2] != _CDR_LE:
            raise MessageError(
                f"rclpy serialized {type(template).__name__} with encapsulation"
                f" {data[:2].hex()}; only little-endian CDR (0001) is written directly"
            )
        locate = JointStateWire._locate
        self._stamp_at = locate(data, STAMP.pack(_MARK_SEC, _MARK_NANOSEC), "stamp")
        offsets = [locate(data, struct.pack("<d", mark), "value") for mark in marks]
        self._buffer = bytearray(data)
        # One struct per run of consecutive doubles (a point, a quaternion): fewer calls.
        self._runs: list[tuple[struct.Struct, int, int, int]] = []
        start = 0
        for k in range(1, len(offsets) + 1):
            if k == len(offsets) or offsets[k] != offsets[k - 1] + 8:
                count = k - start
                self._runs.append((struct.Struct(f"<{count}d"), offsets[start], start, k))
                start = k

    def encode(self, sec: int, nanosec: int, values: Sequence[float]) -> bytes:
        """The serialized message with this stamp and these field values.

        Args:
            sec: Stamp seconds.
            nanosec: Stamp nanoseconds, 0 .. 999 999 999.
            values: One float per field, in the order of ``fields``.

        Returns:
            What rclpy's ``serialize_message`` gives for the template with these values.
        """
        buffer = self._buffer
        STAMP.pack_into(buffer, self._stamp_at, sec, nanosec)
        for packer, offset, first, stop in self._runs:
            packer.pack_into(buffer, offset, *values[first:stop])
        return bytes(buffer)


def _significant_bytes(data: bytes, n: int) -> NDArray[np.bool_]:
    """Mask of the bytes of a serialized JointState that are fields, not alignment padding.

    Walks the layout: stamp, frame_id, the names sequence, then three double sequences of
    length ``n`` (alignment counted from the end of the 4-byte encapsulation header).
    """
    mask = np.zeros(len(data), dtype=bool)
    pos = _HEADER_SIZE

    def field(size: int, align: int) -> int:
        nonlocal pos
        pos += -(pos - _HEADER_SIZE) % align
        start = pos
        mask[start : start + size] = True
        pos += size
        return start

    def string() -> None:
        start = field(4, 4)
        field(int.from_bytes(data[start : start + 4], "little"), 1)

    field(8, 4)  # stamp
    string()  # frame_id
    start = field(4, 4)
    for _ in range(int.from_bytes(data[start : start + 4], "little")):
        string()
    for _ in range(3):
        field(4, 4)
        field(8 * n, 8)
    if pos != len(data):
        raise MessageError(f"JointState layout walk ends at byte {pos} of {len(data)}")
    return mask


def clock_wire(sec: int, nanosec: int) -> bytes:
    """Serialized ``rosgraph_msgs/Clock`` with this reading (sec, nanosec)."""
    return CDR_LE_HEADER + STAMP.pack(sec, nanosec)
