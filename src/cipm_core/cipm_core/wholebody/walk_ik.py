"""Joint trajectories from COM and foot references: whole-body COM placement plus leg IK.

The entry point is :func:`solve_walk_ik`: given the reference COM and the two sole positions
over N samples it finds, for every sample, the pelvis position whose IK solution puts the
*whole-body* COM (all link masses of the description) on the reference, not just the pelvis
point, and returns joint angles and their finite-difference velocities. The pelvis stays
upright; the waist joints keep the trunk upright or follow a commanded attitude.

A sole may be pitched about the world y axis (heel-strike and toe-off,
:mod:`cipm_core.gait.foot_motion`). The 5-DOF leg has no hip yaw, so under a rolled hip it
cannot realise the pitch-only pose ``Ry(pitch)``: every pitched sole target is turned into
``Rz(yaw) Ry(pitch)`` about the vertical through its pivot, the edge it stands on or turns
about (:func:`cipm_core.robot.support.sole_pivot_x`), with the yaw for which the leg needs no
hip yaw (:func:`cipm_core.robot.support.yaw_compensated_sole_pose`). That turn is part of
the COM placement: each pelvis position the placement tries gets its own turned targets, so
the whole-body COM is placed with the soles where the legs really put them. Flat feet (no
pitch given, or zero pitch throughout) take the flat-foot code path, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cipm_core.errors import ParameterError, UnreachableError
from cipm_core.gait.trajectory import WalkTrajectory
from cipm_core.robot.kinematics import LEG_SIDES, RobotKinematics
from cipm_core.robot.support import SoleGeometry, SoleTurn, sole_pivot_x, sole_turn_failure
from cipm_core.types import FloatArray
from cipm_core.validation import flag, float_array, integer, real

_JACOBIAN_STEP = 1e-6  # [m] pelvis displacement for the finite-difference COM Jacobian
_SLOW_CONVERGENCE = 0.1  # retake the Jacobian when an iteration shrinks the error less
MAX_ITERATIONS = 1000  # [-] most COM placement iterations a caller may ask for
YAW_TOLERANCE = 1e-10  # [rad] hip yaw a turned (pitched) sole target may leave over
_YAW_ITERATIONS = 50  # [-] foot yaw iterations per pelvis position before giving up
_YAW_STEP = 1e-4  # [rad] foot yaw step of the finite-difference slope of the leftover hip yaw
_EYE = np.eye(3)


@dataclass(frozen=True)
class WalkJointPlan:
    """Joint trajectory of a walk, with the pelvis motion and the COM it produces.

    Attributes:
        dt: Sample period [s].
        time: Sample times, shape (N,) [s].
        joint_names: Names of the columns (contract order).
        positions: Joint angles, shape (N, 12) [rad].
        velocities: Joint velocities by finite differences of ``positions``, shape (N, 12)
            [rad/s].
        pelvis_position: ``base_link`` origin in the world, shape (N, 3) [m].
        pelvis_rotation: World-from-``base_link`` rotations, shape (N, 3, 3) (upright).
        com_reference: The COM reference that was followed, shape (N, 3) [m].
        com_position: Whole-body COM of the solution, shape (N, 3) [m].
        iterations: Newton (chord) iterations the COM placement took.
        left_sole_position: Left sole-frame origin the leg IK was solved for, shape (N, 3)
            [m]: the planned one for a flat foot; for a pitched foot the target turned by
            the foot yaw about its pivot (the planned pivot point stays where it was).
        right_sole_position: The same for the right sole, shape (N, 3) [m].
        left_sole_rotation: World-from-left-sole rotation the leg IK was solved for,
            ``Rz(yaw) Ry(pitch)``, shape (N, 3, 3); identity for a flat foot.
        right_sole_rotation: The same for the right sole, shape (N, 3, 3).
    """

    dt: float
    time: FloatArray
    joint_names: tuple[str, ...]
    positions: FloatArray
    velocities: FloatArray
    pelvis_position: FloatArray
    pelvis_rotation: FloatArray
    com_reference: FloatArray
    com_position: FloatArray
    iterations: int
    left_sole_position: FloatArray
    right_sole_position: FloatArray
    left_sole_rotation: FloatArray
    right_sole_rotation: FloatArray

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def left_sole_yaw(self) -> FloatArray:
        """Yaw of the left sole about the world z axis, the foot yaw compensation, (N,) [rad]."""
        return _yaw_of(self.left_sole_rotation)

    @property
    def right_sole_yaw(self) -> FloatArray:
        """Yaw of the right sole about the world z axis, (N,) [rad]."""
        return _yaw_of(self.right_sole_rotation)

    @property
    def com_error(self) -> FloatArray:
        """Distance between the solution's whole-body COM and the reference, (N,) [m]."""
        return np.linalg.norm(self.com_position - self.com_reference, axis=1)

    def column(self, joint_name: str) -> FloatArray:
        """Angles of one joint, shape (N,) [rad].

        Raises:
            ParameterError: If the joint is unknown.
        """
        try:
            return self.positions[:, self.joint_names.index(joint_name)]
        except ValueError:
            raise ParameterError(f"no joint {joint_name!r}; joints: {self.joint_names}") from None


def _yaw_of(rotation: FloatArray) -> FloatArray:
    """Yaw of ``Rz(yaw) Ry(pitch)`` rotations, shape (N,) [rad]."""
    yaw: FloatArray = np.arctan2(-rotation[:, 0, 1], rotation[:, 1, 1])
    return yaw


def _check_samples(name: str, array: object, shape: tuple[int, ...]) -> FloatArray:
    return float_array(name, array, shape)


def _check_placement(
    model: object,
    com_position: object,
    left_foot_position: object,
    right_foot_position: object,
    trunk_pitch: object,
    trunk_roll: object,
    com_tolerance: object,
    max_iterations: object,
) -> tuple[
    FloatArray, FloatArray, FloatArray, FloatArray | None, FloatArray | None, float, int
]:
    """Validated arguments of :func:`place_pelvis` (raises ParameterError)."""
    if not isinstance(model, RobotKinematics):
        raise ParameterError(
            f"model {model!r} ({type(model).__name__}) must be RobotKinematics"
        )
    com = float_array("com_position", com_position, (None, 3))
    n = com.shape[0]
    if n < 1:
        raise ParameterError(f"com_position has shape {com.shape}; expected (N >= 1, 3)")
    left = float_array("left_foot_position", left_foot_position, (n, 3))
    right = float_array("right_foot_position", right_foot_position, (n, 3))
    pitch = None if trunk_pitch is None else float_array("trunk_pitch", trunk_pitch, (n,))
    roll = None if trunk_roll is None else float_array("trunk_roll", trunk_roll, (n,))
    tolerance = real("com_tolerance", com_tolerance, "m")
    if not tolerance > 0.0:
        raise ParameterError(f"com_tolerance {com_tolerance} m must be > 0 m")
    iterations = integer("max_iterations", max_iterations)
    if not 1 <= iterations <= MAX_ITERATIONS:
        raise ParameterError(
            f"max_iterations {iterations} is not allowed; it must lie in [1, {MAX_ITERATIONS}]"
        )
    return com, left, right, pitch, roll, tolerance, iterations


class _SoleTargets:
    """One foot's sole target while the pelvis is placed: flat, or pitched and turned.

    A flat foot (no pitch, or zero pitch throughout) keeps its planned pose and takes the
    flat-foot leg IK. A pitched foot's samples of non-zero pitch are turned by the foot yaw
    about their pivot for every pelvis position tried (:class:`SoleTurn`), warm-started
    from the yaw of the previous position; the other samples stay flat. Never raises: the
    hip yaw left over by the last turn is kept in :attr:`leftover`.
    """

    def __init__(
        self,
        model: RobotKinematics,
        side: str,
        position: FloatArray,
        pitch: FloatArray | None,
        pivot_x: FloatArray | None,
    ) -> None:
        self.side = side
        self.position = position
        self.target = position  # the sole positions of the last pelvis position [m]
        self.rotation: FloatArray | None = None  # and their rotations (None: flat)
        self.turn: SoleTurn | None = None
        self.rows: NDArray[np.intp] = np.empty(0, dtype=np.intp)
        self.yaw = np.empty(0)
        self.leftover = np.empty(0)
        self.slope: FloatArray | None = None
        if pitch is None:
            return
        rows = np.flatnonzero(pitch != 0.0)
        if not rows.size:
            return
        if pivot_x is None:
            pivot_x = sole_pivot_x(pitch, SoleGeometry.from_description(model.description, side))
        self.rows = rows
        self.turn = SoleTurn(position[rows], pitch[rows], pivot_x[rows])
        self.yaw = np.zeros(rows.size)
        self.leftover = np.full(rows.size, np.inf)

    @property
    def converged(self) -> bool:
        """Whether the last turn left at most :data:`YAW_TOLERANCE` of hip yaw."""
        return bool(np.all(np.abs(self.leftover) <= YAW_TOLERANCE))

    def pose(
        self, model: RobotKinematics, pelvis: FloatArray
    ) -> tuple[FloatArray, FloatArray | None]:
        """Sole targets for a pelvis position: positions (N, 3) [m], rotations or None."""
        if self.turn is None:
            return self.position, None
        pelvis = pelvis[self.rows]
        if self.slope is None:
            # d leftover / d yaw, nearly constant (about 0.97): the chord iteration's slope.
            at = [
                self.turn.solve(model, self.side, pelvis, np.full(self.rows.size, yaw), 0.0, 1)[3]
                for yaw in (0.0, _YAW_STEP)
            ]
            slope = (at[1] - at[0]) / _YAW_STEP
            self.slope = np.where(np.isfinite(slope) & (slope > 0.5) & (slope < 2.0), slope, 1.0)
            self.yaw = np.where(np.isfinite(at[0]), -at[0] / self.slope, 0.0)
        target, rotation, yaw, leftover = self.turn.solve(
            model, self.side, pelvis, self.yaw, YAW_TOLERANCE, _YAW_ITERATIONS,
            slope=self.slope,
        )
        finite = np.isfinite(leftover)
        # Warm start of the next pelvis position: one more chord step.
        self.yaw = np.where(finite, yaw - np.where(finite, leftover, 0.0) / self.slope, 0.0)
        self.leftover = leftover
        position = self.position.copy()
        position[self.rows] = target
        rotations = np.broadcast_to(_EYE, (position.shape[0], 3, 3)).copy()
        rotations[self.rows] = rotation
        self.target, self.rotation = position, rotations
        return position, rotations

    def failure(self) -> str:
        """Why the last turn did not converge (for an UnreachableError)."""
        return sole_turn_failure(self.side, self.leftover, YAW_TOLERANCE, _YAW_ITERATIONS)


def _sole_targets(
    model: RobotKinematics,
    left: FloatArray,
    right: FloatArray,
    left_foot_pitch: object,
    right_foot_pitch: object,
    left_pivot_x: object,
    right_pivot_x: object,
) -> tuple[_SoleTargets, _SoleTargets]:
    """Validated pitches and pivots of both feet as their targets (raises ParameterError)."""
    n = left.shape[0]
    feet = []
    for side, position, pitch, pivot in (
        ("l", left, left_foot_pitch, left_pivot_x),
        ("r", right, right_foot_pitch, right_pivot_x),
    ):
        name = "left" if side == "l" else "right"
        if pitch is None:
            if pivot is not None:
                raise ParameterError(
                    f"{name}_pivot_x is given without {name}_foot_pitch; a pivot belongs to a "
                    "pitched sole"
                )
            feet.append(_SoleTargets(model, side, position, None, None))
            continue
        checked = float_array(f"{name}_foot_pitch", pitch, (n,))
        worst = float(np.max(np.abs(checked))) if n else 0.0
        if not worst < 0.5 * np.pi:
            raise ParameterError(
                f"{name}_foot_pitch reaches {worst:.6g} rad; a sole pitch must lie in "
                "(-pi/2, pi/2) rad"
            )
        where = None if pivot is None else float_array(f"{name}_pivot_x", pivot, (n,))
        feet.append(_SoleTargets(model, side, position, checked, where))
    return feet[0], feet[1]


class _ComPlacement:
    """Pelvis position -> whole-body COM map for given feet and trunk attitude (no raising)."""

    def __init__(
        self,
        model: RobotKinematics,
        feet: tuple[_SoleTargets, _SoleTargets],
        trunk_pitch: FloatArray | None,
        trunk_roll: FloatArray | None,
    ) -> None:
        self.model = model
        self.feet = feet
        n = feet[0].position.shape[0]
        self.q = np.zeros((n, 12))
        names = model.description.joint_names
        if trunk_pitch is not None:
            self.q[:, names.index("waist_pitch")] = trunk_pitch
        if trunk_roll is not None:
            self.q[:, names.index("waist_roll")] = trunk_roll

    def com(self, pelvis: FloatArray) -> FloatArray:
        q = self.q.copy()
        for foot in self.feet:
            sole, rotation = foot.pose(self.model, pelvis)
            angles, _, _ = self.model._leg_ik(foot.side, pelvis, sole, None, rotation)
            q[:, self.model.legs[foot.side].columns] = angles
        return self.model.center_of_mass_of(pelvis, q)


def _inverse_jacobian(
    placement: _ComPlacement, pelvis: FloatArray, com_position: FloatArray, error: FloatArray
) -> FloatArray:
    """Inverse of d COM / d pelvis by forward differences, shape (N, 3, 3)."""
    jacobian = np.empty((pelvis.shape[0], 3, 3))
    for axis in range(3):
        shifted = pelvis.copy()
        shifted[:, axis] += _JACOBIAN_STEP
        jacobian[:, :, axis] = (placement.com(shifted) - com_position - error) / _JACOBIAN_STEP
    if not np.all(np.isfinite(jacobian)):
        raise UnreachableError(
            "whole-body COM placement: the COM Jacobian is not finite (targets too far away)"
        )
    try:
        inverse: FloatArray = np.linalg.inv(jacobian).astype(np.float64, copy=False)
    except np.linalg.LinAlgError:
        raise UnreachableError(
            "whole-body COM placement: the COM Jacobian is singular (the legs cannot move "
            "the COM there; targets near or beyond the legs' reach)"
        ) from None
    return inverse


@dataclass(frozen=True)
class _Placement:
    """Outcome of the COM placement: the last pelvis, its COM error and the feet."""

    pelvis: FloatArray  # (N, 3) [m]
    iterations: int
    error: FloatArray  # (N, 3) [m] whole-body COM minus reference
    converged: bool
    feet: tuple[_SoleTargets, _SoleTargets]  # their poses are those of ``pelvis``
    reason: str = ""  # why the iteration stopped early (a COM Jacobian it cannot use)

    def failure(self, max_iterations: int, com_tolerance: float) -> str:
        if self.reason:
            return self.reason
        worst = float(np.max(np.abs(self.error)))
        return (
            f"whole-body COM placement did not converge in {max_iterations} iterations: "
            f"largest COM error {worst * 1e3:.4f} mm > {com_tolerance * 1e3:.4f} mm (targets "
            "near or beyond the legs' reach)"
        )


def _place(
    model: RobotKinematics,
    com_position: FloatArray,
    feet: tuple[_SoleTargets, _SoleTargets],
    trunk_pitch: FloatArray | None,
    trunk_roll: FloatArray | None,
    com_tolerance: float,
    max_iterations: int,
) -> _Placement:
    """The chord iteration of :func:`place_pelvis` on validated arguments (no raising).

    A placement that does not converge, or stops at a COM Jacobian that is not finite or
    singular, is returned with ``converged`` False; the feet then hold the poses of its
    last finite pelvis, for a diagnosis.
    """
    placement = _ComPlacement(model, feet, trunk_pitch, trunk_roll)
    zero = np.zeros((1, 3))
    offset = zero - model.center_of_mass(model.forward_kinematics(zero, np.zeros((1, 12))))
    pelvis = com_position + offset
    error = placement.com(pelvis) - com_position
    iteration = 0
    try:
        inverse = _inverse_jacobian(placement, pelvis, com_position, error)
        worst = float(np.max(np.abs(error)))
        for iteration in range(1, max_iterations + 1):
            pelvis = pelvis - np.einsum("nij,nj->ni", inverse, error)
            error = placement.com(pelvis) - com_position
            previous, worst = worst, float(np.max(np.abs(error)))
            if worst <= com_tolerance:
                # The last COM evaluation was at this pelvis: the feet hold its poses.
                return _Placement(pelvis, iteration, error, True, feet)
            if not np.isfinite(worst):
                break
            if worst > _SLOW_CONVERGENCE * previous:
                # The Jacobian changed too much since it was taken (deep crouch): retake it.
                inverse = _inverse_jacobian(placement, pelvis, com_position, error)
    except UnreachableError as stop:
        placement.com(pelvis)  # the feet's poses at this pelvis, not at a Jacobian step
        return _Placement(pelvis, iteration, error, False, feet, str(stop))
    if np.all(np.isfinite(error)):
        placement.com(pelvis)  # the feet's poses at the last pelvis, for a diagnosis
    return _Placement(pelvis, iteration, error, False, feet)


def place_pelvis(
    model: RobotKinematics,
    com_position: FloatArray,
    left_foot_position: FloatArray,
    right_foot_position: FloatArray,
    *,
    trunk_pitch: FloatArray | None = None,
    trunk_roll: FloatArray | None = None,
    left_foot_pitch: FloatArray | None = None,
    right_foot_pitch: FloatArray | None = None,
    left_pivot_x: FloatArray | None = None,
    right_pivot_x: FloatArray | None = None,
    com_tolerance: float = 1e-10,
    max_iterations: int = 30,
) -> tuple[FloatArray, int]:
    """Pelvis positions whose leg IK puts the whole-body COM on the reference.

    Solves ``COM(pelvis) = com_position`` per sample by a chord (fixed-Jacobian Newton)
    iteration: the 3x3 Jacobian of the COM with respect to the pelvis position is taken by
    finite differences at the initial guess ``com_position`` + the zero-posture
    pelvis-to-COM offset and reused, retaken only when an iteration shrinks the error by
    less than 10x. A pitched sole is turned by the foot yaw its leg needs at every pelvis
    position tried (module docstring), so the COM is that of the legs as they will be.

    Args:
        model: Robot kinematics.
        com_position: Reference whole-body COM, shape (N, 3) [m].
        left_foot_position: Left sole-frame origin, shape (N, 3) [m] (of the zero-yaw pose
            ``Ry(pitch)`` for a pitched sole).
        right_foot_position: Right sole-frame origin, shape (N, 3) [m].
        trunk_pitch: Waist pitch, shape (N,) [rad]; zero if None.
        trunk_roll: Waist roll, shape (N,) [rad]; zero if None.
        left_foot_pitch: Left sole pitch about the world y axis, shape (N,) [rad], + toe
            down, in (-pi/2, pi/2); flat if None (the flat-foot code path; so is all zeros).
        right_foot_pitch: Right sole pitch, shape (N,) [rad]; flat if None.
        left_pivot_x: x in the sole frame of the left sole point kept fixed by the foot yaw,
            shape (N,) [m]; if None, the edge it stands on or turns about
            (:func:`cipm_core.robot.support.sole_pivot_x`). Only with ``left_foot_pitch``.
        right_pivot_x: The same for the right sole.
        com_tolerance: Largest COM error accepted [m].
        max_iterations: Iterations before giving up.

    Returns:
        Pelvis positions (N, 3) [m] and the number of iterations used.

    Raises:
        UnreachableError: If the iteration does not converge (the COM cannot be placed), or
            the foot yaw of a pitched sole does not.
        ParameterError: Wrong shapes (expected vs got), non-finite values, a
            ``com_tolerance`` not > 0, ``max_iterations`` outside [1, MAX_ITERATIONS], a
            pitch outside (-pi/2, pi/2) or a pivot without a pitch.
    """
    result = _placement(
        model, com_position, left_foot_position, right_foot_position, trunk_pitch, trunk_roll,
        left_foot_pitch, right_foot_pitch, left_pivot_x, right_pivot_x, com_tolerance,
        max_iterations,
    )
    return result.pelvis, result.iterations


def _placement(
    model: object,
    com_position: object,
    left_foot_position: object,
    right_foot_position: object,
    trunk_pitch: object,
    trunk_roll: object,
    left_foot_pitch: object,
    right_foot_pitch: object,
    left_pivot_x: object,
    right_pivot_x: object,
    com_tolerance: object,
    max_iterations: object,
    *,
    raising: bool = True,
) -> _Placement:
    """Validate, place the pelvis; raise (``raising``) if the placement or a foot yaw failed."""
    com, left, right, pitch, roll, tolerance, iterations = _check_placement(
        model, com_position, left_foot_position, right_foot_position, trunk_pitch, trunk_roll,
        com_tolerance, max_iterations,
    )
    assert isinstance(model, RobotKinematics)  # _check_placement refused anything else
    feet = _sole_targets(
        model, left, right, left_foot_pitch, right_foot_pitch, left_pivot_x, right_pivot_x
    )
    result = _place(model, com, feet, pitch, roll, tolerance, iterations)
    if raising:
        if not result.converged:
            raise UnreachableError(result.failure(iterations, tolerance))
        for foot in feet:
            if not foot.converged:
                raise UnreachableError(foot.failure())
    return result


def leg_reach_margin(
    model: RobotKinematics,
    com_position: FloatArray,
    left_foot_position: FloatArray,
    right_foot_position: FloatArray,
    **placement: Any,
) -> FloatArray:
    """Spare reach of each leg when the pelvis is placed for the whole-body COM.

    Unlike :func:`solve_walk_ik` this never raises for an unreachable target: it says by
    how much each leg would be out of reach, so a planner can pick heights the robot can
    walk with.

    Args:
        model: Robot kinematics.
        com_position: Reference whole-body COM, shape (N, 3) [m].
        left_foot_position: Left sole-frame origin, shape (N, 3) [m].
        right_foot_position: Right sole-frame origin, shape (N, 3) [m].
        **placement: Passed to :func:`place_pelvis` (trunk attitude, sole pitches and
            pivots, tolerances).

    Returns:
        Thigh + shank minus the hip-to-ankle distance, shape (N, 2) [m], columns left and
        right; negative where a leg would have to stretch beyond full reach. A pitched
        sole's ankle is where the turned sole target puts it.
    """
    options = {name: placement.pop(name, None) for name in _PLACEMENT_OPTIONS}
    options["com_tolerance"] = placement.pop("com_tolerance", 1e-10)
    options["max_iterations"] = placement.pop("max_iterations", 30)
    if placement:
        raise ParameterError(
            f"unknown placement options {sorted(placement)}; allowed: "
            f"{[*_PLACEMENT_OPTIONS, 'com_tolerance', 'max_iterations']}"
        )
    result = _placement(
        model, com_position, left_foot_position, right_foot_position, options["trunk_pitch"],
        options["trunk_roll"], options["left_foot_pitch"], options["right_foot_pitch"],
        options["left_pivot_x"], options["right_pivot_x"], options["com_tolerance"],
        options["max_iterations"],
    )
    margins = []
    for foot in result.feet:
        _, excess, _ = model._leg_ik(foot.side, result.pelvis, foot.target, None, foot.rotation)
        margins.append(-excess)
    return np.stack(margins, axis=1)


_PLACEMENT_OPTIONS = (
    "trunk_pitch",
    "trunk_roll",
    "left_foot_pitch",
    "right_foot_pitch",
    "left_pivot_x",
    "right_pivot_x",
)


def solve_walk_ik(
    model: RobotKinematics,
    com_position: FloatArray,
    left_foot_position: FloatArray,
    right_foot_position: FloatArray,
    dt: float,
    *,
    time: FloatArray | None = None,
    trunk_pitch: FloatArray | None = None,
    trunk_roll: FloatArray | None = None,
    left_foot_pitch: FloatArray | None = None,
    right_foot_pitch: FloatArray | None = None,
    left_pivot_x: FloatArray | None = None,
    right_pivot_x: FloatArray | None = None,
    com_tolerance: float = 1e-10,
    max_iterations: int = 30,
    check_limits: bool = True,
    check_velocity_limits: bool = True,
) -> WalkJointPlan:
    """Joint trajectory that realises a COM reference with the soles on given poses.

    Args:
        model: Robot kinematics.
        com_position: Reference whole-body COM, shape (N, 3) [m], N >= 3.
        left_foot_position: Left sole-frame origin, shape (N, 3) [m] (no yaw; of the
            zero-yaw pose ``Ry(pitch)`` for a pitched sole).
        right_foot_position: Right sole-frame origin, shape (N, 3) [m].
        dt: Sample period [s].
        time: Sample times, shape (N,) [s]; ``k * dt`` if None.
        trunk_pitch: Commanded trunk pitch (waist pitch, pelvis upright), (N,) [rad].
        trunk_roll: Commanded trunk roll (waist roll), (N,) [rad].
        left_foot_pitch: Left sole pitch about the world y axis, (N,) [rad], + toe down;
            flat if None. A pitched sole is turned by the foot yaw its leg needs about its
            pivot (module docstring); the plan's ``left_sole_position`` and
            ``left_sole_rotation`` say where it went.
        right_foot_pitch: Right sole pitch, (N,) [rad]; flat if None.
        left_pivot_x: x in the sole frame of the left sole point the yaw keeps fixed, (N,)
            [m]; the edge it stands on or turns about if None
            (:func:`cipm_core.robot.support.sole_pivot_x`).
        right_pivot_x: The same for the right sole.
        com_tolerance: Largest whole-body COM error accepted [m].
        max_iterations: COM placement iterations before giving up.
        check_limits: Raise :class:`~cipm_core.errors.JointLimitError` if an angle leaves
            its URDF limit.
        check_velocity_limits: Also check the URDF velocity limits (the finite-difference
            velocities, so a rotation window too short for the joints is refused too).

    Returns:
        Angles, velocities, pelvis motion, achieved COM and the sole poses solved for.

    Raises:
        ParameterError: Wrong shapes, NaN/inf, non-positive dt, a pitch outside
            (-pi/2, pi/2) or a pivot without a pitch.
        UnreachableError: A foot out of its leg's reach (which leg, by how much, when), or
            a foot yaw that does not converge.
        JointLimitError: An angle (or velocity) out of its limit (joint, value, limit,
            sample and time).
    """
    if not real("dt", dt, "s") > 0.0:
        raise ParameterError(f"dt {dt} s must be finite and positive")
    flag("check_limits", check_limits)
    flag("check_velocity_limits", check_velocity_limits)
    com_position = float_array("com_position", com_position, (None, 3))
    n = com_position.shape[0] if com_position.ndim == 2 else -1
    if n < 3:
        raise ParameterError(f"com_position has shape {com_position.shape}; expected (N >= 3, 3)")
    com = _check_samples("com_position", com_position, (n, 3))
    left = _check_samples("left_foot_position", left_foot_position, (n, 3))
    right = _check_samples("right_foot_position", right_foot_position, (n, 3))
    times = np.arange(n, dtype=float) * dt if time is None else _check_samples("time", time, (n,))
    pitch = None if trunk_pitch is None else _check_samples("trunk_pitch", trunk_pitch, (n,))
    roll = None if trunk_roll is None else _check_samples("trunk_roll", trunk_roll, (n,))
    placed = _placement(
        model, com, left, right, pitch, roll, left_foot_pitch, right_foot_pitch, left_pivot_x,
        right_pivot_x, com_tolerance, max_iterations,
    )
    pelvis, iterations = placed.pelvis, placed.iterations
    soles, rotations = [], []
    if all(foot.turn is None for foot in placed.feet):
        # Flat feet: the flat-foot code path.
        positions = model.solve_ik(
            pelvis, left, right, trunk_pitch=pitch, trunk_roll=roll, time=times
        )
        flat = np.broadcast_to(_EYE, (n, 3, 3))
        soles, rotations = [left, right], [flat.copy(), flat.copy()]
    else:
        positions = np.zeros((n, 12))
        names = model.description.joint_names
        for foot in placed.feet:
            rotation = foot.rotation
            positions[:, model.legs[foot.side].columns] = model.leg_ik(
                foot.side, pelvis, foot.target, None, rotation, time=times
            )
            soles.append(foot.target)
            rotations.append(
                np.broadcast_to(_EYE, (n, 3, 3)).copy() if rotation is None else rotation
            )
        if pitch is not None:
            positions[:, names.index("waist_pitch")] = pitch
        if roll is not None:
            positions[:, names.index("waist_roll")] = roll
    velocities = np.gradient(positions, dt, axis=0, edge_order=2)
    if check_limits:
        model.check_joint_limits(
            positions, velocities if check_velocity_limits else None, time=times
        )
    frames = model.forward_kinematics(pelvis, positions)
    return WalkJointPlan(
        dt=float(dt),
        time=times,
        joint_names=model.description.joint_names,
        positions=positions,
        velocities=velocities,
        pelvis_position=pelvis,
        pelvis_rotation=np.broadcast_to(np.eye(3), (n, 3, 3)).copy(),
        com_reference=com,
        com_position=model.center_of_mass(frames),
        iterations=iterations,
        left_sole_position=soles[0],
        right_sole_position=soles[1],
        left_sole_rotation=rotations[0],
        right_sole_rotation=rotations[1],
    )


def solve_walk_trajectory_ik(
    model: RobotKinematics, walk: WalkTrajectory, **options: object
) -> WalkJointPlan:
    """:func:`solve_walk_ik` on a planned :class:`~cipm_core.gait.trajectory.WalkTrajectory`.

    A walk whose feet pitch (heel-strike, toe-off) is solved with its sole pitches, each
    pitched sole turning about the edge its contact state names (the edge it turns about
    while swinging: :func:`cipm_core.robot.support.sole_pivot_x`); a flat-foot walk takes
    the flat-foot code path.

    Args:
        model: Robot kinematics.
        walk: The planned walk (COM and sole references, world frame).
        **options: Passed to :func:`solve_walk_ik` (trunk attitude, tolerances, checks).

    Returns:
        The joint trajectory of the walk.

    Raises:
        ParameterError: As :func:`solve_walk_ik`, or a contact state that contradicts the
            foot's pitch.
        UnreachableError: As :func:`solve_walk_ik`.
        JointLimitError: As :func:`solve_walk_ik`.
    """
    feet = _walk_feet(model, walk)
    return solve_walk_ik(
        model,
        walk.com_position,
        walk.left_foot_position,
        walk.right_foot_position,
        walk.dt,
        time=walk.time,
        **feet,  # type: ignore[arg-type]
        **options,  # type: ignore[arg-type]
    )


def _walk_feet(model: object, walk: WalkTrajectory) -> dict[str, FloatArray]:
    """Pitch and pivot arguments of a walk's feet; none for a flat-foot walk."""
    if not isinstance(model, RobotKinematics):
        raise ParameterError(f"model {model!r} ({type(model).__name__}) must be RobotKinematics")
    if not isinstance(walk, WalkTrajectory):
        raise ParameterError(f"walk {walk!r} ({type(walk).__name__}) must be WalkTrajectory")
    if walk.flat_feet:
        return {}
    feet: dict[str, FloatArray] = {}
    for side, name in (("l", "left"), ("r", "right")):
        pitch = getattr(walk, f"{name}_foot_pitch")
        contact = getattr(walk, f"{name}_contact")
        sole = SoleGeometry.from_description(model.description, side)
        feet[f"{name}_foot_pitch"] = pitch
        feet[f"{name}_pivot_x"] = sole_pivot_x(pitch, sole, contact)
    return feet


def stance_knee_angle(
    trajectory: WalkJointPlan, support_phase: NDArray[np.integer]
) -> FloatArray:
    """Knee angle of the supporting leg, NaN in double support.

    Args:
        trajectory: Joint trajectory of a walk.
        support_phase: ``SupportPhase`` values per sample (0 double, 1 left, 2 right), (N,).

    Returns:
        Stance knee angle per sample, shape (N,) [rad] (0 = straight).
    """
    knee = np.full(len(trajectory), np.nan)
    for value, side in ((1, LEG_SIDES[0]), (2, LEG_SIDES[1])):
        mask = support_phase == value
        knee[mask] = trajectory.column(f"{side}_knee")[mask]
    return knee


def single_support_knee_angles(
    trajectory: WalkJointPlan, support_phase: NDArray[np.integer]
) -> FloatArray:
    """Stance knee angle at the start, middle and end of every single support.

    A single support is a maximal run of samples with the same non-zero phase; its middle
    is the sample halfway through the run (mid-stance).

    Args:
        trajectory: Joint trajectory of a walk.
        support_phase: ``SupportPhase`` values per sample (0 double, 1 left, 2 right), (N,).

    Returns:
        Shape (K, 3) [rad] for the K single supports in time order: knee at the first,
        middle and last sample (0 = straight).
    """
    phase = np.asarray(support_phase)
    knee = stance_knee_angle(trajectory, phase)
    change = np.flatnonzero(np.diff(phase) != 0) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [phase.shape[0]])) - 1
    rows = [
        (knee[a], knee[(a + b) // 2], knee[b])
        for a, b in zip(starts, ends, strict=True)
        if phase[a] != 0
    ]
    return np.array(rows, dtype=float).reshape(-1, 3)
