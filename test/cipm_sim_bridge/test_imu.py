"""The pelvis IMU: the noise model (cipm_sim_bridge.imu) and what the backends measure."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cipm_core.errors import ParameterError
from cipm_core.robot import JOINT_NAMES
from cipm_sim_bridge.backend import JointCommand, Observation, SimulationConfig
from cipm_sim_bridge.imu import ImuModel, ImuNoise, ImuSample
from cipm_sim_bridge.mock_backend import MockBackend
from cipm_sim_bridge.pybullet_backend import PyBulletBackend

GRAVITY = 9.81  # [m/s^2]
TILTED = np.array([math.sin(0.1), 0.0, 0.0, math.cos(0.1)])  # 0.2 rad about x


def _truth() -> ImuSample:
    return ImuSample(TILTED.copy(), np.array([0.1, -0.2, 0.3]), np.array([0.5, -1.5, 9.7]))


def _angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """Rotation angle between two unit quaternions (x, y, z, w) [rad]."""
    return 2.0 * math.acos(min(1.0, abs(float(np.dot(a, b)))))


def _measure(noise: ImuNoise, n: int) -> list[ImuSample]:
    model = ImuModel(noise)
    return [model.measure(_truth()) for _ in range(n)]


def test_zero_noise_is_the_truth_exactly() -> None:
    """The default (perfect) IMU returns the true sample itself, every component exact."""
    assert ImuNoise().perfect
    truth = _truth()
    measured = ImuModel().measure(truth)
    assert measured is truth
    assert ImuNoise().covariance_diagonals == (0.0, 0.0, 0.0)


def test_bias_shows_as_a_mean_offset_and_noise_as_its_std() -> None:
    """Bias + white noise: the mean is truth + bias, the std the configured one (5000 draws)."""
    noise = ImuNoise(
        gyro_noise_std=0.02, gyro_bias=(0.01, -0.02, 0.03),
        accel_noise_std=0.2, accel_bias=(0.1, 0.0, -0.3), seed=7,
    )
    samples = _measure(noise, 5000)
    gyro = np.array([s.angular_velocity for s in samples])
    accel = np.array([s.linear_acceleration for s in samples])
    truth = _truth()
    n = len(samples)
    np.testing.assert_allclose(
        gyro.mean(axis=0) - truth.angular_velocity, noise.gyro_bias, atol=4 * 0.02 / math.sqrt(n)
    )
    np.testing.assert_allclose(
        accel.mean(axis=0) - truth.linear_acceleration, noise.accel_bias,
        atol=4 * 0.2 / math.sqrt(n),
    )
    np.testing.assert_allclose(gyro.std(axis=0), 0.02, rtol=0.05)
    np.testing.assert_allclose(accel.std(axis=0), 0.2, rtol=0.05)
    assert noise.covariance_diagonals == pytest.approx((0.0, 0.02**2, 0.2**2))
    # No orientation noise: the orientation stays the truth.
    assert all(np.array_equal(s.orientation, truth.orientation) for s in samples)


def test_bias_alone_is_a_constant_offset() -> None:
    """A bias without noise: every sample is truth + bias, to rounding."""
    samples = _measure(ImuNoise(gyro_bias=(0.0, 0.0, 0.05)), 3)
    for s in samples:
        np.testing.assert_allclose(s.angular_velocity, [0.1, -0.2, 0.35], atol=1e-15)
        np.testing.assert_array_equal(s.linear_acceleration, _truth().linear_acceleration)


def test_orientation_noise_is_a_small_rotation_of_that_size() -> None:
    """Orientation noise: unit quaternions, rotated by a vector with the std per axis."""
    samples = _measure(ImuNoise(orientation_noise_std=0.01, seed=3), 4000)
    norms = [float(np.linalg.norm(s.orientation)) for s in samples]
    np.testing.assert_allclose(norms, 1.0, atol=1e-12)
    angles = np.array([_angle_between(s.orientation, TILTED) for s in samples])
    # |rotation vector| of a 3-D Gaussian with std 0.01 per axis: rms 0.01 sqrt(3).
    assert math.sqrt(float(np.mean(angles**2))) == pytest.approx(0.01 * math.sqrt(3), rel=0.05)
    assert ImuNoise(orientation_noise_std=0.01).covariance_diagonals[0] == pytest.approx(1e-4)


def test_same_seed_same_noise_other_seed_other_noise() -> None:
    """Deterministic given the seed; an unrelated std does not change another's sequence."""
    noise = ImuNoise(gyro_noise_std=0.01, accel_noise_std=0.1, orientation_noise_std=0.002)
    first, second = _measure(noise, 50), _measure(noise, 50)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a.angular_velocity, b.angular_velocity)
        np.testing.assert_array_equal(a.linear_acceleration, b.linear_acceleration)
        np.testing.assert_array_equal(a.orientation, b.orientation)
    other = _measure(ImuNoise(gyro_noise_std=0.01, seed=1), 50)
    assert not np.array_equal(other[0].angular_velocity, first[0].angular_velocity)
    gyro_only = _measure(ImuNoise(gyro_noise_std=0.01), 50)
    for a, b in zip(first, gyro_only, strict=True):
        np.testing.assert_array_equal(a.angular_velocity, b.angular_velocity)
    model = ImuModel(noise)
    before = model.measure(_truth())
    model.reset()
    again = model.measure(_truth())
    np.testing.assert_array_equal(again.angular_velocity, before.angular_velocity)


@pytest.mark.parametrize(
    "fields",
    [
        {"gyro_noise_std": -0.1},
        {"gyro_noise_std": math.nan},
        {"gyro_noise_std": 2.0},
        {"accel_noise_std": math.inf},
        {"accel_noise_std": "0.1"},
        {"orientation_noise_std": 1.0},
        {"gyro_bias": (0.0, 0.0)},
        {"gyro_bias": (0.0, 0.0, math.nan)},
        {"accel_bias": (0.0, 0.0, 11.0)},
        {"accel_bias": 0.1},
        {"seed": -1},
        {"seed": 1.5},
        {"seed": True},
    ],
)
def test_bad_parameters_raise(fields: dict[str, object]) -> None:
    """Negative, non-finite, out-of-range or mistyped values are refused naming the field."""
    with pytest.raises(ParameterError, match=next(iter(fields))):
        ImuNoise(**fields)  # type: ignore[arg-type]


def test_the_model_takes_only_imu_noise() -> None:
    """ImuModel refuses anything but an ImuNoise."""
    with pytest.raises(ParameterError, match="ImuNoise"):
        ImuModel(0.1)  # type: ignore[arg-type]


def _crouch(knee: float = 0.8) -> np.ndarray:
    q = np.zeros(len(JOINT_NAMES))
    for side in ("l", "r"):
        q[JOINT_NAMES.index(f"{side}_hip_pitch")] = -knee / 2
        q[JOINT_NAMES.index(f"{side}_knee")] = knee
        q[JOINT_NAMES.index(f"{side}_ankle_pitch")] = -knee / 2
    return q


def test_pybullet_robot_standing_still_measures_g_up_and_no_rotation() -> None:
    """Standing 1 s: specific force ~ (0, 0, +9.81) m/s^2 in the base frame, gyro ~ 0."""
    with PyBulletBackend(SimulationConfig()) as sim:
        start = sim.reset(_crouch())
        np.testing.assert_array_equal(start.imu_linear_acceleration_in_base, [0.0, 0.0, 9.81])
        np.testing.assert_array_equal(start.imu_angular_velocity_in_base, [0.0, 0.0, 0.0])
        command = JointCommand(_crouch())
        observations = [sim.step(command) for _ in range(500)]
    settled = observations[250:]  # after the first 0.5 s (the servos settle)
    accel = np.array([o.imu_linear_acceleration_in_base for o in settled])
    gyro = np.array([o.imu_angular_velocity_in_base for o in settled])
    np.testing.assert_allclose(accel.mean(axis=0), [0.0, 0.0, GRAVITY], atol=0.05)
    assert np.abs(accel - [0.0, 0.0, GRAVITY]).max() < 0.5
    assert np.abs(gyro).max() < 0.01
    last = settled[-1]
    np.testing.assert_array_equal(last.imu.orientation, last.base_orientation_in_world)


def test_pybullet_imu_is_in_the_base_frame() -> None:
    """Under a yawed, moving robot: gyro = R^T omega, accel = R^T (dv/dt + g z)."""
    with PyBulletBackend(SimulationConfig()) as sim:
        previous = sim.reset(_crouch(), base_yaw=0.7)
        q = _crouch()
        for k in range(60):  # sway the waist: the pelvis accelerates and turns
            q[JOINT_NAMES.index("waist_roll")] = 0.3 * math.sin(0.2 * k)
            observation = sim.step(JointCommand(q))
            if k > 0:
                _check_base_frame(previous, observation, sim.dt)
            previous = observation
        assert np.abs(observation.imu_angular_velocity_in_base).max() > 0.05


def _check_base_frame(before: Observation, after: Observation, dt: float) -> None:
    from cipm_core.rotations import quaternion_to_matrix

    rotation = quaternion_to_matrix(after.base_orientation_in_world)
    np.testing.assert_allclose(
        rotation @ after.imu_angular_velocity_in_base, after.base_angular_velocity_in_world,
        atol=1e-12,
    )
    acceleration = (
        after.base_linear_velocity_in_world - before.base_linear_velocity_in_world
    ) / dt
    np.testing.assert_allclose(
        rotation @ after.imu_linear_acceleration_in_base,
        acceleration + [0.0, 0.0, GRAVITY],
        atol=1e-9,
    )


def test_mock_backend_measures_g_up_and_no_rotation() -> None:
    """The mock's pelvis glides upright at constant speed: +g on z, zero angular velocity."""
    backend = MockBackend()
    observations = [backend.reset(np.zeros(len(JOINT_NAMES)))]
    observations += [backend.step(JointCommand(np.zeros(len(JOINT_NAMES)))) for _ in range(3)]
    for o in observations:
        np.testing.assert_array_equal(o.imu.linear_acceleration, [0.0, 0.0, GRAVITY])
        np.testing.assert_array_equal(o.imu.angular_velocity, [0.0, 0.0, 0.0])
        np.testing.assert_array_equal(o.imu.orientation, [0.0, 0.0, 0.0, 1.0])
