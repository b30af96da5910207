"""Single-support analysis (paper eq. 7, 10, 18-21) and support-polygon margins.

Point-mass quantities: the robot is the pendulum's mass m at the COM, the pivot is the stance
foot's sole origin (the reference ZMP of single support).

* leg length ``L = |c - p|``;
* leg force along the leg ``F = m (a + g e_z) . (c - p) / L`` [N]; for a zero-moment pendulum
  the whole contact force lies along the leg, and this equals the paper's eq. 7 (LIPM,
  ``m y'' L / (y - yp)``) and eq. 18 (CIPM, ``m (3 g cos(phi) - 2C) L / r``);
* single-support work ``W = integral |F dL/dt| dt`` (eq. 10, 19) [J];
* point-mass ZMP ``p_x = x - z x'' / (z'' + g)``, the same for y (eq. 20, 21 with one mass).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cipm_core.constants import GRAVITY
from cipm_core.errors import ParameterError
from cipm_core.gait.trajectory import SupportPhase, WalkTrajectory
from cipm_core.types import FloatArray
from cipm_core.validation import float_array, real, require_finite_result


def _samples(name: str, value: object, n: int | None = None) -> FloatArray:
    return float_array(name, value, (n, 3))


def _pivot(value: object, n: int) -> FloatArray:
    try:
        return float_array("pivot", value, (3,))
    except ParameterError:
        return float_array("pivot (shape (3,) or (N, 3))", value, (n, 3))


def _result(name: str, values: FloatArray) -> FloatArray:
    require_finite_result(name, values, error=ParameterError)
    return values


def _check_walk(trajectory: object) -> WalkTrajectory:
    if not isinstance(trajectory, WalkTrajectory):
        raise ParameterError(
            f"trajectory {trajectory!r} ({type(trajectory).__name__}) must be a WalkTrajectory"
        )
    return trajectory


def point_mass_zmp(
    com_position: FloatArray, com_acceleration: FloatArray, gravity: float = GRAVITY
) -> FloatArray:
    """ZMP of a point mass on flat ground (eq. 20, 21 with one mass).

    Args:
        com_position: Shape (N, 3) [m].
        com_acceleration: Shape (N, 3) [m/s^2].
        gravity: g [m/s^2].

    Returns:
        ZMP on the ground, shape (N, 3) [m], z = 0.
    """
    c = _samples("com_position", com_position)
    a = _samples("com_acceleration", com_acceleration, c.shape[0])
    real("gravity", gravity, "m/s^2")
    ratio = c[:, 2] / (a[:, 2] + gravity)
    zmp = np.zeros_like(c)
    zmp[:, 0] = c[:, 0] - ratio * a[:, 0]
    zmp[:, 1] = c[:, 1] - ratio * a[:, 1]
    return _result("the point-mass ZMP (vertical acceleration -g?)", zmp)


def leg_length(com_position: FloatArray, pivot: FloatArray) -> FloatArray:
    """L = |c - p| [m].

    Args:
        com_position: Shape (N, 3) [m].
        pivot: Shape (N, 3) or (3,) [m].

    Returns:
        Shape (N,) [m].
    """
    c = _samples("com_position", com_position)
    return _result("the leg length", np.asarray(np.linalg.norm(c - _pivot(pivot, c.shape[0]),
                                                               axis=1)))


def leg_length_rate(
    com_position: FloatArray, com_velocity: FloatArray, pivot: FloatArray
) -> FloatArray:
    """dL/dt = (c - p) . v / L [m/s].

    Args:
        com_position: Shape (N, 3) [m].
        com_velocity: Shape (N, 3) [m/s].
        pivot: Shape (N, 3) or (3,) [m].

    Returns:
        Shape (N,) [m/s].
    """
    c = _samples("com_position", com_position)
    v = _samples("com_velocity", com_velocity, c.shape[0])
    leg = c - _pivot(pivot, c.shape[0])
    return _result(
        "the leg length rate (COM on the pivot?)",
        np.asarray(np.einsum("ij,ij->i", leg, v) / np.linalg.norm(leg, axis=1)),
    )


def leg_force(
    com_position: FloatArray,
    com_acceleration: FloatArray,
    pivot: FloatArray,
    mass: float,
    gravity: float = GRAVITY,
) -> FloatArray:
    """Force along the leg F = m (a + g e_z) . (c - p) / L [N] (eq. 7, 18).

    Args:
        com_position: Shape (N, 3) [m].
        com_acceleration: Shape (N, 3) [m/s^2].
        pivot: Shape (N, 3) or (3,) [m].
        mass: m [kg].
        gravity: g [m/s^2].

    Returns:
        Shape (N,) [N], positive when the leg pushes.
    """
    c = _samples("com_position", com_position)
    leg = c - _pivot(pivot, c.shape[0])
    total = _samples("com_acceleration", com_acceleration, c.shape[0]).copy()
    real("mass", mass, "kg")
    total[:, 2] += real("gravity", gravity, "m/s^2")
    return _result(
        "the leg force (COM on the pivot?)",
        np.asarray(mass * np.einsum("ij,ij->i", leg, total) / np.linalg.norm(leg, axis=1)),
    )


def work_integral(time: FloatArray, force: FloatArray, length_rate: FloatArray) -> float:
    """W = integral |F dL/dt| dt by the trapezoidal rule [J] (eq. 10, 19).

    Args:
        time: Shape (N,) [s].
        force: Shape (N,) [N].
        length_rate: Shape (N,) [m/s].

    Returns:
        Work [J].
    """
    t = float_array("time", time, (None,))
    f = float_array("force", force, t.shape)
    rate = float_array("length_rate", length_rate, t.shape)
    work = float(np.trapezoid(np.abs(f * rate), t))
    require_finite_result("the work integral", work, error=ParameterError)
    return work


def stance_pivot(trajectory: WalkTrajectory) -> FloatArray:
    """Stance-foot sole origin per sample, NaN in double support.

    Args:
        trajectory: A walk.

    Returns:
        Shape (N, 3) [m].
    """
    pivot = np.full((len(trajectory), 3), np.nan)
    left = trajectory.support_phase == SupportPhase.LEFT
    right = trajectory.support_phase == SupportPhase.RIGHT
    pivot[left] = trajectory.left_foot_position[left]
    pivot[right] = trajectory.right_foot_position[right]
    return pivot


def phase_segments(trajectory: WalkTrajectory) -> list[slice]:
    """Runs of samples with the same support phase and step index, in time order.

    Args:
        trajectory: A walk.

    Returns:
        One slice per phase.
    """
    key = trajectory.support_phase.astype(np.int64) * 1_000_003 + trajectory.step_index
    cuts = np.flatnonzero(np.diff(key)) + 1
    bounds = np.concatenate([[0], cuts, [len(trajectory)]])
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


@dataclass(frozen=True)
class SingleSupportAnalysis:
    """Per single support of a walk (arrays of shape (M,), M single supports).

    Attributes:
        step_index: Step of each single support.
        work: W = integral |F dL/dt| dt [J].
        peak_force: max F [N].
        min_force: min F [N].
        min_leg_length: min L [m].
        max_leg_length: max L [m].
    """

    step_index: NDArray[np.int64]
    work: FloatArray
    peak_force: FloatArray
    min_force: FloatArray
    min_leg_length: FloatArray
    max_leg_length: FloatArray


def analyze_single_supports(
    trajectory: WalkTrajectory, mass: float, gravity: float = GRAVITY
) -> SingleSupportAnalysis:
    """Leg length, leg force and work of every single support of a walk.

    A single support runs from its lift-off sample to its touchdown sample inclusive: the
    touchdown sample is the first of the next double support in the walk's phases, but the
    COM there is the arc's end state (the double support joins it C2), and |F dL/dt| is
    largest there; leaving it out made W 1.3-1.5 % low.

    Args:
        trajectory: A walk.
        mass: Point mass m [kg].
        gravity: g [m/s^2].

    Returns:
        The per-single-support figures.
    """
    _check_walk(trajectory)
    if not real("mass", mass, "kg") > 0.0:
        raise ParameterError(f"mass {mass} kg must be > 0 kg")
    real("gravity", gravity, "m/s^2")
    pivot = stance_pivot(trajectory)
    rows: list[tuple[int, float, float, float, float, float]] = []
    for seg in phase_segments(trajectory):
        if trajectory.support_phase[seg.start] == SupportPhase.DOUBLE:
            continue
        seg = slice(seg.start, min(seg.stop + 1, len(trajectory)))  # with the touchdown
        c = trajectory.com_position[seg]
        p = np.broadcast_to(pivot[seg.start], c.shape)
        force = leg_force(c, trajectory.com_acceleration[seg], p, mass, gravity)
        rate = leg_length_rate(c, trajectory.com_velocity[seg], p)
        length = leg_length(c, p)
        work = work_integral(trajectory.time[seg], force, rate)
        rows.append((int(trajectory.step_index[seg.start]), work, float(force.max()),
                     float(force.min()), float(length.min()), float(length.max())))
    cols = list(zip(*rows, strict=True)) if rows else [()] * 6
    return SingleSupportAnalysis(
        step_index=np.asarray(cols[0], dtype=np.int64),
        work=np.asarray(cols[1], dtype=float),
        peak_force=np.asarray(cols[2], dtype=float),
        min_force=np.asarray(cols[3], dtype=float),
        min_leg_length=np.asarray(cols[4], dtype=float),
        max_leg_length=np.asarray(cols[5], dtype=float),
    )


def _foot_corners(center: FloatArray, length: float, width: float) -> FloatArray:
    hx, hy = 0.5 * length, 0.5 * width
    return np.array([[center[0] + sx * hx, center[1] + sy * hy]
                     for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def convex_hull(points: FloatArray) -> FloatArray:
    """Counter-clockwise convex hull of 2-D points (Andrew's monotone chain).

    Args:
        points: Shape (K, 2).

    Returns:
        Hull vertices, shape (H, 2), counter-clockwise, no repeated first vertex.
    """
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def polygon_margin(points: FloatArray, polygon: FloatArray) -> FloatArray:
    """Signed distance of points to the boundary of a convex polygon, positive inside.

    Inside the polygon this is the exact distance to the nearest edge; outside it is
    negative (a lower bound on the distance in magnitude).

    Args:
        points: Shape (N, 2) [m].
        polygon: Counter-clockwise vertices, shape (H, 2) [m].

    Returns:
        Shape (N,) [m].
    """
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)  # inward for counter-clockwise
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    rel = points[:, None, :] - polygon[None, :, :]
    dist = np.einsum("nhk,hk->nh", rel, normals)
    return np.asarray(dist.min(axis=1))


def support_margin(
    trajectory: WalkTrajectory,
    zmp: FloatArray,
    foot_length: float = 0.09,
    foot_width: float = 0.05,
) -> FloatArray:
    """Margin of a ZMP path inside the support polygon, per sample.

    The polygon is the stance sole in single support and the convex hull of both soles in
    double support (soles are axis-aligned rectangles centred on the sole origins).

    Args:
        trajectory: The walk (support phases and foot positions).
        zmp: ZMP per sample, shape (N, 3) or (N, 2) [m].
        foot_length: Sole length [m].
        foot_width: Sole width [m].

    Returns:
        Signed margin, shape (N,) [m], positive inside.
    """
    _check_walk(trajectory)
    for name, value in (("foot_length", foot_length), ("foot_width", foot_width)):
        if not real(name, value, "m") > 0.0:
            raise ParameterError(f"{name} {value} m must be > 0 m")
    zmp_array = float_array("zmp", zmp, (len(trajectory), None))
    if zmp_array.shape[1] not in (2, 3):
        raise ParameterError(f"zmp has shape {zmp_array.shape}; expected (N, 2) or (N, 3)")
    margin = np.empty(len(trajectory))
    zmp_xy = zmp_array[:, :2]
    for seg in phase_segments(trajectory):
        phase = trajectory.support_phase[seg.start]
        left = trajectory.left_foot_position[seg.start]
        right = trajectory.right_foot_position[seg.start]
        if phase == SupportPhase.LEFT:
            corners = _foot_corners(left, foot_length, foot_width)
        elif phase == SupportPhase.RIGHT:
            corners = _foot_corners(right, foot_length, foot_width)
        else:
            corners = np.vstack([_foot_corners(left, foot_length, foot_width),
                                 _foot_corners(right, foot_length, foot_width)])
        margin[seg] = polygon_margin(zmp_xy[seg], convex_hull(corners))
    return margin
