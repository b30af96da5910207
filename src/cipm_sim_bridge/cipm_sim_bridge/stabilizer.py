"""Balance stabiliser: stance-ankle feedback on the trunk tilt.

The walking patterns are planned for a robot that follows them exactly. A real (or simulated)
robot does not: its mass model is off (a trunk COM a few centimetres from where the planner
assumes it), it gets pushed, its servos are compliant. Open loop, the prototype of gait-notes
section 7 fell with a +4 cm trunk COM error or a 12 N, 0.1 s push. This module closes the loop
in the simplest way that rescued both: the ankles of the stance foot (or feet) lean the body
back against a measured tilt.

Control law, applied on every physics step to the joint targets computed by inverse
kinematics, identically for every pendulum model::

    roll, pitch           = tilt of the pelvis (base_link) in its heading frame [rad]
    roll_rate, pitch_rate = pelvis angular velocity in the heading frame [rad/s]
    ankle_pitch_target   += tilt_gain * pitch + tilt_rate_gain * pitch_rate
    ankle_roll_target    += tilt_gain * roll + tilt_rate_gain * roll_rate

The planned pelvis is upright, so the tilt is the error. On a flat foot held by a stiff servo,
raising the ankle pitch target rotates the leg and everything above it back about the ankle,
so a forward lean (pitch > 0 by the right-hand rule about +y) is answered by a positive
ankle-pitch correction; likewise a lean toward -y (roll > 0) by a positive ankle-roll
correction.

Which ankles: the stance foot in single support, both feet in double support; the swing foot
is never corrected (it must land flat). The support phase is the plan's.

Gains: gait-notes section 7 measured tilt_gain 0.6 and tilt_rate_gain 0.02 s as the values
that rescued both disturbances, and gains of 1.5 and more made nominal walking fall (the
correction then overshoots the error it answers). The correction is not limited: a tilt large
enough to make it large is a fall anyway, and clipping would hide that.

Why no ZMP term: with position-controlled ankles a change of the ankle target does not push
the centre of pressure where a torque-controlled ankle would; it rotates the body, and in the
static limit the centre of pressure follows the COM the wrong way (leaning back to move the
pressure forward moves it back). A ZMP feedback needs torque-controlled ankles or a COM model
in the loop, which this stabiliser deliberately is not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cipm_planner.errors import ParameterError, SimulationError
from cipm_planner.gait.trajectory import SupportPhase
from cipm_planner.robot.description import JOINT_NAMES
from cipm_sim_bridge.backend import FloatArray, Observation, quaternion_to_roll_pitch_yaw


@dataclass(frozen=True)
class StabilizerConfig:
    """Gains of the stance-ankle stabiliser.

    Attributes:
        enabled: Apply the corrections; False passes the joint targets through unchanged.
        tilt_gain: Ankle correction per radian of pelvis tilt [rad/rad].
        tilt_rate_gain: Ankle correction per rad/s of pelvis tilt rate [s].
    """

    enabled: bool = True
    tilt_gain: float = 0.6  # [rad/rad]
    tilt_rate_gain: float = 0.02  # [s]

    def __post_init__(self) -> None:
        for name, upper in (("tilt_gain", 5.0), ("tilt_rate_gain", 1.0)):
            value = float(getattr(self, name))
            if not math.isfinite(value) or not 0.0 <= value <= upper:
                raise ParameterError(f"{name} {value} is outside the allowed 0 .. {upper}")


class AnkleStabilizer:
    """Stance-ankle feedback on the pelvis tilt (see the module docstring).

    Stateless: every call depends only on its arguments, so it behaves the same in the
    offline walk and in the sim bridge node.

    Args:
        config: Gains.
        joint_names: Joint order of the arrays it corrects (must contain the four ankle
            joints ``l_ankle_pitch``, ``l_ankle_roll``, ``r_ankle_pitch``, ``r_ankle_roll``).

    Raises:
        ParameterError: A needed ankle joint is missing from ``joint_names``.
    """

    def __init__(
        self, config: StabilizerConfig | None = None, joint_names: Sequence[str] = JOINT_NAMES
    ) -> None:
        self._config = config if config is not None else StabilizerConfig()
        names = list(joint_names)
        self._n_joints = len(names)
        try:
            self._left = (names.index("l_ankle_pitch"), names.index("l_ankle_roll"))
            self._right = (names.index("r_ankle_pitch"), names.index("r_ankle_roll"))
        except ValueError as error:
            raise ParameterError(
                f"the stabiliser needs the ankle joints in joint_names; got {names}"
            ) from error

    @property
    def config(self) -> StabilizerConfig:
        """The gains in use."""
        return self._config

    def ankle_correction(self, observation: Observation) -> tuple[float, float]:
        """Correction added to a stance ankle's targets.

        Args:
            observation: Current simulated state (pelvis orientation and angular velocity).

        Returns:
            (ankle pitch correction, ankle roll correction) [rad].
        """
        cfg = self._config
        roll, pitch, yaw = quaternion_to_roll_pitch_yaw(observation.base_orientation_in_world)
        cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
        omega = observation.base_angular_velocity_in_world
        roll_rate = cos_yaw * omega[0] + sin_yaw * omega[1]
        pitch_rate = -sin_yaw * omega[0] + cos_yaw * omega[1]
        pitch_correction = cfg.tilt_gain * pitch + cfg.tilt_rate_gain * pitch_rate
        roll_correction = cfg.tilt_gain * roll + cfg.tilt_rate_gain * roll_rate
        return float(pitch_correction), float(roll_correction)

    def correct(
        self,
        observation: Observation,
        joint_positions: FloatArray,
        support_phase: SupportPhase | int,
    ) -> FloatArray:
        """Corrected joint targets for the current step.

        Args:
            observation: Current simulated state.
            joint_positions: Joint targets from inverse kinematics, shape (n_joints,) [rad].
            support_phase: Planned support phase now (which ankles are stance ankles).

        Returns:
            A new array of joint targets, shape (n_joints,) [rad]; a copy of
            ``joint_positions`` when the stabiliser is disabled.

        Raises:
            SimulationError: ``joint_positions`` has the wrong shape, or the support phase is
                not a ``SupportPhase`` value.
        """
        targets = np.array(joint_positions, dtype=np.float64)
        if targets.shape != (self._n_joints,):
            raise SimulationError(
                f"joint_positions has shape {targets.shape}; expected ({self._n_joints},)"
            )
        try:
            phase = SupportPhase(int(support_phase))
        except ValueError as error:
            raise SimulationError(
                f"support phase {support_phase!r} is not one of {[int(p) for p in SupportPhase]}"
            ) from error
        if not self._config.enabled:
            return targets
        pitch_correction, roll_correction = self.ankle_correction(observation)
        stance = {
            SupportPhase.DOUBLE: (self._left, self._right),
            SupportPhase.LEFT: (self._left,),
            SupportPhase.RIGHT: (self._right,),
        }[phase]
        for pitch_index, roll_index in stance:
            targets[pitch_index] += pitch_correction
            targets[roll_index] += roll_correction
        return targets
