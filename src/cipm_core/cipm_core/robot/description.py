"""The robot description read from the project's URDF: the one source of truth.

Link lengths, joint axes, limits, masses and inertias used anywhere in cipm come from
:func:`load_robot_description`, which parses ``cipm_core/robot/urdf/cipm_biped.urdf`` (the
file the simulator loads). Nothing here hard-codes a dimension of the robot; only the joint
*names* and their order are fixed, by docs/contract.md.
"""

from __future__ import annotations

import importlib.resources
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import MappingProxyType

import numpy as np

from cipm_core.errors import ParameterError
from cipm_core.types import FloatArray

JOINT_NAMES: tuple[str, ...] = (
    "waist_pitch",
    "waist_roll",
    "l_hip_roll",
    "l_hip_pitch",
    "l_knee",
    "l_ankle_pitch",
    "l_ankle_roll",
    "r_hip_roll",
    "r_hip_pitch",
    "r_knee",
    "r_ankle_pitch",
    "r_ankle_roll",
)
"""The 12 actuated joints, in the order of every joint array and JointState (contract)."""

URDF_FILE_NAME = "cipm_biped.urdf"
_PACKAGE = "cipm_core"


def default_urdf_path() -> Path:
    """Locate the project's URDF.

    Looks first next to this module (package data: an editable install, a wheel or a colcon
    install all ship ``cipm_core/robot/urdf/cipm_biped.urdf``), then in the ament share
    directory ``share/cipm_core/urdf`` of every prefix in ``AMENT_PREFIX_PATH``.

    Returns:
        Absolute path of ``cipm_biped.urdf``.

    Raises:
        ParameterError: If the file is in none of these places.
    """
    resource = importlib.resources.files("cipm_core.robot").joinpath("urdf", URDF_FILE_NAME)
    candidate = Path(str(resource))
    if candidate.is_file():
        return candidate.resolve()
    searched = [str(candidate)]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if not prefix:
            continue
        shared = Path(prefix) / "share" / _PACKAGE / "urdf" / URDF_FILE_NAME
        searched.append(str(shared))
        if shared.is_file():
            return shared.resolve()
    raise ParameterError(f"{URDF_FILE_NAME} not found; searched: {', '.join(searched)}")


def rotation_from_rpy(rpy: FloatArray) -> FloatArray:
    """Rotation matrix of URDF roll-pitch-yaw angles (fixed axes x, then y, then z).

    Args:
        rpy: Roll, pitch, yaw, shape (3,) [rad].

    Returns:
        ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``, shape (3, 3).
    """
    cr, sr = math.cos(rpy[0]), math.sin(rpy[0])
    cp, sp = math.cos(rpy[1]), math.sin(rpy[1])
    cy, sy = math.cos(rpy[2]), math.sin(rpy[2])
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True)
class LinkDescription:
    """Mass properties and shape of one link.

    Attributes:
        name: URDF link name.
        mass: Link mass [kg].
        com_offset: COM in the link frame, shape (3,) [m].
        inertia: Inertia tensor about the COM, expressed in the link frame, shape (3, 3)
            [kg·m^2].
        box_size: Size of the link's first collision box, shape (3,) [m], or None if the
            link has no box collision.
        box_origin: Centre of that box in the link frame, shape (3,) [m], or None.
    """

    name: str
    mass: float
    com_offset: FloatArray
    inertia: FloatArray
    box_size: FloatArray | None = None
    box_origin: FloatArray | None = None


@dataclass(frozen=True)
class JointDescription:
    """One URDF joint.

    Attributes:
        name: URDF joint name.
        joint_type: ``"revolute"``, ``"fixed"``, ... as in the URDF.
        parent: Parent link name.
        child: Child link name.
        origin_xyz: Child-frame origin in the parent frame at zero angle, shape (3,) [m].
        origin_rotation: Child-frame orientation in the parent frame at zero angle,
            shape (3, 3).
        axis: Unit joint axis in the child frame, shape (3,).
        lower: Lower position limit [rad] (-inf for a fixed joint).
        upper: Upper position limit [rad] (+inf for a fixed joint).
        effort: Effort limit [N·m].
        velocity: Velocity limit [rad/s].
        damping: Viscous damping [N·m·s/rad].
        friction: Coulomb friction [N·m].
    """

    name: str
    joint_type: str
    parent: str
    child: str
    origin_xyz: FloatArray
    origin_rotation: FloatArray
    axis: FloatArray
    lower: float = -math.inf
    upper: float = math.inf
    effort: float = 0.0
    velocity: float = 0.0
    damping: float = 0.0
    friction: float = 0.0

    @property
    def movable(self) -> bool:
        """True for a joint with one degree of freedom (revolute or continuous)."""
        return self.joint_type in ("revolute", "continuous")


@dataclass(frozen=True)
class RobotDescription:
    """The robot as read from its URDF.

    Attributes:
        name: URDF robot name.
        urdf_text: The URDF source the description was parsed from.
        root_link: Name of the root link (``base_link``).
        links: Link descriptions by name (read-only mapping).
        joints: Every joint, fixed ones included, parents before children (depth first,
            children in URDF order).
        joint_names: The actuated joints in contract order (:data:`JOINT_NAMES`).
    """

    name: str
    urdf_text: str
    root_link: str
    links: Mapping[str, LinkDescription]
    joints: tuple[JointDescription, ...]
    joint_names: tuple[str, ...]

    def joint(self, name: str) -> JointDescription:
        """Return the joint called ``name``.

        Raises:
            ParameterError: If there is no such joint.
        """
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise ParameterError(f"no joint named {name!r}; joints: {[j.name for j in self.joints]}")

    def link(self, name: str) -> LinkDescription:
        """Return the link called ``name``.

        Raises:
            ParameterError: If there is no such link.
        """
        try:
            return self.links[name]
        except KeyError:
            raise ParameterError(f"no link named {name!r}; links: {sorted(self.links)}") from None

    def parent_joint(self, link_name: str) -> JointDescription:
        """Return the joint whose child is ``link_name``.

        Raises:
            ParameterError: If the link is the root or unknown.
        """
        for joint in self.joints:
            if joint.child == link_name:
                return joint
        raise ParameterError(f"link {link_name!r} has no parent joint (root or unknown)")

    @property
    def actuated_joints(self) -> tuple[JointDescription, ...]:
        """The actuated joints in contract order."""
        return tuple(self.joint(name) for name in self.joint_names)

    @property
    def link_names(self) -> tuple[str, ...]:
        """Every link, the root first, then in the order of :attr:`joints`."""
        return (self.root_link, *(joint.child for joint in self.joints))

    @property
    def total_mass(self) -> float:
        """Sum of all link masses, correctly rounded (``math.fsum``) [kg]."""
        return math.fsum(link.mass for link in self.links.values())

    @property
    def lower_limits(self) -> FloatArray:
        """Lower position limits of the actuated joints, shape (12,) [rad]."""
        return np.array([j.lower for j in self.actuated_joints])

    @property
    def upper_limits(self) -> FloatArray:
        """Upper position limits of the actuated joints, shape (12,) [rad]."""
        return np.array([j.upper for j in self.actuated_joints])

    @property
    def velocity_limits(self) -> FloatArray:
        """Velocity limits of the actuated joints, shape (12,) [rad/s]."""
        return np.array([j.velocity for j in self.actuated_joints])

    @property
    def effort_limits(self) -> FloatArray:
        """Effort limits of the actuated joints, shape (12,) [N·m]."""
        return np.array([j.effort for j in self.actuated_joints])

    @property
    def joint_axes(self) -> FloatArray:
        """Axes of the actuated joints in their child frames, shape (12, 3)."""
        return np.array([j.axis for j in self.actuated_joints])

    @property
    def joint_origins(self) -> FloatArray:
        """Origins of the actuated joints in their parent frames, shape (12, 3) [m]."""
        return np.array([j.origin_xyz for j in self.actuated_joints])

    @property
    def link_masses(self) -> FloatArray:
        """Masses in the order of :attr:`link_names`, shape (L,) [kg]."""
        return np.array([self.links[name].mass for name in self.link_names])


def _floats(text: str | None, count: int, what: str, default: str) -> FloatArray:
    values = np.array([float(v) for v in (text if text is not None else default).split()])
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise ParameterError(f"{what}: expected {count} finite numbers, got {text!r}")
    return values


def _parse_link(element: ET.Element) -> LinkDescription:
    name = element.attrib["name"]
    mass = 0.0
    com_offset = np.zeros(3)
    inertia = np.zeros((3, 3))
    inertial = element.find("inertial")
    if inertial is not None:
        origin = inertial.find("origin")
        com_offset = _floats(
            None if origin is None else origin.get("xyz"), 3, f"{name} inertial origin", "0 0 0"
        )
        com_rotation = rotation_from_rpy(
            _floats(None if origin is None else origin.get("rpy"), 3, f"{name} rpy", "0 0 0")
        )
        mass_element = inertial.find("mass")
        mass = float(mass_element.attrib["value"]) if mass_element is not None else 0.0
        tensor = inertial.find("inertia")
        if tensor is not None:
            i = {
                key: float(tensor.get(key, "0"))
                for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
            }
            local = np.array(
                [
                    [i["ixx"], i["ixy"], i["ixz"]],
                    [i["ixy"], i["iyy"], i["iyz"]],
                    [i["ixz"], i["iyz"], i["izz"]],
                ]
            )
            inertia = com_rotation @ local @ com_rotation.T
    if not (math.isfinite(mass) and mass >= 0.0):
        raise ParameterError(f"link {name}: mass {mass} kg; must be finite and >= 0")
    box_size = box_origin = None
    for collision in element.findall("collision"):
        box = collision.find("geometry/box")
        if box is not None:
            box_size = _floats(box.get("size"), 3, f"{name} box size", "0 0 0")
            origin = collision.find("origin")
            box_origin = _floats(
                None if origin is None else origin.get("xyz"), 3, f"{name} box", "0 0 0"
            )
            break
    return LinkDescription(name, mass, com_offset, inertia, box_size, box_origin)


def _parse_joint(element: ET.Element) -> JointDescription:
    name = element.attrib["name"]
    joint_type = element.attrib["type"]
    parent_element = element.find("parent")
    child_element = element.find("child")
    if parent_element is None or child_element is None:
        raise ParameterError(f"joint {name}: parent and child links are required")
    origin = element.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"), 3, f"{name} origin", "0 0 0")
    rpy = _floats(None if origin is None else origin.get("rpy"), 3, f"{name} rpy", "0 0 0")
    axis_element = element.find("axis")
    axis = _floats(
        None if axis_element is None else axis_element.get("xyz"), 3, f"{name} axis", "1 0 0"
    )
    norm = float(np.linalg.norm(axis))
    if norm == 0.0:
        raise ParameterError(f"joint {name}: axis is the zero vector")
    axis = axis / norm
    lower, upper, effort, velocity = -math.inf, math.inf, 0.0, 0.0
    limit = element.find("limit")
    if limit is not None and joint_type != "fixed":
        lower = float(limit.get("lower", "-inf"))
        upper = float(limit.get("upper", "inf"))
        effort = float(limit.get("effort", "0"))
        velocity = float(limit.get("velocity", "0"))
        if not lower < upper:
            raise ParameterError(f"joint {name}: lower limit {lower} must be below upper {upper}")
    dynamics = element.find("dynamics")
    damping = float(dynamics.get("damping", "0")) if dynamics is not None else 0.0
    friction = float(dynamics.get("friction", "0")) if dynamics is not None else 0.0
    return JointDescription(
        name=name,
        joint_type=joint_type,
        parent=parent_element.attrib["link"],
        child=child_element.attrib["link"],
        origin_xyz=xyz,
        origin_rotation=rotation_from_rpy(rpy),
        axis=axis,
        lower=lower,
        upper=upper,
        effort=effort,
        velocity=velocity,
        damping=damping,
        friction=friction,
    )


def parse_urdf(urdf_text: str) -> RobotDescription:
    """Parse URDF text into a :class:`RobotDescription`.

    Args:
        urdf_text: The URDF XML.

    Returns:
        The description, joints ordered parents first.

    Raises:
        ParameterError: If the XML is malformed, the tree is not a single tree, or the
            actuated joints are not exactly :data:`JOINT_NAMES`.
    """
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise ParameterError(f"URDF is not well-formed XML: {exc}") from exc
    links = {link.name: link for link in map(_parse_link, root.findall("link"))}
    raw_joints = [_parse_joint(element) for element in root.findall("joint")]
    children = {joint.child for joint in raw_joints}
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise ParameterError(f"URDF must have exactly one root link; found {roots}")
    for joint in raw_joints:
        for link_name in (joint.parent, joint.child):
            if link_name not in links:
                raise ParameterError(f"joint {joint.name} refers to unknown link {link_name}")
    ordered: list[JointDescription] = []

    def visit(link_name: str) -> None:
        for joint in raw_joints:
            if joint.parent == link_name:
                ordered.append(joint)
                visit(joint.child)

    visit(roots[0])
    if len(ordered) != len(raw_joints):
        raise ParameterError("URDF joints do not form a tree rooted at " + roots[0])
    movable = sorted(j.name for j in ordered if j.movable)
    if movable != sorted(JOINT_NAMES):
        raise ParameterError(
            f"URDF actuated joints {movable} differ from the contract's {list(JOINT_NAMES)}"
        )
    return RobotDescription(
        name=root.get("name", ""),
        urdf_text=urdf_text,
        root_link=roots[0],
        links=MappingProxyType(links),
        joints=tuple(ordered),
        joint_names=JOINT_NAMES,
    )


def load_robot_description(path: str | os.PathLike[str] | None = None) -> RobotDescription:
    """Read and parse a URDF file.

    Args:
        path: URDF file; the project's own (:func:`default_urdf_path`) if None.

    Returns:
        The parsed description.

    Raises:
        ParameterError: If the file is missing or not a valid description of this robot.
    """
    urdf_path = default_urdf_path() if path is None else Path(path)
    try:
        text = urdf_path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"cannot read URDF {urdf_path}: {exc}") from exc
    return parse_urdf(text)


@dataclass(frozen=True)
class RobotDimensions:
    """The robot facts the pendulum planner and the energy monitor need, read from the URDF.

    Attributes:
        mass: Total mass, the correctly rounded sum of every link mass (``math.fsum``) [kg].
        leg_length: Thigh plus shank, hip pitch to knee plus knee to ankle pitch; the shorter
            leg if they differ [m].
        hip_width: Distance between the two hip joint centres (the hip roll origins) [m].
        foot_length: Sole length along x: the foot link's collision box [m].
        foot_width: Sole width along y: the foot link's collision box [m].
    """

    mass: float
    leg_length: float
    hip_width: float
    foot_length: float
    foot_width: float

    @classmethod
    def from_description(cls, description: RobotDescription) -> RobotDimensions:
        """Read the dimensions from a parsed URDF.

        Args:
            description: The robot description.

        Returns:
            The dimensions.

        Raises:
            ParameterError: A foot link has no collision box, or a length is not > 0.
        """

        def distance(joint: str) -> float:
            return float(np.linalg.norm(description.joint(joint).origin_xyz))

        legs = [distance(f"{side}_knee") + distance(f"{side}_ankle_pitch") for side in "lr"]
        hips = [description.joint(f"{side}_hip_roll").origin_xyz for side in "lr"]
        feet = []
        for side in "lr":
            foot = description.link(description.joint(f"{side}_ankle_roll").child)
            if foot.box_size is None:
                raise ParameterError(
                    f"foot link {foot.name} has no collision box; the sole size is read from"
                    " the first <collision><geometry><box> of the link after the ankle roll"
                )
            feet.append(foot.box_size)
        dimensions = cls(
            mass=description.total_mass,
            leg_length=min(legs),
            hip_width=float(np.linalg.norm(hips[0] - hips[1])),
            foot_length=float(min(box[0] for box in feet)),
            foot_width=float(min(box[1] for box in feet)),
        )
        for name in ("mass", "leg_length", "hip_width", "foot_length", "foot_width"):
            value = getattr(dimensions, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(
                    f"URDF {description.name}: {name} {value}; it must be finite and > 0"
                )
        return dimensions


def load_robot_dimensions(path: str | os.PathLike[str] | None = None) -> RobotDimensions:
    """Read the robot dimensions from a URDF file.

    Args:
        path: URDF file; the project's own (:func:`default_urdf_path`) if None or empty.
            The project's URDF is parsed once per process (cached).

    Returns:
        The dimensions.

    Raises:
        ParameterError: If the file is missing or not a valid description of this robot.
    """
    if path is None or not os.fspath(path):
        return default_robot_dimensions()
    return RobotDimensions.from_description(load_robot_description(path))


@cache
def default_robot_dimensions() -> RobotDimensions:
    """The dimensions of the project's own URDF, parsed once per process (cached).

    The Python defaults of the robot facts (``GaitParameters.mass``, ``max_leg_length``,
    ``foot_separation``, ``foot_length``, ``foot_width`` and ``EnergyConfig.robot_mass``)
    are these values.

    Returns:
        The dimensions of ``cipm_biped.urdf``.

    Raises:
        ParameterError: If the project's URDF is missing or invalid.
    """
    return RobotDimensions.from_description(load_robot_description())
