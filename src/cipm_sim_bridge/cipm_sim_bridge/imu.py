"""The pelvis IMU: what it measures (:class:`ImuSample`), how a real one errs (:class:`ImuModel`).

An IMU mounted at the ``base_link`` origin (the pelvis), axes aligned with ``base_link``,
measures (the ``sensor_msgs/Imu`` fields, REP-145):

* **orientation**: the rotation of ``base_link`` in the world (``odom``) frame, a unit
  quaternion (x, y, z, w) mapping base vectors to world vectors;
* **angular velocity** of ``base_link`` in the base frame [rad/s];
* **linear acceleration**: the specific force, i.e. the acceleration of the ``base_link``
  origin minus gravity, in the base frame [m/s^2]; at rest it reads +g along the world's
  up axis (+9.81 m/s^2 on the base z axis for an upright pelvis).

The simulator backends provide the true sample (``Observation.imu``; the PyBullet backend
gets the acceleration by a finite difference of the base velocity over the physics step, see
:mod:`cipm_sim_bridge.pybullet_backend`). :class:`ImuModel` turns it into a measured one with
the errors of :class:`ImuNoise`: white noise and a constant bias on the gyroscope and the
accelerometer, and white noise on the orientation (a small rotation about a random axis of the
world frame). The defaults are all zero: a perfect IMU, whose measurement is the truth exactly.
The noise is deterministic given the seed: every sample draws nine standard normal numbers, in
the order gyro x, y, z, accelerometer x, y, z, orientation x, y, z (also for a zero standard
deviation, so that changing one of them leaves the others' sequence as it was).

Pure library code: no rclpy, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cipm_core.errors import ParameterError
from cipm_core.rotations import quaternion_exp, quaternion_product
from cipm_core.types import FloatArray

#: Number of standard normal draws per sample (gyro 3, accelerometer 3, orientation 3).
DRAWS_PER_SAMPLE = 9


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading (true or measured), the content of a ``sensor_msgs/Imu`` message.

    Attributes:
        orientation: Rotation of ``base_link`` in the world frame, unit quaternion
            (x, y, z, w), shape (4,).
        angular_velocity: Angular velocity in the ``base_link`` frame, shape (3,) [rad/s].
        linear_acceleration: Specific force (acceleration minus gravity) in the ``base_link``
            frame, shape (3,) [m/s^2]; +g on the up axis at rest.
    """

    orientation: FloatArray
    angular_velocity: FloatArray  # [rad/s]
    linear_acceleration: FloatArray  # [m/s^2]


def _bias(name: str, value: tuple[float, ...], unit: str, limit: float) -> None:
    if not isinstance(value, tuple) or len(value) != 3:
        raise ParameterError(f"{name} {value!r} must be three values (x, y, z) [{unit}]")
    for component in value:
        if not isinstance(component, (int, float)) or isinstance(component, bool):
            raise ParameterError(f"{name} {value!r} must hold numbers [{unit}]")
        if not (math.isfinite(component) and abs(component) <= limit):
            raise ParameterError(
                f"{name} {value!r} {unit}: every component must be finite and within"
                f" +-{limit} {unit}"
            )


@dataclass(frozen=True)
class ImuNoise:
    """The errors of the simulated IMU; all zero (the default) is a perfect IMU.

    Noise values are standard deviations per sample (one sample per physics step): a
    gyroscope with noise density ``N`` [rad/s/sqrt(Hz)] sampled every ``dt`` has
    ``gyro_noise_std = N / sqrt(dt)``, likewise the accelerometer. The covariances a
    ``sensor_msgs/Imu`` message reports are these squared (diagonal).

    Attributes:
        gyro_noise_std: White noise on each angular velocity axis, standard deviation per
            sample [rad/s], 0 .. 1.
        gyro_bias: Constant offset added to the angular velocity (x, y, z), base frame
            [rad/s], each within +-1.
        accel_noise_std: White noise on each linear acceleration axis, standard deviation
            per sample [m/s^2], 0 .. 10.
        accel_bias: Constant offset added to the linear acceleration (x, y, z), base frame
            [m/s^2], each within +-10.
        orientation_noise_std: White noise on the orientation: a rotation by a vector with
            this standard deviation per world axis [rad], 0 .. 0.5.
        seed: Seed of the noise generator (same seed, same noise) [-], 0 .. 2^31 - 1.
    """

    gyro_noise_std: float = field(default=0.0, metadata={"range": (0.0, 1.0)})  # [rad/s]
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [rad/s]
    accel_noise_std: float = field(default=0.0, metadata={"range": (0.0, 10.0)})  # [m/s^2]
    accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m/s^2]
    orientation_noise_std: float = field(default=0.0, metadata={"range": (0.0, 0.5)})  # [rad]
    seed: int = field(default=0, metadata={"range": (0, 2**31 - 1)})  # [-]

    def __post_init__(self) -> None:
        for name, unit, limit in (
            ("gyro_noise_std", "rad/s", 1.0),
            ("accel_noise_std", "m/s^2", 10.0),
            ("orientation_noise_std", "rad", 0.5),
        ):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise ParameterError(f"{name} {value!r} must be a number [{unit}]")
            if not (math.isfinite(value) and 0.0 <= value <= limit):
                raise ParameterError(
                    f"{name} {value} {unit} must be finite and within 0 .. {limit} {unit}"
                )
        _bias("gyro_bias", self.gyro_bias, "rad/s", 1.0)
        _bias("accel_bias", self.accel_bias, "m/s^2", 10.0)
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise ParameterError(f"seed {self.seed!r} must be an integer")
        if not 0 <= self.seed <= 2**31 - 1:
            raise ParameterError(f"seed {self.seed} must be within 0 .. 2^31 - 1")

    @property
    def perfect(self) -> bool:
        """Whether every error is zero (the measurement is the truth)."""
        return (
            self.gyro_noise_std == 0.0
            and self.accel_noise_std == 0.0
            and self.orientation_noise_std == 0.0
            and not any(self.gyro_bias)
            and not any(self.accel_bias)
        )

    @property
    def covariance_diagonals(self) -> tuple[float, float, float]:
        """The diagonals of the ``sensor_msgs/Imu`` covariances: the variances per axis.

        Orientation [rad^2], angular velocity [(rad/s)^2], linear acceleration [(m/s^2)^2];
        the white noise only: a constant bias is an offset the message cannot express.
        """
        return (
            self.orientation_noise_std**2,
            self.gyro_noise_std**2,
            self.accel_noise_std**2,
        )


def _rotate_quaternion(rotation_vector: FloatArray, quaternion: FloatArray) -> FloatArray:
    """``exp(rotation_vector) * quaternion``: a world-frame rotation applied, (x, y, z, w)."""
    if float(np.linalg.norm(rotation_vector)) == 0.0:
        return quaternion.copy()
    result = quaternion_product(quaternion_exp(rotation_vector), quaternion)
    return result / float(np.linalg.norm(result))


class ImuModel:
    """Turns true IMU samples into measured ones with the errors of an :class:`ImuNoise`.

    Args:
        noise: The errors; a perfect IMU by default.

    Raises:
        ParameterError: ``noise`` is not an :class:`ImuNoise`.
    """

    def __init__(self, noise: ImuNoise | None = None) -> None:
        noise = ImuNoise() if noise is None else noise
        if not isinstance(noise, ImuNoise):
            raise ParameterError(f"noise must be an ImuNoise, got {noise!r}")
        self.noise = noise
        self._rng = np.random.default_rng(noise.seed)
        self._gyro_bias = np.array(noise.gyro_bias, dtype=np.float64)
        self._accel_bias = np.array(noise.accel_bias, dtype=np.float64)

    def reset(self) -> None:
        """Restart the noise sequence from the seed."""
        self._rng = np.random.default_rng(self.noise.seed)

    def measure(self, truth: ImuSample) -> ImuSample:
        """The measured sample: the truth plus the noise and bias of this IMU.

        Args:
            truth: The true sample.

        Returns:
            ``truth`` itself for a perfect IMU (no draw), else a new sample.
        """
        noise = self.noise
        if noise.perfect:
            return truth
        draws = self._rng.standard_normal(DRAWS_PER_SAMPLE)
        gyro = truth.angular_velocity + self._gyro_bias + noise.gyro_noise_std * draws[0:3]
        accel = (
            truth.linear_acceleration + self._accel_bias + noise.accel_noise_std * draws[3:6]
        )
        orientation = (
            _rotate_quaternion(noise.orientation_noise_std * draws[6:9], truth.orientation)
            if noise.orientation_noise_std > 0.0
            else truth.orientation
        )
        return ImuSample(orientation, gyro, accel)
