"""A deterministic stand-in for the simulator: a :class:`Backend` without physics.

For tests of the controllers (the sim bridge node, the stepping policy) that need a backend
that is fast, exact and predictable, not a physical robot. The "robot" is first-order servos:
in each step every joint closes ``position_gain`` of its error to the target, its velocity is
that change over ``dt``, its torque ``stiffness`` times the error before the step. The pelvis
stays upright at a constant height and moves forward at ``base_speed``; the soles lie flat on
the ground either side of it; the COM sits ``com_height`` above the pelvis' ground point and
the ZMP under it; its IMU reads an upright pelvis at constant velocity (no rotation, specific
force +g up). Every command it received is kept in :attr:`MockBackend.commands`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cipm_core.constants import GRAVITY, PHYSICS_DT
from cipm_core.errors import ParameterError, SimulationError
from cipm_core.robot.description import JOINT_NAMES, default_urdf_path
from cipm_core.types import FloatArray
from cipm_sim_bridge.backend import Backend, JointCommand, Observation

_UPRIGHT = np.array([0.0, 0.0, 0.0, 1.0])  # quaternion (x, y, z, w)


class MockBackend(Backend):
    """First-order joint servos and a pelvis gliding forward; see the module docstring.

    Args:
        dt: Physics step [s].
        joint_names: Joint order of every array.
        position_gain: Share of the position error closed per step, in (0, 1] [-].
        stiffness: Torque per radian of position error [N·m/rad].
        base_speed: Forward speed of the pelvis [m/s].
        base_height: Pelvis height [m].
        com_height: COM height above the pelvis' ground point [m].
        foot_half_width: Lateral distance of each sole from the pelvis [m].
        weight: Ground reaction force split evenly on both feet [N].
        urdf_path: The URDF :attr:`urdf_path` reports; empty for the project's.

    Raises:
        ParameterError: A non-finite or out-of-range argument.
    """

    def __init__(
        self,
        dt: float = PHYSICS_DT,
        joint_names: Sequence[str] = JOINT_NAMES,
        *,
        position_gain: float = 0.5,
        stiffness: float = 10.0,
        base_speed: float = 0.1,
        base_height: float = 0.4,
        com_height: float = 0.45,
        foot_half_width: float = 0.05,
        weight: float = 33.0,
        urdf_path: str = "",
    ) -> None:
        for name, value in (
            ("dt", dt),
            ("position_gain", position_gain),
            ("stiffness", stiffness),
            ("base_speed", base_speed),
            ("base_height", base_height),
            ("com_height", com_height),
            ("foot_half_width", foot_half_width),
            ("weight", weight),
        ):
            if not math.isfinite(value):
                raise ParameterError(f"mock backend {name} is {value}; it must be finite")
        if dt <= 0.0:
            raise ParameterError(f"mock backend dt {dt} s must be > 0")
        if not 0.0 < position_gain <= 1.0:
            raise ParameterError(f"mock backend position_gain {position_gain} is outside (0, 1]")
        if not joint_names:
            raise ParameterError("mock backend joint_names is empty; give the joint order")
        self._dt = dt
        self._joint_names = tuple(joint_names)
        self._gain = position_gain
        self._stiffness = stiffness
        self._speed = base_speed
        self._height = base_height
        self._com_height = com_height
        self._half_width = foot_half_width
        self._weight = weight
        self._urdf_path = urdf_path or str(default_urdf_path())
        self._closed = False
        self._step_count = -1  # -1: not reset
        self._q = np.zeros(len(self._joint_names))
        self._base_xy = (0.0, 0.0)
        self.commands: list[JointCommand] = []

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint order of every array."""
        return self._joint_names

    @property
    def dt(self) -> float:
        """Physics step [s]."""
        return self._dt

    @property
    def urdf_path(self) -> str:
        """The URDF reported as the robot's description."""
        return self._urdf_path

    @property
    def step_count(self) -> int:
        """Physics steps since the last reset (0 before it)."""
        return max(self._step_count, 0)

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._closed

    def _require(self, reset: bool) -> None:
        if self._closed:
            raise SimulationError("the mock backend is closed; create a new one")
        if reset and self._step_count < 0:
            raise SimulationError("step() called before reset(); reset the robot first")

    def _vector(self, name: str, values: FloatArray | None) -> FloatArray:
        array = np.asarray(values, dtype=np.float64)
        n = len(self._joint_names)
        if array.shape != (n,) or not bool(np.all(np.isfinite(array))):
            raise SimulationError(f"{name} must be {n} finite values, got {array!r}")
        return array

    def reset(
        self,
        joint_positions: FloatArray,
        base_xy_in_world: tuple[float, float] = (0.0, 0.0),
        base_yaw: float = 0.0,
    ) -> Observation:
        """Stand at ``base_xy_in_world`` in ``joint_positions``, at rest (yaw is ignored)."""
        self._require(reset=False)
        self._q = self._vector("joint_positions", joint_positions).copy()
        self._base_xy = (float(base_xy_in_world[0]), float(base_xy_in_world[1]))
        self._step_count = 0
        self.commands = []
        zeros = np.zeros(len(self._joint_names))
        return self._observe(zeros, zeros)

    def step(self, command: JointCommand) -> Observation:
        """Close ``position_gain`` of every joint's error to ``command.positions``."""
        self._require(reset=True)
        targets = self._vector("command positions", command.positions)
        if command.velocities is not None:
            self._vector("command velocities", command.velocities)
        self.commands.append(command)
        error = targets - self._q
        change = self._gain * error
        self._q = self._q + change
        self._step_count += 1
        return self._observe(change / self._dt, self._stiffness * error)

    def _observe(self, velocities: FloatArray, torques: FloatArray) -> Observation:
        t = self._step_count * self._dt
        x = self._base_xy[0] + self._speed * t
        y = self._base_xy[1]
        base = np.array([x, y, self._height])
        left = np.array([x, y + self._half_width, 0.0])
        right = np.array([x, y - self._half_width, 0.0])
        half_weight = np.array([0.0, 0.0, 0.5 * self._weight])
        return Observation(
            time=t,
            step_count=self._step_count,
            joint_positions=self._q.copy(),
            joint_velocities=np.asarray(velocities, dtype=np.float64),
            joint_torques=np.asarray(torques, dtype=np.float64),
            base_position_in_world=base,
            base_orientation_in_world=_UPRIGHT.copy(),
            base_linear_velocity_in_world=np.array([self._speed, 0.0, 0.0]),
            base_angular_velocity_in_world=np.zeros(3),
            com_position_in_world=np.array([x, y, self._com_height]),
            zmp_in_world=np.array([x, y, 0.0]),
            left_foot_force_in_world=half_weight.copy(),
            right_foot_force_in_world=half_weight.copy(),
            left_sole_position_in_world=left,
            left_sole_orientation_in_world=_UPRIGHT.copy(),
            right_sole_position_in_world=right,
            right_sole_orientation_in_world=_UPRIGHT.copy(),
            imu_angular_velocity_in_base=np.zeros(3),
            imu_linear_acceleration_in_base=np.array([0.0, 0.0, GRAVITY]),
        )

    def close(self) -> None:
        """Mark the backend closed. Idempotent."""
        self._closed = True
