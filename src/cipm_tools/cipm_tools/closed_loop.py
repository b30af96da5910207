"""Closed-loop walking without ROS: plan online, IK per chunk, simulate, estimate, adjust.

The same library calls as the four-node pipeline with feedback on, in one process and in
lockstep (deterministic): an :class:`~cipm_core.gait.online.OnlineWalk` plans two steps
ahead; every chunk goes through the whole-body IK (as the IK node does it, chunk by chunk);
the simulator steps once per pattern sample through the ankle stabiliser; the
:class:`~cipm_core.robot.estimation.StateEstimator` turns joint angles and the pelvis IMU
orientation into the COM relative to the stance sole; the
:class:`~cipm_core.gait.feedback.FeedbackLoop` (the planner node's library call) takes every
sample and, every control period in single support, moves the landing when the state asks
for it: the walk replans (the current chunk from now on, the next step from the new
footstep), the IK checks the new chunks, and they replace the old commands.

With ``feedback=False`` the same loop runs open loop (the chunks as planned): the baseline
of the push benchmark and the drift measurement.

A /cmd_vel script (:class:`VelocityCommand`, sent at sim times, as the planner node takes
them) can drive the walk; with ``continuous`` the walk is the planner node's velocity mode
(stand until a command, stop, set off again) and runs for ``duration``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from cipm_core.errors import CipmError, ParameterError
from cipm_core.gait import POINT_MASS_ONLY
from cipm_core.gait.feedback import (
    STATE_SOURCES,
    AdjustmentRecord,
    FeedbackLoop,
    FeedbackSettings,
    StateSource,
)
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.online import OnlineWalk
from cipm_core.gait.parameters import GaitParameters, ModelParameters
from cipm_core.gait.pendulum import PendulumModel
from cipm_core.gait.trajectory import ContactState, SupportPhase, WalkTrajectory
from cipm_core.robot.description import load_robot_description
from cipm_core.robot.estimation import StateEstimate, StateEstimator
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.rotations import roll_pitch_yaw, yaw_of_quaternion
from cipm_core.types import FloatArray
from cipm_core.wholebody.walk_ik import WalkJointPlan, solve_walk_trajectory_ik
from cipm_sim_bridge.backend import (
    Backend,
    JointCommand,
    Observation,
    SimulationConfig,
    heel_toe_simulation,
)
from cipm_sim_bridge.engines import make_backend
from cipm_sim_bridge.stabilizer import AnkleStabilizer, StabilizerConfig
from cipm_tools.offline_walk import WalkCriteria


@dataclass(frozen=True)
class VelocityCommand:
    """One /cmd_vel of a script.

    Attributes:
        time: Sim time it is sent at [s].
        forward: linear.x [m/s] (< 0 backward).
        lateral: linear.y [m/s] (+ to the left).
    """

    time: float  # [s]
    forward: float  # [m/s]
    lateral: float = 0.0  # [m/s]


@dataclass(frozen=True)
class ClosedLoopSettings:
    """How the closed loop runs.

    Attributes:
        feedback: Adjust footsteps from the measured state; False runs the plan open loop.
        loop: The feedback loop's settings (control period, bad-input bounds, adjustment).
        state_source: ``estimator`` (joint encoders + pelvis IMU, what a robot has) or
            ``ground_truth`` (the simulator's COM and soles: the opt-in source).
    """

    feedback: bool = True
    loop: FeedbackSettings = field(default_factory=FeedbackSettings)
    state_source: StateSource = "estimator"

    def __post_init__(self) -> None:
        if self.state_source not in STATE_SOURCES:
            raise ParameterError(
                f"state_source {self.state_source!r} must be one of {STATE_SOURCES}"
            )


@dataclass(frozen=True)
class ClosedLoopResult:
    """A closed-loop walk: ground truth, estimates and what the planner did.

    Attributes:
        model: Model name.
        feedback: Whether the step adjustment was on.
        dt: Physics step [s].
        time: Observation times (M,) [s].
        com_position: Simulated whole-body COM (M, 3) [m].
        com_estimate: Estimated COM in odom (M, 3) [m] (NaN where the estimator refused).
        base_roll_pitch_yaw: Pelvis attitude (M, 3) [rad].
        joint_torques: (M, 12) [N·m].
        com_reference: The reference COM executed, plan frame (M, 3) [m].
        fell: A fall criterion broke.
        failure: What failed, with the time; empty if nothing did.
        finished: The walk was planned to its end (stop included) and simulated.
        adjustments: The landings moved.
        events: Planner messages (refused adjustments, recoveries).
        steps: Steps planned (chunks of single support).
    """

    model: str
    feedback: bool
    dt: float
    time: FloatArray
    com_position: FloatArray
    com_estimate: FloatArray
    base_roll_pitch_yaw: FloatArray
    joint_torques: FloatArray
    com_reference: FloatArray
    fell: bool
    failure: str
    finished: bool
    adjustments: tuple[AdjustmentRecord, ...]
    events: tuple[str, ...]
    steps: int

    @property
    def survived(self) -> bool:
        """Walked to the end without falling."""
        return self.finished and not self.fell


@dataclass
class _Commands:
    """Joint targets and stabiliser inputs per global sample index."""

    positions: dict[int, FloatArray] = field(default_factory=dict)
    velocities: dict[int, FloatArray] = field(default_factory=dict)
    phase: dict[int, int] = field(default_factory=dict)
    contacts: dict[int, tuple[int, int]] = field(default_factory=dict)
    pitches: dict[int, tuple[float, float]] = field(default_factory=dict)
    com: dict[int, FloatArray] = field(default_factory=dict)

    def put(self, chunk: WalkTrajectory, kinematics: RobotKinematics, after: int,
            solution: WalkJointPlan | None = None) -> None:
        """IK of a chunk; its samples after global index ``after`` replace the old ones."""
        if solution is None:
            solution = solve_walk_trajectory_ik(kinematics, chunk)
        first = int(round(float(chunk.time[0]) / chunk.dt))
        for j in range(len(chunk)):
            k = first + j
            if k <= after:
                continue
            self.positions[k] = solution.positions[j]
            self.velocities[k] = solution.velocities[j]
            self.phase[k] = int(chunk.support_phase[j])
            self.contacts[k] = (int(chunk.left_contact[j]), int(chunk.right_contact[j]))
            self.pitches[k] = (float(chunk.left_foot_pitch[j]), float(chunk.right_foot_pitch[j]))
            self.com[k] = chunk.com_position[j]

    def forget_before(self, k: int) -> None:
        for table in (self.positions, self.velocities, self.phase, self.contacts,
                      self.pitches, self.com):
            for old in [i for i in table if i < k]:
                del table[old]


def run_closed_loop_walk(
    gait: GaitParameters,
    model: PendulumModel | ModelParameters,
    sim_config: SimulationConfig | None = None,
    *,
    settings: ClosedLoopSettings | None = None,
    foot_rotation: FootRotationParameters | None = None,
    stabilizer: StabilizerConfig | None = None,
    criteria: WalkCriteria | None = None,
    settle_time: float = 0.5,
    kinematics: RobotKinematics | None = None,
    backend: Backend | None = None,
    cmd_vel: Sequence[VelocityCommand] = (),
    continuous: bool = False,
    duration: float | None = None,
    steps_ahead: int = 2,
) -> ClosedLoopResult:
    """Walk ``gait`` with ``model`` in PyBullet, with or without step adjustment.

    Args:
        gait: Walk parameters (``dt`` = the physics step).
        model: Pendulum model or its parameters.
        sim_config: Simulator settings and pushes; None for the defaults (heel-toe: those of
            :func:`heel_toe_simulation`).
        settings: Closed-loop settings; None for the defaults (feedback on, estimator).
        foot_rotation: Heel-strike and toe-off; None for flat feet.
        stabilizer: Ankle stabiliser gains; None for the defaults.
        criteria: Fall criteria; None for the defaults.
        settle_time: Time held after the walk ends [s].
        kinematics: Robot kinematics; None reads the URDF.
        backend: A backend to use (reset here, not closed); None opens the engine of
            ``sim_config`` (:func:`cipm_sim_bridge.engines.make_backend`; PyBullet by default).
        cmd_vel: /cmd_vel commands in time order (:meth:`OnlineWalk.command_velocity`); a
            refused one is recorded in ``events``.
        continuous: Velocity mode (stand until commanded, stop, set off again).
        duration: Sim time to run for [s]: required with ``continuous`` (such a walk never
            ends), else the walk ends after its stop and ``settle_time``.
        steps_ahead: Step periods planned ahead (the planner node's ``steps_ahead``).

    Returns:
        The walk.

    Raises:
        ParameterError: Bad settings, ``gait.dt`` not the physics step, or ``continuous``
            without ``duration``.
        InfeasibleStepError: The walk cannot start.
    """
    settings = settings or ClosedLoopSettings()
    criteria = criteria or WalkCriteria()
    kin = kinematics if kinematics is not None else RobotKinematics(load_robot_description())
    rotation = foot_rotation
    if sim_config is None and rotation is not None and not rotation.flat:
        sim_config = heel_toe_simulation()
    if backend is None:
        with make_backend(sim_config) as own:
            return run_closed_loop_walk(
                gait, model, sim_config, settings=settings, foot_rotation=foot_rotation,
                stabilizer=stabilizer, criteria=criteria, settle_time=settle_time,
                kinematics=kin, backend=own, cmd_vel=cmd_vel, continuous=continuous,
                duration=duration, steps_ahead=steps_ahead,
            )
    if abs(gait.dt - backend.dt) > 1e-12:
        raise ParameterError(f"gait dt {gait.dt} s differs from the physics step {backend.dt} s")
    if continuous and (duration is None or not duration > 0.0):
        raise ParameterError(f"a velocity-mode walk needs a duration > 0 s, not {duration}")
    walk = OnlineWalk(gait, model, 0.0, steps_ahead=steps_ahead, keep_chunks=6,
                      foot_rotation=rotation, continuous=continuous, feasibility=POINT_MASS_ONLY)
    script = sorted(cmd_vel, key=lambda c: c.time)
    sent = 0
    loop = FeedbackLoop(settings.loop)
    commands = _Commands()
    pelvis0 = None
    for chunk in walk.advance(0.0):
        solution = solve_walk_trajectory_ik(kin, chunk)
        if pelvis0 is None:
            pelvis0 = solution.pelvis_position[0]
        commands.put(chunk, kin, -1, solution)
    assert pelvis0 is not None
    ankle = AnkleStabilizer(stabilizer, backend.joint_names, kinematics=kin)
    dt = backend.dt
    observation = backend.reset(commands.positions[0], base_xy_in_world=(pelvis0[0], pelvis0[1]))
    standing = float(observation.base_position_in_world[2])
    estimator = StateEstimator(
        kin, left_sole_in_odom=np.asarray(observation.left_sole_position_in_world, dtype=float)
    )
    period = max(int(round(settings.loop.control_period / dt)), 1)
    rows: dict[str, list[FloatArray]] = {"t": [], "com": [], "est": [], "rpy": [], "tau": [],
                                         "ref": []}
    events: list[str] = []
    fell, failure = False, ""
    settle = int(round(settle_time / dt))
    last_k = 0
    end_k: int | None = None

    checked: list[tuple[WalkTrajectory, WalkJointPlan]] = []  # the last replan's IK

    def check(chunks: list[WalkTrajectory]) -> None:
        checked.clear()
        for replanned in chunks:  # raises when the robot cannot
            checked.append((replanned, solve_walk_trajectory_ik(kin, replanned)))

    def checked_solution(chunk: WalkTrajectory) -> WalkJointPlan | None:
        """The IK the check already did for this chunk (the commit plans it again, equal)."""
        for previewed, solution in checked:
            if len(previewed) == len(chunk) and all(
                np.array_equal(getattr(previewed, name), getattr(chunk, name))
                for name in ("time", "com_position", "left_foot_position",
                             "right_foot_position", "left_foot_pitch", "right_foot_pitch")
            ):
                return solution
        return None

    def record(obs: Observation, estimate: StateEstimate | None, ref: FloatArray) -> None:
        rows["t"].append(np.array([obs.time]))
        rows["com"].append(np.asarray(obs.com_position_in_world))
        rows["est"].append(estimate.com_position_in_odom if estimate is not None
                           else np.full(3, math.nan))
        rows["rpy"].append(np.array(roll_pitch_yaw(obs.base_orientation_in_world)))
        rows["tau"].append(np.asarray(obs.joint_torques))
        rows["ref"].append(ref)

    record(observation, estimator.update(
        0.0, observation.joint_positions, observation.base_orientation_in_world
    ), commands.com[0])
    k = 0
    while True:
        k += 1
        if k in commands.positions:
            last_k = k
        elif end_k is None:
            if not walk.finished:
                raise CipmError(f"no command planned for sample {k}: the planner fell behind")
            end_k = k
        if end_k is not None and k >= end_k + settle:
            break
        if duration is not None and k * dt >= duration - 1e-9:
            end_k = end_k if end_k is not None else k
            break
        walking = end_k is None
        phase = commands.phase[last_k] if walking else int(SupportPhase.DOUBLE)
        flat = (int(ContactState.FLAT), int(ContactState.FLAT))
        targets = ankle.correct(
            observation, commands.positions[last_k], phase,
            commands.contacts[last_k] if walking else flat,
            commands.pitches[last_k] if walking else (0.0, 0.0),
        )
        observation = backend.step(JointCommand(
            targets, commands.velocities[last_k] if walking else np.zeros(len(targets))
        ))
        now = float(observation.time)
        estimate: StateEstimate | None
        try:
            estimate = estimator.update(
                now, observation.joint_positions, observation.base_orientation_in_world
            )
        except CipmError as error:
            estimate = None
            events.append(f"t = {now:.3f} s: estimate refused ({error})")
        record(observation, estimate, commands.com[last_k])
        roll, pitch, _ = rows["rpy"][-1]
        failure = criteria.fall(
            roll, pitch, float(observation.base_position_in_world[2]) / standing, now
        )
        fell = bool(failure)
        if fell or not walking:
            if fell:
                break
            continue
        while sent < len(script) and script[sent].time <= now + 1e-9:
            command = script[sent]
            sent += 1
            try:
                walk.command_velocity(command.forward, command.lateral)
                events.append(f"t = {now:.3f} s: cmd_vel ({command.forward}, "
                              f"{command.lateral}) m/s: {walk.command_outcome}")
            except CipmError as error:
                events.append(f"t = {now:.3f} s: cmd_vel refused: {error}")
        if settings.feedback:
            _observe(loop, settings.state_source, observation, estimate)
            if k % period == 0:
                for chunk in loop.control(walk, now, check):
                    commands.put(chunk, kin, k, checked_solution(chunk))
        for chunk in walk.advance(now):
            commands.put(chunk, kin, k)
        commands.forget_before(k - 2)
    data = {name: np.array(values) for name, values in rows.items()}
    return ClosedLoopResult(
        model=walk.planner.model.name,
        feedback=settings.feedback,
        dt=dt,
        time=data["t"].reshape(-1),
        com_position=data["com"],
        com_estimate=data["est"],
        base_roll_pitch_yaw=data["rpy"],
        joint_torques=data["tau"],
        com_reference=data["ref"],
        fell=fell,
        failure=failure,
        finished=(walk.finished or continuous) and end_k is not None and not fell,
        adjustments=tuple(loop.adjustments),
        events=tuple(events + loop.events + walk.messages + [e.message for e in walk.events]),
        steps=walk.planner.next_step_index,
    )



def _observe(
    loop: FeedbackLoop, source: StateSource, observation: Observation,
    estimate: StateEstimate | None,
) -> None:
    """Hand one state sample to the loop: the estimate (with the IMU yaw) or ground truth."""
    if source == "ground_truth":
        left = observation.left_foot_force_in_world[2] >= observation.right_foot_force_in_world[2]
        stance = SupportPhase.LEFT if left else SupportPhase.RIGHT
        sole = (observation.left_sole_position_in_world if left
                else observation.right_sole_position_in_world)
        orientation = (observation.left_sole_orientation_in_world if left
                       else observation.right_sole_orientation_in_world)
        loop.observe(observation.time, stance,
                     np.asarray(observation.com_position_in_world) - np.asarray(sole),
                     np.asarray(sole, dtype=float),
                     yaw_of_quaternion(orientation))
        return
    if estimate is None:
        loop.observe(observation.time, SupportPhase.LEFT, np.full(3, math.nan),
                     np.full(3, math.nan), math.nan)  # the loop falls back and says why
        return
    yaw = yaw_of_quaternion(observation.base_orientation_in_world)
    loop.observe(estimate.time, estimate.stance, estimate.com_position_in_stance_sole,
                 estimate.stance_sole_in_odom, yaw)
