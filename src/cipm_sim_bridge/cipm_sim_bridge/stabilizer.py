"""Balance stabiliser: stance-ankle feedback on the trunk tilt, swing-foot tilt compensation.

The walking patterns are planned for a robot that follows them exactly. A real (or simulated)
robot does not: its mass model is off (a trunk COM a few centimetres from where the planner
assumes it), it gets pushed, its servos are compliant. This module closes the loop with two
corrections of the joint targets that inverse kinematics computed from the plan, applied on
every physics step, identically for every pendulum model. It uses only what a real robot
measures: the pelvis orientation and angular velocity (an IMU), the sole orientations (IMU
plus joint encoders) and the joint angles.

1. Stance-ankle tilt feedback (on each stance foot: the stance foot in single support, both
   feet in double support)::

       roll, pitch            pelvis tilt in its heading frame [rad]
       foot_roll, foot_pitch  tilt of that stance sole in the heading frame [rad]
       roll_rate, pitch_rate  pelvis angular velocity in the heading frame [rad/s]
       ankle_pitch_target += tilt_gain * (pitch - foot_pitch) + tilt_rate_gain * pitch_rate
       ankle_roll_target  += tilt_gain * (roll - foot_roll) + tilt_rate_gain * roll_rate

   The planned pelvis is upright, so the tilt is the error. On a flat foot held by a stiff
   servo, raising the ankle pitch target rotates the leg and everything above it back about
   the ankle, so a forward lean (pitch > 0 by the right-hand rule about +y) is answered by a
   positive ankle-pitch correction; likewise a lean toward -y (roll > 0) by a positive
   ankle-roll correction. The proportional term acts on the tilt *relative to the stance
   sole*: when the foot itself rolls onto its toe or heel, pushing the toe further down would
   only rotate the light foot further (a positive feedback that toppled the robot in our push
   runs); the rate term, on the pelvis, damps the rocking.

2. Swing-foot tilt compensation (``swing_compensation``, single support only): the planned
   joint angles put the swing foot flat and on its path for an upright pelvis; with the
   pelvis tilted, the foot would land tilted and too high or too low (a 5 degree backward
   tilt lifts a foot 10 cm ahead by 9 mm: it never touches down). The swing leg is therefore
   re-solved with the analytic leg IK so that, seen from the measured pelvis orientation, the
   swing sole keeps its planned offset from the stance sole (measured by forward kinematics
   of the stance leg's encoders) and stays flat in the world. The 5-DOF leg cannot turn the
   foot about z, so the small residual yaw (of the order roll x pitch: about 0.4 mrad in
   nominal walks, 12 mrad after a 10 N push) is left out, up to ``SWING_YAW_TOLERANCE``
   (0.1 rad, a trunk tilted some 18 degrees both ways: a fall by the 15 degree tilt criterion
   of the walking tests). A target beyond the leg's reach or beyond that yaw keeps the planned
   angles and is counted.

Gains: docs/design.md section 7 measured 0.6 and 0.02 s for the absolute-tilt law; 0.6 and 0.05 s
(with the relative tilt and the swing compensation) walked every model at both paper speeds
nominally, with the trunk COM 4 cm forward, and after a 5 N, 0.1 s push at mid-walk
(test/cipm_tools/test_offline_walk.py; 7.5 N topples the fast IPM walk pushed 10 ms early,
bench/offline_push_boundary.py). Gains of 1.5 and more made nominal walking fall in the
prototype. The correction is not limited: a tilt large enough to make it large is a fall
anyway, and clipping would hide it.

3. Contact states (heel-strike and toe-off). ``correct`` may be given both feet's
   planned ``ContactState`` (FLAT / TOE / HEEL / SWING, by the one rule of
   :func:`cipm_core.robot.support.foot_contact_states`) and their planned sole pitches:

   * ankle feedback goes only to a stance foot that is FLAT. A foot on its toe or heel edge
     follows its inverse-kinematics reference without ankle feedback: raising its ankle
     target would not lean the body back about a flat sole, it would turn the foot about its
     edge against the planned rotation (the prototype of docs/design.md section 8: pitch
     errors of 4.5-7 degrees and torques at the 6 N·m limit with the feedback on edge feet;
     it walked best with the feedback off there). In a double support with both feet on an
     edge no ankle gets feedback;
   * the swing compensation's anchor, the sole the measured pelvis is referred to, is the
     stance foot of the phase (in single support of a heel-toe walk the stance foot is always
     flat: the edge rotations lie in the double supports and in the swing);
   * a swing foot with a planned pitch keeps that planned orientation in the world (the sole
     orientation of its inverse-kinematics targets, hip-yaw compensation included) instead
     of being held flat, so that it lands on its heel edge as planned. A swing foot with
     zero planned pitch takes the flat-foot code unchanged.

   Without contact states (None, the default) every stance foot counts as FLAT: the
   flat-foot behaviour, bit for bit.

4. Swing-leg counterweight (``swing_abduction_gain``, single support only, off by default):
   when the robot tips over the outer edge of its stance foot, towards the stance side, no
   step can catch it (the swing foot may not cross, design.md section 13) and the stance
   ankle cannot hold the centre of pressure beyond the sole's edge. The swing hip then
   abducts the swing leg, outward and away from the fall::

       e = roll + abduction_lead * roll_rate       predicted pelvis roll [rad]
       excess = max(0, -e - deadband)  (left stance; +e for right stance)
       swing_hip_roll_target   += -/+ min(gain * excess, limit)   outward
       swing_ankle_roll_target -= the same                         the sole stays as it was

   Accelerating the leg (0.8 kg below the hip) outward gives the rest of the body an
   angular impulse away from the fall, and the leg's mass moves the whole-body COM the same
   way (0.3 rad shifts it by about 1 cm): a lateral hip strategy. It acts only towards the
   stance side (a tip towards the swing side is what the swing foot's landing catches) and
   only beyond the deadband (the nominal walks roll by less than 0.5 degrees and are not
   changed). Measured (push grid, docs/results.md): with gain 8, deadband 0.02 rad, lead 0.1 s,
   every model survives the 5 N x 0.1 s push towards the stance foot at the start of single
   support that topples it without; 7.5 N still falls. Off by default: the paper's
   experiment was measured without it.

Why no ZMP term: with position-controlled ankles a change of the ankle target does not push
the centre of pressure where a torque-controlled ankle would; it rotates the body, and in the
static limit the centre of pressure follows the COM the wrong way (leaning back to move the
pressure forward moves it back). A ZMP feedback needs torque-controlled ankles or a COM model
in the loop.

Limits (measured, test/cipm_tools and the sweep in the report): the push survival depends on the
phase the push meets; pushes of 10 N, 0.1 s at the start of single support still topple the
robot. Absorbing them needs step adjustment (moving the next foothold), which this stabiliser
does not do.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cipm_core.errors import ParameterError, SimulationError, UnreachableError
from cipm_core.gait.trajectory import ContactState, SupportPhase
from cipm_core.robot.description import JOINT_NAMES, load_robot_description
from cipm_core.robot.kinematics import LEG_JOINTS, LEG_SIDES, LegGeometry, RobotKinematics
from cipm_core.rotations import roll_pitch_yaw
from cipm_core.types import FloatArray
from cipm_sim_bridge.backend import Observation

SWING_YAW_TOLERANCE = 0.1  # [rad] leftover swing-sole yaw the compensation accepts
_PHASES = {int(p): p for p in SupportPhase}  # a dict lookup costs less than SupportPhase(k)
_CONTACTS = frozenset(int(c) for c in ContactState)
_FLAT = int(ContactState.FLAT)


#: Upper bounds of the gains (each >= 0), the ROS parameters' ranges.
STABILIZER_LIMITS = {
    "tilt_gain": 5.0,  # [rad/rad]
    "tilt_rate_gain": 1.0,  # [s]
    "swing_abduction_gain": 20.0,  # [rad/rad]
    "swing_abduction_deadband": 0.2,  # [rad]
    "swing_abduction_lead": 0.5,  # [s]
    "swing_abduction_limit": 0.6,  # [rad]
}
#: The swing-leg counterweight as measured on the push grid (module docstring, item 4).
SWING_ABDUCTION_GAIN = 8.0  # [rad/rad]


@dataclass(frozen=True)
class StabilizerConfig:
    """Gains of the stance-ankle stabiliser.

    Attributes:
        enabled: Apply the corrections; False passes the joint targets through unchanged.
        tilt_gain: Ankle correction per radian of pelvis tilt [rad/rad].
        tilt_rate_gain: Ankle correction per rad/s of pelvis tilt rate [s].
        swing_compensation: Re-solve the swing leg so the swing foot stays flat and on its
            planned path relative to the stance foot despite the measured pelvis tilt.
        swing_abduction_gain: Swing-leg counterweight: swing hip roll outward per radian of
            predicted pelvis roll towards the stance side beyond the deadband [rad/rad];
            0 turns it off (the default). 8 is the measured value (module docstring).
        swing_abduction_deadband: Predicted pelvis roll towards the stance side left alone
            [rad].
        swing_abduction_lead: The pelvis roll is predicted this far ahead with its rate [s].
        swing_abduction_limit: Largest swing hip roll offset [rad] (the hip roll range is
            +-0.6 rad).
    """

    enabled: bool = True
    tilt_gain: float = 0.6  # [rad/rad]
    tilt_rate_gain: float = 0.05  # [s]
    swing_compensation: bool = True
    swing_abduction_gain: float = 0.0  # [rad/rad]
    swing_abduction_deadband: float = 0.02  # [rad]
    swing_abduction_lead: float = 0.1  # [s]
    swing_abduction_limit: float = 0.4  # [rad]

    def __post_init__(self) -> None:
        for name, upper in STABILIZER_LIMITS.items():
            value = float(getattr(self, name))
            if not math.isfinite(value) or not 0.0 <= value <= upper:
                raise ParameterError(f"{name} {value} is outside the allowed 0 .. {upper}")


def _rx(angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


_Vector = tuple[float, float, float]


def _tilt_rates(observation: Observation, yaw: float) -> tuple[float, float]:
    """Pelvis roll and pitch rates in its heading frame (yaw [rad]) [rad/s]."""
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    omega_x, omega_y, _ = observation.base_angular_velocity_in_world.tolist()
    return cos_yaw * omega_x + sin_yaw * omega_y, -sin_yaw * omega_x + cos_yaw * omega_y


def _sole_position_in_pelvis(leg: LegGeometry, angles: Sequence[float]) -> _Vector:
    """Sole origin in the pelvis frame [m], the :meth:`AnkleStabilizer.sole_in_pelvis` FK.

    Plain floats, rotating the vector link by link from the sole up: three 3-vectors per
    step cost less in Python than the numpy matrix products of the array version.
    """
    hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll = angles
    x, y, z = leg.sole_in_foot.tolist()
    c, s = math.cos(ankle_roll), math.sin(ankle_roll)  # Rx
    y, z = c * y - s * z, s * y + c * z
    c, s = math.cos(ankle_pitch), math.sin(ankle_pitch)  # Ry
    x, z = c * x + s * z, c * z - s * x
    z -= leg.shank_length
    c, s = math.cos(knee), math.sin(knee)  # Ry
    x, z = c * x + s * z, c * z - s * x
    z -= leg.thigh_length
    c, s = math.cos(hip_pitch), math.sin(hip_pitch)  # Ry
    x, z = c * x + s * z, c * z - s * x
    c, s = math.cos(hip_roll), math.sin(hip_roll)  # Rx
    y, z = c * y - s * z, s * y + c * z
    hx, hy, hz = leg.hip_in_pelvis.tolist()
    return hx + x, hy + y, hz + z


class AnkleStabilizer:
    """Stance-ankle feedback on the pelvis tilt, and swing-foot tilt compensation.

    See the module docstring for the control law. The only state is which foot swung last
    (the foot that landed, compensated through the double support that follows); call
    :meth:`reset` between walks.

    Args:
        config: Gains.
        joint_names: Joint order of the arrays it corrects (must contain every leg joint,
            ``{l,r}_{hip_roll,hip_pitch,knee,ankle_pitch,ankle_roll}``).
        kinematics: Robot kinematics for the swing-foot compensation; None reads the
            project's URDF when the compensation is on.

    Raises:
        ParameterError: A leg joint is missing from ``joint_names``.
    """

    def __init__(
        self,
        config: StabilizerConfig | None = None,
        joint_names: Sequence[str] = JOINT_NAMES,
        kinematics: RobotKinematics | None = None,
    ) -> None:
        self._config = config if config is not None else StabilizerConfig()
        names = list(joint_names)
        self._n_joints = len(names)
        try:
            self._columns = {
                side: [names.index(f"{side}_{joint}") for joint in LEG_JOINTS]
                for side in LEG_SIDES
            }
        except ValueError as error:
            raise ParameterError(
                f"the stabiliser needs every leg joint in joint_names; got {names}"
            ) from error
        self._kinematics: RobotKinematics | None = None
        if self._config.enabled and self._config.swing_compensation:
            self._kinematics = (
                kinematics if kinematics is not None else RobotKinematics(load_robot_description())
            )
        self._landed_side: str | None = None
        self._unreachable = 0
        self._abductions = 0

    @property
    def config(self) -> StabilizerConfig:
        """The gains in use."""
        return self._config

    @property
    def unreachable_count(self) -> int:
        """Steps whose swing compensation asked for more than the leg's reach (left out)."""
        return self._unreachable

    @property
    def abduction_count(self) -> int:
        """Physics steps on which the swing-leg counterweight acted."""
        return self._abductions

    def reset(self) -> None:
        """Forget the last swing foot and the counters (start of a new walk)."""
        self._landed_side = None
        self._unreachable = 0
        self._abductions = 0

    def ankle_correction(self, observation: Observation, side: str) -> tuple[float, float]:
        """Correction added to the targets of one stance ankle.

        Args:
            observation: Current simulated state (pelvis and sole orientations, pelvis
                angular velocity).
            side: ``"l"`` or ``"r"``, the stance foot.

        Returns:
            (ankle pitch correction, ankle roll correction) [rad].
        """
        roll, pitch, yaw = roll_pitch_yaw(observation.base_orientation_in_world)
        return self._ankle_correction(observation, side, roll, pitch, yaw)

    def _ankle_correction(
        self, observation: Observation, side: str, roll: float, pitch: float, yaw: float
    ) -> tuple[float, float]:
        """:meth:`ankle_correction` for a pelvis roll, pitch, yaw already computed [rad]."""
        cfg = self._config
        sole = (
            observation.left_sole_orientation_in_world
            if side == "l"
            else observation.right_sole_orientation_in_world
        )
        foot_roll, foot_pitch, _ = roll_pitch_yaw(sole)
        roll_rate, pitch_rate = _tilt_rates(observation, yaw)
        pitch_correction = cfg.tilt_gain * (pitch - foot_pitch) + cfg.tilt_rate_gain * pitch_rate
        roll_correction = cfg.tilt_gain * (roll - foot_roll) + cfg.tilt_rate_gain * roll_rate
        return pitch_correction, roll_correction

    def sole_in_pelvis(self, side: str, leg_angles: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Forward kinematics of one leg: its sole frame in the pelvis frame.

        Args:
            side: ``"l"`` or ``"r"``.
            leg_angles: Hip roll, hip pitch, knee, ankle pitch, ankle roll, shape (5,) [rad].

        Returns:
            Sole origin (3,) [m] and pelvis-from-sole rotation (3, 3).

        Raises:
            SimulationError: The swing compensation (and so the kinematics) is off.
        """
        if self._kinematics is None:
            raise SimulationError("sole_in_pelvis needs the kinematics (swing compensation on)")
        leg = self._kinematics.legs[side]
        hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll = (float(a) for a in leg_angles)
        hip = _rx(hip_roll) @ _ry(hip_pitch)
        shank = _ry(knee)
        foot = _ry(ankle_pitch) @ _rx(ankle_roll)
        position = leg.hip_in_pelvis + hip @ (
            np.array([0.0, 0.0, -leg.thigh_length])
            + shank @ (np.array([0.0, 0.0, -leg.shank_length]) + foot @ leg.sole_in_foot)
        )
        return position, hip @ shank @ foot

    def _compensate_swing(
        self,
        observation: Observation,
        targets: FloatArray,
        anchor: str,
        swing: str,
        roll: float,
        pitch: float,
        pitched: bool = False,
    ) -> None:
        """Re-solve the swing leg for the measured tilt, in place (see the module docstring).

        ``pitched``: the swing foot's planned sole is pitched; it keeps its planned world
        orientation instead of being held flat.
        """
        assert self._kinematics is not None
        legs = self._kinematics.legs
        anchor_columns = self._columns[anchor]
        swing_columns = self._columns[swing]
        ax, ay, az = _sole_position_in_pelvis(
            legs[anchor], observation.joint_positions[anchor_columns].tolist()
        )
        px, py, pz = _sole_position_in_pelvis(legs[anchor], targets[anchor_columns].tolist())
        sx, sy, sz = _sole_position_in_pelvis(legs[swing], targets[swing_columns].tolist())
        # tilt = Ry(pitch) Rx(roll), heading frame from pelvis; its transpose maps the planned
        # offset (heading axes, upright pelvis) into the tilted pelvis and is the rotation
        # that keeps the sole flat in the world, seen from the pelvis.
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        sole_rotation = np.array(
            [[cp, 0.0, -sp], [sp * sr, cr, cp * sr], [sp * cr, -sr, cp * cr]]
        )
        if pitched:
            # The planned sole orientation seen from the upright planned pelvis (the FK of
            # the swing targets: Rx(hip roll) Ry(hip pitch + knee + ankle pitch) Rx(ankle roll)),
            # kept in the world under the tilted pelvis.
            hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll = targets[swing_columns].tolist()
            sole_rotation = sole_rotation @ (
                _rx(hip_roll) @ _ry(hip_pitch + knee + ankle_pitch) @ _rx(ankle_roll)
            )
        ox, oy, oz = sx - px, sy - py, sz - pz
        sole_position = (
            ax + cp * ox - sp * oz,
            ay + sp * sr * ox + cr * oy + cp * sr * oz,
            az + sp * cr * ox - sr * oy + cp * cr * oz,
        )
        try:
            # The one-sample leg IK: bit for bit the vectorised leg_ik, without its per-call
            # array overhead (this runs on every physics step of single support).
            angles = self._kinematics.leg_ik_in_pelvis(
                swing, sole_position, sole_rotation, yaw_tolerance=SWING_YAW_TOLERANCE
            )
        except UnreachableError:
            self._unreachable += 1
            return
        targets[swing_columns] = angles

    def correct(
        self,
        observation: Observation,
        joint_positions: FloatArray,
        support_phase: SupportPhase | int,
        contacts: tuple[int, int] | None = None,
        foot_pitch: tuple[float, float] | None = None,
    ) -> FloatArray:
        """Corrected joint targets for the current step.

        Args:
            observation: Current simulated state.
            joint_positions: Joint targets from inverse kinematics, shape (n_joints,) [rad].
            support_phase: Planned support phase now (which ankles are stance ankles, which
                leg swings).
            contacts: Planned ``ContactState`` of the (left, right) foot now; ankle feedback
                goes only to a FLAT stance foot. None: every stance foot is FLAT (the
                flat-foot gait).
            foot_pitch: Planned sole pitch of the (left, right) foot now [rad]; a swing foot
                with a nonzero pitch keeps its planned orientation in the world. None: zero.

        Returns:
            A new array of joint targets, shape (n_joints,) [rad]; a copy of
            ``joint_positions`` when the stabiliser is disabled.

        Raises:
            SimulationError: ``joint_positions`` has the wrong shape, the support phase is
                not a ``SupportPhase`` value, or a contact state not a ``ContactState``.
        """
        targets = np.array(joint_positions, dtype=np.float64)
        if targets.shape != (self._n_joints,):
            raise SimulationError(
                f"joint_positions has shape {targets.shape}; expected ({self._n_joints},)"
            )
        try:
            phase = _PHASES[int(support_phase)]
        except KeyError as error:
            raise SimulationError(
                f"support phase {support_phase!r} is not one of {[int(p) for p in SupportPhase]}"
            ) from error
        if contacts is not None:
            left_contact, right_contact = (int(c) for c in contacts)
            if left_contact not in _CONTACTS or right_contact not in _CONTACTS:
                raise SimulationError(
                    f"contact states {tuple(contacts)!r} are not"
                    f" {[int(c) for c in ContactState]} values"
                )
            flat = {"l": left_contact == _FLAT, "r": right_contact == _FLAT}
        if not self._config.enabled:
            return targets
        swing: str | None
        if phase == SupportPhase.LEFT:
            stance, swing = ["l"], "r"
        elif phase == SupportPhase.RIGHT:
            stance, swing = ["r"], "l"
        else:
            stance = list(LEG_SIDES)
            swing = None
        roll, pitch, yaw = roll_pitch_yaw(observation.base_orientation_in_world)
        if self._kinematics is not None and swing is not None:
            pitched = foot_pitch is not None and foot_pitch[0 if swing == "l" else 1] != 0.0
            self._compensate_swing(observation, targets, stance[0], swing, roll, pitch, pitched)
        if phase != SupportPhase.DOUBLE:
            self._landed_side = swing
        if contacts is not None:
            stance = [side for side in stance if flat[side]]
        for side in stance:
            pitch_correction, roll_correction = self._ankle_correction(
                observation, side, roll, pitch, yaw
            )
            columns = self._columns[side]
            targets[columns[3]] += pitch_correction
            targets[columns[4]] += roll_correction
        if swing is not None and self._config.swing_abduction_gain > 0.0:
            self._abduct_swing(observation, targets, swing, roll, yaw)
        return targets

    def swing_abduction(self, observation: Observation, swing: str) -> float:
        """Swing hip roll offset of the counterweight (module docstring, item 4).

        Args:
            observation: Current simulated state (pelvis orientation and angular velocity).
            swing: ``"l"`` or ``"r"``, the swing leg of the single support.

        Returns:
            The offset added to the swing hip roll target [rad] (subtracted from its ankle
            roll): outward (positive for the left leg, negative for the right) or zero.
        """
        roll, _, yaw = roll_pitch_yaw(observation.base_orientation_in_world)
        return self._swing_abduction(observation, swing, roll, yaw)

    def _swing_abduction(
        self, observation: Observation, swing: str, roll: float, yaw: float
    ) -> float:
        """:meth:`swing_abduction` for a pelvis roll and yaw already computed [rad]."""
        cfg = self._config
        roll_rate, _ = _tilt_rates(observation, yaw)
        predicted = roll + cfg.swing_abduction_lead * roll_rate
        # Roll < 0 tips the robot towards +y: towards the stance side when the right leg
        # swings; outward for the right leg is a negative hip roll.
        outward = 1.0 if swing == "l" else -1.0
        excess = outward * predicted - cfg.swing_abduction_deadband
        if excess <= 0.0:
            return 0.0
        return outward * min(cfg.swing_abduction_gain * excess, cfg.swing_abduction_limit)

    def _abduct_swing(
        self, observation: Observation, targets: FloatArray, swing: str, roll: float, yaw: float
    ) -> None:
        """Add the counterweight's offset to the swing leg's targets, in place."""
        offset = self._swing_abduction(observation, swing, roll, yaw)
        if offset != 0.0:
            columns = self._columns[swing]
            targets[columns[0]] += offset
            targets[columns[4]] -= offset
            self._abductions += 1
