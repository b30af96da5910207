"""Step adjustment: the next footstep from the measured state, by each model's own dynamics.

The closed loop of online walking (docs/design.md section 13). During the single support of
a step, the measured COM state relative to the stance sole is compared with the reference
at the same time; where they differ, the landing of the swing foot moves so that the next
single support starts on the model's nominal orbit:

1. **Predict.** The model's initial-value solution (:meth:`PendulumModel.predict`) carries
   the measured state to touchdown, and the double support adds ``v T_dsp`` (the planner's
   double support keeps the velocity, ``S - 2a = v T_dsp``).
2. **Capture.** The model's own rule (:meth:`PendulumModel.capture`) says where that COM
   must be relative to the next pivot: LIPM by its divergent component (capture point), CIPM
   by its first integral ``r phi'^2 / 2 + g cos(phi) = C`` and the exact arc, IPM by its
   shooting solution. No model borrows another's rule.
3. **Deviation, beyond what the ankle holds.** The same two stages run on the reference
   state; the landing moves by the difference. With the measured state equal to the
   reference, nothing moves (the rule needs no multibody calibration). The robot has feet:
   a flat stance foot moves its centre of pressure inside the sole and so absorbs a
   deviation whose divergent part ``dx + dv / w`` (``w = sqrt(g / size)``, the small-angle
   rate every model shares) stays within ``ankle_share`` of the sole's extent from the
   pivot in that direction. Only the excess deviation (the measured deviation scaled down
   per axis to it) goes through the model: the point-mass models have no ankle, and fed
   the whole deviation they step for errors the foot already holds.
4. **Path.** At lift-off the measured stance sole (position and yaw, by leg odometry and
   the IMU, or ground truth) is compared with where the commanded path puts it; a share of
   the error (``path_gain``), at most ``max_path_correction`` per step, moves the landing
   back towards the path, in the stance foot's frame: the robot has no hip yaw, so a yaw
   error cannot be steered away, and the feet walk crabwise along the path instead. The
   sideways part is a side step the next double support must carry: with
   ``side_step_limit`` > 0 it is held to that times the double support's duration squared
   (the double support carries about ``0.2 T_dsp^2``, 2.9 mm at T = 0.6 s). Off by default:
   held to 2.9 mm, the crab step no longer feeds LIPM's yaw runaway of a 60-step walk, but
   it no longer keeps any model within 1 cm of the line over 20 steps either (12.9 to 35.5
   mm), because nothing within that bound steers the heading back
   (``bench/heading_bench.py``).
5. **Limits.** The step relative to the stance sole stays inside a box the robot can walk
   (:class:`StepAdjustmentSettings`: forward / backward reach, and a lateral separation of
   the feet from ``min_foot_separation``, the no-leg-crossing bound, to
   ``max_foot_separation``). A recovery larger than the box is clamped; what is left shows
   in the next step's measurement and is corrected there (recovery over several steps).

Pure library code (no rclpy, no clock): time and measurements are passed in.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from cipm_core.errors import ParameterError
from cipm_core.gait.hermite import minimum_jerk, quintic_hermite
from cipm_core.gait.parameters import GaitParameters
from cipm_core.gait.pendulum import OrbitStart, PendulumModel
from cipm_core.gait.trajectory import Footstep, SupportPhase, WalkTrajectory
from cipm_core.robot.support import SoleGeometry, default_sole_geometry
from cipm_core.types import FloatArray
from cipm_core.validation import float_array, real


@dataclass(frozen=True)
class StepAdjustmentSettings:
    """When and how far the planner moves a footstep from the measured state.

    Attributes:
        enabled: Adjust footsteps (capture); False keeps the nominal footsteps.
        path_following: Correct the stance sole's position error against the path.
        position_threshold: COM position error (measured - reference) that triggers a
            replan within a single support [m].
        velocity_threshold: COM velocity error that triggers a replan within a single
            support [m/s].
        min_landing_change: A new landing closer than this to the current one is not sent
            (no replan for noise) [m].
        path_gain: Share of the path error corrected per step [-], in [0, 1].
        max_path_correction: Largest path correction per step, per axis [m].
        side_step_limit: Largest sideways path correction per step, over the square of
            the following double support's duration [m/s^2]; the smaller of this times
            T_dsp^2 and ``max_path_correction`` holds. 0 (the default): no such bound,
            ``max_path_correction`` alone. 0.2 is the side step a double support carries
            (2.9 mm at T_dsp = 0.12 s).
        max_forward_step: Largest landing x ahead of the stance sole [m].
        max_backward_step: Largest landing x behind the stance sole [m].
        min_foot_separation: Smallest lateral distance of the landing from the stance sole,
            on the swing foot's side (no leg crossing; the feet are 0.05 m wide) [m].
        max_foot_separation: Largest lateral distance of the landing from the stance sole [m].
        min_swing_time: No landing change later than this before touchdown [s].
        ankle_share: Share of the sole's extent (toe, heel, inner and outer edge from the
            pivot) the stance ankle is trusted to hold a deviation with [-], in [0, 1].
        step_timing: When the capture step does not fit the step limits, land earlier
            (flat feet): the latest touchdown whose step fits, else the soonest. Off by
            default: on the push grid it made more cells fall than it saved (design.md §13).
        min_time_to_touchdown: The soonest touchdown, from the decision [s].
        timing_resolution: Touchdown times tried, this far apart [s].
    """

    enabled: bool = True
    path_following: bool = True
    position_threshold: float = field(default=0.004, metadata={"range": (0.0, 0.1)})  # [m]
    velocity_threshold: float = field(default=0.04, metadata={"range": (0.0, 1.0)})  # [m/s]
    min_landing_change: float = field(default=0.002, metadata={"range": (0.0, 0.05)})  # [m]
    path_gain: float = field(default=0.5, metadata={"range": (0.0, 1.0)})  # [-]
    max_path_correction: float = field(default=0.004, metadata={"range": (0.0, 0.1)})  # [m]
    side_step_limit: float = field(default=0.0, metadata={"range": (0.0, 10.0)})  # [m/s^2]
    max_forward_step: float = field(default=0.14, metadata={"range": (0.0, 0.3)})  # [m]
    max_backward_step: float = field(default=0.08, metadata={"range": (0.0, 0.3)})  # [m]
    min_foot_separation: float = field(default=0.055, metadata={  # [m]
        "range": (0.0, 0.2), "constraint": "below max_foot_separation"})
    max_foot_separation: float = field(default=0.13, metadata={  # [m]
        "range": (0.0, 0.3), "constraint": "above min_foot_separation"})
    min_swing_time: float = field(default=0.06, metadata={"range": (0.0, 1.0)})  # [s]
    ankle_share: float = field(default=0.5, metadata={"range": (0.0, 1.0)})  # [-]
    step_timing: bool = False
    min_time_to_touchdown: float = field(default=0.1, metadata={"range": (0.02, 1.0)})  # [s]
    timing_resolution: float = field(default=0.04, metadata={"range": (0.004, 0.5)})  # [s]

    def __post_init__(self) -> None:
        for name in (
            "position_threshold", "velocity_threshold", "min_landing_change", "path_gain",
            "max_path_correction", "side_step_limit", "max_forward_step", "max_backward_step",
            "min_foot_separation", "max_foot_separation", "min_swing_time", "ankle_share",
            "min_time_to_touchdown", "timing_resolution",
        ):
            value = real(name, getattr(self, name))
            if not value >= 0.0:
                raise ParameterError(f"{name} {value} must be finite and >= 0")
        if not self.timing_resolution > 0.0:
            raise ParameterError(f"timing_resolution {self.timing_resolution} s must be > 0")
        for name in ("path_gain", "ankle_share"):
            if getattr(self, name) > 1.0:
                raise ParameterError(f"{name} {getattr(self, name)} must be in [0, 1]")
        if not self.min_foot_separation < self.max_foot_separation:
            raise ParameterError(
                f"min_foot_separation {self.min_foot_separation} m must be below "
                f"max_foot_separation {self.max_foot_separation} m"
            )


@dataclass(frozen=True)
class MeasuredState:
    """The measured state the planner adjusts to (from the estimator or ground truth).

    Attributes:
        time: Sample time [s].
        stance: The foot the robot stands on (``LEFT`` or ``RIGHT``).
        com_position_in_stance_sole: COM minus the stance sole, world-aligned axes (3,) [m].
        com_velocity: COM velocity in the world (3,) [m/s].
        stance_sole_in_odom: The stance sole's position in odom (3,) [m].
        stance_sole_yaw: The stance sole's yaw in odom [rad].
    """

    time: float
    stance: SupportPhase
    com_position_in_stance_sole: FloatArray
    com_velocity: FloatArray
    stance_sole_in_odom: FloatArray
    stance_sole_yaw: float = 0.0

    def __post_init__(self) -> None:
        for name in ("com_position_in_stance_sole", "com_velocity", "stance_sole_in_odom"):
            float_array(name, getattr(self, name), (3,))
        real("stance_sole_yaw", self.stance_sole_yaw, "rad")
        real("time", self.time, "s")


def _rotate(vector: FloatArray, angle: float) -> FloatArray:
    """A horizontal vector (2,) turned by ``angle`` about z."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * vector[0] - s * vector[1], s * vector[0] + c * vector[1]])


def orbit_for(model: PendulumModel, gait: GaitParameters, stance: SupportPhase) -> OrbitStart:
    """The nominal start of a single support on ``stance`` for the walk ``gait``, forward.

    A backward walk (``step_length < 0``) gets the forward walk's orbit: its capture is
    computed reflected (x -> -x, :func:`landing_from_state` ``backward``), where every
    model's rule applies as written.

    Args:
        model: The pendulum model.
        gait: Walk parameters.
        stance: The stance foot of that single support.

    Returns:
        The orbit start (mirrored for a right stance foot).
    """
    steady = model.steady_step(
        abs(gait.step_length), gait.foot_separation, gait.single_support_duration,
        gait.double_support_duration,
    )
    return OrbitStart.of_steady(steady, mirrored=stance == SupportPhase.RIGHT)


def landing_from_state(
    model: PendulumModel,
    orbit: OrbitStart,
    com_position_in_pivot: FloatArray,
    com_velocity: FloatArray,
    time_to_touchdown: float,
    double_support_duration: float,
    backward: bool = False,
) -> FloatArray:
    """The landing (relative to the stance pivot) that puts the next support on the orbit.

    Walking backward, the state is reflected (x -> -x) onto the forward walk the orbit
    belongs to, and the landing reflected back: every model is symmetric under x -> -x
    about its pivot, and the CIPM's capture rule is written for a COM moving forward.

    Args:
        model: The pendulum model (its own prediction and capture rule).
        orbit: The next single support's nominal start.
        com_position_in_pivot: COM (x, y) relative to the stance pivot now [m].
        com_velocity: COM (vx, vy) now [m/s].
        time_to_touchdown: Single support left [s].
        double_support_duration: The double support between touchdown and lift-off [s].
        backward: The walk goes backward (``orbit`` is its forward walk's).

    Returns:
        Landing (x, y) relative to the stance pivot [m].

    Raises:
        InfeasibleStepError: The state is beyond the model (prediction or capture fails).
    """
    flip = np.array([-1.0, 1.0]) if backward else np.ones(2)
    position, velocity = model.predict(
        np.asarray(com_position_in_pivot)[:2] * flip, np.asarray(com_velocity)[:2] * flip,
        time_to_touchdown,
    )
    at_lift_off = position + velocity * double_support_duration
    return np.asarray((at_lift_off - model.capture(velocity, orbit)) * flip)


@dataclass(frozen=True)
class Adjustment:
    """A landing the planner should move to.

    Attributes:
        step_index: The step whose landing moves.
        landing: New landing position in the plan frame (3,) [m].
        capture: The capture part of the change, plan frame (2,) [m].
        path: The path-following part of the change, plan frame (2,) [m].
        clamped: The limits cut the change down.
        touchdown: An earlier touchdown time (step timing) [s]; None keeps the planned one.
    """

    step_index: int
    landing: FloatArray
    capture: FloatArray
    path: FloatArray
    clamped: bool
    touchdown: float | None = None


class StepAdjuster:
    """Chooses the landing of the swing foot from the measured and the reference state.

    Args:
        settings: Thresholds, gains and limits.
        sole: The sole rectangle (the ankle's share of it); the URDF's if None.
    """

    def __init__(
        self, settings: StepAdjustmentSettings | None = None, sole: SoleGeometry | None = None
    ) -> None:
        self.settings = settings or StepAdjustmentSettings()
        if not isinstance(self.settings, StepAdjustmentSettings):
            raise ParameterError(f"settings {settings!r} must be StepAdjustmentSettings")
        self.sole = sole if sole is not None else default_sole_geometry()
        self._path_step: int | None = None
        self._path: FloatArray = np.zeros(2)
        self._orbits: dict[tuple[int, str, float, GaitParameters], OrbitStart] = {}
        self._reference_key: tuple[int, str, float, GaitParameters] | None = None
        self._reference_landing: FloatArray = np.zeros(2)

    def orbit(
        self, model: PendulumModel, gait: GaitParameters, stance: SupportPhase
    ) -> OrbitStart:
        """:func:`orbit_for`, kept per (model, gait, stance) (a steady step is a solve)."""
        key = (int(stance), model.name, model.size, gait)
        if key not in self._orbits:
            if len(self._orbits) > 16:
                self._orbits.clear()
            self._orbits[key] = orbit_for(model, gait, stance)
        return self._orbits[key]

    def deviates(self, measured: MeasuredState, reference: WalkTrajectory, k: int,
                 pivot: FloatArray) -> bool:
        """Whether the measured COM state is beyond the thresholds from sample ``k``.

        Args:
            measured: The measured state.
            reference: The chunk the robot is in.
            k: The sample of ``reference`` at the measurement time.
            pivot: The stance sole in the plan frame (3,) [m].

        Returns:
            True if the position or velocity error exceeds its threshold.
        """
        c_ref = reference.com_position[k, :2] - pivot[:2]
        c_meas = _rotate(measured.com_position_in_stance_sole[:2], -measured.stance_sole_yaw)
        v_meas = _rotate(measured.com_velocity[:2], -measured.stance_sole_yaw)
        return bool(
            np.linalg.norm(c_meas - c_ref) > self.settings.position_threshold
            or np.linalg.norm(v_meas - reference.com_velocity[k, :2])
            > self.settings.velocity_threshold
        )

    def beyond_ankle(
        self, model: PendulumModel, position_error: FloatArray, velocity_error: FloatArray,
        stance: SupportPhase,
    ) -> FloatArray:
        """Per axis, the share of a deviation the stance ankle cannot hold (0 to 1).

        Args:
            model: The model (its size sets the small-angle rate ``sqrt(g / size)``).
            position_error: Measured minus reference COM (x, y), stance foot frame [m].
            velocity_error: Measured minus reference COM velocity (vx, vy) [m/s].
            stance: The stance foot (its inner edge is on the other foot's side).

        Returns:
            Scale (2,): 0 where the divergent deviation stays inside the ankle's range.
        """
        rate = math.sqrt(model.gravity / model.size)
        divergent = position_error + velocity_error / rate
        share = self.settings.ankle_share
        sole = self.sole
        low = share * np.array([sole.heel, sole.right])
        high = share * np.array([sole.toe, sole.left])
        excess = np.where(divergent > high, divergent - high,
                          np.where(divergent < low, divergent - low, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(np.abs(divergent) > 1e-12, excess / divergent, 0.0)
        return np.asarray(np.clip(scale, 0.0, 1.0))

    def lateral_limit(self, double_support_duration: float | None) -> float:
        """The largest sideways path correction of one step [m].

        Args:
            double_support_duration: The double support after the landing [s]; None:
                ``max_path_correction`` alone.

        Returns:
            ``min(max_path_correction, side_step_limit * T_dsp^2)``; ``max_path_correction``
            with ``side_step_limit`` 0.
        """
        s = self.settings
        if double_support_duration is None or s.side_step_limit == 0.0:
            return s.max_path_correction
        t_dsp = real("double_support_duration", double_support_duration, "s")
        return min(s.max_path_correction, s.side_step_limit * t_dsp * t_dsp)

    def path_correction(
        self, measured: MeasuredState, step_index: int, stance_on_path: FloatArray,
        nominal_step: FloatArray, double_support_duration: float | None = None,
        side_stepping: bool = False,
    ) -> FloatArray:
        """The landing change (plan frame) that brings the feet back to the path.

        Computed once per step (the first call for a step; later calls return it), from the
        stance sole's measured position and yaw in odom and where the path puts it. The
        forward part is at most ``max_path_correction``, the sideways part at most
        :meth:`lateral_limit` (the side step the double support after the landing carries).

        Args:
            measured: The measured state.
            step_index: The step whose landing is planned.
            stance_on_path: Where the path puts the stance sole, odom (3,) [m].
            nominal_step: The nominal landing minus the stance sole, plan frame (2,) [m].
            double_support_duration: The double support after the landing [s]; None bounds
                the sideways part by ``max_path_correction`` only.
            side_stepping: The walk side-steps at this landing or the next (a commanded
                ``lateral_step``): no sideways part. A side step takes the double support's
                whole sideways budget (``MAX_SIDE_STEP_ACCELERATION``, online.py); a path
                correction on top of it toppled CIPM closed loop (the fast walk's 2.7 mm
                side steps with 4 mm corrections), and the path's sideways error is taken
                up again once the side steps end.

        Returns:
            The change (2,) [m]: zero with path following off.
        """
        if self._path_step == step_index:
            return self._path
        s = self.settings
        self._path_step = step_index
        self._path = np.zeros(2)
        if not s.path_following:
            return self._path
        target_in_odom = stance_on_path[:2] + nominal_step
        wanted = _rotate(target_in_odom - measured.stance_sole_in_odom[:2],
                         -measured.stance_sole_yaw)
        lateral = 0.0 if side_stepping else self.lateral_limit(double_support_duration)
        bound = np.array([s.max_path_correction, lateral])
        self._path = np.clip(s.path_gain * (wanted - nominal_step), -bound, bound)
        return self._path

    def adjust(
        self,
        model: PendulumModel,
        gait: GaitParameters,
        measured: MeasuredState,
        chunk: WalkTrajectory,
        k: int,
        pivot: FloatArray,
        nominal_landing: FloatArray,
        current_landing: FloatArray,
        path: FloatArray,
        capture: bool,
    ) -> Adjustment | None:
        """The new landing of the chunk's step, or None to keep the current one.

        Args:
            model: The model of the chunk.
            gait: The walk parameters of the next step (its orbit and double support).
            measured: The measured state (in single support on the chunk's stance foot).
            chunk: The chunk the robot is in (single support at ``k``).
            k: The sample of ``chunk`` at the measurement time.
            pivot: The stance sole in the plan frame (3,) [m].
            nominal_landing: The landing as first planned, plan frame (3,) [m].
            current_landing: The landing the chunk has now, plan frame (3,) [m].
            path: The path-following change of this step (2,) [m].
            capture: Compute the capture change (the state deviates); else path only.

        Returns:
            The adjustment, or None when the landing would move less than
            ``min_landing_change`` or the swing is too close to touchdown.

        Raises:
            InfeasibleStepError: The model's prediction or capture fails for the state.
        """
        s = self.settings
        stance = SupportPhase(int(chunk.support_phase[k]))
        touchdown = float(chunk.time[-1]) + chunk.dt
        remaining = touchdown - float(chunk.time[k])
        if remaining < s.min_swing_time:
            return None
        swing = SupportPhase.RIGHT if stance == SupportPhase.LEFT else SupportPhase.LEFT
        change_capture = np.zeros(2)
        if capture and s.enabled:
            orbit = self.orbit(model, gait, swing)
            backward = gait.step_length < 0.0
            t_dsp = gait.double_support_duration
            yaw = measured.stance_sole_yaw
            c_meas = _rotate(measured.com_position_in_stance_sole[:2], -yaw)
            v_meas = _rotate(measured.com_velocity[:2], -yaw)
            c_ref = chunk.com_position[k, :2] - pivot[:2]
            v_ref = chunk.com_velocity[k, :2]
            scale = self.beyond_ankle(model, c_meas - c_ref, v_meas - v_ref, stance)
            c_meas = c_ref + scale * (c_meas - c_ref)
            v_meas = v_ref + scale * (v_meas - v_ref)
            # The reference follows the model's arc, so its predicted landing is the same
            # from every sample of the step: computed once per step (IPM: a shooting).
            key = (int(chunk.step_index[k]), model.name, model.size, gait)
            if self._reference_key != key:
                self._reference_landing = landing_from_state(
                    model, orbit, c_ref, v_ref, remaining, t_dsp, backward
                )
                self._reference_key = key
            change_capture = landing_from_state(
                model, orbit, c_meas, v_meas, remaining, t_dsp, backward
            ) - self._reference_landing
        side = 1.0 if swing == SupportPhase.LEFT else -1.0

        def limit(change: FloatArray) -> tuple[FloatArray, float]:
            relative = nominal_landing[:2] + change + path - pivot[:2]
            limited = np.array([
                np.clip(relative[0], -s.max_backward_step, s.max_forward_step),
                side * np.clip(side * relative[1], s.min_foot_separation,
                               s.max_foot_separation),
            ])
            return limited, float(np.max(np.abs(limited - relative)))

        limited, excess = limit(change_capture)
        new_touchdown: float | None = None
        if excess > 1e-12 and capture and s.enabled and s.step_timing:
            # Step timing: the latest earlier touchdown whose capture step fits the box (the
            # divergence grows with time: a sooner step needs a shorter one); else the
            # soonest one (the least excess).
            now = float(chunk.time[k])
            dt = chunk.dt
            earliest = max(s.min_time_to_touchdown, s.min_swing_time)
            best: tuple[float, FloatArray, FloatArray, float | None] = (
                excess, limited, change_capture, None)
            for tau in np.arange(remaining - s.timing_resolution, earliest - 1e-9,
                                 -s.timing_resolution):
                tau = dt * round(float(tau) / dt)
                change = landing_from_state(
                    model, orbit, c_meas, v_meas, tau, t_dsp, backward
                ) - self._reference_landing
                candidate, over = limit(change)
                if over < best[0] - 1e-9:
                    best = (over, candidate, change, now + tau)
                if over <= 1e-12:
                    break
            excess, limited, change_capture, new_touchdown = best
        clamped = excess > 1e-12
        landing = np.array([pivot[0] + limited[0], pivot[1] + limited[1], nominal_landing[2]])
        if new_touchdown is None and np.linalg.norm(landing[:2] - current_landing[:2]) < max(
            s.min_landing_change, 1e-12
        ):
            return None
        return Adjustment(int(chunk.step_index[k]), landing, change_capture, path, clamped,
                          new_touchdown)


def move_landing(
    chunk: WalkTrajectory, landing: FloatArray, from_time: float,
    touchdown: float | None = None,
) -> WalkTrajectory:
    """The chunk with its swing foot landing at ``landing``, unchanged before ``from_time``.

    The swing foot's path becomes the old one plus ``b(t) (landing - old landing)``, with
    ``b`` the minimum-jerk blend from 0 at ``from_time`` (or lift-off, if later) to 1 at
    touchdown: samples before ``from_time`` are the old chunk's bit for bit (what the robot
    has already done), the new foot arrives at rest. The COM and the stance foot are
    unchanged; the chunk's footstep moves.

    With an earlier ``touchdown`` (step timing) the chunk ends one sample before it, and from
    ``from_time`` the swing foot follows the quintic from its state then (position, velocity,
    acceleration) to the landing at rest at the new touchdown; the footstep's time moves.

    Args:
        chunk: A step chunk (double support, then single support with the swing foot).
        landing: New landing position, plan frame (3,) [m].
        from_time: The first time the path may change [s].
        touchdown: New touchdown time, on the chunk's sample grid, after ``from_time`` and
            before the old one [s]; None keeps the old one.

    Returns:
        The new chunk.

    Raises:
        ParameterError: The chunk has no single support or no footstep of its own, or the
            touchdown is not between ``from_time`` and the old touchdown.
    """
    landing = float_array("landing", landing, (3,))
    ssp = np.flatnonzero(chunk.support_phase != SupportPhase.DOUBLE)
    step = int(chunk.step_index[0])
    own = [f for f in chunk.footsteps if f.index == step]
    if not ssp.size or not own:
        raise ParameterError(f"chunk of step {step} has no single support to move a landing in")
    old = own[0]
    stance = SupportPhase(int(chunk.support_phase[ssp[0]]))
    lift = float(chunk.time[ssp[0]])
    old_touchdown = float(chunk.time[-1]) + chunk.dt
    if touchdown is not None and touchdown < old_touchdown - 0.5 * chunk.dt:
        return _retimed(chunk, landing, from_time, touchdown, stance, old)
    touchdown = old_touchdown
    start = max(from_time, lift)
    span = touchdown - start
    tau = np.clip((chunk.time - start) / span, 0.0, 1.0) if span > 0 else np.ones(len(chunk))
    tau[chunk.time < from_time] = 0.0
    blend, slope = minimum_jerk(tau)
    rate = np.where((tau > 0.0) & (tau < 1.0), slope / span, 0.0)
    delta = landing - old.position_in_world
    delta[2] = 0.0
    position_name = "right_foot_position" if stance == SupportPhase.LEFT else "left_foot_position"
    velocity_name = position_name.replace("position", "velocity")
    position = getattr(chunk, position_name) + blend[:, None] * delta
    velocity = getattr(chunk, velocity_name) + rate[:, None] * delta
    footsteps = tuple(
        Footstep(f.index, f.side, landing.copy(), f.time) if f.index == step else f
        for f in chunk.footsteps
    )
    return dataclasses.replace(
        chunk, footsteps=footsteps, **{position_name: position, velocity_name: velocity}
    )


def _retimed(
    chunk: WalkTrajectory, landing: FloatArray, from_time: float, touchdown: float,
    stance: SupportPhase, old: Footstep,
) -> WalkTrajectory:
    """:func:`move_landing` with an earlier touchdown (see there)."""
    start = max(from_time, float(chunk.time[np.flatnonzero(
        chunk.support_phase != SupportPhase.DOUBLE)[0]]))
    if not start < touchdown - 0.5 * chunk.dt:
        raise ParameterError(
            f"touchdown {touchdown:.4f} s is not after the change's start {start:.4f} s"
        )
    keep = chunk.time < touchdown - 0.5 * chunk.dt
    names = [f.name for f in dataclasses.fields(chunk)
             if isinstance(getattr(chunk, f.name), np.ndarray)]
    cut = dataclasses.replace(chunk, **{n: getattr(chunk, n)[keep] for n in names})
    position_name = "right_foot_position" if stance == SupportPhase.LEFT else "left_foot_position"
    velocity_name = position_name.replace("position", "velocity")
    position = getattr(cut, position_name).copy()
    velocity = getattr(cut, velocity_name).copy()
    k0 = int(np.searchsorted(cut.time, start - 1e-9))
    dt = chunk.dt
    if k0 >= 1:  # the state at the change: position, velocity, acceleration (differences)
        p0, v0 = position[k0 - 1], velocity[k0 - 1]
        a0 = (velocity[k0 - 1] - velocity[k0 - 2]) / dt if k0 >= 2 else np.zeros(3)
        t0 = float(cut.time[k0 - 1])
    else:
        p0, v0, a0, t0 = position[0], velocity[0], np.zeros(3), float(cut.time[0])
    zero = np.zeros(3)
    tau = cut.time[k0:] - t0
    p, v, _ = quintic_hermite((p0, v0, a0), (landing, zero, zero), touchdown - t0, tau)
    position[k0:] = p
    velocity[k0:] = v
    footsteps = tuple(
        Footstep(f.index, f.side, landing.copy(), touchdown) if f.index == old.index else f
        for f in cut.footsteps
    )
    return dataclasses.replace(
        cut, footsteps=footsteps, **{position_name: position, velocity_name: velocity}
    )


__all__ = [
    "Adjustment",
    "MeasuredState",
    "StepAdjuster",
    "StepAdjustmentSettings",
    "landing_from_state",
    "move_landing",
    "orbit_for",
]
