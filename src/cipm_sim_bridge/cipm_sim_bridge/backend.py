"""Simulator backend interface: reset / step / close, and the plain data it exchanges.

Controllers (the offline walk, the sim bridge node) talk to a :class:`Backend` only, never to
the simulator itself, so the simulator can be swapped (PyBullet today) without touching them.
A backend is stepped: :meth:`Backend.step` takes one :class:`JointCommand` and advances the
physics by exactly one period ``dt``, returning the :class:`Observation` at the new time.
Time is counted in physics steps from the last :meth:`Backend.reset`; no wall clock is read.

Frames follow REP-103 (x forward, y left, z up, SI units). The world frame is the ``odom``
frame of the walk: its origin lies on the ground, and the ground is the plane z = 0.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field, replace
from types import TracebackType

import numpy as np

from cipm_core.constants import GRAVITY, PHYSICS_DT
from cipm_core.errors import ParameterError, SimulationError
from cipm_core.rotations import roll_pitch_yaw
from cipm_core.types import FloatArray
from cipm_sim_bridge.imu import ImuSample


def _check_finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ParameterError(f"{name} is {value}; it must be a finite number")


@dataclass(frozen=True)
class ExternalPush:
    """A constant external force on one link during a time window.

    The force is applied at the link's centre of mass, expressed in the world frame, on every
    physics step whose start time ``t`` satisfies ``start_time <= t < start_time + duration``
    (the window is rounded to whole physics steps).

    Attributes:
        start_time: Time the push starts [s], >= 0.
        duration: Length of the push [s], > 0.
        force_in_world: Force vector (fx, fy, fz) in the world frame [N].
        link_name: URDF link the force acts on (``base_link`` for the pelvis).
    """

    start_time: float  # [s]
    duration: float  # [s]
    force_in_world: tuple[float, float, float]  # [N]
    link_name: str = "torso"

    def __post_init__(self) -> None:
        _check_finite("push start_time", self.start_time)
        _check_finite("push duration", self.duration)
        if self.start_time < 0.0:
            raise ParameterError(f"push start_time {self.start_time} s is negative; need >= 0")
        if self.duration <= 0.0:
            raise ParameterError(f"push duration {self.duration} s must be > 0")
        if len(self.force_in_world) != 3:
            raise ParameterError(
                f"push force_in_world has {len(self.force_in_world)} components; need 3"
            )
        for component in self.force_in_world:
            _check_finite("push force component", component)
        if not self.link_name:
            raise ParameterError("push link_name is empty; give a URDF link name")

    @property
    def end_time(self) -> float:
        """Time the push stops [s]."""
        return self.start_time + self.duration


ENGINES = ("pybullet", "mujoco")
"""The physics engines a :class:`SimulationConfig` may name (``engine``), the default first."""


@dataclass(frozen=True)
class SimulationConfig:
    """Settings of a simulated run (the physics, the joint servos and the disturbances).

    The defaults are the measured ones of docs/design.md section 7: a 2 ms step with 50 solver
    iterations (5 falls, 10 drifts), small joint damping (1.0 N·m·s/rad falls), rigid contact.

    Attributes:
        dt: Physics step [s].
        solver_iterations: Constraint solver iterations per step.
        gui: Open a PyBullet window instead of running headless (DIRECT).
        urdf_path: Robot URDF; empty for the project's own
            (``cipm_core.robot.description.default_urdf_path()``).
        gravity: Gravity magnitude, acting along -z [m/s^2].
        position_gain: Servo position gain (PyBullet ``positionGain``, per step; see the
            PyBullet backend for the servo law) [-].
        velocity_gain: Servo velocity gain (PyBullet ``velocityGain``) [-].
        effort_scale: Factor on the URDF effort limits used as the servo torque limit [-].
        joint_damping: Viscous damping of every joint [N·m·s/rad]; None keeps the URDF's
            ``<dynamics damping>``.
        lateral_friction: Coulomb friction coefficient of the ground and the feet [-].
        trunk_link_name: URDF link whose COM ``trunk_com_offset`` displaces.
        trunk_com_offset: Displacement of the simulated trunk's COM, in the trunk link frame,
            from where the URDF (and so the planner) puts it [m]. Models a mass-model error.
        pushes: External forces applied during the run.
        foot_spinning_friction: Torsional (spinning) friction coefficient of the feet's
            ground contacts [m]: each contact resists a turn about its normal with up to this
            times its normal force. 0 (the default, PyBullet's) leaves the box foot without
            any: on a flat sole its corner contacts hold the yaw by their lever arms, but a
            foot on one corner (a toe or heel edge, or a rocking sole) then spins freely.
            The heel-toe gait sets :data:`HEEL_TOE_FOOT_SPINNING_FRICTION`
            (:func:`heel_toe_simulation`; docs/design.md section 12); the flat-foot preset
            keeps 0 and its results.
        engine: The physics engine (:data:`ENGINES`): ``"pybullet"`` (the default, the engine
            every measured result of docs/ was obtained with) or ``"mujoco"``
            (:mod:`cipm_sim_bridge.mujoco_backend`, headless only; docs/engines.md).
            :func:`cipm_sim_bridge.engines.make_backend` builds the backend it names.
    """

    dt: float = PHYSICS_DT  # [s]
    solver_iterations: int = 50
    gui: bool = False
    urdf_path: str = ""
    gravity: float = GRAVITY  # [m/s^2]
    position_gain: float = 0.1  # [-]
    velocity_gain: float = 1.0  # [-]
    effort_scale: float = 1.0  # [-]
    joint_damping: float | None = None  # [N·m·s/rad]
    lateral_friction: float = 1.0  # [-]
    trunk_link_name: str = "torso"
    trunk_com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m]
    pushes: tuple[ExternalPush, ...] = field(default_factory=tuple)
    foot_spinning_friction: float = 0.0  # [m]
    engine: str = field(default="pybullet", metadata={"choices": ENGINES})

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ParameterError(
                f"engine {self.engine!r} is not a simulator of this project; allowed:"
                f" {', '.join(ENGINES)}"
            )
        if self.gui and self.engine != "pybullet":
            raise ParameterError(
                f"gui needs engine 'pybullet'; the {self.engine} backend runs headless only"
            )
        for name in (
            "dt",
            "gravity",
            "position_gain",
            "velocity_gain",
            "effort_scale",
            "lateral_friction",
            "foot_spinning_friction",
        ):
            _check_finite(name, float(getattr(self, name)))
        if not 1e-4 <= self.dt <= 0.02:
            raise ParameterError(f"dt {self.dt} s is outside the allowed 0.0001 .. 0.02 s")
        if not 1 <= self.solver_iterations <= 1000:
            raise ParameterError(
                f"solver_iterations {self.solver_iterations} is outside the allowed 1 .. 1000"
            )
        if self.gravity < 0.0:
            raise ParameterError(f"gravity {self.gravity} m/s^2 is negative; give a magnitude")
        if not 0.0 < self.position_gain <= 1.0:
            raise ParameterError(
                f"position_gain {self.position_gain} is outside the allowed (0, 1]"
            )
        if not 0.0 <= self.velocity_gain <= 10.0:
            raise ParameterError(
                f"velocity_gain {self.velocity_gain} is outside the allowed 0 .. 10"
            )
        if not 0.0 < self.effort_scale <= 10.0:
            raise ParameterError(f"effort_scale {self.effort_scale} is outside (0, 10]")
        if self.joint_damping is not None:
            _check_finite("joint_damping", self.joint_damping)
            if self.joint_damping < 0.0:
                raise ParameterError(
                    f"joint_damping {self.joint_damping} N·m·s/rad is negative; need >= 0"
                )
        if self.lateral_friction < 0.0:
            raise ParameterError(f"lateral_friction {self.lateral_friction} is negative")
        if len(self.trunk_com_offset) != 3:
            raise ParameterError(
                f"trunk_com_offset has {len(self.trunk_com_offset)} components; need 3"
            )
        for component in self.trunk_com_offset:
            _check_finite("trunk_com_offset component", component)
        if max(abs(c) for c in self.trunk_com_offset) > 0.2:
            raise ParameterError(
                f"trunk_com_offset {self.trunk_com_offset} m has a component beyond 0.2 m"
            )
        for push in self.pushes:
            if not isinstance(push, ExternalPush):
                raise ParameterError(f"pushes must hold ExternalPush values, got {push!r}")
        if not 0.0 <= self.foot_spinning_friction <= 0.1:
            raise ParameterError(
                f"foot_spinning_friction {self.foot_spinning_friction} m is outside the allowed"
                " 0 .. 0.1 m"
            )


HEEL_TOE_FOOT_SPINNING_FRICTION = 0.01  # [m]
"""Spinning friction of the feet for the heel-toe gait [m].

A 40 mm stretch of a toe or heel edge pressed evenly with friction coefficient 1 resists a turn
about the vertical with mu * N * L / 4 = 0.01 m times its load N; measured in docs/design.md
section 12: without it the box foot, which PyBullet lets rest on a single corner, spins
(7-8 degrees per step in the fast heel-toe walk) and the walk loses up to 19 % of its
distance; with it every model walks within 0.4 %.
"""


def heel_toe_simulation(config: SimulationConfig | None = None) -> SimulationConfig:
    """The simulator settings for a heel-toe walk: ``config`` with the feet's spinning friction.

    Args:
        config: Base settings; the defaults if None.

    Returns:
        ``config`` with ``foot_spinning_friction`` = :data:`HEEL_TOE_FOOT_SPINNING_FRICTION`.
    """
    base = config if config is not None else SimulationConfig()
    return replace(base, foot_spinning_friction=HEEL_TOE_FOOT_SPINNING_FRICTION)


@dataclass(frozen=True)
class JointCommand:
    """Servo targets for every actuated joint, in the backend's joint order.

    Attributes:
        positions: Target joint angles, shape (n_joints,) [rad].
        velocities: Target joint velocities, shape (n_joints,) [rad/s]; None for zero.
    """

    positions: FloatArray
    velocities: FloatArray | None = None


@dataclass(frozen=True)
class Observation:
    """The simulated robot's state after a physics step (or after a reset).

    Attributes:
        time: Simulated time since the reset [s] (``step_count * dt``).
        step_count: Physics steps since the reset.
        joint_positions: Joint angles, shape (n_joints,) [rad].
        joint_velocities: Joint velocities, shape (n_joints,) [rad/s].
        joint_torques: Torques the joint motors applied during the last step, shape
            (n_joints,) [N·m] (zero right after a reset).
        base_position_in_world: Origin of the URDF ``base_link`` frame (pelvis), shape (3,) [m].
        base_orientation_in_world: Orientation of ``base_link`` as a unit quaternion
            (x, y, z, w), shape (4,).
        base_linear_velocity_in_world: Velocity of the ``base_link`` origin, shape (3,) [m/s].
        base_angular_velocity_in_world: Angular velocity of ``base_link``, shape (3,) [rad/s].
        com_position_in_world: Whole-body centre of mass, shape (3,) [m].
        zmp_in_world: Measured ZMP (centre of pressure of the ground contact forces), shape
            (3,) [m], z = 0; all NaN when nothing touches the ground.
        left_foot_force_in_world: Total ground reaction force on the left foot, shape (3,) [N].
        right_foot_force_in_world: Total ground reaction force on the right foot, shape (3,)
            [N].
        left_sole_position_in_world: Origin of the ``l_sole`` frame, shape (3,) [m].
        left_sole_orientation_in_world: ``l_sole`` quaternion (x, y, z, w), shape (4,).
        right_sole_position_in_world: Origin of the ``r_sole`` frame, shape (3,) [m].
        right_sole_orientation_in_world: ``r_sole`` quaternion (x, y, z, w), shape (4,).
        imu_angular_velocity_in_base: What a pelvis IMU's gyroscope measures: the angular
            velocity of ``base_link`` in the ``base_link`` frame, shape (3,) [rad/s] (default
            zero).
        imu_linear_acceleration_in_base: What a pelvis IMU's accelerometer measures: the
            specific force (acceleration of the ``base_link`` origin minus gravity) in the
            ``base_link`` frame, shape (3,) [m/s^2] (default (0, 0, +g): an upright pelvis at
            rest).
    """

    time: float
    step_count: int
    joint_positions: FloatArray
    joint_velocities: FloatArray
    joint_torques: FloatArray
    base_position_in_world: FloatArray
    base_orientation_in_world: FloatArray
    base_linear_velocity_in_world: FloatArray
    base_angular_velocity_in_world: FloatArray
    com_position_in_world: FloatArray
    zmp_in_world: FloatArray
    left_foot_force_in_world: FloatArray
    right_foot_force_in_world: FloatArray
    left_sole_position_in_world: FloatArray
    left_sole_orientation_in_world: FloatArray
    right_sole_position_in_world: FloatArray
    right_sole_orientation_in_world: FloatArray
    imu_angular_velocity_in_base: FloatArray = field(default_factory=lambda: np.zeros(3))
    imu_linear_acceleration_in_base: FloatArray = field(
        default_factory=lambda: np.array([0.0, 0.0, GRAVITY])
    )

    @property
    def imu(self) -> ImuSample:
        """The true reading of an IMU at the ``base_link`` origin (:mod:`cipm_sim_bridge.imu`)."""
        return ImuSample(
            self.base_orientation_in_world,
            self.imu_angular_velocity_in_base,
            self.imu_linear_acceleration_in_base,
        )

    @property
    def base_roll_pitch_yaw(self) -> FloatArray:
        """Base orientation as roll, pitch, yaw (Z-Y-X Euler angles), shape (3,) [rad]."""
        return np.array(roll_pitch_yaw(self.base_orientation_in_world))

    @property
    def total_contact_force_in_world(self) -> FloatArray:
        """Sum of the ground reaction forces on both feet, shape (3,) [N]."""
        return self.left_foot_force_in_world + self.right_foot_force_in_world


def check_joint_vector(
    name: str, values: FloatArray | None, joint_names: tuple[str, ...]
) -> FloatArray:
    """``values`` as a float array of one finite value per joint, in ``joint_names`` order.

    Raises:
        SimulationError: Another shape, or a NaN or inf, naming ``name`` and the joint order.
    """
    array = np.asarray(values, dtype=np.float64)
    n = len(joint_names)
    if array.shape != (n,):
        raise SimulationError(
            f"{name} has shape {array.shape}; expected ({n},) in the order"
            f" {', '.join(joint_names)}"
        )
    if not np.isfinite(array).all():
        raise SimulationError(f"{name} contains NaN or inf: {array}")
    return array


class Backend(abc.ABC):
    """A stepped simulator of the biped: reset, then step one ``dt`` at a time, then close.

    Usable as a context manager (``with PyBulletBackend(config) as sim: ...``), which closes
    it on exit. Implementations raise :class:`cipm_core.errors.SimulationError` when used
    out of order (step before reset, use after close) or with a malformed command.
    """

    @property
    @abc.abstractmethod
    def joint_names(self) -> tuple[str, ...]:
        """Names of the actuated joints, in the order of every joint array."""

    @property
    @abc.abstractmethod
    def dt(self) -> float:
        """Physics step [s]."""

    @property
    @abc.abstractmethod
    def urdf_path(self) -> str:
        """The robot's URDF file (the text a bridge publishes as /robot_description)."""

    @abc.abstractmethod
    def reset(
        self,
        joint_positions: FloatArray,
        base_xy_in_world: tuple[float, float] = (0.0, 0.0),
        base_yaw: float = 0.0,
    ) -> Observation:
        """Start a new run with the robot standing at rest on the ground.

        Args:
            joint_positions: Initial joint angles, shape (n_joints,) [rad]; they must give
                flat feet under an upright pelvis.
            base_xy_in_world: Horizontal position of the ``base_link`` origin [m]; its height
                is chosen so that the soles exactly touch the ground.
            base_yaw: Heading of the pelvis about z [rad].

        Returns:
            The observation at time 0.
        """

    @abc.abstractmethod
    def step(self, command: JointCommand) -> Observation:
        """Apply ``command`` for one physics step and return the state at the new time.

        Args:
            command: Servo targets for every joint.

        Returns:
            The observation ``dt`` later than the previous one.
        """

    @abc.abstractmethod
    def close(self) -> None:
        """Release the simulator. Idempotent."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
