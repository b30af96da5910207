"""PyBullet implementation of :class:`cipm_sim_bridge.backend.Backend`.

The world is a rigid ground plane z = 0 and the project's URDF, loaded with
``URDF_USE_INERTIA_FROM_FILE`` (``changeDynamics(mass=...)`` would silently discard the URDF
inertia, docs/design.md section 7). Each backend owns one physics client (DIRECT by default, GUI on
request) and passes its ``physicsClientId`` to every call, so several backends can coexist in
one process. Every :meth:`PyBulletBackend.reset` rebuilds the world from scratch, so two runs
of the same configuration and commands are bit-identical.

Joint servos: the 12 joints run PyBullet's POSITION_CONTROL motor, a velocity constraint solved
with the other constraints. In each step the motor asks for the joint velocity
``qd + position_gain * (q_target - q) / dt + velocity_gain * (qd_target - qd)``
and may use at most ``effort_scale`` times the URDF effort limit to get it. With the default
``position_gain`` 0.1 and ``velocity_gain`` 1 a position error closes with a time constant of
about ``dt / position_gain`` = 20 ms while the torque stays within the limit: a stiff hobby
servo. The torque the motor applied is read back with ``getJointStates`` (under
POSITION_CONTROL PyBullet reports it; under TORQUE_CONTROL it would report zero).

Foot contact: the foot is a box; PyBullet reports up to four contact points per foot on the
ground. A flat sole gets its corners; a sole on its toe or heel edge gets the two corners of
that edge, but the solver often loads only one of them (a sole rolled by a few tenths of a
degree rests on a corner), and a corner contact has no torsional friction unless
``foot_spinning_friction`` gives it some (the heel-toe setting; docs/design.md section 12).
:meth:`PyBulletBackend.foot_contact_points` returns what a step produced.

Reported state: PyBullet's base pose and velocity are those of the base's inertial frame; they
are converted to the URDF ``base_link`` frame. The whole-body COM is the mass-weighted mean of
the link COMs. The pelvis IMU (``Observation.imu``, an IMU at the ``base_link`` origin, axes
along ``base_link``) reads the base orientation; the angular velocity of ``getBaseVelocity``
rotated into the base frame; and the specific force: the acceleration of the ``base_link``
origin by a backward difference of its velocity over the physics step, ``(v_k - v_{k-1}) /
dt`` (PyBullet integrates semi-implicitly, so this is the acceleration the step applied), plus
``gravity`` upwards (acceleration minus the gravity vector (0, 0, -g)), rotated into the base
frame; at the reset (the robot placed at rest) the acceleration is zero, so the reading is +g
up. A touchdown impact shows as a spike of one step (a velocity jump over 2 ms). The measured
ZMP is the centre of pressure of the ground contacts (normal-force-weighted mean of the contact
points on the plane); per-foot forces sum the normal and friction forces of the contacts of
each foot's links (the links from the ankle-roll joint's child down, which include the sole
frame).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pybullet

from cipm_core.errors import CipmError, SimulationError
from cipm_core.robot.description import JOINT_NAMES, default_urdf_path
from cipm_core.rotations import quaternion_from_matrix, quaternion_to_matrix
from cipm_core.types import FloatArray
from cipm_sim_bridge.backend import (
    Backend,
    JointCommand,
    Observation,
    SimulationConfig,
    check_joint_vector,
)

# Tolerances of reset's standing check: soles parallel to the ground and at the same height.
_FLAT_FOOT_TOLERANCE = math.radians(1.0)  # [rad]
_SOLE_HEIGHT_TOLERANCE = 0.002  # [m]


def _default_urdf_path() -> str:
    try:
        return str(default_urdf_path())
    except CipmError as error:
        raise SimulationError(
            f"no urdf_path given and the project's URDF is missing: {error}"
        ) from error


def _urdf_with_com_offset(
    urdf_path: str, link_name: str, offset: tuple[float, float, float], directory: str
) -> str:
    """Write a copy of ``urdf_path`` whose ``link_name`` inertial origin is shifted.

    Relative mesh file names are made absolute so that the copy loads from ``directory``.

    Returns:
        Path of the modified URDF.
    """
    tree = ET.parse(urdf_path)
    root = tree.getroot()
    base_dir = os.path.dirname(os.path.abspath(urdf_path))
    for element in root.iter():
        filename = element.get("filename")
        if filename and "://" not in filename and not os.path.isabs(filename):
            element.set("filename", os.path.join(base_dir, filename))
    links = [link for link in root.findall("link") if link.get("name") == link_name]
    if not links:
        names = [link.get("name") for link in root.findall("link")]
        raise SimulationError(
            f"trunk_link_name {link_name!r} is not a link of {urdf_path}; links: {names}"
        )
    inertial = links[0].find("inertial")
    if inertial is None:
        raise SimulationError(f"link {link_name!r} has no <inertial> to displace")
    origin = inertial.find("origin")
    if origin is None:
        origin = ET.SubElement(inertial, "origin", {"xyz": "0 0 0", "rpy": "0 0 0"})
    xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()]
    origin.set("xyz", " ".join(repr(v + d) for v, d in zip(xyz, offset, strict=True)))
    path = os.path.join(directory, "robot_with_com_offset.urdf")
    tree.write(path, encoding="unicode", xml_declaration=True)
    return path


@dataclass(frozen=True)
class _PushSteps:
    """An :class:`ExternalPush` rounded to physics steps ``first <= k < stop``."""

    first: int
    stop: int
    link_index: int
    force_in_world: tuple[float, float, float]


class PyBulletBackend(Backend):
    """The biped in PyBullet, stepped one ``config.dt`` at a time.

    Args:
        config: Physics, servo and disturbance settings.

    Raises:
        SimulationError: The URDF cannot be loaded, lacks a joint the contract names, or a
            push or trunk link does not exist.
    """

    def __init__(self, config: SimulationConfig | None = None) -> None:
        self._config = config if config is not None else SimulationConfig()
        self._client = -1
        self._temp_dir: str | None = None
        source_urdf = self._config.urdf_path or _default_urdf_path()
        if not os.path.isfile(source_urdf):
            raise SimulationError(f"URDF {source_urdf!r} does not exist")
        self._source_urdf = source_urdf
        if any(c != 0.0 for c in self._config.trunk_com_offset):
            self._temp_dir = tempfile.mkdtemp(prefix="cipm_urdf_")
            self._urdf_path = _urdf_with_com_offset(
                source_urdf,
                self._config.trunk_link_name,
                self._config.trunk_com_offset,
                self._temp_dir,
            )
        else:
            self._urdf_path = source_urdf
        mode = pybullet.GUI if self._config.gui else pybullet.DIRECT
        self._client = pybullet.connect(mode)
        if self._client < 0:
            self._remove_temp_dir()
            raise SimulationError("PyBullet refused a connection (only one GUI per process)")
        self._robot = -1
        self._plane = -1
        self._step_count = 0
        self._is_reset = False
        self._previous_base_velocity = (0.0, 0.0, 0.0)  # [m/s] for the IMU's acceleration
        try:
            self._build_world()
            self._read_model()
        except Exception:
            self.close()
            raise

    # ------------------------------------------------------------------ properties

    @property
    def config(self) -> SimulationConfig:
        """The settings this backend runs with."""
        return self._config

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the actuated (revolute) joints: the contract order for the project's robot.

        For a URDF with other joints than the contract's, their order in the file.
        """
        return self._joint_names

    @property
    def dt(self) -> float:
        """Physics step [s]."""
        return self._config.dt

    @property
    def time(self) -> float:
        """Simulated time since the last reset [s]."""
        return self._step_count * self._config.dt

    @property
    def step_count(self) -> int:
        """Physics steps since the last reset."""
        return self._step_count

    @property
    def total_mass(self) -> float:
        """Mass of the robot as simulated [kg]."""
        return float(self._total_mass)

    @property
    def effort_limits(self) -> FloatArray:
        """Servo torque limit of every joint, shape (n_joints,) [N·m]."""
        return self._effort_limits.copy()

    @property
    def urdf_path(self) -> str:
        """The URDF this backend was configured with (before any COM displacement)."""
        return self._source_urdf

    @property
    def physics_client_id(self) -> int:
        """The PyBullet physics client of this backend (for debugging tools)."""
        return self._client

    # ------------------------------------------------------------------ world

    def _build_world(self) -> None:
        cid = self._client
        cfg = self._config
        pybullet.resetSimulation(physicsClientId=cid)
        pybullet.setGravity(0.0, 0.0, -cfg.gravity, physicsClientId=cid)
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=cfg.dt,
            numSolverIterations=cfg.solver_iterations,
            numSubSteps=0,
            deterministicOverlappingPairs=1,
            physicsClientId=cid,
        )
        plane_shape = pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=cid)
        self._plane = pybullet.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=plane_shape, physicsClientId=cid
        )
        try:
            self._robot = pybullet.loadURDF(
                self._urdf_path,
                basePosition=[0.0, 0.0, 1.0],
                flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=cid,
            )
        except pybullet.error as error:
            raise SimulationError(f"PyBullet cannot load {self._urdf_path}: {error}") from error
        pybullet.changeDynamics(
            self._plane, -1, lateralFriction=cfg.lateral_friction, physicsClientId=cid
        )

    def _read_model(self) -> None:
        """Index joints and links, read masses and effort limits, set damping and friction."""
        cid, robot, cfg = self._client, self._robot, self._config
        joint_indices: list[int] = []
        joint_names: list[str] = []
        efforts: list[float] = []
        link_index_by_name: dict[str, int] = {
            pybullet.getBodyInfo(robot, physicsClientId=cid)[0].decode(): -1
        }
        parent_of: dict[int, int] = {}
        child_of_joint: dict[str, int] = {}
        for j in range(pybullet.getNumJoints(robot, physicsClientId=cid)):
            info = pybullet.getJointInfo(robot, j, physicsClientId=cid)
            name = info[1].decode()
            link_index_by_name[info[12].decode()] = j
            parent_of[j] = int(info[16])
            child_of_joint[name] = j
            if info[2] == pybullet.JOINT_REVOLUTE:
                joint_indices.append(j)
                joint_names.append(name)
                if info[10] <= 0.0:
                    raise SimulationError(
                        f"joint {name!r} has no effort limit in {self._source_urdf};"
                        " the servo needs one (<limit effort=...>)"
                    )
                efforts.append(float(info[10]) * cfg.effort_scale)
            elif info[2] != pybullet.JOINT_FIXED:
                raise SimulationError(
                    f"joint {name!r} has PyBullet type {info[2]}; only revolute and fixed"
                    " joints are supported"
                )
        if set(joint_names) == set(JOINT_NAMES):
            # The contract's order, whatever the order of the joints in the file.
            order = [joint_names.index(name) for name in JOINT_NAMES]
            joint_indices = [joint_indices[i] for i in order]
            joint_names = [joint_names[i] for i in order]
            efforts = [efforts[i] for i in order]
        self._joint_indices = joint_indices
        self._joint_names = tuple(joint_names)
        self._effort_limits = np.array(efforts)
        self._link_index_by_name = link_index_by_name
        n_links = pybullet.getNumJoints(robot, physicsClientId=cid)
        self._link_indices = list(range(n_links))

        for side in ("l", "r"):
            for name in (f"{side}_ankle_roll",):
                if name not in child_of_joint:
                    raise SimulationError(
                        f"URDF has no joint {name!r}; joints: {sorted(child_of_joint)}"
                    )
            if f"{side}_sole" not in link_index_by_name:
                raise SimulationError(f"URDF has no link '{side}_sole' (contract frame)")
        self._sole_indices = (link_index_by_name["l_sole"], link_index_by_name["r_sole"])

        def subtree(root: int) -> set[int]:
            members = {root}
            changed = True
            while changed:
                changed = False
                for link, parent in parent_of.items():
                    if parent in members and link not in members:
                        members.add(link)
                        changed = True
            return members

        self._left_foot_links = frozenset(subtree(child_of_joint["l_ankle_roll"]))
        self._right_foot_links = frozenset(subtree(child_of_joint["r_ankle_roll"]))

        masses = [pybullet.getDynamicsInfo(robot, -1, physicsClientId=cid)[0]]
        for link in self._link_indices:
            masses.append(pybullet.getDynamicsInfo(robot, link, physicsClientId=cid)[0])
        self._masses = np.array(masses)
        self._total_mass = float(self._masses.sum())
        if self._total_mass <= 0.0:
            raise SimulationError(f"the robot in {self._source_urdf} has no mass")
        base_info = pybullet.getDynamicsInfo(robot, -1, physicsClientId=cid)
        self._base_local_inertial_position = np.array(base_info[3])
        self._base_local_inertial_rotation = quaternion_to_matrix(base_info[4])

        # No artificial link drag (PyBullet's default 0.04 has no physical counterpart).
        for link in [-1, *self._link_indices]:
            pybullet.changeDynamics(
                robot,
                link,
                lateralFriction=cfg.lateral_friction,
                linearDamping=0.0,
                angularDamping=0.0,
                physicsClientId=cid,
            )
        if cfg.foot_spinning_friction > 0.0:
            # Only when asked: an explicit 0 would still be a changeDynamics call, and the
            # flat-foot preset keeps exactly the calls it had.
            for link in sorted(self._left_foot_links | self._right_foot_links):
                pybullet.changeDynamics(
                    robot,
                    link,
                    spinningFriction=cfg.foot_spinning_friction,
                    physicsClientId=cid,
                )
        if cfg.joint_damping is not None:
            for link in self._link_indices:
                pybullet.changeDynamics(
                    robot, link, jointDamping=cfg.joint_damping, physicsClientId=cid
                )

        self._pushes: list[_PushSteps] = []
        for push in cfg.pushes:
            if push.link_name not in link_index_by_name:
                raise SimulationError(
                    f"push link {push.link_name!r} is not a link of the robot;"
                    f" links: {sorted(link_index_by_name)}"
                )
            first = int(round(push.start_time / cfg.dt))
            stop = first + max(1, int(round(push.duration / cfg.dt)))
            self._pushes.append(
                _PushSteps(first, stop, link_index_by_name[push.link_name], push.force_in_world)
            )
        self._zero_velocities = np.zeros(len(joint_indices))
        self._position_gains = [cfg.position_gain] * len(joint_indices)
        self._velocity_gains = [cfg.velocity_gain] * len(joint_indices)
        self._forces = list(self._effort_limits)

    # ------------------------------------------------------------------ Backend API

    def _require_open(self) -> None:
        if self._client < 0:
            raise SimulationError("the backend is closed; create a new one")

    def reset(
        self,
        joint_positions: FloatArray,
        base_xy_in_world: tuple[float, float] = (0.0, 0.0),
        base_yaw: float = 0.0,
    ) -> Observation:
        """Rebuild the world and stand the robot at rest with both soles on the ground.

        Args:
            joint_positions: Initial joint angles, shape (n_joints,) [rad]; with an upright
                pelvis they must put both soles flat and at the same height.
            base_xy_in_world: Horizontal position of the ``base_link`` origin [m].
            base_yaw: Heading of the pelvis about z [rad].

        Returns:
            The observation at time 0 (zero torques, no contact forces yet).

        Raises:
            SimulationError: Wrong shape or non-finite values, or joint positions that do
                not give flat soles at one height.
        """
        self._require_open()
        q = check_joint_vector("joint_positions", joint_positions, self._joint_names)
        x, y = (float(v) for v in base_xy_in_world)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(base_yaw)):
            raise SimulationError(f"base pose ({x}, {y}, yaw {base_yaw}) is not finite")
        cid, robot = self._client, None
        self._build_world()
        self._read_model()
        robot = self._robot
        for index, angle in zip(self._joint_indices, q, strict=True):
            pybullet.resetJointState(robot, index, float(angle), 0.0, physicsClientId=cid)
        orientation = pybullet.getQuaternionFromEuler([0.0, 0.0, base_yaw])
        self._set_base_link_pose(np.array([x, y, 1.0]), np.array(orientation))
        sole_states = pybullet.getLinkStates(
            robot, list(self._sole_indices), computeForwardKinematics=1, physicsClientId=cid
        )
        heights = []
        for side, state in zip(("l_sole", "r_sole"), sole_states, strict=True):
            z_axis = quaternion_to_matrix(state[5])[:, 2]
            tilt = math.acos(max(-1.0, min(1.0, float(z_axis[2]))))
            if tilt > _FLAT_FOOT_TOLERANCE:
                raise SimulationError(
                    f"{side} is tilted {math.degrees(tilt):.2f} deg from flat under an upright"
                    f" pelvis; reset needs joint positions with flat feet (<="
                    f" {math.degrees(_FLAT_FOOT_TOLERANCE):.1f} deg)"
                )
            heights.append(float(state[4][2]))
        if abs(heights[0] - heights[1]) > _SOLE_HEIGHT_TOLERANCE:
            raise SimulationError(
                f"the soles are {abs(heights[0] - heights[1]) * 1000:.1f} mm apart in height;"
                f" reset stands the robot on both feet (<= {_SOLE_HEIGHT_TOLERANCE * 1000:.0f}"
                " mm)"
            )
        base_height = 1.0 - min(heights)
        self._set_base_link_pose(np.array([x, y, base_height]), np.array(orientation))
        pybullet.setJointMotorControlArray(
            robot,
            self._joint_indices,
            pybullet.POSITION_CONTROL,
            targetPositions=list(q),
            targetVelocities=list(self._zero_velocities),
            forces=self._forces,
            positionGains=self._position_gains,
            velocityGains=self._velocity_gains,
            physicsClientId=cid,
        )
        self._step_count = 0
        self._is_reset = True
        return self._observe()

    def _set_base_link_pose(self, position: FloatArray, orientation_xyzw: FloatArray) -> None:
        """Place the URDF base_link frame (PyBullet positions the base inertial frame)."""
        rotation = quaternion_to_matrix(orientation_xyzw)
        inertial_position = position + rotation @ self._base_local_inertial_position
        inertial_rotation = rotation @ self._base_local_inertial_rotation
        pybullet.resetBasePositionAndOrientation(
            self._robot,
            list(inertial_position),
            quaternion_from_matrix(inertial_rotation).tolist(),
            physicsClientId=self._client,
        )
        pybullet.resetBaseVelocity(
            self._robot, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=self._client
        )

    def step(self, command: JointCommand) -> Observation:
        """Apply ``command`` for one physics step and return the state ``dt`` later.

        Args:
            command: Servo targets, in :attr:`joint_names` order.

        Returns:
            The observation at the new time.

        Raises:
            SimulationError: Called before :meth:`reset` or after :meth:`close`, or a command
                of the wrong size or with NaN/inf.
        """
        self._require_open()
        if not self._is_reset:
            raise SimulationError("step() called before reset(); reset the robot first")
        positions = check_joint_vector("command positions", command.positions, self._joint_names)
        velocities = (
            self._zero_velocities
            if command.velocities is None
            else check_joint_vector("command velocities", command.velocities, self._joint_names)
        )
        cid, robot = self._client, self._robot
        pybullet.setJointMotorControlArray(
            robot,
            self._joint_indices,
            pybullet.POSITION_CONTROL,
            targetPositions=positions.tolist(),
            targetVelocities=velocities.tolist(),
            forces=self._forces,
            positionGains=self._position_gains,
            velocityGains=self._velocity_gains,
            physicsClientId=cid,
        )
        for push in self._pushes:
            if push.first <= self._step_count < push.stop:
                if push.link_index < 0:
                    point = pybullet.getBasePositionAndOrientation(robot, physicsClientId=cid)[0]
                else:
                    point = pybullet.getLinkState(robot, push.link_index, physicsClientId=cid)[0]
                pybullet.applyExternalForce(
                    robot,
                    push.link_index,
                    push.force_in_world,
                    point,
                    pybullet.WORLD_FRAME,
                    physicsClientId=cid,
                )
        pybullet.stepSimulation(physicsClientId=cid)
        self._step_count += 1
        return self._observe()

    def _observe(self) -> Observation:
        cid, robot = self._client, self._robot
        # One call per kind of state: the joints, the base, the links (FK), the contacts.
        joint_states = pybullet.getJointStates(robot, self._joint_indices, physicsClientId=cid)
        positions, velocities, _, torques = zip(*joint_states, strict=True)
        joint_positions = np.array(positions)
        joint_velocities = np.array(velocities)
        joint_torques = np.array(torques) if self._step_count else np.zeros(len(torques))

        inertial_position, inertial_orientation = pybullet.getBasePositionAndOrientation(
            robot, physicsClientId=cid
        )
        linear_velocity, angular_velocity = pybullet.getBaseVelocity(robot, physicsClientId=cid)
        inertial_position_array = np.array(inertial_position)
        inertial_rotation = quaternion_to_matrix(inertial_orientation)
        base_rotation = inertial_rotation @ self._base_local_inertial_rotation.T
        base_position = (
            inertial_position_array - base_rotation @ self._base_local_inertial_position
        )
        omega = np.array(angular_velocity)
        # The velocity of the base_link origin, v + omega x lever, in floats (the same
        # roundings as the arrays, without numpy's per-element cost).
        bx, by, bz = base_position.tolist()
        ix, iy, iz = inertial_position_array.tolist()
        lx, ly, lz = bx - ix, by - iy, bz - iz
        wx, wy, wz = omega.tolist()
        vx, vy, vz = (float(v) for v in linear_velocity)
        ux, uy, uz = (
            vx + (wy * lz - wz * ly), vy + (wz * lx - wx * lz), vz + (wx * ly - wy * lx)
        )
        base_velocity = np.array([ux, uy, uz])
        # The IMU: specific force = (v_k - v_{k-1}) / dt - (0, 0, -g); zero acceleration at
        # the reset. Both vectors into the base frame (R^T v), in floats.
        if self._step_count:
            px, py, pz = self._previous_base_velocity
            rate = 1.0 / self._config.dt
            ax, ay, az = (ux - px) * rate, (uy - py) * rate, (uz - pz) * rate
        else:
            ax = ay = az = 0.0
        self._previous_base_velocity = (ux, uy, uz)
        az += self._config.gravity
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = base_rotation.tolist()
        imu_gyro = np.array([
            r00 * wx + r10 * wy + r20 * wz,
            r01 * wx + r11 * wy + r21 * wz,
            r02 * wx + r12 * wy + r22 * wz,
        ])
        imu_accel = np.array([
            r00 * ax + r10 * ay + r20 * az,
            r01 * ax + r11 * ay + r21 * az,
            r02 * ax + r12 * ay + r22 * az,
        ])

        link_states = pybullet.getLinkStates(
            robot, self._link_indices, computeForwardKinematics=1, physicsClientId=cid
        )
        com_positions = np.array([inertial_position, *(state[0] for state in link_states)])
        com = self._masses @ com_positions / self._total_mass
        left_sole = link_states[self._sole_indices[0]]
        right_sole = link_states[self._sole_indices[1]]

        zmp, left_force, right_force = self._contact_summary()
        return Observation(
            time=self._step_count * self._config.dt,
            step_count=self._step_count,
            joint_positions=joint_positions,
            joint_velocities=joint_velocities,
            joint_torques=joint_torques,
            base_position_in_world=base_position,
            base_orientation_in_world=quaternion_from_matrix(base_rotation),
            base_linear_velocity_in_world=base_velocity,
            base_angular_velocity_in_world=omega,
            com_position_in_world=com,
            zmp_in_world=zmp,
            left_foot_force_in_world=left_force,
            right_foot_force_in_world=right_force,
            left_sole_position_in_world=np.array(left_sole[4]),
            left_sole_orientation_in_world=np.array(left_sole[5]),
            right_sole_position_in_world=np.array(right_sole[4]),
            right_sole_orientation_in_world=np.array(right_sole[5]),
            imu_angular_velocity_in_base=imu_gyro,
            imu_linear_acceleration_in_base=imu_accel,
        )

    def _contact_summary(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Centre of pressure and per-foot ground reaction forces of the last step."""
        contacts = pybullet.getContactPoints(
            bodyA=self._robot, bodyB=self._plane, physicsClientId=self._client
        )
        # Plain floats: a handful of contacts per step, numpy per contact would cost more.
        left = [0.0, 0.0, 0.0]
        right = [0.0, 0.0, 0.0]
        moment_x = moment_y = total_normal = 0.0
        for contact in contacts:
            normal_force = contact[9]
            normal, dir1, dir2 = contact[7], contact[11], contact[13]
            f1, f2 = contact[10], contact[12]
            link = contact[3]
            if link in self._left_foot_links:
                target = left
            elif link in self._right_foot_links:
                target = right
            else:
                target = None
            if target is not None:  # per axis: normal + friction 1 + friction 2
                nx, ny, nz = normal
                ax, ay, az = dir1
                bx, by, bz = dir2
                target[0] += normal_force * nx + f1 * ax + f2 * bx
                target[1] += normal_force * ny + f1 * ay + f2 * by
                target[2] += normal_force * nz + f1 * az + f2 * bz
            if normal_force > 0.0:
                point = contact[6]
                moment_x += normal_force * point[0]
                moment_y += normal_force * point[1]
                total_normal += normal_force
        if total_normal > 0.0:
            zmp = np.array([moment_x / total_normal, moment_y / total_normal, 0.0])
        else:
            zmp = np.full(3, np.nan)
        return zmp, np.array(left), np.array(right)

    def foot_contact_points(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The ground contacts of each foot after the last step (for measuring edge contact).

        Returns:
            Left foot contact points on the ground (K, 3) [m] and their normal forces (K,)
            [N], then the same for the right foot; PyBullet's contact manifold as it is,
            unloaded points (normal force 0) included.

        Raises:
            SimulationError: Called before :meth:`reset` or after :meth:`close`.
        """
        self._require_open()
        if not self._is_reset:
            raise SimulationError("foot_contact_points() called before reset()")
        contacts = pybullet.getContactPoints(
            bodyA=self._robot, bodyB=self._plane, physicsClientId=self._client
        )
        result = []
        for links in (self._left_foot_links, self._right_foot_links):
            mine = [c for c in contacts if c[3] in links]
            result.append(np.array([c[6] for c in mine]).reshape(-1, 3))
            result.append(np.array([c[9] for c in mine], dtype=float))
        return result[0], result[1], result[2], result[3]

    def sole_poses_in_world(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Current sole-frame poses (forward kinematics of the simulated robot).

        Returns:
            Left sole origin (3,) [m], left orientation quaternion (x, y, z, w), right sole
            origin (3,) [m], right orientation quaternion.

        Raises:
            SimulationError: Called before :meth:`reset` or after :meth:`close`.
        """
        self._require_open()
        if not self._is_reset:
            raise SimulationError("sole_poses_in_world() called before reset()")
        left, right = pybullet.getLinkStates(
            self._robot,
            list(self._sole_indices),
            computeForwardKinematics=1,
            physicsClientId=self._client,
        )
        return (np.array(left[4]), np.array(left[5]), np.array(right[4]), np.array(right[5]))

    def _link_index(self, link_name: str) -> int:
        if link_name not in self._link_index_by_name:
            raise SimulationError(
                f"{link_name!r} is not a link of the robot; links:"
                f" {sorted(self._link_index_by_name)}"
            )
        return self._link_index_by_name[link_name]

    def link_mass(self, link_name: str) -> float:
        """Mass of one link as simulated [kg].

        Args:
            link_name: URDF link name.

        Raises:
            SimulationError: Unknown link.
        """
        self._require_open()
        return float(self._masses[self._link_index(link_name) + 1])

    def link_frame_and_com_in_world(self, link_name: str) -> tuple[FloatArray, FloatArray]:
        """Current position of one link's URDF frame origin and of its COM.

        Args:
            link_name: URDF link name.

        Returns:
            Link frame origin (3,) [m] and link COM (3,) [m], world frame.

        Raises:
            SimulationError: Unknown link, or called before :meth:`reset`.
        """
        self._require_open()
        index = self._link_index(link_name)
        if not self._is_reset:
            raise SimulationError("link_frame_and_com_in_world() called before reset()")
        if index < 0:
            observation = self._observe()
            inertial = pybullet.getBasePositionAndOrientation(
                self._robot, physicsClientId=self._client
            )[0]
            return observation.base_position_in_world, np.array(inertial)
        state = pybullet.getLinkState(
            self._robot, index, computeForwardKinematics=1, physicsClientId=self._client
        )
        return np.array(state[4]), np.array(state[0])

    def close(self) -> None:
        """Disconnect the physics client and delete temporary files. Idempotent."""
        if self._client >= 0:
            try:
                pybullet.disconnect(physicsClientId=self._client)
            except pybullet.error:
                pass  # already disconnected (e.g. GUI window closed by the user)
            self._client = -1
        self._is_reset = False
        self._remove_temp_dir()

    def _remove_temp_dir(self) -> None:
        if self._temp_dir is not None:
            shutil.rmtree(self._temp_dir, ignore_errors=True)
            self._temp_dir = None

    def __del__(self) -> None:
        # A forgotten close() must not leak the physics server of a long-lived process.
        if getattr(self, "_client", -1) >= 0:
            self.close()


