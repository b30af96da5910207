"""Joint trajectories from COM and foot references: whole-body COM placement plus leg IK.

The entry point is :func:`solve_walk_ik`: given the reference COM and the two sole positions
over N samples it finds, for every sample, the pelvis position whose IK solution puts the
*whole-body* COM (all link masses of the description) on the reference, not just the pelvis
point, and returns joint angles and their finite-difference velocities. The pelvis stays
upright; the waist joints keep the trunk upright or follow a commanded attitude.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from cipm_core.errors import ParameterError, UnreachableError
from cipm_core.robot.kinematics import LEG_SIDES, RobotKinematics
from cipm_core.validation import flag, float_array, integer, real

if TYPE_CHECKING:
    from cipm_core.gait.trajectory import WalkTrajectory

FloatArray = NDArray[np.float64]

_JACOBIAN_STEP = 1e-6  # [m] pelvis displacement for the finite-difference COM Jacobian
_SLOW_CONVERGENCE = 0.1  # retake the Jacobian when an iteration shrinks the error less
MAX_ITERATIONS = 1000  # [-] most COM placement iterations a caller may ask for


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

    def __len__(self) -> int:
        return int(self.time.shape[0])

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
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray | None, FloatArray | None]:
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
    if not real("com_tolerance", com_tolerance, "m") > 0.0:
        raise ParameterError(f"com_tolerance {com_tolerance} m must be > 0 m")
    iterations = integer("max_iterations", max_iterations)
    if not 1 <= iterations <= MAX_ITERATIONS:
        raise ParameterError(
            f"max_iterations {iterations} is not allowed; it must lie in [1, {MAX_ITERATIONS}]"
        )
    return com, left, right, pitch, roll


class _ComPlacement:
    """Pelvis position -> whole-body COM map for fixed feet and trunk attitude (no raising)."""

    def __init__(
        self,
        model: RobotKinematics,
        left: FloatArray,
        right: FloatArray,
        trunk_pitch: FloatArray | None,
        trunk_roll: FloatArray | None,
    ) -> None:
        self.model = model
        self.left = left
        self.right = right
        n = left.shape[0]
        self.q = np.zeros((n, 12))
        names = model.description.joint_names
        if trunk_pitch is not None:
            self.q[:, names.index("waist_pitch")] = trunk_pitch
        if trunk_roll is not None:
            self.q[:, names.index("waist_roll")] = trunk_roll

    def com(self, pelvis: FloatArray) -> FloatArray:
        q = self.q.copy()
        for side, sole in (("l", self.left), ("r", self.right)):
            angles, _, _ = self.model._leg_ik(side, pelvis, sole, None, None)
            q[:, self.model.legs[side].columns] = angles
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


def place_pelvis(
    model: RobotKinematics,
    com_position: FloatArray,
    left_foot_position: FloatArray,
    right_foot_position: FloatArray,
    *,
    trunk_pitch: FloatArray | None = None,
    trunk_roll: FloatArray | None = None,
    com_tolerance: float = 1e-10,
    max_iterations: int = 30,
) -> tuple[FloatArray, int]:
    """Pelvis positions whose leg IK puts the whole-body COM on the reference.

    Solves ``COM(pelvis) = com_position`` per sample by a chord (fixed-Jacobian Newton)
    iteration: the 3x3 Jacobian of the COM with respect to the pelvis position is taken by
    finite differences at the initial guess ``com_position`` + the zero-posture
    pelvis-to-COM offset and reused, retaken only when an iteration shrinks the error by
    less than 10x.

    Args:
        model: Robot kinematics.
        com_position: Reference whole-body COM, shape (N, 3) [m].
        left_foot_position: Left sole-frame origin, shape (N, 3) [m].
        right_foot_position: Right sole-frame origin, shape (N, 3) [m].
        trunk_pitch: Waist pitch, shape (N,) [rad]; zero if None.
        trunk_roll: Waist roll, shape (N,) [rad]; zero if None.
        com_tolerance: Largest COM error accepted [m].
        max_iterations: Iterations before giving up.

    Returns:
        Pelvis positions (N, 3) [m] and the number of iterations used.

    Raises:
        UnreachableError: If the iteration does not converge (the COM cannot be placed).
        ParameterError: Wrong shapes (expected vs got), non-finite values, a
            ``com_tolerance`` not > 0 or ``max_iterations`` outside [1, MAX_ITERATIONS].
    """
    com_position, left_foot_position, right_foot_position, trunk_pitch, trunk_roll = (
        _check_placement(model, com_position, left_foot_position, right_foot_position,
                         trunk_pitch, trunk_roll, com_tolerance, max_iterations)
    )
    placement = _ComPlacement(
        model, left_foot_position, right_foot_position, trunk_pitch, trunk_roll
    )
    zero = np.zeros((1, 3))
    offset = zero - model.center_of_mass(model.forward_kinematics(zero, np.zeros((1, 12))))
    pelvis = com_position + offset
    error = placement.com(pelvis) - com_position
    inverse = _inverse_jacobian(placement, pelvis, com_position, error)
    worst = float(np.max(np.abs(error)))
    for iteration in range(1, max_iterations + 1):
        pelvis = pelvis - np.einsum("nij,nj->ni", inverse, error)
        error = placement.com(pelvis) - com_position
        previous, worst = worst, float(np.max(np.abs(error)))
        if worst <= com_tolerance:
            return pelvis, iteration
        if not np.isfinite(worst):
            break
        if worst > _SLOW_CONVERGENCE * previous:
            # The Jacobian changed too much since it was taken (deep crouch): retake it.
            inverse = _inverse_jacobian(placement, pelvis, com_position, error)
    raise UnreachableError(
        f"whole-body COM placement did not converge in {max_iterations} iterations: largest "
        f"COM error {worst * 1e3:.4f} mm > {com_tolerance * 1e3:.4f} mm (targets near or "
        "beyond the legs' reach)"
    )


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
        **placement: Passed to :func:`place_pelvis` (trunk attitude, tolerances).

    Returns:
        Thigh + shank minus the hip-to-ankle distance, shape (N, 2) [m], columns left and
        right; negative where a leg would have to stretch beyond full reach.
    """
    pelvis, _ = place_pelvis(
        model, com_position, left_foot_position, right_foot_position, **placement
    )
    left_foot_position = float_array("left_foot_position", left_foot_position, pelvis.shape)
    right_foot_position = float_array("right_foot_position", right_foot_position, pelvis.shape)
    margins = []
    for side, sole in (("l", left_foot_position), ("r", right_foot_position)):
        _, excess, _ = model._leg_ik(side, pelvis, sole, None, None)
        margins.append(-excess)
    return np.stack(margins, axis=1)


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
    com_tolerance: float = 1e-10,
    max_iterations: int = 30,
    check_limits: bool = True,
    check_velocity_limits: bool = True,
) -> WalkJointPlan:
    """Joint trajectory that realises a COM reference with flat feet on given soles.

    Args:
        model: Robot kinematics.
        com_position: Reference whole-body COM, shape (N, 3) [m], N >= 3.
        left_foot_position: Left sole-frame origin, shape (N, 3) [m] (flat foot, no yaw).
        right_foot_position: Right sole-frame origin, shape (N, 3) [m].
        dt: Sample period [s].
        time: Sample times, shape (N,) [s]; ``k * dt`` if None.
        trunk_pitch: Commanded trunk pitch (waist pitch, pelvis upright), (N,) [rad].
        trunk_roll: Commanded trunk roll (waist roll), (N,) [rad].
        com_tolerance: Largest whole-body COM error accepted [m].
        max_iterations: COM placement iterations before giving up.
        check_limits: Raise :class:`~cipm_core.errors.JointLimitError` if an angle leaves
            its URDF limit.
        check_velocity_limits: Also check the URDF velocity limits.

    Returns:
        Angles, velocities, pelvis motion and achieved COM.

    Raises:
        ParameterError: Wrong shapes, NaN/inf, non-positive dt.
        UnreachableError: A foot out of its leg's reach (which leg, by how much, when).
        JointLimitError: An angle (or velocity) out of its limit (joint, value, limit).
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
    pelvis, iterations = place_pelvis(
        model,
        com,
        left,
        right,
        trunk_pitch=pitch,
        trunk_roll=roll,
        com_tolerance=com_tolerance,
        max_iterations=max_iterations,
    )
    positions = model.solve_ik(pelvis, left, right, trunk_pitch=pitch, trunk_roll=roll, time=times)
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
    )


def solve_walk_trajectory_ik(
    model: RobotKinematics, walk: WalkTrajectory, **options: object
) -> WalkJointPlan:
    """:func:`solve_walk_ik` on a planned :class:`~cipm_core.gait.trajectory.WalkTrajectory`.

    Args:
        model: Robot kinematics.
        walk: The planned walk (COM and sole references, world frame).
        **options: Passed to :func:`solve_walk_ik` (trunk attitude, tolerances, checks).

    Returns:
        The joint trajectory of the walk.
    """
    return solve_walk_ik(
        model,
        walk.com_position,
        walk.left_foot_position,
        walk.right_foot_position,
        walk.dt,
        time=walk.time,
        **options,  # type: ignore[arg-type]
    )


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
