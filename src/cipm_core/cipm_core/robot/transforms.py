"""The robot's transform tree, as /tf and /tf_static carry it (no rclpy).

What robot_state_publisher computes from a URDF and joint angles, from the project's own
kinematics: one parent-to-child transform per URDF joint (frame names = URDF link names), the
fixed joints once (``/tf_static``), the movable ones per joint-state sample (``/tf``), plus the
base pose ``odom -> base_link``. The joint transforms are
:meth:`cipm_core.robot.kinematics.RobotKinematics.joint_transforms`, the steps its forward
kinematics chains, so chaining the transforms here from ``odom`` gives the link frames of
:meth:`~cipm_core.robot.kinematics.RobotKinematics.forward_kinematics`.

:class:`StampDecimator` is the publishing-rate rule, on message stamps (sim time), never on the
wall clock: the first sample of each period ``[k P, (k + 1) P)`` is published.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cipm_core.errors import ParameterError
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.rotations import canonical_quaternion, quaternion_from_matrix, quaternion_to_matrix
from cipm_core.types import FloatArray
from cipm_core.validation import float_array, real

ODOM_FRAME = "odom"
# A base orientation whose quaternion norm is this far from 1 is refused, not normalised: it
# is not a rotation that lost some precision but a malformed message.
QUATERNION_NORM_TOLERANCE = 1e-3
NANOSECONDS_PER_SECOND = 1_000_000_000


@dataclass(frozen=True)
class FrameTransform:
    """One parent-to-child transform: geometry_msgs/TransformStamped without the stamp.

    Attributes:
        parent_frame: Frame the transform is expressed in (``header.frame_id``).
        child_frame: Frame it places (``child_frame_id``).
        translation: Child-frame origin in the parent frame, (x, y, z) [m].
        rotation_xyzw: Parent-from-child rotation as a unit quaternion (x, y, z, w), w >= 0.
    """

    parent_frame: str
    child_frame: str
    translation: tuple[float, float, float]
    rotation_xyzw: tuple[float, float, float, float]


def _transform(parent: str, child: str, xyz: FloatArray, xyzw: FloatArray) -> FrameTransform:
    x, y, z = (float(v) for v in xyz)
    qx, qy, qz, qw = (float(v) for v in xyzw)
    return FrameTransform(parent, child, (x, y, z), (qx, qy, qz, qw))


class RobotTransforms:
    """The transform tree of the robot: ``odom -> base_link -> ...`` every URDF link.

    Args:
        kinematics: The robot model (its URDF).
        odom_frame: Name of the world frame the base pose is given in.

    Raises:
        ParameterError: If ``odom_frame`` is empty or names a link of the robot.
    """

    def __init__(self, kinematics: RobotKinematics, odom_frame: str = ODOM_FRAME) -> None:
        description = kinematics.description
        if not odom_frame or odom_frame in description.links:
            raise ParameterError(
                f"odom_frame {odom_frame!r} must be a non-empty name that is not a robot link"
            )
        self.kinematics = kinematics
        self.odom_frame = odom_frame
        self.base_frame: str = description.root_link
        joints = description.joints
        self._moving = tuple(j for j, joint in enumerate(joints) if joint.movable)
        self._fixed = tuple(j for j, joint in enumerate(joints) if not joint.movable)
        self._edges = tuple((joint.parent, joint.child) for joint in joints)
        translations, rotations = kinematics.joint_transforms(np.zeros((1, 12)))
        quaternions = canonical_quaternion(quaternion_from_matrix(rotations[0]))
        self.static_transforms: tuple[FrameTransform, ...] = tuple(
            _transform(*self._edges[j], translations[0, j], quaternions[j]) for j in self._fixed
        )
        """The fixed joints' transforms, for /tf_static (they never change)."""

    @property
    def frames(self) -> tuple[str, ...]:
        """Every frame of the tree: ``odom`` and each URDF link (parents before children)."""
        return (self.odom_frame, *self.kinematics.link_names)

    @property
    def moving_child_frames(self) -> tuple[str, ...]:
        """Child frames of the movable joints, in the order of :meth:`joint_transforms`."""
        return tuple(self._edges[j][1] for j in self._moving)

    @property
    def static_child_frames(self) -> tuple[str, ...]:
        """Child frames of the fixed joints, in the order of :attr:`static_transforms`."""
        return tuple(t.child_frame for t in self.static_transforms)

    def joint_transforms(self, joint_positions: object) -> tuple[FrameTransform, ...]:
        """Transforms of the movable joints at one set of joint angles (/tf, per sample).

        Args:
            joint_positions: Joint angles in contract order, shape (12,) [rad].

        Returns:
            One transform per movable joint, parent link to child link.

        Raises:
            ParameterError: If the angles are not 12 finite numbers.
        """
        q = float_array("joint_positions", joint_positions, (12,))
        translations, rotations = self.kinematics.joint_transforms(q[None, :])
        moving = list(self._moving)
        quaternions = canonical_quaternion(quaternion_from_matrix(rotations[0, moving]))
        return tuple(
            _transform(*self._edges[j], translations[0, j], quaternions[k])
            for k, j in enumerate(moving)
        )

    def base_transform(
        self, base_position: object, base_orientation_xyzw: object
    ) -> FrameTransform:
        """``odom -> base_link`` from the base pose (nav_msgs/Odometry's pose).

        Args:
            base_position: ``base_link`` origin in ``odom``, shape (3,) [m].
            base_orientation_xyzw: Odom-from-base rotation as a quaternion (x, y, z, w),
                shape (4,), of norm 1 within :data:`QUATERNION_NORM_TOLERANCE`
                (normalised here).

        Returns:
            The transform, its quaternion normalised with w >= 0.

        Raises:
            ParameterError: If the position is not 3 finite numbers or the quaternion is not
                4 finite numbers of unit norm.
        """
        position = float_array("base_position", base_position, (3,))
        q = float_array("base_orientation_xyzw", base_orientation_xyzw, (4,))
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            raise ParameterError(
                f"base_orientation_xyzw {q.tolist()} has norm {norm:.6g}; a unit quaternion"
                f" (norm 1 within {QUATERNION_NORM_TOLERANCE}) is required"
            )
        return _transform(
            self.odom_frame, self.base_frame, position, canonical_quaternion(q / norm)
        )


def compose_to_frames(
    transforms: tuple[FrameTransform, ...] | list[FrameTransform], root: str
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Chain parent-to-child transforms from ``root``: every reachable frame's pose in it.

    The inverse of what a tf2 buffer does with the transforms: used to check the tree
    against the forward kinematics, and to read a received /tf back as link poses.

    Args:
        transforms: Transforms of a tree (each child once).
        root: The frame the poses are expressed in.

    Returns:
        Frame -> (origin in ``root``, shape (3,) [m]; root-from-frame rotation, (3, 3)), for
        ``root`` and every frame reachable from it.

    Raises:
        ParameterError: If a frame is the child of two transforms.
    """
    children: dict[str, list[FrameTransform]] = {}
    seen: set[str] = set()
    for t in transforms:
        if t.child_frame in seen:
            raise ParameterError(f"frame {t.child_frame!r} is the child of two transforms")
        seen.add(t.child_frame)
        children.setdefault(t.parent_frame, []).append(t)
    poses: dict[str, tuple[FloatArray, FloatArray]] = {root: (np.zeros(3), np.eye(3))}
    stack = [root]
    while stack:
        parent = stack.pop()
        origin, rotation = poses[parent]
        for t in children.get(parent, []):
            poses[t.child_frame] = (
                origin + rotation @ np.array(t.translation),
                rotation @ quaternion_to_matrix(np.array(t.rotation_xyzw)),
            )
            stack.append(t.child_frame)
    return poses


class StampDecimator:
    """Publishing-rate rule on message stamps: the first sample of every period is due.

    Time is cut into periods ``[k P, (k + 1) P)`` of ``P = 1 / frequency`` (integer
    nanoseconds, so stamps on a physics grid decimate exactly); a sample is due when it is the
    first one taken in its period. A stamp in an earlier period than the last taken one (the
    simulation started again) starts over: it is due. Only stamps count, never the wall clock.

    Args:
        frequency: Publishing frequency [Hz], finite and > 0.

    Raises:
        ParameterError: If ``frequency`` is not finite and > 0.
    """

    def __init__(self, frequency: float) -> None:
        self._period_ns = self._period(frequency)
        self._last_period: int | None = None

    @staticmethod
    def _period(frequency: float) -> int:
        value = real("publish_frequency", frequency, "Hz")
        if not value > 0.0:
            raise ParameterError(f"publish_frequency {frequency} Hz must be > 0")
        return max(1, round(NANOSECONDS_PER_SECOND / value))

    @property
    def period_ns(self) -> int:
        """The period [ns]."""
        return self._period_ns

    def set_frequency(self, frequency: float) -> None:
        """Change the frequency [Hz]; the next sample is due.

        Raises:
            ParameterError: If ``frequency`` is not finite and > 0.
        """
        self._period_ns = self._period(frequency)
        self._last_period = None

    def due(self, stamp_ns: int) -> bool:
        """Whether the sample stamped ``stamp_ns`` [ns] is to be published (changes nothing).

        A sample is due when no sample of its period was taken yet, or when its period lies
        before the last taken one (time went back: a new simulation).
        """
        return stamp_ns // self._period_ns != self._last_period

    def take(self, stamp_ns: int) -> None:
        """Note that the sample stamped ``stamp_ns`` [ns] was published.

        Separate from :meth:`due` so that a due sample that turns out malformed leaves its
        period open for the next one.
        """
        self._last_period = stamp_ns // self._period_ns

    def offer(self, stamp_ns: int) -> bool:
        """:meth:`due`, and :meth:`take` if it is; returns whether it was due."""
        if not self.due(stamp_ns):
            return False
        self.take(stamp_ns)
        return True


def stamp_nanoseconds(sec: int, nanosec: int) -> int:
    """A builtin_interfaces/Time stamp as integer nanoseconds (no rounding)."""
    return int(sec) * NANOSECONDS_PER_SECOND + int(nanosec)


__all__ = [
    "ODOM_FRAME",
    "QUATERNION_NORM_TOLERANCE",
    "FrameTransform",
    "RobotTransforms",
    "StampDecimator",
    "compose_to_frames",
    "stamp_nanoseconds",
]
