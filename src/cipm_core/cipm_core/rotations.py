"""Rotations as ROS carries them: unit quaternions (x, y, z, w) and rotation matrices.

The one home of the conversions every part uses: the transform tree (/tf), the simulator
backend, the IMU model, the state estimator and the planner node. A single quaternion or
matrix goes through plain floats (the per-step form: the same double arithmetic as numpy,
at a fraction of the cost); arrays of them are vectorised.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cipm_core.types import FloatArray

__all__ = [
    "canonical_quaternion",
    "quaternion_exp",
    "quaternion_from_matrix",
    "quaternion_product",
    "quaternion_to_matrix",
    "roll_pitch_yaw",
    "yaw_of_quaternion",
]

Quaternion = tuple[float, float, float, float]


def _floats(quaternion_xyzw: Sequence[float] | FloatArray) -> Quaternion:
    values = (
        quaternion_xyzw.tolist() if isinstance(quaternion_xyzw, np.ndarray) else quaternion_xyzw
    )
    x, y, z, w = (float(c) for c in values)
    return x, y, z, w


def _matrix_rows(x: Any, y: Any, z: Any, w: Any) -> tuple[tuple[Any, Any, Any], ...]:
    """The rotation matrix of (x, y, z, w), row by row: of floats, or of arrays of them."""
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)),
        (2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)),
        (2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)),
    )


def quaternion_to_matrix(quaternion_xyzw: Sequence[float] | FloatArray) -> FloatArray:
    """Rotation matrices of unit quaternions (x, y, z, w).

    Args:
        quaternion_xyzw: One quaternion, shape (4,), or many, shape (..., 4).

    Returns:
        Parent-from-child (frame-to-world) rotation matrices, shape (3, 3) or (..., 3, 3).
    """
    q = np.asarray(quaternion_xyzw, dtype=np.float64)
    if q.shape == (4,):
        return np.array(_matrix_rows(*_floats(q)))
    rows = _matrix_rows(q[..., 0], q[..., 1], q[..., 2], q[..., 3])
    result: FloatArray = np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)
    return result


def quaternion_from_matrix(rotation: ArrayLike) -> FloatArray:
    """Unit quaternions (x, y, z, w) of rotation matrices (Shepperd's method).

    The branch of the largest of trace, m00, m11 and m22 keeps the division well away from
    zero; the result is normalised. Its sign is the one the branch gives (w > 0 when the
    trace is positive); :func:`canonical_quaternion` picks the one with w >= 0.

    Args:
        rotation: One rotation matrix, shape (3, 3), or many, shape (..., 3, 3).

    Returns:
        Quaternions, shape (4,) or (..., 4).
    """
    m = np.asarray(rotation, dtype=np.float64)
    if m.shape == (3, 3):
        return np.array(_shepperd(m))
    rows = [_shepperd(one) for one in m.reshape(-1, 3, 3)]
    return np.array(rows, dtype=np.float64).reshape(*m.shape[:-2], 4)


def canonical_quaternion(quaternion_xyzw: FloatArray) -> FloatArray:
    """Of q and -q (the same rotation), the one with w >= 0; shape (..., 4) as given."""
    q = np.asarray(quaternion_xyzw, dtype=np.float64)
    result: FloatArray = np.where(q[..., 3:4] < 0.0, -q, q)
    return result


def _shepperd(m: FloatArray) -> Quaternion:
    """:func:`quaternion_from_matrix` of one matrix, in floats."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m.tolist()
    trace = m00 + m11 + m22
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        w = 0.25 * s
        x = (m21 - m12) / s
        y = (m02 - m20) / s
        z = (m10 - m01) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        w = (m21 - m12) / s
        x = 0.25 * s
        y = (m01 + m10) / s
        z = (m02 + m20) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        w = (m02 - m20) / s
        x = (m01 + m10) / s
        y = 0.25 * s
        z = (m12 + m21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        w = (m10 - m01) / s
        x = (m02 + m20) / s
        y = (m12 + m21) / s
        z = 0.25 * s
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    return float(x / norm), float(y / norm), float(z / norm), float(w / norm)


def yaw_of_quaternion(quaternion_xyzw: Sequence[float] | FloatArray) -> float:
    """The heading of a unit quaternion (x, y, z, w): the yaw of its Z-Y-X Euler angles [rad]."""
    x, y, z, w = _floats(quaternion_xyzw)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def roll_pitch_yaw(quaternion_xyzw: Sequence[float] | FloatArray) -> tuple[float, float, float]:
    """Z-Y-X Euler angles of a unit quaternion (x, y, z, w).

    Returns:
        Roll (about x), pitch (about y), yaw (about z) [rad]; the rotation is
        ``Rz(yaw) Ry(pitch) Rx(roll)``.
    """
    x, y, z, w = _floats(quaternion_xyzw)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sin_pitch = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    return roll, math.asin(sin_pitch), yaw_of_quaternion((x, y, z, w))


def quaternion_product(
    a: Sequence[float] | FloatArray, b: Sequence[float] | FloatArray
) -> FloatArray:
    """The Hamilton product ``a * b`` of quaternions (x, y, z, w), shape (4,)."""
    ax, ay, az, aw = _floats(a)
    bx, by, bz, bw = _floats(b)
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def quaternion_exp(rotation_vector: FloatArray) -> FloatArray:
    """The unit quaternion (x, y, z, w) of a rotation vector (axis times angle [rad]), (4,)."""
    angle = float(np.linalg.norm(rotation_vector))
    scale = math.sin(0.5 * angle) / angle if angle > 1e-12 else 0.5
    return np.array([*(rotation_vector * scale).tolist(), math.cos(0.5 * angle)])
