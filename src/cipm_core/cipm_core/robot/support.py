"""Feet on the ground: sole geometry, contact states and the support region (no rclpy).

The feet of heel-strike and toe-off (docs/design.md section 9). A foot touches
the ground in one of three ways, or not at all (:class:`ContactState`): flat on its whole
sole (it supports over the sole rectangle), on its toe edge or on its heel edge (it supports
along that edge only, a segment). :func:`support_region_margin` gives the signed distance of
a point (the ZMP) to the convex hull of what the feet support, per sample.

The sole geometry (:class:`SoleGeometry`) is read from the URDF: the foot link's collision
box and the ``l_sole`` / ``r_sole`` frames, which lie on the underside of that box.

A pitched sole under a rolled hip needs a foot yaw the 5-DOF leg cannot make (no hip yaw):
:func:`yaw_compensated_sole_pose` turns the sole target about the vertical through its
contact point by the small yaw the leg needs, so that the leg IK realises it exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray

from cipm_core.errors import ParameterError, UnreachableError
from cipm_core.phases import FOOT_AT_REST, ContactState, SupportPhase
from cipm_core.robot.description import RobotDescription, load_robot_description
from cipm_core.robot.kinematics import LEG_SIDES, RobotKinematics, rotation_y
from cipm_core.types import FloatArray
from cipm_core.validation import choice, float_array, integer, real

_GEOMETRY_ROUNDING = 1e-12  # [m] URDF offsets that differ by less are the same
_HULL_TOLERANCE = 1e-12  # [m] a point this close to a hull edge's line lies on it
_BLOCK = 4096  # samples per block of the vectorised hull (bounds the temporary arrays)


@dataclass(frozen=True)
class SoleGeometry:
    """The sole rectangle in the sole frame (x forward, y left, z up, origin on the sole).

    Attributes:
        toe: x of the toe edge (front edge of the sole) [m], > 0.
        heel: x of the heel edge (rear edge of the sole) [m], < 0.
        left: y of the left edge of the sole [m], > 0.
        right: y of the right edge of the sole [m], < 0.
    """

    toe: float
    heel: float
    left: float
    right: float

    def __post_init__(self) -> None:
        for name in ("toe", "heel", "left", "right"):
            real(name, getattr(self, name), "m")
        for name, value, sign in (
            ("toe", self.toe, 1.0),
            ("heel", self.heel, -1.0),
            ("left", self.left, 1.0),
            ("right", self.right, -1.0),
        ):
            if not sign * value > 0.0:
                raise ParameterError(
                    f"{name} {value} m is not allowed; it must be {'>' if sign > 0 else '<'} 0 m"
                    " (the sole-frame origin lies inside the sole rectangle)"
                )

    @property
    def length(self) -> float:
        """Sole length along x, toe minus heel [m]."""
        return self.toe - self.heel

    @property
    def width(self) -> float:
        """Sole width along y, left minus right [m]."""
        return self.left - self.right

    def edge_x(self, contact: ContactState) -> float:
        """The x of the edge a foot in state ``contact`` rests on (TOE or HEEL) [m].

        Raises:
            ParameterError: ``contact`` is not TOE or HEEL.
        """
        if contact == ContactState.TOE:
            return self.toe
        if contact == ContactState.HEEL:
            return self.heel
        raise ParameterError(f"contact {contact!r} has no edge; only TOE and HEEL have one")

    @classmethod
    def from_description(cls, description: RobotDescription, side: str = "l") -> SoleGeometry:
        """Read the sole of one foot from the URDF.

        The foot link is the parent of ``{side}_sole``; its first collision box is the sole
        plate, and the sole frame must lie, unrotated, on the underside of that box.

        Args:
            description: The parsed URDF.
            side: ``"l"`` or ``"r"``.

        Returns:
            The sole rectangle in the sole frame.

        Raises:
            ParameterError: No such foot, no collision box, a rotated sole frame, or a sole
                frame that is not on the underside of the box.
        """
        choice("side", side, LEG_SIDES)
        joint = description.parent_joint(f"{side}_sole")
        foot = description.link(joint.parent)
        if foot.box_size is None or foot.box_origin is None:
            raise ParameterError(
                f"foot link {foot.name} has no collision box; the sole is read from its first"
                " <collision><geometry><box>"
            )
        if not np.allclose(joint.origin_rotation, np.eye(3), rtol=0.0, atol=1e-12):
            raise ParameterError(f"{joint.name}: the sole frame must not be rotated")
        centre = foot.box_origin - joint.origin_xyz  # box centre in the sole frame [m]
        half = 0.5 * foot.box_size
        underside = float(centre[2] - half[2])
        if abs(underside) > _GEOMETRY_ROUNDING:
            raise ParameterError(
                f"{joint.name}: the sole frame lies {underside * 1e3:.3f} mm below the underside"
                f" of the {foot.name} collision box; it must lie on it (0 mm)"
            )
        return cls(
            toe=float(centre[0] + half[0]),
            heel=float(centre[0] - half[0]),
            left=float(centre[1] + half[1]),
            right=float(centre[1] - half[1]),
        )

    def corners(self) -> FloatArray:
        """The four sole corners in the sole frame, counter-clockwise, shape (4, 3) [m]."""
        return np.array(
            [
                [self.heel, self.right, 0.0],
                [self.toe, self.right, 0.0],
                [self.toe, self.left, 0.0],
                [self.heel, self.left, 0.0],
            ]
        )


@cache
def default_sole_geometry() -> SoleGeometry:
    """The sole of the project's URDF (left foot; the right one is the same), cached.

    Raises:
        ParameterError: If the project's URDF is missing or its feet differ.
    """
    description = load_robot_description()
    left = SoleGeometry.from_description(description, "l")
    right = SoleGeometry.from_description(description, "r")
    if left != right:
        raise ParameterError(f"the URDF's soles differ: left {left}, right {right}")
    return left


def _contact_array(name: str, value: object, n: int) -> NDArray[np.int8]:
    array = np.asarray(value)
    if array.shape != (n,) or array.dtype.kind not in "iu":
        raise ParameterError(
            f"{name} has shape {array.shape} and dtype {array.dtype}; expected ({n},) integer "
            "ContactState values"
        )
    allowed = [int(c) for c in ContactState]
    if not np.all(np.isin(array, allowed)):
        raise ParameterError(f"{name} holds values outside ContactState {allowed}")
    return array.astype(np.int8)


def support_points(
    position: FloatArray,
    contact: NDArray[np.integer],
    sole: SoleGeometry,
    rotation: FloatArray | None = None,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Ground points one foot supports over, per sample.

    Args:
        position: Sole-frame origin in the world, shape (N, 3) [m].
        contact: ``ContactState`` per sample, shape (N,).
        sole: The sole rectangle.
        rotation: World-from-sole rotations, shape (N, 3, 3); flat (identity) if None.

    Returns:
        Points (N, 4, 2) [m] (x, y in the world) and which of them are valid (N, 4): the four
        sole corners of a FLAT foot, the two ends of the toe or heel edge of a TOE or HEEL
        foot, none for a SWING foot.

    Raises:
        ParameterError: A wrong shape or a value that is not a ContactState.
    """
    position = float_array("position", position, (None, 3))
    n = position.shape[0]
    state = _contact_array("contact", contact, n)
    if rotation is not None:
        rotation = float_array("rotation", rotation, (n, 3, 3))
    corners = np.broadcast_to(sole.corners(), (n, 4, 3)).copy()
    toe = state == ContactState.TOE
    heel = state == ContactState.HEEL
    # Edge contacts: both halves of the rectangle collapse onto the edge.
    corners[toe, :, 0] = sole.toe
    corners[heel, :, 0] = sole.heel
    if rotation is None:
        world = position[:, None, :] + corners
    else:
        world = position[:, None, :] + np.einsum("nij,nkj->nki", rotation, corners)
    valid = np.broadcast_to((state != ContactState.SWING)[:, None], (n, 4)).copy()
    return world[:, :, :2], valid


def support_region_margin(
    point: FloatArray,
    left_position: FloatArray,
    right_position: FloatArray,
    left_contact: NDArray[np.integer],
    right_contact: NDArray[np.integer],
    sole: SoleGeometry | None = None,
    *,
    left_rotation: FloatArray | None = None,
    right_rotation: FloatArray | None = None,
) -> FloatArray:
    """Signed distance of a point to the support region of both feet, per sample.

    The support region is the convex hull of every foot's support (:func:`support_points`):
    the sole rectangle of a FLAT foot, the toe or heel edge of a TOE or HEEL foot. The
    distance is exact on both sides: inside, the distance to the hull's boundary (positive);
    outside, minus the distance to the hull. A hull without area (one foot on one edge) has
    no inside: a point on the edge gets 0, any other point minus its distance to the edge.

    Args:
        point: The points (the ZMP), shape (N, 2) or (N, 3) [m] (z ignored).
        left_position: Left sole-frame origin, shape (N, 3) [m].
        right_position: Right sole-frame origin, shape (N, 3) [m].
        left_contact: Left ``ContactState`` per sample, shape (N,).
        right_contact: Right ``ContactState`` per sample, shape (N,).
        sole: The sole rectangle of both feet; the project's URDF's if None.
        left_rotation: World-from-left-sole rotations (N, 3, 3); flat if None.
        right_rotation: World-from-right-sole rotations (N, 3, 3); flat if None.

    Returns:
        Margin per sample, shape (N,) [m], positive inside; ``-inf`` where no foot supports.

    Raises:
        ParameterError: A wrong shape (expected vs got), a non-finite value or a contact that
            is not a ContactState.
    """
    sole = default_sole_geometry() if sole is None else sole
    if not isinstance(sole, SoleGeometry):
        raise ParameterError(f"sole {sole!r} ({type(sole).__name__}) must be SoleGeometry")
    left_points, left_valid = support_points(left_position, left_contact, sole, left_rotation)
    n = left_points.shape[0]
    right_position = float_array("right_position", right_position, (n, 3))
    right_points, right_valid = support_points(
        right_position, right_contact, sole, right_rotation
    )
    p = float_array("point", point, (n, None))
    if p.shape[1] not in (2, 3):
        raise ParameterError(f"point has shape {p.shape}; expected (N, 2) or (N, 3)")
    vertices = np.concatenate([left_points, right_points], axis=1)
    valid = np.concatenate([left_valid, right_valid], axis=1)
    return convex_hull_margin(p[:, :2], vertices, valid)


def convex_hull_margin(
    point: FloatArray, vertices: FloatArray, valid: NDArray[np.bool_] | None = None
) -> FloatArray:
    """Signed distance of points to the convex hulls of point sets, vectorised over samples.

    Args:
        point: One point per sample, shape (N, 2) [m].
        vertices: The points spanning each sample's hull, shape (N, K, 2) [m], any order,
            repeats allowed.
        valid: Which vertices count, shape (N, K); all if None.

    Returns:
        Shape (N,) [m]: inside the hull the distance to its boundary (> 0), outside minus the
        distance to the hull; a hull without area (collinear points) gives minus the distance
        to it (0 on it); ``-inf`` for a sample with no valid vertex.

    Raises:
        ParameterError: A wrong shape or a non-finite value.
    """
    vertices = float_array("vertices", vertices, (None, None, 2))
    n, k = vertices.shape[:2]
    point = float_array("point", point, (n, 2))
    valid = np.ones((n, k), dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    if valid.shape != (n, k):
        raise ParameterError(f"valid has shape {valid.shape}; expected ({n}, {k})")
    margin = np.full(n, -math.inf)
    some = valid.any(axis=1)
    if k == 0 or not some.any():
        return margin
    # Invalid vertices repeat the first valid one: a repeat changes no hull.
    first = np.argmax(valid, axis=1)
    filled = np.where(valid[:, :, None], vertices, vertices[np.arange(n), first][:, None, :])
    rows = np.flatnonzero(some)
    for start in range(0, rows.size, _BLOCK):
        block = rows[start:start + _BLOCK]
        margin[block] = _hull_margin(point[block], filled[block])
    return margin


def _hull_margin(p: FloatArray, v: FloatArray) -> FloatArray:
    """:func:`convex_hull_margin` for (M, 2) points and (M, K, 2) vertices, all valid."""
    a = v[:, :, None, :]  # edge starts i, (M, K, 1, 2)
    edge = v[:, None, :, :] - a  # edges i -> j, (M, K, K, 2)
    length = np.hypot(edge[..., 0], edge[..., 1])
    real_edge = length > _HULL_TOLERANCE
    safe = np.where(real_edge, length, 1.0)
    rel = v[:, None, None, :, :] - a[:, :, :, None, :]  # vertex k from start i, (M, K, K, K, 2)
    # Signed distance of every vertex k to the line i -> j, positive on its left.
    side = (edge[..., None, 0] * rel[..., 1] - edge[..., None, 1] * rel[..., 0]) / safe[..., None]
    # i -> j is a counter-clockwise hull edge when no vertex lies to its right.
    hull_edge = real_edge & np.all(side >= -_HULL_TOLERANCE, axis=-1)
    flat = ~np.any(real_edge[..., None] & (np.abs(side) > _HULL_TOLERANCE), axis=(1, 2, 3))
    q = p[:, None, None, :] - a  # point from the edge starts, (M, K, K, 2)
    line = (edge[..., 0] * q[..., 1] - edge[..., 1] * q[..., 0]) / safe
    along = np.clip((edge[..., 0] * q[..., 0] + edge[..., 1] * q[..., 1]) / safe**2, 0.0, 1.0)
    gap = q - along[..., None] * edge
    to_segment = np.where(real_edge, np.hypot(gap[..., 0], gap[..., 1]), math.inf)
    # Distance to the vertices too: a hull of one repeated point has no real edge.
    to_vertex = np.min(np.hypot(*(p[:, None, :] - v).transpose(2, 0, 1)), axis=1)
    nearest = np.minimum(np.min(to_segment, axis=(1, 2)), to_vertex)
    inside = ~flat & np.all(np.where(hull_edge, line >= 0.0, True), axis=(1, 2))
    depth = np.min(np.where(hull_edge, line, math.inf), axis=(1, 2))
    result: FloatArray = np.where(inside, depth, -nearest)
    return result


def yaw_compensated_sole_pose(
    model: RobotKinematics,
    side: str,
    pelvis_position: FloatArray,
    sole_position: FloatArray,
    sole_pitch: FloatArray,
    pivot_x: FloatArray | float = 0.0,
    *,
    pelvis_rotation: FloatArray | None = None,
    tolerance: float = 1e-12,
    max_iterations: int = 50,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A pitched sole target turned by the foot yaw that the 5-DOF leg can realise.

    The leg has no hip yaw, so a sole pitched about the world y axis under a rolled hip asks
    for a hip yaw of about pitch x hip roll (docs/design.md section 8: 0.65 / 1.3 / 2.1
    degrees at 10 / 20 / 30 degrees of pitch). This turns the sole target ``Ry(pitch)`` into
    ``Rz(yaw) Ry(pitch)`` about the vertical through its contact point, the sole point
    ``(pivot_x, 0, 0)`` (the toe or heel edge's midpoint for a foot on that edge), with the
    yaw for which the leg IK needs no hip yaw (a fixed-point iteration, vectorised). The sole
    y axis stays horizontal, so a contact edge stays level on the ground and its midpoint
    stays where it was; the edge turns by the yaw about that midpoint (its ends move by at
    most ``|yaw| * width / 2``).

    Args:
        model: Robot kinematics.
        side: ``"l"`` or ``"r"``.
        pelvis_position: ``base_link`` origin in the world, shape (N, 3) [m].
        sole_position: Target sole-frame origin of the zero-yaw pose, shape (N, 3) [m].
        sole_pitch: Target sole pitch about the world y axis, shape (N,) [rad].
        pivot_x: x of the sole point kept fixed, in the sole frame [m]: a number, or one per
            sample, shape (N,).
        pelvis_rotation: World-from-pelvis rotations (N, 3, 3); upright if None.
        tolerance: Largest hip yaw left over [rad], > 0.
        max_iterations: Iterations before giving up, in [1, 1000].

    Returns:
        Sole positions (N, 3) [m], world-from-sole rotations ``Rz(yaw) Ry(pitch)``
        (N, 3, 3), and the yaw (N,) [rad].

    Raises:
        UnreachableError: The iteration does not converge (a target near or beyond reach).
        ParameterError: Wrong shapes, non-finite values, a bad side, tolerance or count.
    """
    if not isinstance(model, RobotKinematics):
        raise ParameterError(f"model {model!r} ({type(model).__name__}) must be RobotKinematics")
    choice("side", side, LEG_SIDES)
    pelvis = float_array("pelvis_position", pelvis_position, (None, 3))
    n = pelvis.shape[0]
    position = float_array("sole_position", sole_position, (n, 3))
    pitch = float_array("sole_pitch", sole_pitch, (n,))
    pivot = float_array("pivot_x", np.broadcast_to(np.asarray(pivot_x), (n,)), (n,))
    if pelvis_rotation is not None:
        pelvis_rotation = float_array("pelvis_rotation", pelvis_rotation, (n, 3, 3))
    if not real("tolerance", tolerance, "rad") > 0.0:
        raise ParameterError(f"tolerance {tolerance} rad must be > 0 rad")
    iterations = integer("max_iterations", max_iterations)
    if not 1 <= iterations <= 1000:
        raise ParameterError(f"max_iterations {iterations} must lie in [1, 1000]")
    turning = SoleTurn(position, pitch, pivot)
    target, rotation, yaw, leftover = turning.solve(
        model, side, pelvis, np.zeros(n), tolerance, iterations, pelvis_rotation
    )
    if np.all(np.abs(leftover) <= tolerance):
        return target, rotation, yaw
    raise UnreachableError(sole_turn_failure(side, leftover, tolerance, iterations))


def sole_turn_failure(
    side: str, leftover: FloatArray, tolerance: float, iterations: int
) -> str:
    """Message of a foot yaw that did not converge (:func:`yaw_compensated_sole_pose`)."""
    worst = float(np.max(np.abs(leftover)))
    return (
        f"{'left' if side == 'l' else 'right'} leg: the foot yaw of a pitched sole did not "
        f"converge in {iterations} iterations (leftover hip yaw {worst:.3g} rad > "
        f"{tolerance:.3g} rad; targets near or beyond the leg's reach)"
    )


class SoleTurn:
    """Pitched sole targets turned about the vertical through a fixed sole point (no checks).

    The fixed-point iteration of :func:`yaw_compensated_sole_pose`, split out so that the
    walk IK can run it inside its COM placement, warm-started from the last yaw, and never
    raise: the caller checks the leftover.

    Args:
        position: Zero-yaw sole-frame origins, shape (N, 3) [m].
        pitch: Sole pitch about the world y axis, shape (N,) [rad].
        pivot_x: x of the fixed sole point in the sole frame, shape (N,) [m].
    """

    def __init__(self, position: FloatArray, pitch: FloatArray, pivot_x: FloatArray) -> None:
        n = position.shape[0]
        self.pitched = rotation_y(pitch)
        self.offset = np.zeros((n, 3))
        self.offset[:, 0] = pivot_x
        # The fixed point [m].
        self.contact = position + np.einsum("nij,nj->ni", self.pitched, self.offset)

    def solve(
        self,
        model: RobotKinematics,
        side: str,
        pelvis: FloatArray,
        yaw: FloatArray,
        tolerance: float,
        iterations: int,
        pelvis_rotation: FloatArray | None = None,
        slope: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Iterate the yaw from ``yaw`` until the leg needs no hip yaw (or give up).

        Each step takes the leftover hip yaw off the yaw (``slope`` None: the fixed-point
        iteration), or the leftover divided by ``slope``, d leftover / d yaw per sample (a
        chord iteration, which converges in one or two steps from a good start).

        Returns:
            Sole positions (N, 3) [m], world-from-sole rotations ``Rz(yaw) Ry(pitch)``
            (N, 3, 3), the yaw (N,) [rad] and the hip yaw left over with it (N,) [rad]
            (inf where it was not computed).
        """
        n = pelvis.shape[0]
        target, rotation, leftover = self.contact, self.pitched, np.full(n, math.inf)
        for iteration in range(iterations):
            if iteration:
                yaw = yaw - (leftover if slope is None else leftover / slope)
            c, s = np.cos(yaw), np.sin(yaw)
            turn = np.zeros((n, 3, 3))
            turn[:, 0, 0], turn[:, 0, 1], turn[:, 1, 0], turn[:, 1, 1] = c, -s, s, c
            turn[:, 2, 2] = 1.0
            rotation = turn @ self.pitched
            target = self.contact - np.einsum("nij,nj->ni", rotation, self.offset)
            _, _, leftover = model._leg_ik(side, pelvis, target, pelvis_rotation, rotation)
            if np.all(np.abs(leftover) <= tolerance) or not np.all(np.isfinite(leftover)):
                break
        return target, rotation, yaw, leftover


def sole_pivot_x(
    pitch: FloatArray, sole: SoleGeometry, contact: NDArray[np.integer] | None = None
) -> FloatArray:
    """Where a pitched foot turns about: the x of that sole point, per sample [m].

    The x, in the sole frame, of the point :func:`yaw_compensated_sole_pose` keeps fixed:
    the toe edge's midpoint where the sole is pitched toe down (pitch > 0), the heel edge's
    midpoint where it is pitched toe up (pitch < 0), the sole origin where it is flat (a
    flat sole under an upright pelvis needs no yaw, so any point would do). For a foot on
    its toe or heel edge (TOE, HEEL) this is the edge it stands on. For a swinging pitched
    foot it is the edge the plan rotates it about (:mod:`cipm_core.gait.foot_motion`: the
    toe edge while the foot pitches back to flat after lift-off, the heel edge while it
    pitches toe up before touchdown), so the pivot does not jump at lift-off or touchdown
    and the edge follows its planned path. The sole origin as the swing pivot would shift
    the turned target by about the yaw times the half-length of the foot within one sample
    (0.8 / 1.1 mm at 15 / 20 degrees on the paper's slow CIPM walk).

    Args:
        pitch: Sole pitch about the world y axis, shape (N,) [rad] (+ toe down).
        sole: The sole rectangle.
        contact: ``ContactState`` per sample, shape (N,), checked against the pitch if given.

    Returns:
        Shape (N,) [m].

    Raises:
        ParameterError: A wrong shape or a non-finite pitch, a value that is not a
            ContactState, or a contact that contradicts the pitch (TOE needs a pitch > 0,
            HEEL < 0, FLAT = 0).
    """
    pitch = float_array("pitch", pitch, (None,))
    if not isinstance(sole, SoleGeometry):
        raise ParameterError(f"sole {sole!r} ({type(sole).__name__}) must be SoleGeometry")
    if contact is not None:
        state = _contact_array("contact", contact, pitch.shape[0])
        for value, wrong, needs in (
            (ContactState.TOE, pitch <= 0.0, "> 0 (toe down)"),
            (ContactState.HEEL, pitch >= 0.0, "< 0 (toe up)"),
            (ContactState.FLAT, pitch != 0.0, "0"),
        ):
            bad = np.flatnonzero((state == value) & wrong)
            if bad.size:
                raise ParameterError(
                    f"contact {value.name} at sample {int(bad[0])} with pitch "
                    f"{float(pitch[bad[0]]):.6g} rad; a {value.name} foot needs a pitch {needs}"
                )
    result: FloatArray = np.where(pitch > 0.0, sole.toe, np.where(pitch < 0.0, sole.heel, 0.0))
    return result


def foot_contact_states(
    position: FloatArray,
    velocity: FloatArray,
    pitch: FloatArray,
    pitch_rate: FloatArray,
    sole: SoleGeometry | None = None,
    tolerance: float = FOOT_AT_REST,
) -> NDArray[np.int8]:
    """Contact state of a reference foot per sample, from its pose and velocity alone.

    With :func:`support_phase_of_contacts` the one support rule of cipm for every part that
    sees only the feet (the simulator's stabiliser, the energy monitor's single/double split,
    the report, a reference chunk's phase): a foot with zero pitch is FLAT when its sole is on
    the ground and at rest; a foot pitched toe down (pitch > 0) is TOE when its toe edge is on
    the ground and at rest (it rotates about that edge), one pitched toe up is HEEL by its
    heel edge; any other foot is SWING. "On the ground and at rest" means height and speed at
    most ``tolerance``.

    Args:
        position: Sole-frame origin in the world, shape (N, 3) [m].
        velocity: Its velocity, shape (N, 3) [m/s].
        pitch: Sole pitch about the world y axis, shape (N,) [rad] (+ toe down).
        pitch_rate: Its rate, shape (N,) [rad/s].
        sole: The sole rectangle; the project's URDF's if None.
        tolerance: Largest height [m] and speed [m/s] of a supporting edge or sole.

    Returns:
        ``ContactState`` values, shape (N,) int8.

    Raises:
        ParameterError: A wrong shape or type, or a tolerance that is not a finite number >= 0.
    """
    if not real("tolerance", tolerance, "m") >= 0.0:
        raise ParameterError(f"tolerance {tolerance} must be >= 0")
    sole = default_sole_geometry() if sole is None else sole
    if not isinstance(sole, SoleGeometry):
        raise ParameterError(f"sole {sole!r} ({type(sole).__name__}) must be SoleGeometry")
    position = float_array("position", position, (None, 3), finite=False)
    n = position.shape[0]
    velocity = float_array("velocity", velocity, (n, 3), finite=False)
    pitch = float_array("pitch", pitch, (n,), finite=False)
    pitch_rate = float_array("pitch_rate", pitch_rate, (n,), finite=False)
    # The edge that can touch: the toe edge of a toe-down sole, the heel edge of a toe-up one
    # (x = 0 for a flat sole, whose whole underside is at the origin's height).
    edge = np.where(pitch > 0.0, sole.toe, np.where(pitch < 0.0, sole.heel, 0.0))
    sin, cos = np.sin(pitch), np.cos(pitch)
    # Ry(pitch) (edge, 0, 0) = (edge cos, 0, -edge sin); its velocity adds w x r, w = (0, q, 0).
    height = position[:, 2] - edge * sin
    edge_velocity = velocity + np.stack(
        [-pitch_rate * edge * sin, np.zeros(n), -pitch_rate * edge * cos], axis=1
    )
    on_ground = (height <= tolerance) & (np.linalg.norm(edge_velocity, axis=1) <= tolerance)
    state = np.full(n, int(ContactState.SWING), dtype=np.int8)
    state[on_ground & (pitch == 0.0)] = int(ContactState.FLAT)
    state[on_ground & (pitch > 0.0)] = int(ContactState.TOE)
    state[on_ground & (pitch < 0.0)] = int(ContactState.HEEL)
    return state


def support_phase_of_contacts(
    left_contact: NDArray[np.integer], right_contact: NDArray[np.integer]
) -> NDArray[np.int8]:
    """``SupportPhase`` per sample from both feet's contact states.

    Args:
        left_contact: ``ContactState`` of the left foot, shape (N,).
        right_contact: Of the right foot, shape (N,).

    Returns:
        LEFT when only the left foot touches (any of FLAT, TOE, HEEL), RIGHT when only the
        right one does, DOUBLE otherwise, shape (N,) int8. Of :func:`foot_contact_states`:
        the one support rule (so the lift-off sample, the swing foot still down and at rest,
        is double support, as is the touchdown sample; the planner's own phase differs only
        in calling the lift-off sample single support).

    Raises:
        ParameterError: A wrong shape or a value that is not a ContactState.
    """
    left = _contact_array("left_contact", left_contact, np.shape(left_contact)[0]) != (
        ContactState.SWING
    )
    right = _contact_array("right_contact", right_contact, left.shape[0]) != ContactState.SWING
    phase = np.full(left.shape[0], int(SupportPhase.DOUBLE), dtype=np.int8)
    phase[left & ~right] = int(SupportPhase.LEFT)
    phase[right & ~left] = int(SupportPhase.RIGHT)
    return phase
