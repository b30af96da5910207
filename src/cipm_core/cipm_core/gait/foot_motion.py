"""Heel-strike and toe-off: pitched foot poses on top of a planned flat-foot walk (no rclpy).

The heel-toe gait (docs/design.md section 9); the flat-foot gait is unchanged, and
zero angles (the default) give its foot poses bit for bit. One code for every model: it
works on the feet of a :class:`~cipm_core.gait.trajectory.WalkTrajectory` only.

* **Toe-off.** Before lift-off the trailing foot rotates about its toe edge, heel up, from
  flat to ``toe_off_angle`` over ``toe_off_before`` seconds, its toe edge fixed on the
  ground; after lift-off it rotates back to flat over ``toe_off_after`` seconds while its toe
  edge follows the flat-foot swing path of that edge.
* **Heel-strike.** Before touchdown the leading foot rotates, toe up, to ``heel_strike_angle``
  over ``heel_strike_before`` seconds while its heel edge follows the flat-foot swing path of
  that edge, so it lands on its heel edge; after touchdown it rotates flat about the heel
  edge, fixed on the ground, over ``heel_strike_after`` seconds.

Both are applied at every lift-off of a foot that is behind the other foot and every
touchdown ahead of it, so the first lift-off (feet side by side) and the closing landing
(beside the stance foot) of a planned walk stay flat, as in the prototype of docs/design.md
section 8. The pitch follows a quintic blend (zero rate and acceleration at both ends of
each window: C2), and the pitched sole-frame origin is the edge point minus the rotated
edge offset, so the edge is exactly where the flat foot's edge is.

Pitch is about the world y axis (no yaw; the robot has no hip yaw): + is toe down (heel
raised, toe-off), - is toe up (heel-strike). The leg IK of a pitched foot under a rolled
hip needs a small foot yaw: :func:`cipm_core.robot.support.yaw_compensated_sole_pose`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from cipm_core.errors import ParameterError
from cipm_core.gait.hermite import quintic_hermite
from cipm_core.gait.parameters import GaitParameters, require_finite
from cipm_core.gait.trajectory import WalkTrajectory, foot_supports
from cipm_core.robot.kinematics import rotation_y
from cipm_core.robot.support import (
    ContactState,
    SoleGeometry,
    default_sole_geometry,
    support_region_margin,
)
from cipm_core.types import FloatArray

MIN_WINDOW_SAMPLES = 4  # [-] a rotation window needs at least this many samples of dt
_TIME_ROUNDING = 1e-9  # [s] phase durations read from sample times are this exact
_AHEAD = 1e-9  # [m] a foot this far ahead of the other one (in x) is ahead of it
WINDOW_NAMES = ("toe_off_before", "toe_off_after", "heel_strike_before", "heel_strike_after")
"""The rotation-window fields of :class:`FootRotationParameters` [s]."""


@dataclass(frozen=True)
class FootRotationParameters:
    """Heel-strike and toe-off of the feet; zero angles are the flat-foot gait exactly.

    Attributes:
        toe_off_angle: Largest pitch of the trailing foot about its toe edge, heel up [rad];
            in [0, pi/2): beyond pi/2 the foot would pass below the ground, and a negative
            angle would put the heel edge below it. 0 = no toe-off.
        heel_strike_angle: Pitch of the leading foot at touchdown about its heel edge, toe up
            [rad]; in [0, pi/2) for the same reasons. 0 = no heel-strike.
        toe_off_before: Time before lift-off during which the trailing foot rotates about its
            toe edge, on the ground [s], > 0; it must fit in the double support before
            lift-off.
        toe_off_after: Time after lift-off during which the foot rotates back to flat [s],
            > 0; with ``heel_strike_before`` it must fit in the swing.
        heel_strike_before: Time before touchdown during which the leading foot rotates toe
            up [s], > 0.
        heel_strike_after: Time after touchdown during which the foot rotates flat about its
            heel edge, on the ground [s], > 0; it must fit in the double support after
            touchdown.
        min_support_margin: Smallest distance the planned (point-mass) ZMP keeps inside the
            support region, edge contacts included [m], in [0, 0.02]; the planner refuses a
            heel-toe step that comes closer.
    """

    toe_off_angle: float = field(default=0.0, metadata={  # [rad]
        "range": (0.0, 1.57),
        "constraint": "the robot (URDF) must be able to walk the resulting gait (whole-body IK)",
    })
    heel_strike_angle: float = field(  # [rad]
        default=0.0, metadata={
            "range": (0.0, 1.57),
            "constraint": "the robot (URDF) must be able to walk the resulting gait (whole-body"
            " IK)",
        }
    )
    toe_off_before: float = field(default=0.1, metadata={"range": (0.001, 10.0)})  # [s]
    toe_off_after: float = field(default=0.1, metadata={"range": (0.001, 10.0)})  # [s]
    heel_strike_before: float = field(default=0.1, metadata={"range": (0.001, 10.0)})  # [s]
    heel_strike_after: float = field(default=0.1, metadata={"range": (0.001, 10.0)})  # [s]
    min_support_margin: float = field(  # [m]
        default=0.005, metadata={"range": (0.0, 0.02)}
    )

    def __post_init__(self) -> None:
        require_finite(self)
        for name, edge, other in (
            ("toe_off_angle", "toe", "heel"),
            ("heel_strike_angle", "heel", "toe"),
        ):
            value = getattr(self, name)
            if value < 0.0:
                raise ParameterError(
                    f"{name} {value} rad is not allowed; it must lie in [0, pi/2) rad: a "
                    f"negative angle turns the foot about its {edge} edge the wrong way and "
                    f"puts its {other} edge below the ground"
                )
            if not value < math.pi / 2:
                raise ParameterError(
                    f"{name} {value} rad is not allowed; it must lie in [0, pi/2) rad: at "
                    f"pi/2 the sole stands vertical on its {edge} edge, beyond it the foot "
                    "passes below the ground"
                )
        if not 0.0 <= self.min_support_margin <= 0.02:
            raise ParameterError(
                f"min_support_margin {self.min_support_margin} m is not allowed; it must lie "
                "in [0, 0.02] m (the sole is 0.05 m wide)"
            )
        for name in WINDOW_NAMES:
            value = getattr(self, name)
            if not 0.0 < value <= 10.0:
                raise ParameterError(
                    f"{name} {value} s is not allowed; it must lie in (0, 10] s (a rotation "
                    "needs time)"
                )

    @property
    def flat(self) -> bool:
        """Whether both angles are zero: the flat-foot gait."""
        return self.toe_off_angle == 0.0 and self.heel_strike_angle == 0.0

    def check_gait(self, gait: GaitParameters) -> None:
        """Check that the rotation windows fit the phases of a walk.

        Only the windows of a rotation that is on (angle > 0) are checked.

        Args:
            gait: The walk parameters.

        Raises:
            ParameterError: A window longer than the phase it lies in (naming it, its value
                and the phase's length) or shorter than 4 samples of ``gait.dt``.
        """
        if not isinstance(gait, GaitParameters):
            raise ParameterError(f"gait {gait!r} ({type(gait).__name__}) must be GaitParameters")
        dsp = gait.double_support_duration
        ssp = gait.single_support_duration
        toe, heel = self.toe_off_angle > 0.0, self.heel_strike_angle > 0.0
        if toe:
            _fits("toe_off_before", self.toe_off_before, dsp, "the double support")
        if heel:
            _fits("heel_strike_after", self.heel_strike_after, dsp, "the double support")
        swing = (self.toe_off_after if toe else 0.0) + (self.heel_strike_before if heel else 0.0)
        if swing > 0.0:
            _fits_swing(self, toe, heel, swing, ssp)
        for name in WINDOW_NAMES:
            if (toe and name.startswith("toe")) or (heel and name.startswith("heel")):
                value = getattr(self, name)
                if not value >= MIN_WINDOW_SAMPLES * gait.dt - _TIME_ROUNDING:
                    raise ParameterError(
                        f"{name} {value} s is too short for dt {gait.dt} s; a rotation window "
                        f"needs >= {MIN_WINDOW_SAMPLES} samples, so >= "
                        f"{MIN_WINDOW_SAMPLES * gait.dt:.6g} s"
                    )


HEEL_TOE = FootRotationParameters(
    toe_off_angle=math.radians(8.0),
    heel_strike_angle=math.radians(12.0),
    toe_off_before=0.05,
    toe_off_after=0.2,
    heel_strike_before=0.2,
    heel_strike_after=0.06,
)
"""The heel-toe preset: 8 degrees of toe-off and 12 of heel-strike, for both paper speeds.

Chosen without looking at torque or energy: among the settings within every joint's speed
limit whose ground windows fit the fast walk's 0.12 s double support without overlapping (a
foot on its edge supports along that edge only, and with both feet on their edges the
support region is too thin for the ZMP), the one with the highest fairness-rule COM averaged
over LIPM and CIPM and both speeds (docs/results.md, "The heel-toe gait"). On the ground the
toe-off takes 0.05 s before lift-off and the heel-strike 0.06 s after touchdown; in the air
each takes 0.2 s. Larger angles need longer ground windows than the double support has
(20 degrees of heel-strike in 0.07 s drives the ankle past 10 rad/s).
"""


def _fits(name: str, value: float, phase: float, what: str) -> None:
    if not value <= phase + _TIME_ROUNDING:
        raise ParameterError(
            f"{name} {value} s is not allowed; it must fit in {what}, so <= {phase:.6g} s"
        )


def _fits_swing(
    rotation: FootRotationParameters, toe: bool, heel: bool, total: float, swing: float
) -> None:
    if not total <= swing + _TIME_ROUNDING:
        names = [n for n, on in (("toe_off_after", toe), ("heel_strike_before", heel)) if on]
        values = " + ".join(f"{getattr(rotation, n)} s" for n in names)
        raise ParameterError(
            f"{' + '.join(names)} = {values} is not allowed; the rotations after lift-off and "
            f"before touchdown must fit in the swing, so <= {swing:.6g} s together"
        )


@dataclass(frozen=True)
class FootMotion:
    """Pose, velocity and contact of one foot per sample.

    Attributes:
        position: Sole-frame origin in the world, shape (N, 3) [m].
        velocity: Its velocity, shape (N, 3) [m/s].
        pitch: Sole pitch about the world y axis, shape (N,) [rad]; + toe down (on the toe
            edge), - toe up (on the heel edge), 0 flat.
        pitch_rate: Its rate, the sole's angular velocity about y, shape (N,) [rad/s].
        contact: ``ContactState`` per sample as int8, shape (N,).
    """

    position: FloatArray
    velocity: FloatArray
    pitch: FloatArray
    pitch_rate: FloatArray
    contact: NDArray[np.int8]

    @property
    def rotation(self) -> FloatArray:
        """World-from-sole rotations ``Ry(pitch)``, shape (N, 3, 3)."""
        return rotation_y(self.pitch)

    def point_in_world(self, point_in_sole: FloatArray) -> FloatArray:
        """Where a point fixed in the sole frame is, per sample, shape (N, 3) [m].

        Args:
            point_in_sole: The point in the sole frame, shape (3,) [m].
        """
        point = np.asarray(point_in_sole, dtype=float)
        return self.position + np.einsum("nij,j->ni", self.rotation, point)


@dataclass(frozen=True)
class FeetMotion:
    """Pitched foot motion of a walk (:func:`plan_foot_motion`).

    Attributes:
        time: Sample times, shape (N,) [s] (those of the walk).
        left: The left foot.
        right: The right foot.
        sole: The sole rectangle the edges belong to.
        rotation: The rotation parameters it was made with.
    """

    time: FloatArray
    left: FootMotion
    right: FootMotion
    sole: SoleGeometry
    rotation: FootRotationParameters

    def support_margin(self, point: FloatArray) -> FloatArray:
        """Signed distance of a point per sample (the ZMP) to the support region [m].

        Edge contacts support along their edge only
        (:func:`cipm_core.robot.support.support_region_margin`).

        Args:
            point: Shape (N, 2) or (N, 3) [m].

        Returns:
            Shape (N,) [m], positive inside.
        """
        return support_region_margin(
            point,
            self.left.position,
            self.right.position,
            self.left.contact,
            self.right.contact,
            self.sole,
            left_rotation=self.left.rotation,
            right_rotation=self.right.rotation,
        )


def plan_foot_motion(
    walk: WalkTrajectory,
    rotation: FootRotationParameters | None = None,
    sole: SoleGeometry | None = None,
) -> FeetMotion:
    """Pitched sole poses, velocities and contact states of a planned flat-foot walk.

    Outside the rotation windows every pose is the walk's flat-foot pose, bit for bit; with
    zero angles that holds everywhere. The contact state follows the project's rule for the
    flat feet (:func:`cipm_core.gait.trajectory.foot_supports`: a foot supports when its flat
    sole is on the ground and at rest): a supporting foot is FLAT, TOE or HEEL by its pitch,
    any other foot SWING.

    Args:
        walk: A whole planned walk (:func:`cipm_core.gait.pattern.plan_walk`): both feet on
            the ground at its first and last sample, so every swing lifts off and lands
            within it.
        rotation: Angles and windows; zero angles (the flat-foot gait) if None.
        sole: The sole rectangle; the project's URDF's if None.

    Returns:
        Both feet's motion.

    Raises:
        ParameterError: A wrong argument type, a walk that does not begin and end on both
            feet (with a rotation on), or a rotation window that does not fit the phase it
            lies in (naming the window, its value and the phase's length at that time).
    """
    if not isinstance(walk, WalkTrajectory):
        raise ParameterError(f"walk {walk!r} ({type(walk).__name__}) must be WalkTrajectory")
    rotation = FootRotationParameters() if rotation is None else rotation
    if not isinstance(rotation, FootRotationParameters):
        raise ParameterError(
            f"rotation {rotation!r} ({type(rotation).__name__}) must be FootRotationParameters"
        )
    sole = default_sole_geometry() if sole is None else sole
    if not isinstance(sole, SoleGeometry):
        raise ParameterError(f"sole {sole!r} ({type(sole).__name__}) must be SoleGeometry")
    feet = (
        (walk.left_foot_position, walk.left_foot_velocity),
        (walk.right_foot_position, walk.right_foot_velocity),
    )
    supports = [foot_supports(p, v) for p, v in feet]
    if not rotation.flat and len(walk) and not (
        supports[0][0] and supports[1][0] and supports[0][-1] and supports[1][-1]
    ):
        raise ParameterError(
            "foot rotation needs a whole walk: both feet on the ground at its first and last "
            "sample (a chunk cut in mid-swing has lift-offs or touchdowns outside it)"
        )
    motions = []
    for own, other in ((0, 1), (1, 0)):
        motions.append(
            _foot_motion(walk.time, feet[own], feet[other][0], supports[own],
                         supports[other], rotation, sole)
        )
    return FeetMotion(walk.time.copy(), motions[0], motions[1], sole, rotation)


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(first, last) indices of the maximal runs of True in ``mask``."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    change = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b) - 1) for a, b in zip(change[::2], change[1::2], strict=True)]


@dataclass(frozen=True)
class PitchWindow:
    """One rotation of a foot about one of its edges, a quintic blend of its pitch.

    Attributes:
        edge_x: x of the edge in the sole frame [m] (``SoleGeometry.toe`` or ``.heel``).
        angle: Pitch at the rotated end of the blend [rad] (+ toe down, - toe up).
        start: Start of the window [s].
        end: End of the window [s].
        rising: True for 0 -> angle (the start sample keeps its pose), False for
            angle -> 0 (the end sample is flat again).
    """

    edge_x: float
    angle: float
    start: float
    end: float
    rising: bool


def toe_off_applies(rotation: FootRotationParameters, foot_x: float, other_x: float) -> bool:
    """Whether a foot lifting off at x ``foot_x`` [m] takes off from its toe.

    Toe-off is on and the foot is behind the other foot (at x ``other_x`` [m]).
    """
    return rotation.toe_off_angle > 0.0 and foot_x < other_x - _AHEAD


def heel_strike_applies(
    rotation: FootRotationParameters, foot_x: float, other_x: float
) -> bool:
    """Whether a foot landing at x ``foot_x`` [m] lands on its heel.

    Heel-strike is on and the foot lands ahead of the other foot (at x ``other_x`` [m]).
    """
    return rotation.heel_strike_angle > 0.0 and foot_x > other_x + _AHEAD


def toe_off_windows(
    rotation: FootRotationParameters, sole: SoleGeometry, lift_off_time: float
) -> list[PitchWindow]:
    """The two toe-off rotations around a lift-off at ``lift_off_time`` [s]."""
    angle, t = rotation.toe_off_angle, lift_off_time
    return [
        PitchWindow(sole.toe, angle, t - rotation.toe_off_before, t, True),
        PitchWindow(sole.toe, angle, t, t + rotation.toe_off_after, False),
    ]


def heel_strike_windows(
    rotation: FootRotationParameters, sole: SoleGeometry, touchdown_time: float
) -> list[PitchWindow]:
    """The two heel-strike rotations around a touchdown at ``touchdown_time`` [s]."""
    angle, t = -rotation.heel_strike_angle, touchdown_time
    return [
        PitchWindow(sole.heel, angle, t - rotation.heel_strike_before, t, True),
        PitchWindow(sole.heel, angle, t, t + rotation.heel_strike_after, False),
    ]


def pitched_foot_motion(
    time: FloatArray,
    position: FloatArray,
    velocity: FloatArray,
    windows: list[PitchWindow],
) -> FootMotion:
    """A flat foot's motion with its rotation windows applied (the one pitching code).

    Outside the windows the pose is the flat one, bit for bit. Inside, the sole-frame origin
    is placed so that the edge point ``(edge_x, 0, 0)`` of the sole is where the flat foot's
    edge point is. Samples of the windows outside ``time`` are ignored, so a walk planned
    chunk by chunk gets the same poses as the whole walk.

    Args:
        time: Sample times, shape (N,) [s].
        position: Flat-foot sole-frame origin, shape (N, 3) [m].
        velocity: Its velocity, shape (N, 3) [m/s].
        windows: The rotations of this foot.

    Returns:
        The foot's motion; its contact state is FLAT / TOE / HEEL (by the pitch) where the
        flat foot supports (:func:`~cipm_core.gait.trajectory.foot_supports`), SWING
        elsewhere.
    """
    supports = foot_supports(position, velocity)
    position, velocity = position.copy(), velocity.copy()
    n = time.shape[0]
    pitch = np.zeros(n)
    pitch_rate = np.zeros(n)
    edge = np.zeros(n)  # x of the rotation edge in the sole frame, where pitch != 0
    pitched = False
    for window in windows:
        pitched |= _blend(time, pitch, pitch_rate, edge, window.edge_x, window.angle,
                          window.start, window.end, rising=window.rising)
    if not pitched:  # flat throughout: the flat foot's pose
        contact = np.where(supports, np.int8(ContactState.FLAT), np.int8(ContactState.SWING))
        return FootMotion(position, velocity, pitch, pitch_rate, contact)
    moving = pitch != 0.0
    # The edge point (edge, 0, 0) of the sole is where the flat foot's edge point is:
    # origin = flat origin + e - Ry(pitch) e, e = (edge, 0, 0).
    e, s, c = edge[moving], np.sin(pitch[moving]), np.cos(pitch[moving])
    rate = pitch_rate[moving]
    position[moving, 0] += e * (1.0 - c)
    position[moving, 2] += e * s
    velocity[moving, 0] += e * s * rate
    velocity[moving, 2] += e * c * rate
    contact = np.full(n, int(ContactState.SWING), dtype=np.int8)
    contact[supports & (pitch == 0.0)] = int(ContactState.FLAT)
    contact[supports & (pitch > 0.0)] = int(ContactState.TOE)
    contact[supports & (pitch < 0.0)] = int(ContactState.HEEL)
    return FootMotion(position, velocity, pitch, pitch_rate, contact)


def _foot_motion(
    time: FloatArray,
    foot: tuple[FloatArray, FloatArray],
    other_position: FloatArray,
    supports: NDArray[np.bool_],
    other_supports: NDArray[np.bool_],
    rotation: FootRotationParameters,
    sole: SoleGeometry,
) -> FootMotion:
    position = foot[0]
    windows: list[PitchWindow] = []
    if not rotation.flat:
        both = supports & other_supports
        double_runs = _runs(both)
        for first, last in _runs(~supports):
            lift, land = first - 1, last + 1  # last sample at rest, first at rest again
            toe = toe_off_applies(rotation, position[lift, 0], other_position[lift, 0])
            heel = heel_strike_applies(rotation, position[land, 0], other_position[land, 0])
            t_lift, t_land = float(time[lift]), float(time[land])
            swing = (rotation.toe_off_after if toe else 0.0) + (
                rotation.heel_strike_before if heel else 0.0
            )
            if swing > 0.0:
                _fits_swing_at(rotation, toe, heel, swing, t_land - t_lift, t_lift)
            if toe:
                before = _run_time(double_runs, time, lift, end=True)
                _fits(
                    "toe_off_before", rotation.toe_off_before, before,
                    f"the double support before the lift-off at t = {t_lift:.4f} s",
                )
                windows += toe_off_windows(rotation, sole, t_lift)
            if heel:
                after = _run_time(double_runs, time, land, end=False)
                _fits(
                    "heel_strike_after", rotation.heel_strike_after, after,
                    f"the double support after the touchdown at t = {t_land:.4f} s",
                )
                windows += heel_strike_windows(rotation, sole, t_land)
    return pitched_foot_motion(time, foot[0], foot[1], windows)


def _run_time(
    runs: list[tuple[int, int]], time: FloatArray, index: int, *, end: bool
) -> float:
    """Duration of the double-support run that ends (``end``) or starts at ``index`` [s]."""
    for first, last in runs:
        if (last if end else first) == index:
            return float(time[last] - time[first])
    return 0.0


def _fits_swing_at(
    rotation: FootRotationParameters,
    toe: bool,
    heel: bool,
    total: float,
    swing: float,
    t_lift: float,
) -> None:
    try:
        _fits_swing(rotation, toe, heel, total, swing)
    except ParameterError as exc:
        raise ParameterError(f"{exc} (the swing from t = {t_lift:.4f} s)") from None


def _blend(
    time: FloatArray,
    pitch: FloatArray,
    pitch_rate: FloatArray,
    edge: FloatArray,
    edge_x: float,
    angle: float,
    start: float,
    end: float,
    *,
    rising: bool,
) -> bool:
    """Write a quintic pitch blend 0 -> angle (``rising``) or angle -> 0 over [start, end].

    Returns:
        Whether any sample of ``time`` lies in the window.
    """
    inside = (time >= start - _TIME_ROUNDING) & (time <= end + _TIME_ROUNDING)
    if rising:
        inside &= time > start + _TIME_ROUNDING  # the start sample stays as it was
    else:
        inside &= time < end - _TIME_ROUNDING  # the end sample is flat again
    if not inside.any():
        return False
    zero = np.zeros(1)
    top = np.array([angle])
    ends = ((zero, zero, zero), (top, zero, zero))
    a, b = ends if rising else ends[::-1]
    tau = np.clip(time[inside] - start, 0.0, end - start)
    value, rate, _ = quintic_hermite(a, b, end - start, tau)
    pitch[inside] = value[:, 0]
    pitch_rate[inside] = rate[:, 0]
    edge[inside] = edge_x
    return True
