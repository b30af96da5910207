"""Robot-true feasibility of a planned walk: does the robot's whole-body IK realise it?

The planner's point-mass reach check (``|COM - pivot| <= max_leg_length``)
overstates the reach of this robot by 15-20 mm (docs/design.md section 8: the whole-body
COM sits about 45 mm below the hip axis, the ankle 30 mm above the sole). Here a walk, or one
chunk of it, is checked by running the walk IK the robot will run (:mod:`.walk_ik`: the
whole-body COM placement with the real legs, hip offsets, thigh, shank and ankle height of
the robot description, pitched soles turned by their foot yaw) over **every sample**, and
asking of its solution:

* every leg reaches its sole target (the hip-to-ankle distance is at most thigh + shank),
* every knee of every leg at every sample (stance, swing, both in double support) is bent
  by at least ``knee_margin``: a nearly straight knee is close to the singular posture
  where a position servo loses authority (the project's fairness rule uses the same
  margin, :mod:`cipm_core.fairness`),
* every joint angle and every finite-difference joint velocity is within its URDF limit.

So a walk this module accepts is exactly one that
:func:`~cipm_core.wholebody.walk_ik.solve_walk_trajectory_ik` solves within every joint limit
with every knee bent by the margin, and a refused one gets a message naming the leg, its
role, the instant and how far out of reach (or how close to the straight knee, or how far
beyond a joint limit) it is. One exception at rounding level: the COM placement iterates
all samples of a call together, so a sample's solution differs in the last bits (1e-10 m,
1e-9 rad) between a chunk and the whole walk, and the finite-difference velocities at a
chunk's ends are one-sided, as in the IK node, which solves chunk by chunk.

A gait is checked before it is walked on a short template walk (:func:`template_gait`:
``num_steps`` cut to 4 covers every distinct chunk: setting off, the first transition, a
steady step, the last step and stopping; the steady steps repeat exactly, mirrored, and the
robot is left-right symmetric), chunk by chunk as the planner and the IK node will see it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.gait.foot_motion import FootRotationParameters, plan_foot_motion
from cipm_core.gait.parameters import GaitParameters, ModelParameters
from cipm_core.gait.pattern import plan_walk
from cipm_core.gait.pendulum import PendulumModel
from cipm_core.gait.robot_check import POINT_MASS_ONLY, register_default_feasibility
from cipm_core.gait.trajectory import SupportPhase, WalkTrajectory
from cipm_core.robot.description import load_robot_description
from cipm_core.robot.kinematics import _REACH_ROUNDING, LEG_SIDES, RobotKinematics
from cipm_core.types import FloatArray
from cipm_core.validation import flag, integer, real
from cipm_core.wholebody.walk_ik import (
    MAX_ITERATIONS,
    YAW_TOLERANCE,
    _Placement,
    _placement,
    _walk_feet,
)

KNEE_MARGIN_DEG = 15.0  # [deg] smallest knee bend allowed, the fairness rule's
KNEE_MARGIN = math.radians(KNEE_MARGIN_DEG)  # [rad]
TEMPLATE_STEPS = 4  # [-] steps of the template walk that covers every distinct chunk
_LEG_NAMES = {"l": "left", "r": "right"}
KINDS = ("reach", "placement", "knee", "position_limit", "velocity_limit")
"""Kinds of :class:`Violation`, in the order a verdict lists them: how far out of reach
first (a placement that does not converge is the symptom of a target beyond reach)."""


@dataclass(frozen=True)
class KneeBend:
    """The smallest knee bend of a walk's joint solution, and where it happens.

    Attributes:
        angle: Knee bend [rad] (0 = straight).
        leg: ``"left"`` or ``"right"``.
        role: ``"stance"`` or ``"swing"`` (single support) or ``"double support"``.
        sample: Index of the sample.
        time: Its time [s].
        step: Its ``step_index`` (the planner's chunk).
    """

    angle: float
    leg: str
    role: str
    sample: int
    time: float
    step: int

    def describe(self) -> str:
        """Where the bend occurs, as the fairness rule prints it.

        E.g. "left knee, swing leg in single support, at t = 0.968 s (step 0)".
        """
        where = {
            "double support": "in double support",
            "stance": "stance leg in single support",
            "swing": "swing leg in single support",
        }[self.role]
        return f"{self.leg} knee, {where}, at t = {self.time:.3f} s (step {self.step})"


def leg_role(support_phase: int, side: str) -> str:
    """Role of leg ``side`` ("l" or "r") in a ``SupportPhase``: stance, swing, double support."""
    if support_phase == SupportPhase.DOUBLE:
        return "double support"
    stance = SupportPhase.LEFT if side == "l" else SupportPhase.RIGHT
    return "stance" if support_phase == stance else "swing"


def smallest_knee_bend(
    kinematics: RobotKinematics, joint_positions: FloatArray, walk: WalkTrajectory
) -> KneeBend:
    """The smallest bend of either knee over a walk's joint solution: the knee margin's measure.

    Args:
        kinematics: The robot (for the joint order).
        joint_positions: Joint angles of the walk, shape (N, 12) [rad], N >= 1.
        walk: The walk they solve (for the phases, times and steps).

    Returns:
        The smallest bend, its leg (the left one on a tie) and where it is.
    """
    names = kinematics.description.joint_names
    left = joint_positions[:, names.index("l_knee")]
    right = joint_positions[:, names.index("r_knee")]
    both = np.minimum(left, right)
    k = int(np.argmin(both))
    side = "l" if left[k] <= right[k] else "r"
    return KneeBend(
        angle=float(both[k]),
        leg=_LEG_NAMES[side],
        role=leg_role(int(walk.support_phase[k]), side),
        sample=k,
        time=float(walk.time[k]),
        step=int(walk.step_index[k]),
    )


@dataclass(frozen=True)
class Violation:
    """The worst breach of one kind of a walk's feasibility.

    Attributes:
        kind: ``"placement"`` (the whole-body COM cannot be placed), ``"reach"`` (a sole
            beyond full stretch), ``"knee"`` (a knee bent less than the margin),
            ``"position_limit"`` or ``"velocity_limit"`` (a joint beyond its URDF limit).
        leg: ``"left"``, ``"right"``, or ``"trunk"`` for a waist joint.
        role: ``"stance"``, ``"swing"`` or ``"double support"`` ("" for the trunk).
        sample: Index of the sample in the checked walk.
        time: Its time [s].
        step: Its ``step_index``.
        joint: The joint (knee for ``"knee"``, "" for reach and placement).
        value: The hip-to-ankle distance [m] (reach), the knee bend [rad] (knee), the angle
            [rad] or velocity [rad/s] (limits), the largest COM error [m] or the leftover
            hip yaw [rad] (placement).
        limit: Thigh + shank [m], the knee margin [rad], the URDF limit [rad or rad/s], the
            COM tolerance [m] or the hip yaw tolerance [rad].
        amount: How far beyond ``limit`` ``value`` is, in the same unit, > 0.
        message: Leg, role, instant and amount in words.
    """

    kind: str
    leg: str
    role: str
    sample: int
    time: float
    step: int
    joint: str
    value: float
    limit: float
    amount: float
    message: str


@dataclass(frozen=True)
class FeasibilityResult:
    """What the robot's IK says of a walk.

    Attributes:
        violations: The worst breach of each kind found, in the order of :data:`KINDS`
            (reach first); empty if the walk is feasible.
        knee_margin: The margin checked [rad].
        min_knee: Smallest knee bend of any leg at any sample [rad] (of the last pelvis
            tried if the COM could not be placed).
        min_knee_at: Where it is (:meth:`KneeBend.describe`).
        min_spare_reach: Smallest thigh + shank minus hip-to-ankle distance of any leg at
            any sample [m] (negative: out of reach).
        samples: Samples checked.
    """

    violations: tuple[Violation, ...]
    knee_margin: float
    min_knee: float
    min_knee_at: str
    min_spare_reach: float
    samples: int

    @property
    def feasible(self) -> bool:
        """Whether the robot's IK realises the walk within the knee margin and joint limits."""
        return not self.violations

    @property
    def violation(self) -> Violation | None:
        """The first breach of :attr:`violations` (None if feasible)."""
        return self.violations[0] if self.violations else None

    @property
    def message(self) -> str:
        """The first breach in words ("" if feasible)."""
        return self.violations[0].message if self.violations else ""

    def require(self) -> None:
        """Raise if the walk is not feasible.

        Raises:
            InfeasibleStepError: With the first breach's message (:data:`KINDS` order).
        """
        if self.violations:
            raise InfeasibleStepError(self.violations[0].message)


def _check_settings(
    kinematics: object,
    knee_margin: object,
    check_velocity_limits: object,
    com_tolerance: object,
    max_iterations: object,
    trunk_pitch: object = 0.0,
    trunk_roll: object = 0.0,
) -> float:
    """Validate the settings of a check; return the knee margin [rad]."""
    if not isinstance(kinematics, RobotKinematics):
        raise ParameterError(
            f"kinematics {kinematics!r} ({type(kinematics).__name__}) must be RobotKinematics"
        )
    margin = real("knee_margin", knee_margin, "rad")
    if not 0.0 < margin < 0.5 * math.pi:
        raise ParameterError(
            f"knee_margin {margin} rad ({math.degrees(margin):.2f} deg) is not allowed; it "
            "must lie in (0, pi/2) rad: the smallest knee bend allowed, > 0 so that no knee "
            "is straight"
        )
    flag("check_velocity_limits", check_velocity_limits)
    if not real("com_tolerance", com_tolerance, "m") > 0.0:
        raise ParameterError(f"com_tolerance {com_tolerance} m must be > 0 m")
    iterations = integer("max_iterations", max_iterations)
    if not 1 <= iterations <= MAX_ITERATIONS:
        raise ParameterError(
            f"max_iterations {iterations} is not allowed; it must lie in [1, {MAX_ITERATIONS}]"
        )
    real("trunk_pitch", trunk_pitch, "rad")
    real("trunk_roll", trunk_roll, "rad")
    return margin


def _where(walk: WalkTrajectory, k: int, side: str) -> tuple[str, str, float, int, str]:
    """Leg name, role, time, step of sample ``k`` for leg ``side``, and them in words."""
    leg = _LEG_NAMES.get(side, "trunk")
    time, step = float(walk.time[k]), int(walk.step_index[k])
    role = leg_role(int(walk.support_phase[k]), side) if side in LEG_SIDES else ""
    what = f"{leg} leg" if side in LEG_SIDES else "trunk"
    if role == "double support":
        what += " (double support)"
    elif role:
        what += f" ({role} leg, single support)"
    return leg, role, time, step, f"{what} at t = {time:.4f} s (step {step}, sample {k})"


def check_walk_feasibility(
    kinematics: RobotKinematics,
    walk: WalkTrajectory,
    knee_margin: float = KNEE_MARGIN,
    *,
    check_velocity_limits: bool = True,
    com_tolerance: float = 1e-10,
    max_iterations: int = 30,
    trunk_pitch: float = 0.0,
    trunk_roll: float = 0.0,
) -> FeasibilityResult:
    """Run the robot's whole-body walk IK over every sample of a walk or chunk and judge it.

    Args:
        kinematics: The robot (``RobotKinematics(load_robot_description())``).
        walk: A planned walk or one chunk of it, >= 3 samples; pitched feet (heel-strike,
            toe-off) are solved with their pitch, turned about the edge of their contact
            state (:func:`~cipm_core.wholebody.walk_ik.solve_walk_trajectory_ik`).
        knee_margin: Smallest knee bend allowed for every leg at every sample [rad], in
            (0, pi/2).
        check_velocity_limits: Also hold the finite-difference joint velocities to their
            URDF limits.
        com_tolerance: Whole-body COM tolerance of the COM placement [m], > 0 (the IK
            node's ``com_tolerance`` to judge as it solves).
        max_iterations: COM placement iterations, in [1, MAX_ITERATIONS].
        trunk_pitch: Constant waist pitch the IK commands [rad] (the IK node's
            ``trunk_pitch``); 0 keeps the trunk upright.
        trunk_roll: Constant waist roll [rad] (the IK node's ``trunk_roll``).

    Returns:
        The verdict with the worst breach of each kind.

    Raises:
        ParameterError: A wrong argument type, a margin outside (0, pi/2), a tolerance or
            iteration count out of range, a walk of fewer than 3 samples or whose contact
            states contradict its foot pitches.
    """
    margin = _check_settings(
        kinematics, knee_margin, check_velocity_limits, com_tolerance, max_iterations,
        trunk_pitch, trunk_roll,
    )
    if not isinstance(walk, WalkTrajectory):
        raise ParameterError(f"walk {walk!r} ({type(walk).__name__}) must be WalkTrajectory")
    n = len(walk)
    if n < 3:
        raise ParameterError(f"walk has {n} samples; the check needs >= 3 (velocities)")
    feet = _walk_feet(kinematics, walk)
    # As the IK node: a zero attitude is no attitude (the upright code path).
    pitch = np.full(n, float(trunk_pitch)) if trunk_pitch else None
    roll = np.full(n, float(trunk_roll)) if trunk_roll else None
    placed = _placement(
        kinematics, walk.com_position, walk.left_foot_position, walk.right_foot_position,
        pitch, roll, feet.get("left_foot_pitch"), feet.get("right_foot_pitch"),
        feet.get("left_pivot_x"), feet.get("right_pivot_x"), com_tolerance, max_iterations,
        raising=False,
    )
    q = np.zeros((n, 12))
    names = kinematics.description.joint_names
    q[:, names.index("waist_pitch")] = float(trunk_pitch)
    q[:, names.index("waist_roll")] = float(trunk_roll)
    excess = np.empty((n, 2))
    hip_yaw = np.empty((n, 2))
    for column, foot in enumerate(placed.feet):
        angles, excess[:, column], hip_yaw[:, column] = kinematics._leg_ik(
            foot.side, placed.pelvis, foot.target, None, foot.rotation
        )
        q[:, kinematics.legs[foot.side].columns] = angles
    violations: list[Violation] = []
    # The walk IK's test of a pitched sole's foot yaw (a flat sole's hip yaw is exactly 0).
    bad_yaw = ~(np.abs(hip_yaw) <= YAW_TOLERANCE)
    if not placed.converged or bad_yaw.any():
        violations.append(_placement_violation(kinematics, walk, placed, excess, hip_yaw,
                                               float(com_tolerance)))
    reach = _reach_violation(kinematics, walk, excess)
    if reach is not None:
        violations.append(reach)
    bend = smallest_knee_bend(kinematics, q, walk)
    if not bend.angle >= margin:
        violations.append(_knee_violation(walk, bend, margin))
    violations.extend(_limit_violations(kinematics, walk, q, check_velocity_limits))
    return FeasibilityResult(
        violations=tuple(violations),
        knee_margin=margin,
        min_knee=bend.angle,
        min_knee_at=bend.describe(),
        min_spare_reach=float(np.min(-excess)),
        samples=n,
    )


def _placement_violation(
    kinematics: RobotKinematics,
    walk: WalkTrajectory,
    placed: _Placement,
    excess: FloatArray,
    hip_yaw: FloatArray,
    com_tolerance: float,
) -> Violation:
    if placed.converged:  # only the foot yaw of a pitched sole failed
        bad = ~(np.abs(hip_yaw) <= YAW_TOLERANCE)
        k, column = (int(i) for i in np.argwhere(bad)[0])
        value, limit = float(abs(hip_yaw[k, column])), YAW_TOLERANCE
        what = (
            f"the foot yaw of its pitched sole does not converge (hip yaw {value:.3g} rad left "
            f"over > {limit:.3g} rad; this leg has no hip yaw joint)"
        )
    else:
        error = np.max(np.abs(placed.error), axis=1)  # the placement's own measure
        k = int(np.argmax(np.where(np.isfinite(error), error, np.inf)))
        column = int(np.argmax(excess[k]))
        value, limit = float(error[k]), com_tolerance
        what = placed.reason or (
            f"the whole-body COM cannot be placed (COM error {value:.3g} m > {limit:.3g} m "
            f"after {placed.iterations} iterations)"
        )
    side = LEG_SIDES[column]
    leg, role, time, step, where = _where(walk, k, side)
    beyond = (
        f"; the ankle is {excess[k, column] * 1e3:.3f} mm beyond full reach there (thigh + "
        f"shank {kinematics.legs[side].reach:.5f} m)" if excess[k, column] > 0.0 else ""
    )
    return Violation(
        "placement", leg, role, k, time, step, "", value, limit, value - limit,
        f"{where}: {what}{beyond}",
    )


def _reach_violation(
    kinematics: RobotKinematics, walk: WalkTrajectory, excess: FloatArray
) -> Violation | None:
    over = np.where(np.isfinite(excess), excess, np.inf)
    k, column = (int(i) for i in np.unravel_index(int(np.argmax(over)), over.shape))
    if not over[k, column] > _REACH_ROUNDING:
        return None
    side = LEG_SIDES[column]
    reach = kinematics.legs[side].reach
    leg, role, time, step, where = _where(walk, k, side)
    amount = float(over[k, column])
    return Violation(
        "reach", leg, role, k, time, step, "", reach + amount, reach, amount,
        f"{where}: the ankle is {amount * 1e3:.3f} mm beyond full reach (hip-to-ankle "
        f"distance {reach + amount:.5f} m > thigh + shank {reach:.5f} m; COM too high or "
        "the foot too far)",
    )


def _knee_violation(walk: WalkTrajectory, bend: KneeBend, margin: float) -> Violation:
    side = "l" if bend.leg == "left" else "r"
    _, _, _, _, where = _where(walk, bend.sample, side)
    amount = margin - bend.angle
    return Violation(
        "knee", bend.leg, bend.role, bend.sample, bend.time, bend.step, f"{side}_knee",
        bend.angle, margin, amount,
        f"{where}: the knee is bent {math.degrees(bend.angle):.2f} deg, "
        f"{math.degrees(amount):.2f} deg below the knee margin {math.degrees(margin):.2f} "
        "deg (too close to the straight knee; COM too high or the step too long)",
    )


def _limit_violations(
    kinematics: RobotKinematics,
    walk: WalkTrajectory,
    q: FloatArray,
    check_velocity_limits: bool,
) -> list[Violation]:
    names = kinematics.description.joint_names
    found = []
    beyond = np.maximum(kinematics.lower_limits - q, q - kinematics.upper_limits)
    if np.any(beyond > 0.0):
        k, j = (int(i) for i in np.unravel_index(int(np.argmax(beyond)), beyond.shape))
        lower = q[k, j] < kinematics.lower_limits[j]
        limit = float(kinematics.lower_limits[j] if lower else kinematics.upper_limits[j])
        leg, role, time, step, where = _where(walk, k, names[j][0])
        found.append(Violation(
            "position_limit", leg, role, k, time, step, names[j], float(q[k, j]), limit,
            float(beyond[k, j]),
            f"{where}: {names[j]} = {q[k, j]:.4f} rad, {beyond[k, j]:.4f} rad "
            f"{'below its lower' if lower else 'above its upper'} limit {limit:.4f} rad",
        ))
    if check_velocity_limits:
        velocity = np.gradient(q, walk.dt, axis=0, edge_order=2)
        over = np.abs(velocity) - kinematics.velocity_limits
        if np.any(over > 0.0):
            k, j = (int(i) for i in np.unravel_index(int(np.argmax(over)), over.shape))
            limit = float(kinematics.velocity_limits[j])
            leg, role, time, step, where = _where(walk, k, names[j][0])
            found.append(Violation(
                "velocity_limit", leg, role, k, time, step, names[j], float(velocity[k, j]),
                limit, float(over[k, j]),
                f"{where}: {names[j]} velocity {velocity[k, j]:.3f} rad/s, {over[k, j]:.3f} "
                f"rad/s beyond its limit {limit:.3f} rad/s (a rotation window or the step too "
                "short)",
            ))
    return found


def require_feasible(
    kinematics: RobotKinematics,
    walk: WalkTrajectory,
    knee_margin: float = KNEE_MARGIN,
    *,
    check_velocity_limits: bool = True,
    com_tolerance: float = 1e-10,
    max_iterations: int = 30,
    trunk_pitch: float = 0.0,
    trunk_roll: float = 0.0,
) -> FeasibilityResult:
    """:func:`check_walk_feasibility`, raising for an infeasible walk.

    Returns:
        The verdict of a feasible walk (its knee and reach margins).

    Raises:
        InfeasibleStepError: Naming the leg, its role, the instant and how far out of reach,
            below the knee margin or beyond a joint limit it is.
        ParameterError: As :func:`check_walk_feasibility`.
    """
    result = check_walk_feasibility(
        kinematics, walk, knee_margin, check_velocity_limits=check_velocity_limits,
        com_tolerance=com_tolerance, max_iterations=max_iterations, trunk_pitch=trunk_pitch,
        trunk_roll=trunk_roll,
    )
    result.require()
    return result


def template_gait(gait: GaitParameters) -> GaitParameters:
    """The short walk whose chunks are every distinct chunk of a walk with ``gait``.

    ``num_steps`` cut to :data:`TEMPLATE_STEPS` (4): setting off, the first transition, one
    steady step, the last step and stopping; a walk of 2 or 3 steps is its own template.
    """
    return dataclasses.replace(gait, num_steps=min(gait.num_steps, TEMPLATE_STEPS))


def with_foot_rotation(
    walk: WalkTrajectory, rotation: FootRotationParameters
) -> WalkTrajectory:
    """A whole flat-foot walk with the pitched feet of heel-strike and toe-off put in.

    The poses, velocities, pitches and contact states of
    :func:`cipm_core.gait.foot_motion.plan_foot_motion` (the project's URDF sole).

    Raises:
        ParameterError: As :func:`~cipm_core.gait.foot_motion.plan_foot_motion`.
    """
    motion = plan_foot_motion(walk, rotation)
    fields: dict[str, Any] = {}
    for name, foot in (("left", motion.left), ("right", motion.right)):
        fields[f"{name}_foot_position"] = foot.position
        fields[f"{name}_foot_velocity"] = foot.velocity
        fields[f"{name}_foot_pitch"] = foot.pitch
        fields[f"{name}_foot_pitch_rate"] = foot.pitch_rate
        fields[f"{name}_contact"] = foot.contact
    return dataclasses.replace(walk, **fields)


def chunks_of(walk: WalkTrajectory) -> list[WalkTrajectory]:
    """A whole walk cut into the planner's chunks (maximal runs of one ``step_index``)."""
    change = np.flatnonzero(np.diff(walk.step_index) != 0) + 1
    bounds = [0, *change.tolist(), len(walk)]
    chunks = []
    for start, end in zip(bounds[:-1], bounds[1:], strict=True):
        rows = slice(start, end)
        fields: dict[str, Any] = {
            f.name: getattr(walk, f.name)[rows]
            for f in dataclasses.fields(walk)
            if isinstance(getattr(walk, f.name), np.ndarray)
        }
        step = int(walk.step_index[start])
        # The planner's chunk 0 carries the two initial feet (indices -2, -1) too.
        footsteps = tuple(
            f for f in walk.footsteps if f.index == step or (step == 0 and f.index < 0)
        )
        chunks.append(dataclasses.replace(walk, footsteps=footsteps, **fields))
    return chunks


def check_gait_feasibility(
    kinematics: RobotKinematics,
    gait: GaitParameters,
    model: PendulumModel | ModelParameters,
    rotation: FootRotationParameters | None = None,
    knee_margin: float = KNEE_MARGIN,
    *,
    check_velocity_limits: bool = True,
    com_tolerance: float = 1e-10,
    max_iterations: int = 30,
    trunk_pitch: float = 0.0,
    trunk_roll: float = 0.0,
) -> FeasibilityResult:
    """Check a gait before walking it, on its template walk, chunk by chunk.

    The template (:func:`template_gait`) is planned with
    :func:`~cipm_core.gait.pattern.plan_walk` without a robot check (``POINT_MASS_ONLY``, so a
    planner may call this from its constructor), heel-strike and toe-off are put in if
    ``rotation`` has an angle (:func:`with_foot_rotation`), and every chunk is checked as
    :func:`check_walk_feasibility` checks the planner's chunks.

    Args:
        kinematics: The robot.
        gait: The walk parameters.
        model: The pendulum model or its parameters.
        rotation: Heel-strike and toe-off; flat feet if None or with zero angles.
        knee_margin: As :func:`check_walk_feasibility`.
        check_velocity_limits: As :func:`check_walk_feasibility`.
        com_tolerance: As :func:`check_walk_feasibility`.
        max_iterations: As :func:`check_walk_feasibility`.
        trunk_pitch: As :func:`check_walk_feasibility`.
        trunk_roll: As :func:`check_walk_feasibility`.

    Returns:
        The verdict: the worst breach of each kind over all chunks (the least knee bend and
        spare reach over all chunks).

    Raises:
        ParameterError: As :func:`check_walk_feasibility`, or invalid gait, model or rotation
            parameters.
        InfeasibleStepError: The template walk cannot be planned (the pendulum cannot
            realise a step, or the point-mass reach check refuses it).
    """
    _check_settings(kinematics, knee_margin, check_velocity_limits, com_tolerance,
                    max_iterations, trunk_pitch, trunk_roll)
    walk = plan_walk(template_gait(gait), model, feasibility=POINT_MASS_ONLY)
    if rotation is not None and not rotation.flat:
        walk = with_foot_rotation(walk, rotation)
    results = [
        check_walk_feasibility(
            kinematics, chunk, knee_margin, check_velocity_limits=check_velocity_limits,
            com_tolerance=com_tolerance, max_iterations=max_iterations,
            trunk_pitch=trunk_pitch, trunk_roll=trunk_roll,
        )
        for chunk in chunks_of(walk)
    ]
    return merge_results(results)


def merge_results(results: list[FeasibilityResult]) -> FeasibilityResult:
    """One verdict for consecutive chunks: the worst breach of each kind, the least margins.

    Raises:
        ParameterError: No results, or results for different knee margins.
    """
    if not results:
        raise ParameterError("merge_results needs at least one result")
    margins = {r.knee_margin for r in results}
    if len(margins) != 1:
        raise ParameterError(f"results of different knee margins {sorted(margins)} cannot merge")
    worst: dict[str, Violation] = {}
    for result in results:
        for v in result.violations:
            if v.kind not in worst or not v.amount <= worst[v.kind].amount:
                worst[v.kind] = v
    least = min(results, key=lambda r: r.min_knee)
    return FeasibilityResult(
        violations=tuple(worst[k] for k in KINDS if k in worst),
        knee_margin=results[0].knee_margin,
        min_knee=least.min_knee,
        min_knee_at=least.min_knee_at,
        min_spare_reach=min(r.min_spare_reach for r in results),
        samples=sum(r.samples for r in results),
    )


@dataclass(frozen=True)
class RobotFeasibility:
    """The robot-true feasibility check with its settings, for a planner to hold.

    Attributes:
        kinematics: The robot (``RobotKinematics(load_robot_description())``).
        knee_margin: Smallest knee bend allowed [rad], in (0, pi/2).
        check_velocity_limits: Hold the joint velocities to their URDF limits too.
        com_tolerance: Whole-body COM tolerance of the COM placement [m], > 0.
        max_iterations: COM placement iterations, in [1, MAX_ITERATIONS].
        trunk_pitch: Constant waist pitch the IK commands [rad] (the IK node's).
        trunk_roll: Constant waist roll the IK commands [rad] (the IK node's).
    """

    kinematics: RobotKinematics
    knee_margin: float = KNEE_MARGIN
    check_velocity_limits: bool = True
    com_tolerance: float = 1e-10
    max_iterations: int = 30
    trunk_pitch: float = 0.0
    trunk_roll: float = 0.0
    # (gait, model, rotation) -> verdict: a velocity command ramps through the same gaits
    # again and again (about 60-180 ms per template walk).
    _gait_results: dict[tuple[object, ...], FeasibilityResult] = field(
        default_factory=dict, compare=False, repr=False
    )

    def __post_init__(self) -> None:
        _check_settings(self.kinematics, self.knee_margin, self.check_velocity_limits,
                        self.com_tolerance, self.max_iterations, self.trunk_pitch,
                        self.trunk_roll)

    def _settings(self) -> dict[str, object]:
        return {
            "check_velocity_limits": self.check_velocity_limits,
            "com_tolerance": self.com_tolerance,
            "max_iterations": self.max_iterations,
            "trunk_pitch": self.trunk_pitch,
            "trunk_roll": self.trunk_roll,
        }

    def check_walk(self, walk: WalkTrajectory) -> FeasibilityResult:
        """:func:`check_walk_feasibility` of a walk or chunk with these settings."""
        return check_walk_feasibility(
            self.kinematics, walk, self.knee_margin, **self._settings()  # type: ignore[arg-type]
        )

    def require_walk(self, walk: WalkTrajectory) -> FeasibilityResult:
        """:func:`require_feasible`: raise InfeasibleStepError for an infeasible chunk."""
        result = self.check_walk(walk)
        result.require()
        return result

    def check_gait(
        self,
        gait: GaitParameters,
        model: PendulumModel | ModelParameters,
        rotation: FootRotationParameters | None = None,
    ) -> FeasibilityResult:
        """:func:`check_gait_feasibility` with these settings (kept per input)."""
        if isinstance(model, PendulumModel):
            model_key: object = (type(model).__name__, getattr(model, "parameters", None),
                                 model.gravity)
        else:
            model_key = model
        key = (gait, model_key, rotation)
        result = self._gait_results.get(key)
        if result is None:
            result = check_gait_feasibility(
                self.kinematics, gait, model, rotation, self.knee_margin,
                **self._settings(),  # type: ignore[arg-type]
            )
            if len(self._gait_results) >= 128:
                self._gait_results.clear()
            self._gait_results[key] = result
        return result

    def require_gait(
        self,
        gait: GaitParameters,
        model: PendulumModel | ModelParameters,
        rotation: FootRotationParameters | None = None,
    ) -> FeasibilityResult:
        """:meth:`check_gait`, raising InfeasibleStepError for an infeasible gait."""
        result = self.check_gait(gait, model, rotation)
        result.require()
        return result


@functools.cache
def default_robot_feasibility() -> RobotFeasibility:
    """The project's robot check: :class:`RobotFeasibility` of the suite's URDF, default settings.

    One per process (its verdicts per gait are kept for every planner that uses it); what
    ``feasibility=ROBOT``, the planner's default, stands for once this module is imported.
    """
    return RobotFeasibility(RobotKinematics(load_robot_description()))


register_default_feasibility(default_robot_feasibility)
