"""State estimation from what a real robot measures: joint encoders and a pelvis IMU.

The planner needs the centre of mass relative to the stance sole, and the support state,
to replan from the robot's state (closed-loop walking). A real robot has no
ground truth; it has its joint angles (``/joint_states``) and a pelvis IMU
(``sensor_msgs/Imu``: orientation, angular velocity, linear acceleration). This module turns
those into an estimate, by kinematics alone:

1. **Forward kinematics from the pelvis.** With the pelvis at the origin and rotated by the
   IMU orientation, the library's FK gives both soles and the whole-body COM in axes aligned
   with the world (odom) frame.
2. **Support state.** The foot whose sole is lower supports; when both soles are within
   :attr:`EstimatorSettings.contact_height` of each other, both do (double support). In
   double support the COM stays referred to the foot that supported last (hysteresis), so
   the reference foot changes only when the other foot becomes the single stance foot.
3. **COM relative to the stance sole**: ``com - sole`` in world-aligned axes [m], the quantity
   the pendulum models are written in.
4. **COM velocity**: the backward difference of ``com - sole`` over two consecutive samples
   for one foot on the ground (a standing foot does not move, so this is the COM's velocity
   in the world) [m/s]; NaN for the first sample. The foot is the stance foot in single
   support and the lower sole in double support (late in double support the trailing foot
   already rolls onto its toe, so its sole origin moves).
5. **Leg odometry**: the COM in odom is the reference sole's position in odom plus the vector
   of 3. In double support the other foot's position in odom is the reference foot's plus the
   measured sole-to-sole vector, taken at the double-support sample where the two soles are
   most level (both flat on the ground: before it the landing foot is still descending, after
   it the trailing foot rolls onto its toe); when the other foot becomes the single stance
   foot, that position becomes the new reference. In double support the COM in odom is
   measured from the lower (standing) sole, like the velocity.

**Feeding it from an IMU.** The orientation argument is the IMU's orientation (``sensor_msgs/Imu``
``orientation``, x, y, z, w). A perfect one can be passed as it comes. A noisy one cannot: the
velocity is a difference over one 2 ms sample, and white orientation noise of standard deviation
``s`` [rad] moves the COM relative to the sole by ``s`` times the ~0.3 m lever in every sample,
so 0.002 rad of noise makes ~0.35 m/s of velocity error (docs/design.md section 10). A real
robot fuses the gyroscope, and so does :class:`OrientationFilter`: a complementary filter that
integrates the IMU's angular velocity and pulls towards its orientation with a time constant,
which passes the orientation's slow (drift-free) part and the gyro's fast part.

What it cannot see: a sole that slips or rotates on the ground (the estimate assumes the
reference foot stands still), and IMU yaw drift (the IMU's orientation is taken as it comes;
the simulated one has none). Pure library code: time and measurements are passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cipm_core.errors import MessageError, ParameterError
from cipm_core.phases import SupportPhase
from cipm_core.robot.kinematics import RobotKinematics, rotations_from_quaternions
from cipm_core.rotations import quaternion_exp, quaternion_product
from cipm_core.types import FloatArray
from cipm_core.validation import float_array, real

_SOLES = {SupportPhase.LEFT: "l_sole", SupportPhase.RIGHT: "r_sole"}


@dataclass(frozen=True)
class EstimatorSettings:
    """Settings of :class:`StateEstimator`.

    Attributes:
        contact_height: Sole-height difference below which both feet support [m], > 0.
        max_com_speed: A COM velocity estimate faster than this is refused as not physical
            (a glitch in the measurements) [m/s], > 0.
    """

    contact_height: float = field(default=0.003, metadata={"range": (1e-5, 0.05)})  # [m]
    max_com_speed: float = field(default=3.0, metadata={"range": (0.1, 100.0)})  # [m/s]

    def __post_init__(self) -> None:
        for name, unit in (("contact_height", "m"), ("max_com_speed", "m/s")):
            value = real(name, getattr(self, name), unit)
            if not value > 0.0:
                raise ParameterError(f"{name} {value} {unit} must be finite and > 0")


@dataclass(frozen=True)
class StateEstimate:
    """The estimated state at one sample.

    Attributes:
        time: Sample time [s].
        support: ``DOUBLE``, ``LEFT`` or ``RIGHT``: which feet support.
        stance: ``LEFT`` or ``RIGHT``: the foot the COM is referred to.
        com_position_in_stance_sole: COM minus the stance sole origin, world-aligned axes,
            shape (3,) [m].
        com_velocity_in_world: COM velocity, shape (3,) [m/s]; NaN for the first sample.
        com_position_in_odom: COM by leg odometry (from the standing foot: see the module
            docstring), shape (3,) [m].
        stance_sole_in_odom: The stance sole origin by leg odometry, shape (3,) [m].
    """

    time: float
    support: SupportPhase
    stance: SupportPhase
    com_position_in_stance_sole: FloatArray
    com_velocity_in_world: FloatArray
    com_position_in_odom: FloatArray
    stance_sole_in_odom: FloatArray


@dataclass(frozen=True)
class _Measured:
    """One sample through the kinematics: vectors from the pelvis, world-aligned axes."""

    com: FloatArray  # (3,) [m]
    soles: dict[SupportPhase, FloatArray]  # (3,) [m] each


def _quaternion_log(quaternion: FloatArray) -> FloatArray:
    """The rotation vector [rad] of a unit quaternion (x, y, z, w), angle within [0, pi]."""
    q = quaternion if quaternion[3] >= 0.0 else -quaternion
    sine = float(np.linalg.norm(q[:3]))
    if sine < 1e-12:
        return 2.0 * q[:3]
    return q[:3] * (2.0 * math.atan2(sine, float(q[3])) / sine)


@dataclass(frozen=True)
class OrientationFilterSettings:
    """Settings of :class:`OrientationFilter`.

    Attributes:
        time_constant: Time constant of the pull towards the measured orientation [s], > 0:
            orientation errors faster than this are smoothed out (replaced by the integrated
            gyro), slower ones (and the measured orientation's mean) pass. A gyro bias ``b``
            [rad/s] leaves an orientation error of about ``b * time_constant`` [rad].
        max_time_step: Longest gap between two samples the gyro is integrated over [s], > 0;
            after a longer gap the filter restarts from the measured orientation.
    """

    time_constant: float = field(default=0.1, metadata={"range": (1e-4, 100.0)})  # [s]
    max_time_step: float = field(default=0.1, metadata={"range": (1e-4, 10.0)})  # [s]

    def __post_init__(self) -> None:
        for name in ("time_constant", "max_time_step"):
            value = real(name, getattr(self, name), "s")
            if not value > 0.0:
                raise ParameterError(f"{name} {value} s must be finite and > 0")


class OrientationFilter:
    """IMU orientation + angular velocity -> a smoothed orientation (complementary filter).

    Per sample ``k`` (time ``t_k``, ``dt = t_k - t_{k-1}``): predict by integrating the body-frame
    angular velocity of the sample, ``q = q_{k-1} * exp(omega_k dt)`` (the simulator's
    semi-implicit step turns the body with the velocity at the step's end), then rotate ``q``
    towards the measured orientation by the share ``dt / (time_constant + dt)`` of the rotation
    between them. The first sample (and the first after a gap longer than ``max_time_step``)
    is taken as measured.

    With white orientation noise of standard deviation ``sigma`` [rad] the output's error is
    about ``sigma * sqrt(dt / (2 time_constant))`` and changes by about
    ``sigma * dt / time_constant`` per sample (time constant 0.1 s, dt 2 ms: 0.1 and 0.02 times
    ``sigma``), which is what the estimator's one-sample velocity differentiates.

    Args:
        settings: The time constant and the restart gap.
    """

    def __init__(self, settings: OrientationFilterSettings | None = None) -> None:
        self.settings = settings or OrientationFilterSettings()
        self._previous: tuple[float, FloatArray] | None = None

    def reset(self) -> None:
        """Forget the past: the next sample is taken as measured."""
        self._previous = None

    def update(
        self, time: float, orientation: FloatArray, angular_velocity: FloatArray
    ) -> FloatArray:
        """The filtered orientation at one sample.

        Args:
            time: Sample time [s], after the previous sample's.
            orientation: Measured orientation (x, y, z, w) of the pelvis in the world frame,
                shape (4,).
            angular_velocity: Measured angular velocity in the pelvis frame, shape (3,)
                [rad/s].

        Returns:
            The filtered orientation, unit quaternion (x, y, z, w), shape (4,).

        Raises:
            MessageError: Non-finite values, wrong shapes, a quaternion far from unit norm, or
                a time not after the previous one (the filter keeps its state).
        """
        t = real("time", time, "s", error=MessageError)
        measured = float_array("orientation", orientation, (4,), MessageError)
        omega = float_array("angular_velocity", angular_velocity, (3,), MessageError)
        norm = float(np.linalg.norm(measured))
        if not abs(norm - 1.0) <= 1e-3:
            raise MessageError(f"orientation {measured.tolist()} has norm {norm:.6g}; need 1")
        measured = measured / norm
        if self._previous is None:
            result = measured
        else:
            before_t, before = self._previous
            dt = t - before_t
            if not dt > 0.0:
                raise MessageError(
                    f"sample time {t} s is not after the previous one, {before_t} s"
                )
            if dt > self.settings.max_time_step:
                result = measured
            else:
                predicted = quaternion_product(before, quaternion_exp(omega * dt))
                gain = dt / (self.settings.time_constant + dt)
                error = _quaternion_log(quaternion_product(measured, _conjugate(predicted)))
                result = quaternion_product(quaternion_exp(gain * error), predicted)
                result = result / float(np.linalg.norm(result))
        self._previous = (t, result)
        return result.copy()


def _conjugate(quaternion: FloatArray) -> FloatArray:
    """The inverse of a unit quaternion (x, y, z, w)."""
    return np.array([-quaternion[0], -quaternion[1], -quaternion[2], quaternion[3]])


class StateEstimator:
    """Joint encoders + pelvis IMU -> COM relative to the stance sole, velocity, support.

    Args:
        kinematics: The robot's kinematics (the URDF's).
        settings: Thresholds.
        left_sole_in_odom: Where the left sole stands at the first sample [m], shape (3,);
            the odometry origin (the bridge starts the robot with its feet at y = +-w/2).
    """

    def __init__(
        self,
        kinematics: RobotKinematics,
        settings: EstimatorSettings | None = None,
        left_sole_in_odom: FloatArray | None = None,
    ) -> None:
        self._kinematics = kinematics
        self.settings = settings or EstimatorSettings()
        self._sole_rows = [kinematics.link_names.index(_SOLES[s]) for s in _SOLES]
        start = np.zeros(3) if left_sole_in_odom is None else left_sole_in_odom
        self._left_sole_start = float_array("left_sole_in_odom", start, (3,))
        self._previous: tuple[float, _Measured] | None = None
        self._stance = SupportPhase.LEFT
        self._anchor = self._left_sole_start.copy()  # stance sole in odom [m]
        self._other_anchor: FloatArray | None = None  # the other sole, most level DSP sample
        self._level = math.inf  # [m] |sole height difference| at that sample

    def reset(self) -> None:
        """Forget the past: the next sample starts a new estimate (odometry from the start)."""
        self._previous = None
        self._stance = SupportPhase.LEFT
        self._anchor = self._left_sole_start.copy()
        self._other_anchor = None
        self._level = math.inf

    def measure(
        self, joint_positions: FloatArray, pelvis_orientation: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Vectors from the pelvis to the COM and both soles, world-aligned, for N samples.

        Args:
            joint_positions: Joint angles in contract order, shape (N, 12) [rad].
            pelvis_orientation: IMU orientations (x, y, z, w), shape (N, 4).

        Returns:
            COM, left sole, right sole, each shape (N, 3) [m].

        Raises:
            MessageError: Wrong shapes, non-finite values, or a quaternion far from unit norm.
        """
        q = float_array("joint_positions", joint_positions, (None, 12), MessageError)
        quaternions = float_array("pelvis_orientation", pelvis_orientation, (q.shape[0], 4),
                                  MessageError)
        rotation = rotations_from_quaternions(quaternions, error=MessageError)
        frames = self._kinematics.forward_kinematics(np.zeros((q.shape[0], 3)), q, rotation)
        com = self._kinematics.center_of_mass(frames)
        left, right = (frames.positions[:, row] for row in self._sole_rows)
        return com, left, right

    def update(
        self, time: float, joint_positions: FloatArray, pelvis_orientation: FloatArray
    ) -> StateEstimate:
        """Estimate the state at one sample.

        Args:
            time: Sample time [s], after the previous sample's.
            joint_positions: Joint angles in contract order, shape (12,) [rad].
            pelvis_orientation: IMU orientation (x, y, z, w), shape (4,).

        Returns:
            The estimate.

        Raises:
            MessageError: Bad measurements (shape, NaN, quaternion norm), a time not after
                the previous one, or a COM velocity beyond ``max_com_speed`` (the estimator
                keeps its previous state, so the next good sample continues from it).
        """
        t = real("time", time, "s", error=MessageError)
        q = float_array("joint_positions", joint_positions, (12,), MessageError)
        quaternion = float_array("pelvis_orientation", pelvis_orientation, (4,), MessageError)
        com, left, right = self.measure(q[None], quaternion[None])
        now = _Measured(com[0], {SupportPhase.LEFT: left[0], SupportPhase.RIGHT: right[0]})
        if self._previous is not None and not t > self._previous[0]:
            raise MessageError(
                f"sample time {t} s is not after the previous one, {self._previous[0]} s"
            )
        support = self._support(now)
        stance, anchor = self._stance, self._anchor
        other_anchor, level = self._other_anchor, self._level
        other = SupportPhase.RIGHT if stance == SupportPhase.LEFT else SupportPhase.LEFT
        between = now.soles[other] - now.soles[stance]
        if support == SupportPhase.DOUBLE:
            if abs(between[2]) <= level:
                other_anchor, level = anchor + between, abs(between[2])
        elif support != stance:
            # The other foot now carries the robot alone; where it stood while both were down.
            if other_anchor is None:  # no double support seen (first sample): measure now
                other_anchor = anchor + between
            anchor, stance, other_anchor, level = other_anchor, support, None, math.inf
        else:
            other_anchor, level = None, math.inf  # single support: the next DSP starts afresh
        relative = now.com - now.soles[stance]
        standing, standing_anchor = stance, anchor
        if support == SupportPhase.DOUBLE and between[2] < 0.0 and other_anchor is not None:
            standing, standing_anchor = other, other_anchor  # the lower sole
        velocity = np.full(3, math.nan)
        if self._previous is not None:
            before_t, before = self._previous
            velocity = (
                (now.com - now.soles[standing]) - (before.com - before.soles[standing])
            ) / (t - before_t)
            speed = float(np.linalg.norm(velocity))
            if not speed <= self.settings.max_com_speed:
                raise MessageError(
                    f"COM speed {speed:.3f} m/s between {before_t:.4f} s and {t:.4f} s exceeds"
                    f" max_com_speed {self.settings.max_com_speed} m/s: not physical, the"
                    " measurements are inconsistent"
                )
        self._previous = (t, now)
        self._stance, self._anchor = stance, anchor
        self._other_anchor, self._level = other_anchor, level
        return StateEstimate(
            time=t,
            support=support,
            stance=stance,
            com_position_in_stance_sole=relative,
            com_velocity_in_world=velocity,
            com_position_in_odom=standing_anchor + (now.com - now.soles[standing]),
            stance_sole_in_odom=anchor.copy(),
        )

    def _support(self, measured: _Measured) -> SupportPhase:
        z_left = measured.soles[SupportPhase.LEFT][2]
        z_right = measured.soles[SupportPhase.RIGHT][2]
        if abs(z_left - z_right) < self.settings.contact_height:
            return SupportPhase.DOUBLE
        return SupportPhase.LEFT if z_left < z_right else SupportPhase.RIGHT
