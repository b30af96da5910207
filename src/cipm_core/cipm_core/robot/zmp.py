"""Multibody ZMP of a joint trajectory and its margin to the support polygon (no rclpy).

The ZMP is the paper's eq. (20)/(21) summed over every link of the description::

    p_x = (sum m_i (z_i'' + g) x_i - sum m_i x_i'' z_i - sum dH_iy/dt) / sum m_i (z_i'' + g)
    p_y = (sum m_i (z_i'' + g) y_i - sum m_i y_i'' z_i + sum dH_ix/dt) / sum m_i (z_i'' + g)

with link COM accelerations by finite differences of the FK positions at dt and, optionally,
the rate of change of each link's angular momentum about its own COM, ``H_i = R_i I_i R_i^T
omega_i`` (the paper's equations leave it out). Heights are measured from the ground plane.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cipm_core.constants import GRAVITY
from cipm_core.errors import ParameterError
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.types import FloatArray
from cipm_core.validation import flag, real, require_finite_result


def second_difference(samples: FloatArray, dt: float) -> FloatArray:
    """Second time derivative by finite differences along axis 0.

    Central differences inside, second-order one-sided differences at both ends.

    Args:
        samples: Values sampled every dt, shape (N, ...), N >= 4.
        dt: Sample period [s].

    Returns:
        Second derivative, same shape [unit/s^2].
    """
    if samples.shape[0] < 4:
        raise ParameterError(
            f"need at least 4 samples for a second difference, got {samples.shape[0]}"
        )
    out = np.empty_like(samples)
    out[1:-1] = (samples[2:] - 2.0 * samples[1:-1] + samples[:-2]) / dt**2
    out[0] = (2.0 * samples[0] - 5.0 * samples[1] + 4.0 * samples[2] - samples[3]) / dt**2
    out[-1] = (2.0 * samples[-1] - 5.0 * samples[-2] + 4.0 * samples[-3] - samples[-4]) / dt**2
    return out


def angular_velocities(rotations: FloatArray, dt: float) -> FloatArray:
    """World-frame angular velocities of rotation samples, by finite differences.

    Args:
        rotations: World-from-body rotations sampled every dt, shape (N, ..., 3, 3).
        dt: Sample period [s].

    Returns:
        omega with ``R' R^T = [omega]x``, shape (N, ..., 3) [rad/s].
    """
    rate = np.gradient(rotations, dt, axis=0, edge_order=2)
    skew = rate @ np.swapaxes(rotations, -1, -2)
    return 0.5 * np.stack(
        (
            skew[..., 2, 1] - skew[..., 1, 2],
            skew[..., 0, 2] - skew[..., 2, 0],
            skew[..., 1, 0] - skew[..., 0, 1],
        ),
        axis=-1,
    )


def multibody_zmp(
    model: RobotKinematics,
    pelvis_position: FloatArray,
    joint_positions: FloatArray,
    dt: float,
    *,
    pelvis_rotation: FloatArray | None = None,
    include_angular_momentum: bool = False,
    ground_height: float = 0.0,
    gravity: float = GRAVITY,
) -> FloatArray:
    """ZMP of the whole multibody robot following a joint trajectory.

    Args:
        model: Robot kinematics (link masses, COM offsets, inertias from the URDF).
        pelvis_position: ``base_link`` origin per sample, shape (N, 3) [m], N >= 4.
        joint_positions: Joint angles per sample, shape (N, 12) [rad].
        dt: Sample period [s].
        pelvis_rotation: World-from-pelvis rotations (N, 3, 3); upright if None.
        include_angular_momentum: Add the links' rate of change of angular momentum about
            their own COMs (eq. 20/21 omit it).
        ground_height: Height of the ground plane in the world [m].
        gravity: Gravitational acceleration [m/s^2].

    Returns:
        ZMP on the ground plane, shape (N, 3) [m] (z = ground_height).

    Raises:
        ParameterError: Bad dt, too few samples, or a vertical force that is not positive
            (the robot would leave the ground).
    """
    if not real("dt", dt, "s") > 0.0:
        raise ParameterError(f"dt {dt} s must be finite and positive")
    real("ground_height", ground_height, "m")
    real("gravity", gravity, "m/s^2")
    flag("include_angular_momentum", include_angular_momentum)
    if not isinstance(model, RobotKinematics):
        raise ParameterError(f"model {model!r} ({type(model).__name__}) must be RobotKinematics")
    frames = model.forward_kinematics(pelvis_position, joint_positions, pelvis_rotation)
    coms = model.link_com_positions(frames)
    acc = second_difference(coms, dt)
    m = model.link_masses
    x, y, z = coms[..., 0], coms[..., 1], coms[..., 2] - ground_height
    weight = m * (acc[..., 2] + gravity)  # (N, L) [N]
    normal = weight.sum(axis=1)
    if not np.all(normal > 0.0):
        k = int(np.argmin(np.where(np.isnan(normal), -np.inf, normal)))
        raise ParameterError(
            f"vertical ground force {normal[k]:.3f} N at sample {k} is not positive: the robot "
            "would leave the ground, the ZMP is undefined"
        )
    moment_y = (weight * x).sum(axis=1) - (m * acc[..., 0] * z).sum(axis=1)
    moment_x = (weight * y).sum(axis=1) - (m * acc[..., 1] * z).sum(axis=1)
    if include_angular_momentum:
        omega = angular_velocities(frames.rotations, dt)  # (N, L, 3)
        r = frames.rotations
        inertia_world = r @ model.link_inertias @ np.swapaxes(r, -1, -2)
        momentum = np.einsum("nlij,nlj->ni", inertia_world, omega)
        rate = np.gradient(momentum, dt, axis=0, edge_order=2)
        moment_y = moment_y - rate[:, 1]
        moment_x = moment_x + rate[:, 0]
    zmp = np.stack(
        (moment_y / normal, moment_x / normal, np.full(normal.shape, ground_height)), axis=1
    )
    require_finite_result("the multibody ZMP", zmp, error=ParameterError)
    return zmp


def support_polygon_margin(
    point: FloatArray,
    left_sole_position: FloatArray,
    right_sole_position: FloatArray,
    support_phase: NDArray[np.integer],
    foot_size: tuple[float, float],
) -> FloatArray:
    """Signed distance of ground points to the support polygon (positive inside).

    The support polygon is the stance foot's rectangle in single support and the convex
    hull of both (flat, zero-yaw, same-size) foot rectangles in double support; each foot
    rectangle is centred on its sole-frame origin. The hull is the Minkowski sum of one
    rectangle and the segment between the sole origins, whose edge normals are among +-x,
    +-y and +- the segment's normal; the margin is the smallest support-function gap over
    those normals. Inside the polygon that is the exact distance to the boundary; outside
    it is minus the distance to the farthest violated edge line (exact unless the nearest
    boundary point is a corner).

    Args:
        point: Points, shape (N, 2) or (N, 3) [m] (z ignored).
        left_sole_position: Left sole-frame origin, shape (N, 3) [m].
        right_sole_position: Right sole-frame origin, shape (N, 3) [m].
        support_phase: 0 double, 1 left stance, 2 right stance, shape (N,).
        foot_size: Foot length (x) and width (y) [m].

    Returns:
        Margin per sample, shape (N,) [m].
    """
    p = np.asarray(point, dtype=float)[:, :2]
    left = np.asarray(left_sole_position, dtype=float)[:, :2]
    right = np.asarray(right_sole_position, dtype=float)[:, :2]
    phase = np.asarray(support_phase)
    first = np.where((phase == 2)[:, None], right, left)
    second = np.where((phase == 1)[:, None], left, right)
    half = np.array(foot_size, dtype=float) / 2.0
    segment = second - first
    length = np.linalg.norm(segment, axis=1)
    safe = np.where(length > 0.0, length, 1.0)
    perpendicular = np.stack((-segment[:, 1], segment[:, 0]), axis=1) / safe[:, None]
    perpendicular[length == 0.0] = (1.0, 0.0)
    n = p.shape[0]
    normals = [
        np.broadcast_to(np.array(v, dtype=float), (n, 2))
        for v in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))
    ]
    normals += [perpendicular, -perpendicular]
    gaps = []
    for normal in normals:
        support = np.abs(normal) @ half + np.maximum(
            np.einsum("ni,ni->n", normal, first), np.einsum("ni,ni->n", normal, second)
        )
        gaps.append(support - np.einsum("ni,ni->n", normal, p))
    return np.min(np.stack(gaps, axis=1), axis=1)
