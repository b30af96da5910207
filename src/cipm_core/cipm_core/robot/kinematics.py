"""Forward kinematics, whole-body COM and analytic leg inverse kinematics (no rclpy).

Everything is vectorised over N samples: a base pose is ``(N, 3)`` positions and
``(N, 3, 3)`` rotation matrices (world from link), joint angles are ``(N, 12)`` in contract
order. All dimensions come from the :class:`~cipm_core.robot.description.RobotDescription`.

The analytic leg IK (Kajita et al., "Introduction to Humanoid Robotics", sec. 2.5, without
the hip yaw this robot lacks) needs hip roll and pitch axes that intersect, a knee parallel
to the hip pitch, thigh and shank straight along the leg's -z, and ankle pitch and roll axes
that intersect; :class:`RobotKinematics` checks the URDF has that structure.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cipm_core.errors import CipmError, JointLimitError, ParameterError, UnreachableError
from cipm_core.robot.description import RobotDescription
from cipm_core.rotations import quaternion_to_matrix
from cipm_core.types import FloatArray
from cipm_core.validation import choice, float_array, real, require_finite_result

LEG_SIDES = ("l", "r")
LEG_JOINTS = ("hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
_SIDE_NAMES = {"l": "left", "r": "right"}
_X = np.array([1.0, 0.0, 0.0])
_Y = np.array([0.0, 1.0, 0.0])
_EYE = np.eye(3)
# Rounding guard for the law of cosines at full stretch: a target this far [m] beyond
# thigh + shank is taken as exactly at full reach; anything farther is unreachable.
_REACH_ROUNDING = 1e-12


def rotation_about_axis(axis: FloatArray, angle: FloatArray) -> FloatArray:
    """Rotation matrices about one fixed unit axis (Rodrigues), vectorised over angles.

    Args:
        axis: Unit axis, shape (3,).
        angle: Angles, shape (N,) [rad].

    Returns:
        Rotation matrices, shape (N, 3, 3).
    """
    c = np.cos(angle)
    s = np.sin(angle)
    out = np.zeros((angle.shape[0], 3, 3))
    for i in range(3):
        if axis[i] == 1.0:  # coordinate axis: fill the matrix directly (the common case)
            j, k = (i + 1) % 3, (i + 2) % 3
            out[:, i, i] = 1.0
            out[:, j, j] = c
            out[:, k, k] = c
            out[:, k, j] = s
            out[:, j, k] = -s
            return out
    skew = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return _EYE + s[:, None, None] * skew + (1.0 - c)[:, None, None] * (skew @ skew)


def rotation_x(angle: FloatArray) -> FloatArray:
    """Rotations about x, shape (N, 3, 3), for angles of shape (N,) [rad]."""
    return rotation_about_axis(_X, angle)


def rotation_y(angle: FloatArray) -> FloatArray:
    """Rotations about y, shape (N, 3, 3), for angles of shape (N,) [rad]."""
    return rotation_about_axis(_Y, angle)


def rotations_from_quaternions(
    quaternions_xyzw: FloatArray,
    *,
    error: type[CipmError] = ParameterError,
    norm_tolerance: float = 1e-3,
) -> FloatArray:
    """Rotation matrices of unit quaternions (x, y, z, w) (ROS order), vectorised.

    Args:
        quaternions_xyzw: Quaternions, shape (N, 4).
        error: Exception class for a bad quaternion.
        norm_tolerance: Largest accepted | |q| - 1 |; within it q is normalised first.

    Returns:
        Frame-to-world rotations, shape (N, 3, 3).

    Raises:
        CipmError: ``error``, for a wrong shape, a non-finite value or a norm off by more than
            ``norm_tolerance``.
    """
    q = float_array("quaternion", quaternions_xyzw, (None, 4), error)
    norm = np.linalg.norm(q, axis=1)
    worst = int(np.argmax(np.abs(norm - 1.0))) if q.shape[0] else 0
    if q.shape[0] and not abs(norm[worst] - 1.0) <= norm_tolerance:
        raise error(
            f"quaternion {q[worst].tolist()} has norm {norm[worst]:.6g}; a rotation needs a unit"
            f" quaternion (within {norm_tolerance})"
        )
    return quaternion_to_matrix(q / norm[:, None])


def _check_pose(
    base_position: object, joint_positions: object, base_rotation: object
) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """Validated (N, 3) base positions, (N, 12) joint angles and (N, 3, 3) rotations."""
    q = float_array("joint_positions", joint_positions, (None, 12))
    n = q.shape[0]
    base = float_array("base_position", base_position, (None, 3))
    if base.shape[0] != n:
        raise ParameterError(
            f"joint_positions {q.shape} and base_position {base.shape} must be (N, 12) and "
            "(N, 3) with the same N"
        )
    rotation = (
        None if base_rotation is None else float_array("base_rotation", base_rotation, (n, 3, 3))
    )
    return base, q, rotation


def _check_leg_targets(
    pelvis_position: object,
    sole_position: object,
    pelvis_rotation: object,
    sole_rotation: object,
) -> tuple[FloatArray, FloatArray, FloatArray | None, FloatArray | None]:
    """Validated leg IK targets: (N, 3) positions and (N, 3, 3) rotations or None."""
    pelvis = float_array("pelvis_position", pelvis_position, (None, 3))
    n = pelvis.shape[0]
    sole = float_array("sole_position", sole_position, (n, 3))
    pelvis_r = (
        None
        if pelvis_rotation is None
        else float_array("pelvis_rotation", pelvis_rotation, (n, 3, 3))
    )
    sole_r = (
        None if sole_rotation is None else float_array("sole_rotation", sole_rotation, (n, 3, 3))
    )
    return pelvis, sole, pelvis_r, sole_r


@dataclass(frozen=True)
class LinkFrames:
    """Poses of every link frame (the URDF link frames, not the inertial frames).

    Attributes:
        names: Link names, the order of the second axis.
        positions: Link-frame origins in the world, shape (N, L, 3) [m].
        rotations: World-from-link rotations, shape (N, L, 3, 3).
    """

    names: tuple[str, ...]
    positions: FloatArray
    rotations: FloatArray

    def index(self, name: str) -> int:
        """Index of link ``name`` on the second axis.

        Raises:
            ParameterError: If there is no such link.
        """
        try:
            return self.names.index(name)
        except ValueError:
            raise ParameterError(f"no link named {name!r}; links: {self.names}") from None

    def position(self, name: str) -> FloatArray:
        """Origin of link ``name`` in the world, shape (N, 3) [m]."""
        return self.positions[:, self.index(name)]

    def rotation(self, name: str) -> FloatArray:
        """World-from-link rotation of link ``name``, shape (N, 3, 3)."""
        return self.rotations[:, self.index(name)]


@dataclass(frozen=True)
class LegGeometry:
    """Dimensions of one leg, read from the URDF.

    Attributes:
        side: ``"l"`` or ``"r"``.
        hip_in_pelvis: Hip joint centre (hip roll origin) in ``base_link``, shape (3,) [m].
        thigh_length: Hip-to-knee distance [m].
        shank_length: Knee-to-ankle distance [m].
        sole_in_foot: Sole-frame origin in the foot (ankle) frame, shape (3,) [m].
        columns: Columns of the leg joints in a 12-joint array (hip roll ... ankle roll).
    """

    side: str
    hip_in_pelvis: FloatArray
    thigh_length: float
    shank_length: float
    sole_in_foot: FloatArray
    columns: tuple[int, int, int, int, int]

    @property
    def name(self) -> str:
        """``"left"`` or ``"right"``."""
        return _SIDE_NAMES[self.side]

    @property
    def reach(self) -> float:
        """Largest hip-to-ankle distance, thigh + shank [m]."""
        return self.thigh_length + self.shank_length


@dataclass(frozen=True)
class _JointStep:
    parent: int  # index of the parent link in the link order
    origin_xyz: FloatArray
    origin_rotation: FloatArray | None  # None: identity
    axis: FloatArray | None  # None: fixed joint
    column: int  # column in the 12-joint array, -1 for a fixed joint


class RobotKinematics:
    """Kinematic and mass model of the robot, built from its description.

    Args:
        description: The parsed URDF.

    Raises:
        ParameterError: If the legs do not have the structure the analytic IK needs.
    """

    def __init__(self, description: RobotDescription) -> None:
        self.description = description
        self.link_names: tuple[str, ...] = description.link_names
        index = {name: i for i, name in enumerate(self.link_names)}
        column = {name: i for i, name in enumerate(description.joint_names)}
        steps = []
        for joint in description.joints:
            rotation = None if np.allclose(joint.origin_rotation, _EYE) else joint.origin_rotation
            steps.append(
                _JointStep(
                    parent=index[joint.parent],
                    origin_xyz=joint.origin_xyz,
                    origin_rotation=rotation,
                    axis=joint.axis if joint.movable else None,
                    column=column.get(joint.name, -1),
                )
            )
        self._steps = tuple(steps)
        self.link_masses: FloatArray = np.array(
            [description.links[n].mass for n in self.link_names]
        )
        self.link_com_offsets: FloatArray = np.array(
            [description.links[n].com_offset for n in self.link_names]
        )
        self.link_inertias: FloatArray = np.array(
            [description.links[n].inertia for n in self.link_names]
        )
        self.total_mass: float = float(self.link_masses.sum())
        self.legs: dict[str, LegGeometry] = {s: self._leg(s) for s in LEG_SIDES}
        self.lower_limits: FloatArray = description.lower_limits
        self.upper_limits: FloatArray = description.upper_limits
        self.velocity_limits: FloatArray = description.velocity_limits

    def _leg(self, side: str) -> LegGeometry:
        d = self.description
        joints = [d.joint(f"{side}_{name}") for name in LEG_JOINTS]
        hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll = joints
        expected_axes = (_X, _Y, _Y, _Y, _X)
        for joint, axis in zip(joints, expected_axes, strict=True):
            if not np.allclose(joint.axis, axis) or not np.allclose(joint.origin_rotation, _EYE):
                raise ParameterError(
                    f"{joint.name}: axis {joint.axis} with origin rotation; the analytic leg IK "
                    f"needs axis {axis} and no origin rotation"
                )
        for joint in (hip_pitch, ankle_roll):
            if not np.allclose(joint.origin_xyz, 0.0):
                raise ParameterError(
                    f"{joint.name}: origin {joint.origin_xyz} m; the analytic leg IK needs "
                    "intersecting roll and pitch axes (origin 0 0 0)"
                )
        for joint in (knee, ankle_pitch):
            if not (np.allclose(joint.origin_xyz[:2], 0.0) and joint.origin_xyz[2] < 0.0):
                raise ParameterError(
                    f"{joint.name}: origin {joint.origin_xyz} m; the analytic leg IK needs "
                    "the thigh and shank along the leg's -z (origin 0 0 -length)"
                )
        foot = ankle_roll.child
        sole_joints = [j for j in d.joints if j.parent == foot and j.child == f"{side}_sole"]
        if not sole_joints or not np.allclose(sole_joints[0].origin_rotation, _EYE):
            raise ParameterError(f"{side}_sole must hang from {foot} by an unrotated fixed joint")
        columns = tuple(d.joint_names.index(j.name) for j in joints)
        return LegGeometry(
            side=side,
            hip_in_pelvis=hip_roll.origin_xyz.copy(),
            thigh_length=float(-knee.origin_xyz[2]),
            shank_length=float(-ankle_pitch.origin_xyz[2]),
            sole_in_foot=sole_joints[0].origin_xyz.copy(),
            columns=(columns[0], columns[1], columns[2], columns[3], columns[4]),
        )

    @property
    def foot_size(self) -> tuple[float, float]:
        """Length (x) and width (y) of the foot box of the left foot [m]."""
        foot = self.description.link(self.description.parent_joint("l_sole").parent)
        if foot.box_size is None:
            raise ParameterError(f"{foot.name} has no collision box to take the foot size from")
        return float(foot.box_size[0]), float(foot.box_size[1])

    # ----------------------------------------------------------------------------- FK
    def forward_kinematics(
        self,
        base_position: FloatArray,
        joint_positions: FloatArray,
        base_rotation: FloatArray | None = None,
    ) -> LinkFrames:
        """Poses of all link frames.

        Args:
            base_position: ``base_link`` origin in the world, shape (N, 3) [m].
            joint_positions: Joint angles in contract order, shape (N, 12) [rad].
            base_rotation: World-from-``base_link`` rotations, shape (N, 3, 3); upright
                (identity) if None.

        Returns:
            Every link frame, in the order of :attr:`link_names`.

        Raises:
            ParameterError: A wrong shape (expected vs got), a non-numeric or non-finite
                value, or poses that overflow.
        """
        base_position, q, base_rotation = _check_pose(base_position, joint_positions,
                                                      base_rotation)
        positions, rotations = self._link_major_frames(base_position, q, base_rotation)
        require_finite_result("forward kinematics", positions, rotations, error=ParameterError)
        return LinkFrames(
            self.link_names, np.moveaxis(positions, 0, 1), np.moveaxis(rotations, 0, 1)
        )

    def _link_major_frames(
        self, base_position: FloatArray, q: FloatArray, base_rotation: FloatArray | None
    ) -> tuple[FloatArray, FloatArray]:
        """FK into link-major arrays (L, N, 3) and (L, N, 3, 3), no checks."""
        count = len(self.link_names)
        n = q.shape[0]
        # Link-major: each link's (N, 3, 3) block is contiguous for the batched matmuls.
        positions = np.empty((count, n, 3))
        rotations = np.empty((count, n, 3, 3))
        positions[0] = base_position
        rotations[0] = _EYE if base_rotation is None else base_rotation
        for i, step in enumerate(self._steps, start=1):
            parent_rotation = rotations[step.parent]
            positions[i] = positions[step.parent] + parent_rotation @ step.origin_xyz
            rotation = parent_rotation
            if step.origin_rotation is not None:
                rotation = rotation @ step.origin_rotation
            if step.axis is not None:
                rotation = rotation @ rotation_about_axis(step.axis, q[:, step.column])
            rotations[i] = rotation
        return positions, rotations

    def joint_transforms(self, joint_positions: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Parent-from-child transform of every joint: the steps :meth:`forward_kinematics` chains.

        Joint ``j`` of ``description.joints`` (fixed ones included, parents before children)
        places its child link in its parent link: the child-frame origin is the joint origin,
        and the child frame is the origin rotation followed by the rotation about the joint
        axis by the joint angle. Chaining these from ``base_link`` gives the link frames of
        :meth:`forward_kinematics` (to rounding).

        Args:
            joint_positions: Joint angles in contract order, shape (N, 12) [rad].

        Returns:
            Child-frame origins in the parent frames, shape (N, J, 3) [m], and
            parent-from-child rotations, shape (N, J, 3, 3), for the J joints.

        Raises:
            ParameterError: A wrong shape (expected vs got), a non-numeric or non-finite
                value.
        """
        q = float_array("joint_positions", joint_positions, (None, 12))
        n = q.shape[0]
        translations = np.empty((n, len(self._steps), 3))
        rotations = np.empty((n, len(self._steps), 3, 3))
        for j, step in enumerate(self._steps):
            translations[:, j] = step.origin_xyz
            rotation: FloatArray = _EYE if step.origin_rotation is None else step.origin_rotation
            if step.axis is not None:
                rotation = rotation @ rotation_about_axis(step.axis, q[:, step.column])
            rotations[:, j] = rotation
        return translations, rotations

    def center_of_mass_of(
        self,
        base_position: FloatArray,
        joint_positions: FloatArray,
        base_rotation: FloatArray | None = None,
    ) -> FloatArray:
        """Whole-body COM straight from a base pose and joint angles, shape (N, 3) [m].

        Same as ``center_of_mass(forward_kinematics(...))``, without building the frames.

        Raises:
            ParameterError: As :meth:`forward_kinematics`.
        """
        base, q, rotation = _check_pose(base_position, joint_positions, base_rotation)
        positions, rotations = self._link_major_frames(base, q, rotation)
        coms = positions + (rotations @ self.link_com_offsets[:, None, :, None])[..., 0]
        com: FloatArray = np.tensordot(self.link_masses, coms, axes=((0,), (0,))) / self.total_mass
        require_finite_result("the centre of mass", com, error=ParameterError)
        return com

    def link_com_positions(self, frames: LinkFrames) -> FloatArray:
        """COM of every link in the world, shape (N, L, 3) [m]."""
        offsets = self.link_com_offsets[None, :, :, None]
        return frames.positions + (frames.rotations @ offsets)[..., 0]

    def center_of_mass(self, frames: LinkFrames) -> FloatArray:
        """Whole-body COM in the world, shape (N, 3) [m]."""
        coms = self.link_com_positions(frames)
        return np.tensordot(coms, self.link_masses, axes=((1,), (0,))) / self.total_mass

    # ----------------------------------------------------------------------------- IK
    def leg_ik(
        self,
        side: str,
        pelvis_position: FloatArray,
        sole_position: FloatArray,
        pelvis_rotation: FloatArray | None = None,
        sole_rotation: FloatArray | None = None,
        *,
        time: FloatArray | None = None,
        yaw_tolerance: float = 1e-9,
    ) -> FloatArray:
        """Analytic IK of one 5-DOF leg.

        The leg has no hip yaw joint, so it can only realise sole orientations without a yaw
        relative to the pelvis. A pelvis tilted in both roll and pitch over a flat foot asks
        for a small hip yaw (of the order roll x pitch). The angles returned leave that yaw
        out: the sole ends up turned by about it, and off its target position by about the
        yaw times the horizontal hip-to-ankle offset. ``yaw_tolerance`` is the leftover yaw
        the caller accepts; a larger one makes the target unreachable.

        Args:
            side: ``"l"`` or ``"r"``.
            pelvis_position: ``base_link`` origin in the world, shape (N, 3) [m].
            sole_position: Target sole-frame origin in the world, shape (N, 3) [m].
            pelvis_rotation: World-from-pelvis rotations (N, 3, 3); upright if None.
            sole_rotation: World-from-sole rotations (N, 3, 3); flat with zero yaw if None.
            time: Sample times (N,) [s], only used to name the sample in errors.
            yaw_tolerance: Largest accepted leftover sole yaw about the sole's z axis [rad],
                >= 0; the default only absorbs rounding.

        Returns:
            Angles hip roll, hip pitch, knee, ankle pitch, ankle roll, shape (N, 5) [rad].

        Raises:
            UnreachableError: If a target is beyond full reach, or needs a hip yaw larger
                than ``yaw_tolerance``.
            ParameterError: If ``side`` is not ``"l"`` or ``"r"``, ``yaw_tolerance`` is
                negative or not finite, or a target has the wrong shape (expected vs got) or
                is not finite.
        """
        choice("side", side, LEG_SIDES)
        if not real("yaw_tolerance", yaw_tolerance, "rad") >= 0.0:
            raise ParameterError(f"yaw_tolerance {yaw_tolerance} rad must be finite and >= 0")
        pelvis_position, sole_position, pelvis_rotation, sole_rotation = _check_leg_targets(
            pelvis_position, sole_position, pelvis_rotation, sole_rotation
        )
        if time is not None:
            time = float_array("time", time, (pelvis_position.shape[0],))
        angles, excess, yaw = self._leg_ik(
            side, pelvis_position, sole_position, pelvis_rotation, sole_rotation
        )
        leg = self.legs[side]
        if not np.all(np.isfinite(excess)):
            worst = int(np.argmin(np.isfinite(excess)))
            raise UnreachableError(
                f"{leg.name} leg: the hip-to-ankle distance at {_sample_name(worst, time)} is "
                f"not finite (a target too far away); full reach is {leg.reach:.5f} m"
            )
        worst = int(np.argmax(excess))
        if excess[worst] > _REACH_ROUNDING:
            when = _sample_name(worst, time)
            raise UnreachableError(
                f"{leg.name} leg: ankle target {excess[worst] * 1e3:.3f} mm beyond full reach at "
                f"{when}: hip-to-ankle distance {(leg.reach + excess[worst]):.5f} m exceeds "
                f"thigh + shank = {leg.reach:.5f} m (pelvis too high or foot too far)"
            )
        worst = int(np.argmax(np.abs(yaw)))
        if abs(yaw[worst]) > yaw_tolerance:
            raise UnreachableError(
                f"{leg.name} leg: the pelvis and foot orientations at {_sample_name(worst, time)} "
                f"need a hip yaw of {yaw[worst]:.3g} rad; this robot has no hip yaw joint"
                f" (accepted leftover yaw {yaw_tolerance:.3g} rad)"
            )
        require_finite_result(f"{leg.name} leg IK", angles, error=UnreachableError)
        return angles

    def leg_ik_in_pelvis(
        self,
        side: str,
        sole_position: Sequence[float],
        sole_rotation: FloatArray,
        *,
        yaw_tolerance: float = 1e-9,
    ) -> tuple[float, float, float, float, float]:
        """:meth:`leg_ik` of one sample whose pelvis is upright at the origin, in plain floats.

        The per-step form (the simulator's stabiliser re-solves one leg on every physics
        step): the result is bit for bit that of ``leg_ik(side, np.zeros((1, 3)),
        [sole_position], None, [sole_rotation], yaw_tolerance=...)[0]``, because every
        operation is the vectorised path's own, in its order, on one sample: the roundings
        of numpy's transcendental functions (its SIMD implementations differ from the
        ``math`` module's in the last bit) come from numpy called on floats, the two
        products with a rotation matrix from numpy's ``@`` on (3, 3) arrays (BLAS, which
        fuses multiply-adds), the sums numpy reduces from the same sums of floats. What
        it leaves out is the array validation and the per-call cost of numpy on arrays of
        one sample (about 10x less time).

        Args:
            side: ``"l"`` or ``"r"``.
            sole_position: Target sole-frame origin in the pelvis frame, 3 floats [m].
            sole_rotation: Pelvis-from-sole rotation, shape (3, 3), float64.
            yaw_tolerance: Largest accepted leftover sole yaw about the sole's z axis [rad],
                >= 0.

        Returns:
            Angles hip roll, hip pitch, knee, ankle pitch, ankle roll [rad].

        Raises:
            UnreachableError: As :meth:`leg_ik`: beyond full reach, a hip yaw larger than
                ``yaw_tolerance``, or a result that is not finite.
            ParameterError: ``side`` is not ``"l"`` or ``"r"``, ``yaw_tolerance`` is
                negative or not finite, or ``sole_rotation`` is not a (3, 3) array.
        """
        leg = self.legs.get(side)
        if leg is None:
            choice("side", side, LEG_SIDES)
            raise AssertionError("unreachable")  # choice raised
        if not (math.isfinite(yaw_tolerance) and yaw_tolerance >= 0.0):
            raise ParameterError(f"yaw_tolerance {yaw_tolerance} rad must be finite and >= 0")
        if not (isinstance(sole_rotation, np.ndarray) and sole_rotation.shape == (3, 3)):
            raise ParameterError(
                f"sole_rotation must be a (3, 3) array; got {np.shape(sole_rotation)}"
            )
        a, b = leg.thigh_length, leg.shank_length
        hx, hy, hz = (0.0 + h for h in leg.hip_in_pelvis.tolist())  # pelvis at the origin
        px, py, pz = (float(v) for v in sole_position)
        mx, my, mz = (sole_rotation @ leg.sole_in_foot).tolist()
        dx, dy, dz = hx - (px - mx), hy - (py - my), hz - (pz - mz)  # hip - ankle
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = sole_rotation.tolist()
        # r = sole_rotation^T (hip - ankle): numpy's einsum sums the three products in order.
        rx = r00 * dx + r10 * dy + r20 * dz
        ry = r01 * dx + r11 * dy + r21 * dz
        rz = r02 * dx + r12 * dy + r22 * dz
        # |r|^2: numpy's einsum reduction adds the x and z terms first.
        c = math.sqrt((rx * rx + rz * rz) + ry * ry)
        excess = c - (a + b)
        cos_knee = min(max((c * c - a * a - b * b) / (2.0 * a * b), -1.0), 1.0)
        knee = float(np.arccos(cos_knee))
        ankle_pitch_offset = float(
            np.arcsin(min(max(a * float(np.sin(knee)) / c, -1.0), 1.0))
        )
        ankle_roll = float(np.arctan2(ry, rz))
        if ankle_roll > np.pi / 2:
            ankle_roll = ankle_roll - np.pi
        if ankle_roll < -np.pi / 2:
            ankle_roll = ankle_roll + np.pi
        sign_z = 1.0 if rz > 0.0 else -1.0 if rz < 0.0 else rz  # np.sign (0 and NaN kept)
        ankle_pitch = (
            -float(np.arctan2(rx, sign_z * float(np.hypot(ry, rz)))) - ankle_pitch_offset
        )
        # rest = sole Rx(-ankle_roll) Ry(-ankle_pitch - knee), as rotation_x / rotation_y
        # build the two matrices.
        angle = -ankle_roll
        cx, sx = float(np.cos(angle)), float(np.sin(angle))
        angle = -ankle_pitch - knee
        cy, sy = float(np.cos(angle)), float(np.sin(angle))
        rest = sole_rotation @ (
            np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
            @ np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
        )
        (_, t01, _), (_, t11, _), (t20, t21, t22) = rest.tolist()
        yaw = float(np.arctan2(-t01, t11))
        hip_roll = float(
            np.arctan2(t21, t11 * float(np.cos(yaw)) - t01 * float(np.sin(yaw)))
        )
        hip_pitch = float(np.arctan2(-t20, t22))
        if not math.isfinite(excess):
            raise UnreachableError(
                f"{leg.name} leg: the hip-to-ankle distance at sample 0 is not finite (a"
                f" target too far away); full reach is {leg.reach:.5f} m"
            )
        if excess > _REACH_ROUNDING:
            raise UnreachableError(
                f"{leg.name} leg: ankle target {excess * 1e3:.3f} mm beyond full reach at"
                f" sample 0: hip-to-ankle distance {(leg.reach + excess):.5f} m exceeds"
                f" thigh + shank = {leg.reach:.5f} m (pelvis too high or foot too far)"
            )
        if abs(yaw) > yaw_tolerance:
            raise UnreachableError(
                f"{leg.name} leg: the pelvis and foot orientations at sample 0 need a hip yaw"
                f" of {yaw:.3g} rad; this robot has no hip yaw joint (accepted leftover yaw"
                f" {yaw_tolerance:.3g} rad)"
            )
        angles = (hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll)
        if not all(math.isfinite(v) for v in angles):
            raise UnreachableError(f"{leg.name} leg IK gave a non-finite result {angles}")
        return angles

    def _leg_ik(
        self,
        side: str,
        pelvis_position: FloatArray,
        sole_position: FloatArray,
        pelvis_rotation: FloatArray | None,
        sole_rotation: FloatArray | None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Leg IK that never raises; returns (angles (N, 5), reach excess (N,), yaw (N,)).

        A target beyond reach gets the straight-knee solution pointing at it and a positive
        excess [m]; callers must check it.
        """
        leg = self.legs[side]
        a, b = leg.thigh_length, leg.shank_length
        if pelvis_rotation is None:
            hip = pelvis_position + leg.hip_in_pelvis
        else:
            hip = pelvis_position + pelvis_rotation @ leg.hip_in_pelvis
        if sole_rotation is None:
            ankle = sole_position - leg.sole_in_foot
            r = hip - ankle  # hip seen from the ankle, in the foot frame
        else:
            ankle = sole_position - sole_rotation @ leg.sole_in_foot
            r = np.einsum("nji,nj->ni", sole_rotation, hip - ankle)
        c = np.sqrt(np.einsum("ni,ni->n", r, r))
        excess = c - (a + b)
        cos_knee = np.clip((c * c - a * a - b * b) / (2.0 * a * b), -1.0, 1.0)
        knee = np.arccos(cos_knee)
        ankle_pitch_offset = np.arcsin(np.clip(a * np.sin(knee) / c, -1.0, 1.0))
        ankle_roll = np.arctan2(r[:, 1], r[:, 2])
        ankle_roll = np.where(ankle_roll > np.pi / 2, ankle_roll - np.pi, ankle_roll)
        ankle_roll = np.where(ankle_roll < -np.pi / 2, ankle_roll + np.pi, ankle_roll)
        ankle_pitch = (
            -np.arctan2(r[:, 0], np.sign(r[:, 2]) * np.hypot(r[:, 1], r[:, 2]))
            - ankle_pitch_offset
        )
        # Hip rotation Rx(hip_roll) Ry(hip_pitch) = pelvis^T sole Rx(-roll) Ry(-pitch - knee).
        rest = rotation_x(-ankle_roll) @ rotation_y(-ankle_pitch - knee)
        if sole_rotation is not None:
            rest = sole_rotation @ rest
        if pelvis_rotation is not None:
            rest = np.swapaxes(pelvis_rotation, 1, 2) @ rest
        yaw = np.arctan2(-rest[:, 0, 1], rest[:, 1, 1])
        hip_roll = np.arctan2(
            rest[:, 2, 1], rest[:, 1, 1] * np.cos(yaw) - rest[:, 0, 1] * np.sin(yaw)
        )
        hip_pitch = np.arctan2(-rest[:, 2, 0], rest[:, 2, 2])
        angles = np.stack((hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll), axis=1)
        return angles, excess, yaw

    def solve_ik(
        self,
        pelvis_position: FloatArray,
        left_sole_position: FloatArray,
        right_sole_position: FloatArray,
        *,
        pelvis_rotation: FloatArray | None = None,
        trunk_pitch: FloatArray | None = None,
        trunk_roll: FloatArray | None = None,
        time: FloatArray | None = None,
    ) -> FloatArray:
        """Joint angles for a pelvis pose, two flat feet and a trunk attitude.

        Args:
            pelvis_position: ``base_link`` origin in the world, shape (N, 3) [m].
            left_sole_position: Left sole-frame origin, shape (N, 3) [m]; foot flat, no yaw.
            right_sole_position: Right sole-frame origin, shape (N, 3) [m]; foot flat, no yaw.
            pelvis_rotation: World-from-pelvis rotations (N, 3, 3); upright if None.
            trunk_pitch: Waist pitch (torso relative to the pelvis), shape (N,) [rad]; zero
                (trunk upright on an upright pelvis) if None.
            trunk_roll: Waist roll, shape (N,) [rad]; zero if None.
            time: Sample times (N,) [s], only used to name the sample in errors.

        Returns:
            Joint angles in contract order, shape (N, 12) [rad].

        Raises:
            UnreachableError: If a foot target is out of its leg's reach.
            ParameterError: A wrong shape (expected vs got) or a non-finite value.
        """
        pelvis_position = float_array("pelvis_position", pelvis_position, (None, 3))
        n = pelvis_position.shape[0]
        left_sole_position = float_array("left_sole_position", left_sole_position, (n, 3))
        right_sole_position = float_array("right_sole_position", right_sole_position, (n, 3))
        if pelvis_rotation is not None:
            pelvis_rotation = float_array("pelvis_rotation", pelvis_rotation, (n, 3, 3))
        if trunk_pitch is not None:
            trunk_pitch = float_array("trunk_pitch", trunk_pitch, (n,))
        if trunk_roll is not None:
            trunk_roll = float_array("trunk_roll", trunk_roll, (n,))
        q = np.zeros((n, 12))
        for side, sole in (("l", left_sole_position), ("r", right_sole_position)):
            q[:, self.legs[side].columns] = self.leg_ik(
                side, pelvis_position, sole, pelvis_rotation, time=time
            )
        if trunk_pitch is not None:
            q[:, self.description.joint_names.index("waist_pitch")] = trunk_pitch
        if trunk_roll is not None:
            q[:, self.description.joint_names.index("waist_roll")] = trunk_roll
        return q

    def check_joint_limits(
        self,
        joint_positions: FloatArray,
        joint_velocities: FloatArray | None = None,
        *,
        time: FloatArray | None = None,
    ) -> None:
        """Raise if any angle (or velocity) leaves the URDF limits.

        Args:
            joint_positions: Angles in contract order, shape (N, 12) [rad].
            joint_velocities: Velocities, shape (N, 12) [rad/s]; not checked if None.
            time: Sample times (N,) [s], only used to name the sample in errors.

        Raises:
            JointLimitError: Naming the first joint out of its limit, the value and the limit.
            ParameterError: A wrong shape (expected vs got) or a non-finite value.
        """
        joint_positions = float_array("joint_positions", joint_positions, (None, 12))
        if joint_velocities is not None:
            joint_velocities = float_array(
                "joint_velocities", joint_velocities, joint_positions.shape
            )
        names = self.description.joint_names
        below = joint_positions < self.lower_limits
        above = joint_positions > self.upper_limits
        for mask, limits, word in (
            (below, self.lower_limits, "below its lower"),
            (above, self.upper_limits, "above its upper"),
        ):
            if mask.any():
                k, j = np.argwhere(mask)[0]
                raise JointLimitError(
                    f"{names[j]} = {joint_positions[k, j]:.4f} rad at {_sample_name(int(k), time)}"
                    f" is {word} limit {limits[j]:.4f} rad"
                )
        if joint_velocities is not None:
            over = np.abs(joint_velocities) > self.velocity_limits
            if over.any():
                k, j = np.argwhere(over)[0]
                raise JointLimitError(
                    f"{names[j]} velocity {joint_velocities[k, j]:.3f} rad/s at "
                    f"{_sample_name(int(k), time)} exceeds its limit {self.velocity_limits[j]:.3f}"
                    " rad/s"
                )


def _sample_name(k: int, time: FloatArray | None) -> str:
    return f"sample {k}" if time is None else f"sample {k} (t = {float(time[k]):.4f} s)"
