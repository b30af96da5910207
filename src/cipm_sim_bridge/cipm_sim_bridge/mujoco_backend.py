"""MuJoCo implementation of :class:`cipm_sim_bridge.backend.Backend`, beside PyBullet's.

The same robot, the same contract: the project's URDF (or ``config.urdf_path``) is parsed by
MuJoCo's URDF importer into an :class:`mujoco.MjSpec`, edited there, and compiled; no
intermediate file is written. Chosen with ``SimulationConfig(engine="mujoco")`` through
:func:`cipm_sim_bridge.engines.make_backend`. docs/engines.md compares the two engines.

Model edits of the imported URDF:

* Floating base. MuJoCo's URDF import welds the root link (``base_link``) to the world; a
  free joint is added to it. The free joint sits at the ``base_link`` origin, so MuJoCo's base
  pose and velocity are those of the URDF frame (no inertial-frame conversion as in PyBullet).
* Static links are kept (``fusestatic`` off), so the massless ``l_sole`` / ``r_sole`` frames
  are bodies whose poses are read directly. Visual geometry is discarded; the collision boxes
  of the URDF (box feet included) are the geoms.
* Ground: a plane z = 0. Only robot-ground contacts exist (``contype`` 1 / ``conaffinity`` 0
  on the robot, the reverse on the floor): like PyBullet's ``loadURDF`` without
  ``URDF_USE_SELF_COLLISION``, the links never collide with each other.
* Friction. PyBullet multiplies the two bodies' coefficients; MuJoCo takes the larger. Every
  geom gets ``lateral_friction**2`` as its sliding coefficient, so the ground-foot pair has
  PyBullet's product. Bullet's spinning friction of a pair is ``spin_A * mu_B + spin_B * mu_A``
  = ``foot_spinning_friction * lateral_friction`` (the plane has none); with a positive
  ``foot_spinning_friction`` the foot geoms get that torsional coefficient and ``condim`` 4,
  otherwise every contact is ``condim`` 3 (no torsional friction, as PyBullet's default).
  Rolling friction: none, as in PyBullet.
* Contact softness: MuJoCo's contacts are soft constraints; ``solref`` (time constant
  ``2 * dt``, damping ratio 1: the stiffest MuJoCo recommends for the step) on every geom, the
  default ``solimp``. A standing robot sinks a fraction of a millimetre into the ground
  (PyBullet: its contact ERP leaves a similar residual).
* Trunk COM offset: the ``trunk_link_name`` body's inertial frame moves by
  ``trunk_com_offset`` (PyBullet: a rewritten URDF copy; same effect).
* Joint damping: ``joint_damping`` replaces the URDF ``<dynamics damping>`` when given. MuJoCo
  also imports the URDF ``friction`` as ``frictionloss`` (a dry friction of 0.01 N·m);
  PyBullet's motor replaces its default joint motors and does not model that friction.
* Solver: Newton, ``solver_iterations`` iterations, elliptic friction cones, step ``dt``; the
  Euler integrator with every force explicit (``eulerdamp`` disabled), so that the constraint
  solver sees the dynamics the step integrates (the servo below depends on it).

Joint servos, replicating PyBullet's POSITION_CONTROL motor. PyBullet solves, with the contacts,
for the joint velocity ``v* = qd + position_gain * (q_target - q) / dt + velocity_gain *
(qd_target - qd)`` with at most the effort limit (``effort_scale`` times the URDF's) of torque:
a velocity constraint. MuJoCo has none; a velocity servo ``kv * (v* - qd)`` stiff enough to
stand for it must be implicit in ``qd``, and MuJoCo's implicit actuators are not seen by its
constraint solver, which sizes the contact forces for the bare inertia: with them the standing
robot chattered on its feet (ground force 33 +- 25 N for its 33.35 N weight). Here the servo
torque ``kv * (v* - qd)`` is computed in Python and applied by a motor actuator, and its
implicit part is the joint's armature ``kv * dt``, which the constraint solver does see: for
the joint's motion under the servo, ``(M + kv dt) (qd_new - qd) / dt = kv (v* - qd) + ...`` is
the implicit damper's update. After one step the joint velocity reaches ``v*`` up to
``M / (M + kv * dt)``, M the joint's effective inertia. ``kv`` is ``_SERVO_INERTIA / dt``:
``kv * dt`` = 2 kg·m^2, more than ten times the largest effective inertia a joint of this robot
moves (the whole 3.4 kg robot pivoting about an ankle, m h^2 ~ 0.16 kg·m^2), so the servo
follows the PyBullet law to within 8 % at worst and to 1 % for a swinging leg (~0.02 kg·m^2
about the hip). Saturation: a servo whose predicted torque ``kv (v* - qd) M / (M + kv dt)`` (M
from the diagonal of the last step's inertia matrix) exceeds its limit applies exactly the
limit, without armature. The prediction knows only the joint's own inertia, not the contacts'
share, so the step checks it: if a servo below its limit applied more than the limit, or one
at its limit drove its joint past ``v*``, the step is taken again from the saved state
(``mj_getState`` / ``mj_setState``) with those servos switched, up to ``_SERVO_PASSES`` times
(:attr:`MujocoBackend.servo_repeats` counts them; none in the default walks, 72 of 8571
steps in the slow 20-step CIPM walk with a third of the effort limits). The reported torque is
the one the step applied: ``kv * (v* - qd_new)`` (the servo torque minus what the armature
took) or the limit. No speed limit is enforced: the PyBullet backend sets none either (its
POSITION_CONTROL ran a waist joint at 58 rad/s, past the URDF's 6 rad/s, with ``effort_scale``
10 and ``position_gain`` 1).

Reported state, as the PyBullet backend's: joint angles and velocities; torques of the servos
during the last step (zero right after a reset); base pose and velocity of the ``base_link``
frame (angular velocity in the world frame); the whole-body COM; per-foot ground reaction
forces (normal plus friction of every contact of the links from the ankle-roll joint's child
down) in the world frame; the measured ZMP (normal-force-weighted mean of the contact points,
on the ground); the sole frames; the pelvis IMU (orientation, gyroscope in the base frame,
specific force by the backward difference of the ``base_link`` origin velocity over ``dt``
plus g up, in the base frame). Contact forces are those of the last step; poses are those at
its end (forward kinematics is rerun after ``mj_step``, whose own kinematics are of the
step's start). External pushes are ``xfrc_applied`` forces at the link's COM in the world
frame during the pushed steps.

Determinism: :meth:`MujocoBackend.reset` clears the whole ``MjData`` (warm starts included),
so two runs of the same configuration and commands give bit-identical observations.
"""

from __future__ import annotations

import math
import os

import mujoco
import numpy as np

from cipm_core.errors import CipmError, SimulationError
from cipm_core.robot.description import JOINT_NAMES, default_urdf_path, load_robot_description
from cipm_core.rotations import quaternion_from_matrix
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
_SERVO_INERTIA = 2.0  # [kg·m^2] servo velocity gain times dt (module docstring)
_CONTACT_TIME_CONSTANT_STEPS = 2.0  # [-] contact solref time constant in physics steps
_SERVO_PASSES = 4  # most tries of one physics step to settle which servos saturate
_STEP_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # what a repeated step restores
_PLACEMENT_HEIGHT = 1.0  # [m] pelvis height while reset measures the soles
_FLOOR_NAME = "cipm_floor"


def _default_urdf_path() -> str:
    try:
        return str(default_urdf_path())
    except CipmError as error:
        raise SimulationError(
            f"no urdf_path given and the project's URDF is missing: {error}"
        ) from error


def _wxyz_to_xyzw(quaternion_wxyz: FloatArray) -> FloatArray:
    w, x, y, z = (float(v) for v in quaternion_wxyz)
    return np.array([x, y, z, w])


class MujocoBackend(Backend):
    """The biped in MuJoCo, stepped one ``config.dt`` at a time (see the module docstring).

    Args:
        config: Physics, servo and disturbance settings (``engine`` is not read here;
            ``gui`` must be False: this backend runs headless).

    Raises:
        SimulationError: ``gui`` asked for; the URDF cannot be loaded, lacks a joint or frame
            the contract names, or a push or trunk link does not exist.
    """

    def __init__(self, config: SimulationConfig | None = None) -> None:
        self._config = config if config is not None else SimulationConfig()
        self._closed = False
        self._is_reset = False
        cfg = self._config
        if cfg.gui:
            raise SimulationError(
                "the MuJoCo backend runs headless only; gui=true needs engine 'pybullet'"
            )
        source_urdf = cfg.urdf_path or _default_urdf_path()
        if not os.path.isfile(source_urdf):
            raise SimulationError(f"URDF {source_urdf!r} does not exist")
        self._source_urdf = source_urdf
        try:
            description = load_robot_description(source_urdf)
        except CipmError as error:
            raise SimulationError(f"cannot read the robot of {source_urdf}: {error}") from error
        actuated = [joint.name for joint in description.actuated_joints]
        if set(actuated) == set(JOINT_NAMES):
            names = list(JOINT_NAMES)
        else:
            names = actuated
        efforts = []
        for name in names:
            effort = float(description.joint(name).effort)
            if effort <= 0.0:
                raise SimulationError(
                    f"joint {name!r} has no effort limit in {source_urdf};"
                    " the servo needs one (<limit effort=...>)"
                )
            efforts.append(effort * cfg.effort_scale)
        self._joint_names = tuple(names)
        self._effort_limits = np.array(efforts)
        self._servo_gain = _SERVO_INERTIA / cfg.dt  # [N·m·s/rad]
        self._model = self._compile(description.root_link)
        self._data = mujoco.MjData(self._model)
        self._index_model()
        self._step_count = 0
        self._previous_base_velocity = (0.0, 0.0, 0.0)  # [m/s] for the IMU's acceleration
        self._contacts: list[tuple[int, FloatArray, float]] = []  # (side, point, normal)
        self._left_force = np.zeros(3)
        self._right_force = np.zeros(3)
        self._zmp = np.full(3, np.nan)
        self._torques = np.zeros(len(names))
        self._state = np.zeros(mujoco.mj_stateSize(self._model, _STEP_STATE))
        self._armature_in_inertia = np.zeros(len(names))  # the armature d.M was built with
        self._servo_repeats = 0

    # ------------------------------------------------------------------ model

    def _compile(self, root_link: str) -> mujoco.MjModel:
        cfg = self._config
        try:
            spec = mujoco.MjSpec.from_file(self._source_urdf)
        except ValueError as error:
            raise SimulationError(f"MuJoCo cannot load {self._source_urdf}: {error}") from error
        spec.compiler.fusestatic = False
        spec.compiler.discardvisual = True
        body_names = [body.name for body in spec.bodies]
        if root_link not in body_names:
            raise SimulationError(f"the URDF root link {root_link!r} is not a MuJoCo body")
        spec.body(root_link).add_freejoint(name="floating_base")
        for side in ("l", "r"):
            if f"{side}_sole" not in body_names:
                raise SimulationError(f"URDF has no link '{side}_sole' (contract frame)")
        if any(c != 0.0 for c in cfg.trunk_com_offset):
            if cfg.trunk_link_name not in body_names:
                raise SimulationError(
                    f"trunk_link_name {cfg.trunk_link_name!r} is not a link of"
                    f" {self._source_urdf}; links: {body_names[1:]}"
                )
            trunk = spec.body(cfg.trunk_link_name)
            trunk.ipos = np.asarray(trunk.ipos) + np.asarray(cfg.trunk_com_offset)
        for push in cfg.pushes:
            if push.link_name not in body_names[1:]:
                raise SimulationError(
                    f"push link {push.link_name!r} is not a link of the robot;"
                    f" links: {sorted(body_names[1:])}"
                )

        option = spec.option
        option.timestep = cfg.dt
        option.gravity = [0.0, 0.0, -cfg.gravity]
        option.integrator = mujoco.mjtIntegrator.mjINT_EULER
        # Every force explicit, so that the constraint solver sees the dynamics the step
        # integrates (the servo's implicit part is the armature of step()).
        option.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
        option.solver = mujoco.mjtSolver.mjSOL_NEWTON
        option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        option.iterations = cfg.solver_iterations

        solref = [_CONTACT_TIME_CONSTANT_STEPS * cfg.dt, 1.0]
        sliding = cfg.lateral_friction**2
        torsional = cfg.foot_spinning_friction * cfg.lateral_friction
        foot_bodies = self._foot_body_names(spec)
        for geom in spec.geoms:
            geom.contype = 1
            geom.conaffinity = 0
            geom.solref = solref
            on_foot = geom.parent.name in foot_bodies
            if on_foot and torsional > 0.0:
                geom.condim = 4
                geom.friction = [sliding, torsional, 0.0]
            else:
                geom.condim = 3
                geom.friction = [sliding, 0.0, 0.0]
        spec.worldbody.add_geom(
            name=_FLOOR_NAME,
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0.0, 0.0, 1.0],
            contype=0,
            conaffinity=1,
            condim=3,
            friction=[sliding, 0.0, 0.0],
            solref=solref,
        )
        joint_names = {joint.name for joint in spec.joints}
        for name in self._joint_names:
            if name not in joint_names:
                raise SimulationError(f"joint {name!r} is not a MuJoCo joint of the URDF")
            joint = spec.joint(name)
            # The importer turns <limit effort> into a joint force clamp; the actuator's
            # forcerange (with effort_scale) is the one limit.
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
            if cfg.joint_damping is not None:
                # MuJoCo's damping is a polynomial in the velocity: linear term only.
                joint.damping = [cfg.joint_damping, 0.0, 0.0]
            actuator = spec.add_actuator(name=f"{name}_servo", target=name)
            actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
            actuator.set_to_motor()  # torque = ctrl, computed and clamped in step()
            actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
            actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
        try:
            return spec.compile()
        except ValueError as error:
            raise SimulationError(
                f"MuJoCo cannot compile {self._source_urdf}: {error}"
            ) from error

    @staticmethod
    def _foot_body_names(spec: mujoco.MjSpec) -> frozenset[str]:
        """The bodies from each ankle-roll joint's child down (both feet)."""
        names: set[str] = set()
        for side in ("l", "r"):
            joint_name = f"{side}_ankle_roll"
            if joint_name not in {joint.name for joint in spec.joints}:
                raise SimulationError(f"URDF has no joint {joint_name!r}")
            stack = [spec.joint(joint_name).parent]
            while stack:
                body = stack.pop()
                names.add(body.name)
                stack.extend(body.bodies)
        return frozenset(names)

    def _index_model(self) -> None:
        m = self._model
        self._qpos_adr = np.array(
            [m.jnt_qposadr[m.joint(name).id] for name in self._joint_names], dtype=np.intp
        )
        self._dof_adr = np.array(
            [m.jnt_dofadr[m.joint(name).id] for name in self._joint_names], dtype=np.intp
        )
        # Where the diagonal of each servo's row lies in the sparse inertia matrix MjData.M.
        diagonal: list[int] = []
        for dof in self._dof_adr:
            row = range(m.M_rowadr[dof], m.M_rowadr[dof] + m.M_rownnz[dof])
            diagonal.extend(k for k in row if m.M_colind[k] == dof)
        self._diagonal_adr = np.array(diagonal, dtype=np.intp)
        self._actuator_ids = np.array(
            [m.actuator(f"{name}_servo").id for name in self._joint_names], dtype=np.intp
        )
        self._body_id_by_name = {m.body(i).name: i for i in range(1, m.nbody)}
        self._base_body = m.body(self._description_root()).id
        self._sole_bodies = (m.body("l_sole").id, m.body("r_sole").id)
        self._floor_geom = m.geom(_FLOOR_NAME).id

        def subtree(root: int) -> frozenset[int]:
            members = {root}
            for body in range(root + 1, m.nbody):
                if m.body_parentid[body] in members:
                    members.add(body)
            return frozenset(members)

        left_root = m.jnt_bodyid[m.joint("l_ankle_roll").id]
        right_root = m.jnt_bodyid[m.joint("r_ankle_roll").id]
        left, right = subtree(int(left_root)), subtree(int(right_root))
        # Per geom: 0 left foot, 1 right foot, -1 another link.
        self._geom_side = np.array(
            [
                0 if m.geom_bodyid[g] in left else 1 if m.geom_bodyid[g] in right else -1
                for g in range(m.ngeom)
            ],
            dtype=np.intp,
        )
        self._masses = np.array(m.body_mass[1:])
        self._total_mass = float(self._masses.sum())
        if self._total_mass <= 0.0:
            raise SimulationError(f"the robot in {self._source_urdf} has no mass")
        self._pushes: list[tuple[int, int, int, tuple[float, float, float]]] = []
        for push in self._config.pushes:
            first = int(round(push.start_time / self._config.dt))
            stop = first + max(1, int(round(push.duration / self._config.dt)))
            body = self._body_id_by_name[push.link_name]
            self._pushes.append((first, stop, body, push.force_in_world))
        self._contact_force = np.zeros(6)

    def _description_root(self) -> str:
        m = self._model
        for joint in range(m.njnt):
            if m.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE:
                return str(m.body(int(m.jnt_bodyid[joint])).name)
        raise SimulationError("the compiled model has no floating base")

    # ------------------------------------------------------------------ properties

    @property
    def config(self) -> SimulationConfig:
        """The settings this backend runs with."""
        return self._config

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the actuated joints: the contract order for the project's robot."""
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
        return self._total_mass

    @property
    def effort_limits(self) -> FloatArray:
        """Servo torque limit of every joint, shape (n_joints,) [N·m]."""
        return self._effort_limits.copy()

    @property
    def servo_velocity_gain(self) -> float:
        """The servo actuators' velocity gain ``kv`` [N·m·s/rad] (module docstring)."""
        return self._servo_gain

    @property
    def servo_repeats(self) -> int:
        """Physics steps since the reset that were taken again to settle servo saturation."""
        return self._servo_repeats

    @property
    def urdf_path(self) -> str:
        """The URDF this backend was configured with."""
        return self._source_urdf

    @property
    def model(self) -> mujoco.MjModel:
        """The compiled MuJoCo model (for debugging tools; do not modify)."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo data (for debugging tools; do not modify)."""
        return self._data

    # ------------------------------------------------------------------ Backend API

    def _require_open(self) -> None:
        if self._closed:
            raise SimulationError("the backend is closed; create a new one")

    def reset(
        self,
        joint_positions: FloatArray,
        base_xy_in_world: tuple[float, float] = (0.0, 0.0),
        base_yaw: float = 0.0,
    ) -> Observation:
        """Clear the simulation and stand the robot at rest with both soles on the ground.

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
        m, d = self._model, self._data
        mujoco.mj_resetData(m, d)
        base_qpos = m.jnt_qposadr[m.body_jntadr[self._base_body]]
        d.qpos[base_qpos : base_qpos + 3] = (x, y, _PLACEMENT_HEIGHT)
        d.qpos[base_qpos + 3 : base_qpos + 7] = (
            math.cos(base_yaw / 2.0), 0.0, 0.0, math.sin(base_yaw / 2.0)
        )
        d.qpos[self._qpos_adr] = q
        mujoco.mj_kinematics(m, d)
        heights = []
        for side, body in zip(("l_sole", "r_sole"), self._sole_bodies, strict=True):
            z_axis = d.xmat[body].reshape(3, 3)[:, 2]
            tilt = math.acos(max(-1.0, min(1.0, float(z_axis[2]))))
            if tilt > _FLAT_FOOT_TOLERANCE:
                raise SimulationError(
                    f"{side} is tilted {math.degrees(tilt):.2f} deg from flat under an upright"
                    f" pelvis; reset needs joint positions with flat feet (<="
                    f" {math.degrees(_FLAT_FOOT_TOLERANCE):.1f} deg)"
                )
            heights.append(float(d.xpos[body][2]))
        if abs(heights[0] - heights[1]) > _SOLE_HEIGHT_TOLERANCE:
            raise SimulationError(
                f"the soles are {abs(heights[0] - heights[1]) * 1000:.1f} mm apart in height;"
                f" reset stands the robot on both feet (<= {_SOLE_HEIGHT_TOLERANCE * 1000:.0f}"
                " mm)"
            )
        d.qpos[base_qpos + 2] = _PLACEMENT_HEIGHT - min(heights)
        self._armature_in_inertia = np.full(len(self._dof_adr), self._servo_gain * self._config.dt)
        m.dof_armature[self._dof_adr] = self._armature_in_inertia
        mujoco.mj_forward(m, d)  # kinematics and the inertia matrix the first step reads
        self._servo_repeats = 0
        self._step_count = 0
        self._torques = np.zeros(len(self._joint_names))
        self._contacts = []
        self._left_force = np.zeros(3)
        self._right_force = np.zeros(3)
        self._zmp = np.full(3, np.nan)
        self._is_reset = True
        return self._observe()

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
            None
            if command.velocities is None
            else check_joint_vector("command velocities", command.velocities, self._joint_names)
        )
        m, d, cfg = self._model, self._data, self._config
        q = d.qpos[self._qpos_adr]
        qd = d.qvel[self._dof_adr]
        # PyBullet's POSITION_CONTROL velocity target (module docstring).
        target_velocity = qd + cfg.position_gain * (positions - q) / cfg.dt
        if velocities is not None:
            target_velocity = target_velocity + cfg.velocity_gain * (velocities - qd)
        else:
            target_velocity = target_velocity - cfg.velocity_gain * qd
        # The velocity servo kv * (v* - qd), its implicit part as the armature kv * dt; a
        # servo whose torque would exceed its limit gives the limit, without armature.
        explicit = self._servo_gain * (target_velocity - qd)
        inertia = d.M[self._diagonal_adr] - self._armature_in_inertia
        armature = self._servo_gain * cfg.dt
        predicted = explicit * inertia / (inertia + armature)
        saturated = np.abs(predicted) > self._effort_limits
        direction = np.sign(predicted)
        d.xfrc_applied[:] = 0.0
        for first, stop, body, force in self._pushes:
            if first <= self._step_count < stop:
                d.xfrc_applied[body, :3] += force
        mujoco.mj_getState(m, d, self._state, _STEP_STATE)
        for attempt in range(_SERVO_PASSES):
            torque = np.where(saturated, direction * self._effort_limits, explicit)
            armature_used = np.where(saturated, 0.0, armature)
            m.dof_armature[self._dof_adr] = armature_used
            d.ctrl[self._actuator_ids] = torque
            mujoco.mj_step(m, d)
            # What a servo below its limit applied: its torque minus what its armature took.
            implicit = self._servo_gain * (target_velocity - d.qvel[self._dof_adr])
            # The prediction knows only the joint's own inertia; the step tells the truth: a
            # servo that applied more than its limit saturates, one whose limit torque drove
            # the joint past v* did not need it.
            over = ~saturated & (np.abs(implicit) > self._effort_limits)
            past = saturated & (np.sign(implicit) != direction)
            if not (over.any() or past.any()) or attempt == _SERVO_PASSES - 1:
                break
            self._servo_repeats += 1
            direction = np.where(over, np.sign(implicit), direction)
            saturated = (saturated | over) & ~past
            mujoco.mj_setState(m, d, self._state, _STEP_STATE)
        self._armature_in_inertia = armature_used
        self._step_count += 1
        self._torques = np.where(saturated, torque, implicit)
        self._summarise_contacts()
        mujoco.mj_kinematics(m, d)  # poses at the end of the step
        return self._observe()

    def _summarise_contacts(self) -> None:
        """Per-foot forces, the centre of pressure and the contact points of the last step."""
        m, d = self._model, self._data
        left = np.zeros(3)
        right = np.zeros(3)
        moment_x = moment_y = total_normal = 0.0
        contacts: list[tuple[int, FloatArray, float]] = []
        wrench = self._contact_force
        for i in range(d.ncon):
            contact = d.contact[i]
            if contact.efc_address < 0:
                continue
            g1, g2 = int(contact.geom1), int(contact.geom2)
            if g1 == self._floor_geom:
                robot_geom, sign = g2, 1.0  # the force acts on geom2 along the normal
            elif g2 == self._floor_geom:
                robot_geom, sign = g1, -1.0
            else:
                continue
            mujoco.mj_contactForce(m, d, i, wrench)
            frame = contact.frame.reshape(3, 3)  # rows: normal, tangent 1, tangent 2
            force_in_world = sign * (frame.T @ wrench[:3])
            normal_force = float(wrench[0])
            side = int(self._geom_side[robot_geom])
            if side == 0:
                left += force_in_world
            elif side == 1:
                right += force_in_world
            point = np.array(contact.pos)
            if normal_force > 0.0:
                moment_x += normal_force * float(point[0])
                moment_y += normal_force * float(point[1])
                total_normal += normal_force
            contacts.append((side, point, normal_force))
        self._left_force = left
        self._right_force = right
        self._contacts = contacts
        if total_normal > 0.0:
            self._zmp = np.array([moment_x / total_normal, moment_y / total_normal, 0.0])
        else:
            self._zmp = np.full(3, np.nan)

    def _observe(self) -> Observation:
        m, d, cfg = self._model, self._data, self._config
        base = self._base_body
        base_rotation = d.xmat[base].reshape(3, 3).copy()
        base_position = d.xpos[base].copy()
        dof = m.jnt_dofadr[m.body_jntadr[base]]
        linear = d.qvel[dof : dof + 3].copy()  # world frame, at the base_link origin
        omega = base_rotation @ d.qvel[dof + 3 : dof + 6]  # local -> world
        ux, uy, uz = (float(v) for v in linear)
        if self._step_count:
            px, py, pz = self._previous_base_velocity
            rate = 1.0 / cfg.dt
            acceleration = np.array([(ux - px) * rate, (uy - py) * rate, (uz - pz) * rate])
        else:
            acceleration = np.zeros(3)
        self._previous_base_velocity = (ux, uy, uz)
        specific_force = acceleration + np.array([0.0, 0.0, cfg.gravity])
        com = self._masses @ d.xipos[1:] / self._total_mass
        left_sole, right_sole = self._sole_bodies
        return Observation(
            time=self._step_count * cfg.dt,
            step_count=self._step_count,
            joint_positions=d.qpos[self._qpos_adr].copy(),
            joint_velocities=d.qvel[self._dof_adr].copy(),
            joint_torques=self._torques.copy(),
            base_position_in_world=base_position,
            base_orientation_in_world=quaternion_from_matrix(base_rotation),
            base_linear_velocity_in_world=linear,
            base_angular_velocity_in_world=omega,
            com_position_in_world=com,
            zmp_in_world=self._zmp.copy(),
            left_foot_force_in_world=self._left_force.copy(),
            right_foot_force_in_world=self._right_force.copy(),
            left_sole_position_in_world=d.xpos[left_sole].copy(),
            left_sole_orientation_in_world=_wxyz_to_xyzw(d.xquat[left_sole]),
            right_sole_position_in_world=d.xpos[right_sole].copy(),
            right_sole_orientation_in_world=_wxyz_to_xyzw(d.xquat[right_sole]),
            imu_angular_velocity_in_base=base_rotation.T @ omega,
            imu_linear_acceleration_in_base=base_rotation.T @ specific_force,
        )

    # ------------------------------------------------------------------ extras

    def _require_reset(self, what: str) -> None:
        self._require_open()
        if not self._is_reset:
            raise SimulationError(f"{what}() called before reset()")

    def foot_contact_points(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The ground contacts of each foot after the last step.

        Returns:
            Left foot contact points (K, 3) [m] (MuJoCo's contact positions: midway in the
            penetration, a fraction of a millimetre below z = 0) and their normal forces
            (K,) [N], then the same for the right foot.

        Raises:
            SimulationError: Called before :meth:`reset` or after :meth:`close`.
        """
        self._require_reset("foot_contact_points")
        result = []
        for side in (0, 1):
            mine = [(p, f) for s, p, f in self._contacts if s == side]
            result.append(np.array([p for p, _ in mine]).reshape(-1, 3))
            result.append(np.array([f for _, f in mine], dtype=float))
        return result[0], result[1], result[2], result[3]

    def sole_poses_in_world(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Current sole-frame poses: left origin (3,) [m], quaternion (x, y, z, w), right ones.

        Raises:
            SimulationError: Called before :meth:`reset` or after :meth:`close`.
        """
        self._require_reset("sole_poses_in_world")
        d = self._data
        left, right = self._sole_bodies
        return (
            d.xpos[left].copy(),
            _wxyz_to_xyzw(d.xquat[left]),
            d.xpos[right].copy(),
            _wxyz_to_xyzw(d.xquat[right]),
        )

    def _body(self, link_name: str) -> int:
        if link_name not in self._body_id_by_name:
            raise SimulationError(
                f"{link_name!r} is not a link of the robot; links:"
                f" {sorted(self._body_id_by_name)}"
            )
        return self._body_id_by_name[link_name]

    def link_mass(self, link_name: str) -> float:
        """Mass of one link as simulated [kg].

        Raises:
            SimulationError: Unknown link.
        """
        self._require_open()
        return float(self._model.body_mass[self._body(link_name)])

    def link_frame_and_com_in_world(self, link_name: str) -> tuple[FloatArray, FloatArray]:
        """Current position of one link's URDF frame origin (3,) [m] and of its COM (3,) [m].

        Raises:
            SimulationError: Unknown link, or called before :meth:`reset`.
        """
        body = self._body(link_name)
        self._require_reset("link_frame_and_com_in_world")
        return self._data.xpos[body].copy(), self._data.xipos[body].copy()

    def link_orientation_in_world(self, link_name: str) -> FloatArray:
        """Current orientation of one link's URDF frame, quaternion (x, y, z, w).

        Raises:
            SimulationError: Unknown link, or called before :meth:`reset`.
        """
        body = self._body(link_name)
        self._require_reset("link_orientation_in_world")
        return _wxyz_to_xyzw(self._data.xquat[body])

    def close(self) -> None:
        """Mark the backend closed (MuJoCo's memory goes with the object). Idempotent."""
        self._closed = True
        self._is_reset = False

