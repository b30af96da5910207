"""Multibody ZMP tracking: the COM reference corrected so that the whole-body ZMP follows the plan.

The planned COM makes the point-mass ZMP ``p = x - z x'' / (z'' + g)`` follow the planned ZMP,
and the walk IK puts the whole-body COM exactly on it. The multibody ZMP of the IK motion
(paper eq. 20/21 over all links, :func:`~cipm_core.robot.zmp.multibody_zmp`) still leaves the
plan by 18-36 mm in single support, mostly through the swinging legs (docs/design.md
section 11). :func:`track_multibody_zmp` corrects the horizontal COM reference so that it
does not, with the same code for every pendulum model:

1. whole-body IK of the corrected reference (:func:`~cipm_core.wholebody.walk_ik.place_pelvis`
   and the leg IK), multibody ZMP, error ``e = zmp_mb - zmp_reference`` (x and y);
2. a horizontal correction step ``delta(t)`` from the point-mass ZMP relation of the plan,
   linearised in the horizontal COM with the model's own height profile ``z(t)``:
   ``delta_p = delta - c(t) delta''`` with ``c = z / (z'' + g)`` (so the varying height of
   CIPM and IPM enters), chosen by least squares::

       minimise  sum_k w_k^2 (e_k + delta_p_k)^2 + acceleration_weight sum_k delta''_k^2

   with ``w = 1`` in single support and ``double_support_weight`` in double support (the
   double support only has to keep its ZMP in the support polygon, so it takes up what the
   boundary conditions leave over); a chunk without single support (the closing double
   support) weighs and scores all its samples alike;
3. repeat from 1 until the largest single-support error is below ``tolerance``.

The height ``z`` is not changed, so the COM stays on LIPM's plane; for CIPM and IPM the
horizontal shift moves it off the cylinder or sphere by a fraction of the shift.

**Discretisation.** The correction is a sequence ``d_k`` on the samples; its velocity and
acceleration are central differences ``(d_{k+1} - d_{k-1}) / 2 dt`` and
``(d_{k+1} - 2 d_k + d_{k-1}) / dt^2``, and the returned reference uses exactly these, so its
point-mass ZMP is the planned ZMP plus ``d - c d''`` to rounding. The differences at the
first and last sample need one sample on either side of the chunk:

* **Start.** The correction at the sample before the chunk and at the chunk's first two
  samples is given (``handover``): zero for a walk that starts here (the correction then
  starts with zero value and velocity, and a walk from rest keeps its rest state), or the
  ``handover`` of the previous chunk's result, so that consecutive chunks join with
  continuous position and velocity.
* **End at rest** (the walk's last chunk): the correction is zero at the last two samples and
  after them, so the walk stops at rest where it was planned to.
* **Free end** (a chunk followed by another): the correction ends on the stable mode of the
  ZMP dynamics, ``d_{N} = rho d_{N-1}`` with ``rho + 1/rho = 2 + dt^2 / c``: the discrete
  ``d = c d''`` decay, whose point-mass ZMP shift is zero. The next chunk starts from it
  (``handover``). Forcing the correction to zero (with zero velocity) at the end of every
  single support instead is not possible: the error there is 10-20 mm, and the unstable
  mode of the ZMP dynamics grows like ``exp(t / sqrt(c))`` backwards from a fixed end state,
  some 13-40 times over a single support; measured, chunks corrected that way kept
  11-22 mm of error.

The multibody ZMP is evaluated on the chunk padded by one sample at each end: the reference
extrapolated by a cubic through its last four samples (the planned reference is C2 across
chunk boundaries) with the correction of the boundary conditions. The central differences
at the chunk's first and last sample then match those of the concatenated walk (the one
the robot executes).

Everything is a pure function of arrays: the IK node calls it on one ``/gait/reference``
chunk at a time, passing each result's ``handover`` to the next chunk, and
:func:`track_walk_zmp` does the same over a planned walk.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sparse
from numpy.typing import NDArray
from scipy.sparse.linalg import factorized

from cipm_core.constants import GRAVITY
from cipm_core.errors import ParameterError
from cipm_core.gait.trajectory import WalkTrajectory, plan_ends_at_rest
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.robot.zmp import multibody_zmp
from cipm_core.types import FloatArray
from cipm_core.validation import check_dataclass_fields, flag, float_array, real
from cipm_core.wholebody.walk_ik import place_pelvis, solve_walk_ik

MIN_SAMPLES = 5
"""Fewest samples a chunk may have [-] (two fixed at the start, two at a rest end)."""

MAX_ITERATIONS = 50
"""Most correction passes a caller may ask for [-]."""


@dataclass(frozen=True)
class ZmpTrackingParameters:
    """Settings of the multibody ZMP tracking (module docstring).

    Attributes:
        iterations: Most correction passes (each one whole-body IK plus multibody ZMP) [-].
        tolerance: Stop once the largest single-support |multibody ZMP - planned ZMP| is at
            most this [m] (over every sample in a chunk without single support); 0 runs
            every pass.
        acceleration_weight: Weight of the squared correction acceleration against the
            squared ZMP error in the least-squares step [s^4].
        double_support_weight: Weight of the double-support ZMP error relative to the
            single-support one [-], in (0, 1].
        include_angular_momentum: Track the multibody ZMP with the links' rate of change of
            angular momentum about their own COMs (eq. 20/21 leave it out).
    """

    iterations: int = field(default=8, metadata={"range": (1, MAX_ITERATIONS)})  # [-]
    tolerance: float = field(default=1e-4, metadata={"range": (0.0, 0.05)})  # [m]
    acceleration_weight: float = field(  # [s^4]
        default=1e-9, metadata={"range": (0.0, 1.0)}
    )
    double_support_weight: float = field(default=0.1, metadata={"range": (0.001, 1.0)})  # [-]
    include_angular_momentum: bool = False

    def __post_init__(self) -> None:
        check_dataclass_fields(self)
        if not 1 <= self.iterations <= MAX_ITERATIONS:
            raise ParameterError(
                f"iterations {self.iterations} is not allowed; it must lie in "
                f"[1, {MAX_ITERATIONS}]"
            )
        if not 0.0 <= self.tolerance <= 0.05:
            raise ParameterError(
                f"tolerance {self.tolerance} m is not allowed; it must lie in [0, 0.05] m"
            )
        if not 0.0 <= self.acceleration_weight <= 1.0:
            raise ParameterError(
                f"acceleration_weight {self.acceleration_weight} s^4 is not allowed; it must "
                "lie in [0, 1] s^4"
            )
        if not 0.0 < self.double_support_weight <= 1.0:
            raise ParameterError(
                f"double_support_weight {self.double_support_weight} is not allowed; it must "
                "lie in (0, 1]"
            )


@dataclass(frozen=True)
class ZmpTrackingResult:
    """A corrected COM reference and how the tracking went.

    Attributes:
        com_position: Corrected COM reference, shape (N, 3) [m] (z unchanged).
        com_velocity: Its velocity, shape (N, 3) [m/s].
        com_acceleration: Its acceleration, shape (N, 3) [m/s^2].
        correction: Horizontal correction added to the COM reference, shape (N, 2) [m].
        multibody_zmp: Multibody ZMP of the IK motion of the corrected reference, shape
            (N, 3) [m].
        errors: Largest single-support |multibody ZMP - planned ZMP| before each pass and
            after the last one, shape (passes + 1,) [m] (over every sample of a chunk
            without single support). ``errors[0]`` is that of the reference with only the
            handover's smoothest continuation added: the uncorrected reference's when the
            handover is zero.
        converged: Whether ``errors[-1]`` is within the tolerance.
        handover: The correction at the last sample and the two samples after it, shape
            (3, 2) [m]: the ``handover`` of the next chunk (zero after a rest end).
    """

    com_position: FloatArray
    com_velocity: FloatArray
    com_acceleration: FloatArray
    correction: FloatArray
    multibody_zmp: FloatArray
    errors: FloatArray
    converged: bool
    handover: FloatArray

    @property
    def iterations(self) -> int:
        """Correction passes made [-]."""
        return int(self.errors.shape[0]) - 1


@dataclass(frozen=True)
class WalkZmpTracking:
    """A planned walk with its COM reference corrected for multibody ZMP tracking.

    Attributes:
        walk: The walk with the corrected COM position, velocity and acceleration; the
            planned ZMP, feet and phases are the original ones.
        chunks: The tracking result of each chunk in time order (one for a whole walk).
    """

    walk: WalkTrajectory
    chunks: tuple[ZmpTrackingResult, ...]

    @property
    def correction(self) -> FloatArray:
        """Horizontal correction of the whole walk, shape (N, 2) [m]."""
        return np.concatenate([c.correction for c in self.chunks], axis=0)

    @property
    def largest_error(self) -> float:
        """Largest single-support error left in any chunk after tracking [m]."""
        return max(float(c.errors[-1]) for c in self.chunks)


def _extrapolated(samples: FloatArray) -> FloatArray:
    """``samples`` with one sample added at each end by a cubic through the nearest four."""
    first = 4.0 * samples[0] - 6.0 * samples[1] + 4.0 * samples[2] - samples[3]
    last = 4.0 * samples[-1] - 6.0 * samples[-2] + 4.0 * samples[-3] - samples[-4]
    return np.concatenate([first[None], samples, last[None]], axis=0)


class _CorrectionSystem:
    """The least-squares step of one chunk (module docstring), built once per chunk.

    The padded correction is ``q = P u + q0`` over the samples -1..N, with ``u`` the free
    samples (2..N-1 for a free end, 2..N-3 for a rest end). ``u`` starts as the smoothest
    continuation of the handover (all zero when the handover is zero).
    """

    def __init__(
        self,
        height_ratio: FloatArray,
        weights: FloatArray,
        handover: FloatArray,
        ends_at_rest: bool,
        dt: float,
        acceleration_weight: float,
    ) -> None:
        n = height_ratio.shape[0]
        h = dt * dt / float(height_ratio[-1])
        self.rho = 0.0 if ends_at_rest else 1.0 + 0.5 * h - float(np.sqrt(h + 0.25 * h * h))
        last_free = n - 3 if ends_at_rest else n - 1
        m = last_free - 1
        rows = list(range(3, last_free + 2))
        cols = list(range(m))
        values = [1.0] * m
        if not ends_at_rest:
            rows.append(n + 1)
            cols.append(m - 1)
            values.append(self.rho)
        self.ends_at_rest = ends_at_rest
        self.dt = dt
        self.lift = sparse.csr_matrix((values, (rows, cols)), shape=(n + 2, m))
        self.fixed = np.zeros((n + 2, 2))
        self.fixed[:3] = handover
        ones = np.ones(n)
        self.second = sparse.diags(
            [ones, -2.0 * ones, ones], [0, 1, 2], shape=(n, n + 2), format="csr"
        ) / (dt * dt)
        middle = sparse.eye(n, n + 2, k=1, format="csr")
        shift = middle - sparse.diags(height_ratio) @ self.second  # padded d -> ZMP shift
        fixed_shift = shift @ self.fixed
        self.zmp_shift = (shift @ self.lift).tocsr()
        self.acceleration = (self.second @ self.lift).tocsr()
        self.acceleration_fixed = self.second @ self.fixed
        self.weights_squared = sparse.diags(weights * weights)
        self.acceleration_weight = acceleration_weight
        normal = (
            self.zmp_shift.T @ self.weights_squared @ self.zmp_shift
            + acceleration_weight * (self.acceleration.T @ self.acceleration)
        )
        self._solve = factorized(sparse.csc_matrix(normal))
        # Start from the smoothest continuation of the handover: the step that cancels the
        # fixed samples' own ZMP shift (zero when nothing is handed over).
        self.free = np.zeros((m, 2))
        self.step(fixed_shift)

    def padded(self) -> FloatArray:
        """The correction over the samples -1..N, shape (N + 2, 2) [m]."""
        padded: FloatArray = self.lift @ self.free + self.fixed
        return padded

    def step(self, error: FloatArray) -> None:
        """Move the free samples by the least-squares step for the ZMP error (N, 2) [m]."""
        rhs = -(self.zmp_shift.T @ (self.weights_squared @ error)) - self.acceleration_weight * (
            self.acceleration.T @ (self.acceleration @ self.free + self.acceleration_fixed)
        )
        self.free = self.free + np.column_stack([self._solve(rhs[:, 0]), self._solve(rhs[:, 1])])

    def handover(self) -> FloatArray:
        """The correction at the last sample and the two after it, shape (3, 2) [m]."""
        if self.ends_at_rest:
            return np.zeros((3, 2))
        last = self.padded()[-2]
        return np.stack((last, self.rho * last, self.rho * self.rho * last))


def track_multibody_zmp(
    kinematics: RobotKinematics,
    com_position: FloatArray,
    com_velocity: FloatArray,
    com_acceleration: FloatArray,
    zmp_reference: FloatArray,
    left_foot_position: FloatArray,
    right_foot_position: FloatArray,
    support_phase: NDArray[np.integer],
    dt: float,
    *,
    params: ZmpTrackingParameters | None = None,
    handover: FloatArray | None = None,
    ends_at_rest: bool = False,
    trunk_pitch: FloatArray | None = None,
    trunk_roll: FloatArray | None = None,
    gravity: float = GRAVITY,
    left_foot_pitch: FloatArray | None = None,
    right_foot_pitch: FloatArray | None = None,
) -> ZmpTrackingResult:
    """Correct a chunk's COM reference so that the multibody ZMP follows the planned ZMP.

    Args:
        kinematics: Robot kinematics (link masses and the IK).
        com_position: Planned COM, shape (N, 3) [m], N >= ``MIN_SAMPLES``, z > 0.
        com_velocity: Planned COM velocity, shape (N, 3) [m/s].
        com_acceleration: Planned COM acceleration, shape (N, 3) [m/s^2], z'' > -g.
        zmp_reference: Planned ZMP, shape (N, 3) [m] (z ignored).
        left_foot_position: Left sole-frame origin, shape (N, 3) [m] (flat foot).
        right_foot_position: Right sole-frame origin, shape (N, 3) [m].
        support_phase: ``SupportPhase`` per sample (0 double support), shape (N,).
        dt: Sample period [s].
        params: Tracking settings; the defaults if None.
        handover: The correction at the sample before the chunk and at its first two
            samples, shape (3, 2) [m]: the previous chunk's ``handover``, or None (zero)
            when nothing precedes.
        ends_at_rest: The chunk ends the walk at rest: the correction ends at zero with
            zero velocity; otherwise it ends on the stable mode and hands over.
        trunk_pitch: Commanded waist pitch for the IK, shape (N,) [rad]; zero if None.
        trunk_roll: Commanded waist roll for the IK, shape (N,) [rad]; zero if None.
        gravity: g [m/s^2].
        left_foot_pitch: Left sole pitch (heel-strike, toe-off), shape (N,) [rad], + toe
            down; flat if None. The IK solves a pitched sole as the walk IK does
            (:func:`~cipm_core.wholebody.walk_ik.solve_walk_ik`).
        right_foot_pitch: Right sole pitch, shape (N,) [rad]; flat if None.

    Returns:
        The corrected reference and the tracking record.

    Raises:
        ParameterError: Wrong shapes or types, NaN/inf, too few samples, a non-positive
            ``dt``, or a COM height ratio ``z / (z'' + g)`` that is not positive.
        UnreachableError: A corrected reference the legs cannot reach.
    """
    params = ZmpTrackingParameters() if params is None else params
    if not isinstance(params, ZmpTrackingParameters):
        raise ParameterError(
            f"params {params!r} ({type(params).__name__}) must be ZmpTrackingParameters"
        )
    if not isinstance(kinematics, RobotKinematics):
        raise ParameterError(
            f"kinematics {kinematics!r} ({type(kinematics).__name__}) must be RobotKinematics"
        )
    if not real("dt", dt, "s") > 0.0:
        raise ParameterError(f"dt {dt} s must be finite and positive")
    if not real("gravity", gravity, "m/s^2") > 0.0:
        raise ParameterError(f"gravity {gravity} m/s^2 must be positive")
    flag("ends_at_rest", ends_at_rest)
    com = float_array("com_position", com_position, (None, 3))
    n = com.shape[0]
    if n < MIN_SAMPLES:
        raise ParameterError(
            f"com_position has {n} samples; multibody ZMP tracking needs at least {MIN_SAMPLES}"
        )
    velocity = float_array("com_velocity", com_velocity, (n, 3))
    acceleration = float_array("com_acceleration", com_acceleration, (n, 3))
    zmp_ref = float_array("zmp_reference", zmp_reference, (n, 3))
    left = float_array("left_foot_position", left_foot_position, (n, 3))
    right = float_array("right_foot_position", right_foot_position, (n, 3))
    phase = float_array("support_phase", support_phase, (n,))
    start = np.zeros((3, 2)) if handover is None else float_array("handover", handover, (3, 2))
    pitch = None if trunk_pitch is None else float_array("trunk_pitch", trunk_pitch, (n,))
    roll = None if trunk_roll is None else float_array("trunk_roll", trunk_roll, (n,))
    ratio = com[:, 2] / (acceleration[:, 2] + gravity)
    if not np.all(ratio > 0.0):
        k = int(np.argmin(ratio))
        raise ParameterError(
            f"the COM height ratio z / (z'' + g) is {ratio[k]:.4g} s^2 at sample {k}; it must "
            "be positive (COM above the ground, vertical acceleration above -g)"
        )
    single = phase != 0
    # A chunk without single support (the closing double support) tracks its double support.
    scored = single if np.any(single) else np.ones(n, dtype=bool)
    weights = np.where(scored, 1.0, params.double_support_weight)
    system = _CorrectionSystem(
        ratio, weights, start, ends_at_rest, float(dt), params.acceleration_weight
    )
    padded_com = _extrapolated(com)
    padded_left = _extrapolated(left)
    padded_right = _extrapolated(right)
    padded_pitch = None if pitch is None else _extrapolated(pitch)
    padded_roll = None if roll is None else _extrapolated(roll)
    # The pitched feet, padded by holding the end samples (a pitch is never extrapolated
    # beyond a rotation window: it would change which edge the sole turns about).
    feet_pitch = [
        None if value is None or not np.any(value)
        else np.pad(float_array(name, value, (n,)), 1, mode="edge")
        for name, value in (("left_foot_pitch", left_foot_pitch),
                            ("right_foot_pitch", right_foot_pitch))
    ]

    def evaluate(correction: FloatArray) -> tuple[FloatArray, FloatArray, float]:
        target = padded_com.copy()
        target[:, :2] += correction
        if feet_pitch[0] is None and feet_pitch[1] is None:
            pelvis, _ = place_pelvis(
                kinematics, target, padded_left, padded_right,
                trunk_pitch=padded_pitch, trunk_roll=padded_roll,
            )
            joints = kinematics.solve_ik(
                pelvis, padded_left, padded_right, trunk_pitch=padded_pitch,
                trunk_roll=padded_roll,
            )
        else:
            plan = solve_walk_ik(
                kinematics, target, padded_left, padded_right, dt,
                trunk_pitch=padded_pitch, trunk_roll=padded_roll,
                left_foot_pitch=feet_pitch[0], right_foot_pitch=feet_pitch[1],
                check_limits=False,
            )
            pelvis, joints = plan.pelvis_position, plan.positions
        zmp = multibody_zmp(
            kinematics, pelvis, joints, dt,
            include_angular_momentum=params.include_angular_momentum, gravity=gravity,
        )[1:-1]
        error = zmp[:, :2] - zmp_ref[:, :2]
        size = np.linalg.norm(error, axis=1)
        largest = float(np.max(size[scored]))
        return zmp, error, largest

    zmp, error, largest = evaluate(system.padded())
    errors = [largest]
    for _ in range(params.iterations):
        if largest <= params.tolerance:
            break
        system.step(error)
        zmp, error, largest = evaluate(system.padded())
        errors.append(largest)
    padded = system.padded()
    correction = padded[1:-1]
    out_position = com.copy()
    out_velocity = velocity.copy()
    out_acceleration = acceleration.copy()
    out_position[:, :2] += correction
    out_velocity[:, :2] += (padded[2:] - padded[:-2]) / (2.0 * dt)
    out_acceleration[:, :2] += (padded[2:] - 2.0 * correction + padded[:-2]) / (dt * dt)
    return ZmpTrackingResult(
        com_position=out_position,
        com_velocity=out_velocity,
        com_acceleration=out_acceleration,
        correction=correction.copy(),
        multibody_zmp=zmp,
        errors=np.array(errors),
        converged=errors[-1] <= params.tolerance,
        handover=system.handover(),
    )


def track_walk_zmp(
    kinematics: RobotKinematics,
    walk: WalkTrajectory,
    params: ZmpTrackingParameters | None = None,
    *,
    by_chunk: bool = True,
    gravity: float = GRAVITY,
) -> WalkZmpTracking:
    """:func:`track_multibody_zmp` over a planned walk.

    Args:
        kinematics: Robot kinematics.
        walk: The planned walk (its first sample starts the correction from zero).
        params: Tracking settings; the defaults if None.
        by_chunk: Correct one chunk (``step_index``) at a time, handing over from each to
            the next, as the IK node does with ``/gait/reference``; else the whole walk in
            one least-squares problem.
        gravity: g the walk was planned with [m/s^2].

    Returns:
        The walk with the corrected COM reference, and the record of every chunk.

    Raises:
        ParameterError: A bad argument, or a chunk shorter than ``MIN_SAMPLES``.
        UnreachableError: A corrected reference the legs cannot reach.
    """
    if not isinstance(walk, WalkTrajectory):
        raise ParameterError(f"walk {walk!r} ({type(walk).__name__}) must be a WalkTrajectory")
    flag("by_chunk", by_chunk)
    n = len(walk)
    if by_chunk:
        change = np.flatnonzero(np.diff(walk.step_index) != 0) + 1
        bounds = list(zip(np.r_[0, change], np.r_[change, n], strict=True))
    else:
        bounds = [(0, n)]
    rest = plan_ends_at_rest(int(walk.support_phase[-1]), walk.com_velocity[-1])
    results: list[ZmpTrackingResult] = []
    handover = None
    for a, b in bounds:
        part = slice(int(a), int(b))
        result = track_multibody_zmp(
            kinematics,
            walk.com_position[part],
            walk.com_velocity[part],
            walk.com_acceleration[part],
            walk.zmp_reference[part],
            walk.left_foot_position[part],
            walk.right_foot_position[part],
            walk.support_phase[part],
            walk.dt,
            params=params,
            handover=handover,
            ends_at_rest=rest and b == n,
            gravity=gravity,
            left_foot_pitch=None if walk.flat_feet else walk.left_foot_pitch[part],
            right_foot_pitch=None if walk.flat_feet else walk.right_foot_pitch[part],
        )
        results.append(result)
        handover = result.handover
    corrected = dataclasses.replace(
        walk,
        com_position=np.concatenate([r.com_position for r in results]),
        com_velocity=np.concatenate([r.com_velocity for r in results]),
        com_acceleration=np.concatenate([r.com_acceleration for r in results]),
    )
    return WalkZmpTracking(walk=corrected, chunks=tuple(results))
