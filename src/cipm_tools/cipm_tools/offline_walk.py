"""Plan -> inverse kinematics -> simulate, in one process and without ROS.

The pipeline the ROS nodes run, as plain function calls: a planned
:class:`~cipm_core.gait.trajectory.WalkTrajectory` is turned into joint targets by the
whole-body-COM inverse kinematics of :mod:`cipm_core.wholebody.walk_ik`, and the targets drive
a :class:`~cipm_sim_bridge.backend.Backend` one physics step per pattern sample, through the
:class:`~cipm_sim_bridge.stabilizer.AnkleStabilizer` (the same for every model). Used by the
tests, the benchmarks and the ROS-free model comparison.

Timing: the pattern's sample time must equal the physics step. The robot is reset standing in
the posture of sample 0 at simulated time 0; physics step k (from ``t_k`` to ``t_{k+1}``)
servos to the targets of sample k + 1, so the observation after it is compared with sample
k + 1 of the plan. After the last sample the final posture is held for ``settle_time``, so a
fall right after the robot stops counts. Every array of a :class:`WalkResult` has one row per
observation: row 0 is the state after the reset, row k the state after k physics steps.

Heel-strike and toe-off: a plan with pitched feet (``plan_walk(..., foot_rotation=...)``) runs
the same way. The IK solves the pitched soles (:func:`~cipm_core.wholebody.walk_ik.solve_walk_ik`
with the plan's pitches and pivots), the stabiliser gets both feet's planned contact states
and pitches per sample (ankle feedback only on FLAT stance feet; a pitched swing foot keeps
its planned orientation), and, unless the caller gives its own simulator settings, the
heel-toe walk runs with the feet's spinning friction of
:func:`cipm_sim_bridge.backend.heel_toe_simulation` (docs/design.md section 12). A flat-foot
plan runs exactly as it always has.

Fall criteria (:class:`WalkCriteria`, the project's definition of walking): trunk roll and pitch
within 15 degrees, pelvis height above 70 % of its standing height, and, for the walk as a
whole, the distance walked within 15 % of the planned one. The simulation stops at the first
sample that breaks a fall criterion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from cipm_core.errors import ParameterError
from cipm_core.gait import POINT_MASS_ONLY
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.parameters import GaitParameters, ModelParameters
from cipm_core.gait.pattern import plan_walk
from cipm_core.gait.pendulum import PendulumModel
from cipm_core.gait.trajectory import ContactState, SupportPhase, WalkTrajectory
from cipm_core.robot.description import load_robot_description
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.rotations import roll_pitch_yaw
from cipm_core.types import FloatArray
from cipm_core.wholebody.walk_ik import WalkJointPlan, solve_walk_trajectory_ik
from cipm_core.wholebody.zmp_tracking import ZmpTrackingParameters, track_walk_zmp
from cipm_sim_bridge.backend import (
    Backend,
    JointCommand,
    Observation,
    SimulationConfig,
    heel_toe_simulation,
)
from cipm_sim_bridge.engines import make_backend
from cipm_sim_bridge.stabilizer import AnkleStabilizer, StabilizerConfig

_DT_TOLERANCE = 1e-12  # [s] pattern sample time vs physics step
_Scalar = TypeVar("_Scalar", bound=np.generic)


@dataclass(frozen=True)
class WalkCriteria:
    """When a simulated walk counts as a fall or a failure.

    Attributes:
        max_tilt: Largest |roll| and |pitch| of the pelvis [rad].
        min_height_ratio: Smallest pelvis height as a share of its standing height [-].
        distance_tolerance: Largest |walked - planned| / planned distance [-].
    """

    max_tilt: float = math.radians(15.0)  # [rad]
    min_height_ratio: float = 0.7  # [-]
    distance_tolerance: float = 0.15  # [-]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_tilt) and 0.0 < self.max_tilt < math.pi / 2):
            raise ParameterError(f"max_tilt {self.max_tilt} rad is outside (0, pi/2)")
        if not (math.isfinite(self.min_height_ratio) and 0.0 < self.min_height_ratio < 1.0):
            raise ParameterError(f"min_height_ratio {self.min_height_ratio} is outside (0, 1)")
        if not (math.isfinite(self.distance_tolerance) and 0.0 < self.distance_tolerance < 1.0):
            raise ParameterError(f"distance_tolerance {self.distance_tolerance} is outside (0, 1)")

    def fall(self, roll: float, pitch: float, height_ratio: float, time: float) -> str:
        """Why one sample is a fall (tilt, then height), or "" if it is not.

        Args:
            roll: Pelvis roll [rad].
            pitch: Pelvis pitch [rad].
            height_ratio: Pelvis height over its standing height [-].
            time: Sample time, for the message [s].

        Returns:
            The failure message, empty when the sample is upright.
        """
        if abs(roll) > self.max_tilt or abs(pitch) > self.max_tilt:
            return (
                f"pelvis tilt roll {math.degrees(roll):.1f} deg, pitch"
                f" {math.degrees(pitch):.1f} deg beyond {math.degrees(self.max_tilt):.0f}"
                f" deg at t = {time:.3f} s"
            )
        if height_ratio < self.min_height_ratio:
            return (
                f"pelvis at {height_ratio:.0%} of its standing height (< "
                f"{self.min_height_ratio:.0%}) at t = {time:.3f} s"
            )
        return ""


@dataclass(frozen=True)
class WalkSummary:
    """Outcome of a simulated walk.

    Attributes:
        fell: A fall criterion broke (tilt or pelvis height).
        completed: The whole pattern and the settle time were simulated (no fall).
        succeeded: Completed and the distance walked is within tolerance.
        failure: What went wrong, with the time; empty when it succeeded.
        max_abs_roll: Largest |pelvis roll| [rad].
        max_abs_pitch: Largest |pelvis pitch| [rad].
        min_height_ratio: Smallest pelvis height over its standing height [-].
        planned_distance: Planned pelvis displacement over the walk [m].
        distance_walked: Simulated pelvis displacement along the planned direction [m].
        distance_error_ratio: (walked - planned) / planned [-].
        final_yaw: Pelvis heading at the end [rad].
        abs_torque_integral: Sum over joints of the time integral of |torque| [N·m·s].
    """

    fell: bool
    completed: bool
    succeeded: bool
    failure: str
    max_abs_roll: float  # [rad]
    max_abs_pitch: float  # [rad]
    min_height_ratio: float  # [-]
    planned_distance: float  # [m]
    distance_walked: float  # [m]
    distance_error_ratio: float  # [-]
    final_yaw: float  # [rad]
    abs_torque_integral: float  # [N·m·s]


@dataclass(frozen=True)
class WalkResult:
    """Everything a simulated walk produced, sampled every physics step.

    All per-sample arrays have the same first dimension M (observations: the reset plus one
    per physics step; M is smaller than the planned length if the robot fell).

    Attributes:
        model: Pendulum model of the plan.
        dt: Physics step = pattern sample time [s].
        joint_names: Column order of the joint arrays.
        time: Simulated time, shape (M,) [s].
        joint_targets: Servo targets after the stabiliser (the ones applied during the step
            that ended at this sample; the reset posture for row 0), shape (M, 12) [rad].
        joint_positions: Measured joint angles, shape (M, 12) [rad].
        joint_velocities: Measured joint velocities, shape (M, 12) [rad/s].
        joint_torques: Joint motor torques, shape (M, 12) [N·m].
        base_position: ``base_link`` origin, shape (M, 3) [m].
        base_orientation: ``base_link`` quaternion (x, y, z, w), shape (M, 4).
        base_roll_pitch_yaw: ``base_link`` Z-Y-X Euler angles, shape (M, 3) [rad].
        imu_angular_velocity: The true pelvis IMU's angular velocity, ``base_link`` frame,
            shape (M, 3) [rad/s] (its orientation is ``base_orientation``).
        imu_linear_acceleration: The true pelvis IMU's specific force, ``base_link`` frame,
            shape (M, 3) [m/s^2].
        com_position: Simulated whole-body COM, shape (M, 3) [m].
        zmp_measured: Centre of pressure of the ground contacts, shape (M, 3) [m] (NaN rows
            without contact).
        left_foot_force: Ground reaction on the left foot, shape (M, 3) [N].
        right_foot_force: Ground reaction on the right foot, shape (M, 3) [N].
        support_phase: Planned ``SupportPhase`` per sample, shape (M,) int8.
        foot_contact: Planned ``ContactState`` of the left and right foot per sample (what the
            stabiliser was given), shape (M, 2) int8.
        com_reference: Planned COM, shape (M, 3) [m].
        zmp_reference: Planned ZMP, shape (M, 3) [m].
        pelvis_reference: Pelvis position from the inverse kinematics, shape (M, 3) [m].
        summary: Fall / distance / energy summary.
        plan: The planned walk.
        joint_plan: The inverse-kinematics solution of the whole plan.
    """

    model: str
    dt: float
    joint_names: tuple[str, ...]
    time: FloatArray
    joint_targets: FloatArray
    joint_positions: FloatArray
    joint_velocities: FloatArray
    joint_torques: FloatArray
    base_position: FloatArray
    base_orientation: FloatArray
    base_roll_pitch_yaw: FloatArray
    imu_angular_velocity: FloatArray
    imu_linear_acceleration: FloatArray
    com_position: FloatArray
    zmp_measured: FloatArray
    left_foot_force: FloatArray
    right_foot_force: FloatArray
    support_phase: NDArray[np.int8]
    foot_contact: NDArray[np.int8]
    com_reference: FloatArray
    zmp_reference: FloatArray
    pelvis_reference: FloatArray
    summary: WalkSummary
    plan: WalkTrajectory = field(repr=False)
    joint_plan: WalkJointPlan = field(repr=False)

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def abs_torque_integral_per_joint(self) -> FloatArray:
        """Time integral of |torque| per joint, shape (12,) [N·m·s].

        Backward rectangle, as :mod:`cipm_core.energy`: sample k carries the torque
        held over the step that ended at it; row 0 (the reset) has weight 0.
        """
        return np.sum(np.abs(self.joint_torques[1:]), axis=0) * self.dt


class _Recorder:
    """Preallocated per-sample arrays, filled one observation at a time."""

    def __init__(self, capacity: int, n_joints: int) -> None:
        self.count = 0
        self.time = np.empty(capacity)
        self.targets = np.empty((capacity, n_joints))
        self.positions = np.empty((capacity, n_joints))
        self.velocities = np.empty((capacity, n_joints))
        self.torques = np.empty((capacity, n_joints))
        self.base_position = np.empty((capacity, 3))
        self.base_orientation = np.empty((capacity, 4))
        self.rpy = np.empty((capacity, 3))
        self.gyro = np.empty((capacity, 3))
        self.accel = np.empty((capacity, 3))
        self.com = np.empty((capacity, 3))
        self.zmp = np.empty((capacity, 3))
        self.left = np.empty((capacity, 3))
        self.right = np.empty((capacity, 3))

    def add(self, observation: Observation, targets: FloatArray) -> FloatArray:
        k = self.count
        self.time[k] = observation.time
        self.targets[k] = targets
        self.positions[k] = observation.joint_positions
        self.velocities[k] = observation.joint_velocities
        self.torques[k] = observation.joint_torques
        self.base_position[k] = observation.base_position_in_world
        self.base_orientation[k] = observation.base_orientation_in_world
        self.rpy[k] = roll_pitch_yaw(observation.base_orientation_in_world)
        self.gyro[k] = observation.imu_angular_velocity_in_base
        self.accel[k] = observation.imu_linear_acceleration_in_base
        self.com[k] = observation.com_position_in_world
        self.zmp[k] = observation.zmp_in_world
        self.left[k] = observation.left_foot_force_in_world
        self.right[k] = observation.right_foot_force_in_world
        self.count += 1
        return self.rpy[k]


def _extend(array: NDArray[_Scalar], length: int) -> NDArray[_Scalar]:
    """``array`` with its last row repeated up to ``length`` rows."""
    if array.shape[0] >= length:
        return array[:length]
    tail = np.repeat(array[-1:], length - array.shape[0], axis=0)
    return np.concatenate([array, tail])


def simulate_walk(
    plan: WalkTrajectory,
    backend: Backend,
    *,
    stabilizer: StabilizerConfig | None = None,
    criteria: WalkCriteria | None = None,
    settle_time: float = 0.5,
    kinematics: RobotKinematics | None = None,
    joint_plan: WalkJointPlan | None = None,
    zmp_tracking: ZmpTrackingParameters | None = None,
) -> WalkResult:
    """Walk a planned trajectory in the simulator (inverse kinematics included).

    Args:
        plan: The planned walk; its ``dt`` must equal the backend's physics step.
        backend: The simulator; it is reset here (not closed).
        stabilizer: Stabiliser gains; None for the defaults (on).
        criteria: Fall and distance criteria; None for the defaults.
        settle_time: Time the final posture is held after the last sample [s].
        kinematics: Robot kinematics for the inverse kinematics and the stabiliser; None
            reads the project's URDF.
        joint_plan: A precomputed inverse-kinematics solution of ``plan`` (skips the IK).
        zmp_tracking: Correct the COM reference for multibody ZMP tracking before the IK,
            chunk by chunk as the IK node does (:func:`cipm_core.robot.track_walk_zmp`);
            None (the default) for the plan as it is. Ignored with ``joint_plan``.

    Returns:
        The recorded walk and its summary.

    Raises:
        ParameterError: ``plan.dt`` differs from the physics step, the joint order differs,
            or ``settle_time`` is negative.
        UnreachableError: The plan asks a leg for more than its reach.
        JointLimitError: The plan needs an angle or velocity beyond a URDF limit.
    """
    if abs(plan.dt - backend.dt) > _DT_TOLERANCE:
        raise ParameterError(
            f"the pattern's sample time {plan.dt} s differs from the physics step"
            f" {backend.dt} s; plan with dt = {backend.dt} s (no resampling here)"
        )
    if not (math.isfinite(settle_time) and settle_time >= 0.0):
        raise ParameterError(f"settle_time {settle_time} s must be finite and >= 0")
    criteria = criteria if criteria is not None else WalkCriteria()
    model = kinematics if kinematics is not None else RobotKinematics(load_robot_description())
    if joint_plan is None:
        reference = plan
        if zmp_tracking is not None:
            reference = track_walk_zmp(model, plan, zmp_tracking).walk
        joint_plan = solve_walk_trajectory_ik(model, reference)
    if tuple(joint_plan.joint_names) != tuple(backend.joint_names):
        raise ParameterError(
            f"IK joint order {joint_plan.joint_names} differs from the backend's"
            f" {backend.joint_names}"
        )
    ankle = AnkleStabilizer(stabilizer, backend.joint_names, kinematics=model)

    n_plan = len(plan)
    n_settle = int(round(settle_time / backend.dt))
    total = n_plan + n_settle
    positions = _extend(joint_plan.positions, total)
    velocities = _extend(joint_plan.velocities, total)
    velocities[n_plan:] = 0.0
    phases = _extend(plan.support_phase.reshape(-1, 1), total).reshape(-1)
    phases[n_plan:] = int(SupportPhase.DOUBLE)
    # Both feet's planned contact states and pitches (flat and on the ground while settling).
    contacts = _extend(np.stack([plan.left_contact, plan.right_contact], axis=1), total)
    contacts[n_plan:] = int(ContactState.FLAT)
    pitches = _extend(np.stack([plan.left_foot_pitch, plan.right_foot_pitch], axis=1), total)
    pitches[n_plan:] = 0.0
    contact_rows = [(int(left), int(right)) for left, right in contacts.tolist()]
    pitch_rows = [(float(left), float(right)) for left, right in pitches.tolist()]

    pelvis0 = joint_plan.pelvis_position[0]
    observation = backend.reset(positions[0], base_xy_in_world=(pelvis0[0], pelvis0[1]))
    standing_height = float(observation.base_position_in_world[2])
    recorder = _Recorder(total, len(backend.joint_names))
    recorder.add(observation, positions[0])
    failure = ""
    fell = False
    min_ratio = 1.0
    for k in range(1, total):
        targets = ankle.correct(
            observation, positions[k], int(phases[k]), contact_rows[k], pitch_rows[k]
        )
        observation = backend.step(JointCommand(targets, velocities[k]))
        roll, pitch, _ = recorder.add(observation, targets)
        ratio = float(observation.base_position_in_world[2]) / standing_height
        min_ratio = min(min_ratio, ratio)
        failure = criteria.fall(roll, pitch, ratio, observation.time)
        if failure:
            fell = True
            break

    m = recorder.count
    pelvis_reference = _extend(joint_plan.pelvis_position, total)[:m]
    planned_vector = joint_plan.pelvis_position[-1, :2] - joint_plan.pelvis_position[0, :2]
    planned_distance = float(np.linalg.norm(planned_vector))
    walked_vector = recorder.base_position[m - 1, :2] - recorder.base_position[0, :2]
    if planned_distance > 0.0:
        walked = float(walked_vector @ planned_vector) / planned_distance
        error_ratio = (walked - planned_distance) / planned_distance
    else:
        walked = float(np.linalg.norm(walked_vector))
        error_ratio = math.inf if walked > 0.0 else 0.0
    completed = not fell
    distance_ok = abs(error_ratio) <= criteria.distance_tolerance
    if completed and not distance_ok:
        failure = (
            f"walked {walked:.3f} m of the planned {planned_distance:.3f} m"
            f" ({error_ratio:+.1%}, allowed +-{criteria.distance_tolerance:.0%})"
        )
    torques = recorder.torques[:m]
    summary = WalkSummary(
        fell=fell,
        completed=completed,
        succeeded=completed and distance_ok,
        failure=failure,
        max_abs_roll=float(np.max(np.abs(recorder.rpy[:m, 0]))),
        max_abs_pitch=float(np.max(np.abs(recorder.rpy[:m, 1]))),
        min_height_ratio=min_ratio,
        planned_distance=planned_distance,
        distance_walked=walked,
        distance_error_ratio=error_ratio,
        final_yaw=float(recorder.rpy[m - 1, 2]),
        abs_torque_integral=float(np.sum(np.abs(torques[1:])) * backend.dt),
    )
    return WalkResult(
        model=plan.model,
        dt=backend.dt,
        joint_names=tuple(backend.joint_names),
        time=recorder.time[:m].copy(),
        joint_targets=recorder.targets[:m].copy(),
        joint_positions=recorder.positions[:m].copy(),
        joint_velocities=recorder.velocities[:m].copy(),
        joint_torques=torques.copy(),
        base_position=recorder.base_position[:m].copy(),
        base_orientation=recorder.base_orientation[:m].copy(),
        base_roll_pitch_yaw=recorder.rpy[:m].copy(),
        imu_angular_velocity=recorder.gyro[:m].copy(),
        imu_linear_acceleration=recorder.accel[:m].copy(),
        com_position=recorder.com[:m].copy(),
        zmp_measured=recorder.zmp[:m].copy(),
        left_foot_force=recorder.left[:m].copy(),
        right_foot_force=recorder.right[:m].copy(),
        support_phase=phases[:m].astype(np.int8),
        foot_contact=contacts[:m].astype(np.int8),
        com_reference=_extend(plan.com_position, total)[:m],
        zmp_reference=_extend(plan.zmp_reference, total)[:m],
        pelvis_reference=pelvis_reference,
        summary=summary,
        plan=plan,
        joint_plan=joint_plan,
    )


def run_planned_walk(
    plan: WalkTrajectory,
    sim_config: SimulationConfig | None = None,
    *,
    stabilizer: StabilizerConfig | None = None,
    criteria: WalkCriteria | None = None,
    settle_time: float = 0.5,
    kinematics: RobotKinematics | None = None,
    joint_plan: WalkJointPlan | None = None,
    zmp_tracking: ZmpTrackingParameters | None = None,
    engine: str | None = None,
) -> WalkResult:
    """Walk a planned trajectory in a fresh simulator backend, closed afterwards.

    Args:
        plan: The planned walk (``plan.dt`` = ``sim_config.dt``).
        sim_config: Simulator settings, disturbances included; None for the defaults, and
            for a plan with pitched feet the defaults of :func:`heel_toe_simulation`.
        stabilizer: Stabiliser gains; None for the defaults (on).
        criteria: Fall and distance criteria; None for the defaults.
        settle_time: Time the final posture is held after the last sample [s].
        kinematics: Robot kinematics; None reads the project's URDF.
        joint_plan: A precomputed inverse-kinematics solution of ``plan``.
        zmp_tracking: Multibody ZMP tracking settings (:func:`simulate_walk`); None for off.
        engine: The physics engine (``"pybullet"`` or ``"mujoco"``,
            :func:`cipm_sim_bridge.engines.make_backend`); None for ``sim_config.engine``
            (PyBullet by default).

    Returns:
        The recorded walk and its summary.
    """
    if sim_config is None and not plan.flat_feet:
        sim_config = heel_toe_simulation()
    with make_backend(sim_config, engine) as backend:
        return simulate_walk(
            plan,
            backend,
            stabilizer=stabilizer,
            criteria=criteria,
            settle_time=settle_time,
            kinematics=kinematics,
            joint_plan=joint_plan,
            zmp_tracking=zmp_tracking,
        )


def run_walk(
    model: PendulumModel | ModelParameters | WalkTrajectory,
    gait: GaitParameters | None = None,
    sim_config: SimulationConfig | None = None,
    *,
    stabilizer: StabilizerConfig | None = None,
    criteria: WalkCriteria | None = None,
    settle_time: float = 0.5,
    zmp_tracking: ZmpTrackingParameters | None = None,
    foot_rotation: FootRotationParameters | None = None,
    engine: str | None = None,
) -> WalkResult:
    """Plan a walk with ``model`` and walk it in the simulator: the whole pipeline, no ROS.

    Args:
        model: Pendulum model (or its parameters: LIPM, CIPM, IPM), or an already planned
            walk (then ``gait`` and ``foot_rotation`` must be None).
        gait: Walk parameters; None for the defaults (the paper's slow walk). Its ``dt`` must
            equal the physics step.
        sim_config: Simulator settings, disturbances included; None for the defaults (for a
            heel-toe walk those of :func:`heel_toe_simulation`). Its ``dt`` is the physics
            step.
        stabilizer: Stabiliser gains; None for the defaults (on).
        criteria: Fall and distance criteria; None for the defaults.
        settle_time: Time the final posture is held after the last sample [s].
        zmp_tracking: Multibody ZMP tracking settings (:func:`simulate_walk`); None for off.
        foot_rotation: Heel-strike and toe-off of the plan
            (:data:`cipm_core.gait.foot_motion.HEEL_TOE` for the preset); None or zero
            angles: the flat-foot gait.
        engine: The physics engine (``"pybullet"`` or ``"mujoco"``); None for
            ``sim_config.engine`` (PyBullet by default).

    Returns:
        The recorded walk and its summary.

    Raises:
        ParameterError: ``gait.dt`` differs from the physics step (or a bad parameter).
        InfeasibleStepError: The model cannot realise the steps.
        UnreachableError: The plan asks a leg for more than its reach.
    """
    if isinstance(model, WalkTrajectory):
        if gait is not None or foot_rotation is not None:
            raise ParameterError(
                "run_walk got a planned walk and gait parameters or a foot rotation; give one"
            )
        return run_planned_walk(
            model, sim_config, stabilizer=stabilizer, criteria=criteria, settle_time=settle_time,
            zmp_tracking=zmp_tracking, engine=engine,
        )
    gait = gait if gait is not None else GaitParameters()
    physics_dt = sim_config.dt if sim_config is not None else SimulationConfig().dt
    if abs(gait.dt - physics_dt) > _DT_TOLERANCE:
        raise ParameterError(
            f"gait dt {gait.dt} s differs from the physics step {physics_dt} s; the"
            " pattern must be sampled at the physics step"
        )
    plan = plan_walk(gait, model, foot_rotation=foot_rotation, feasibility=POINT_MASS_ONLY)
    return run_planned_walk(
        plan, sim_config, stabilizer=stabilizer, criteria=criteria, settle_time=settle_time,
        zmp_tracking=zmp_tracking, engine=engine,
    )
