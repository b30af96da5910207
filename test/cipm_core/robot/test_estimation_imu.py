"""The state estimator fed from the simulated pelvis IMU (cipm_sim_bridge.imu) and encoders.

Measured along a 20-step slow CIPM walk in PyBullet against its ground truth; the numbers are
those of docs/design.md section 10.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import robot_model

from cipm_core.errors import MessageError, ParameterError
from cipm_core.robot.estimation import (
    OrientationFilter,
    OrientationFilterSettings,
    StateEstimator,
)
from cipm_sim_bridge.imu import ImuModel, ImuNoise, ImuSample

KINEMATICS = robot_model.kinematics()
SMALL_NOISE = ImuNoise(orientation_noise_std=0.002, gyro_noise_std=0.01, seed=11)


@pytest.fixture
def walk(paper_walks):  # type: ignore[no-untyped-def]
    """A 20-step slow CIPM walk in PyBullet, every physics step recorded (the suite's shared one).

    ``run_walk(CipmParameters(), gait)`` with the robot's 20-step slow gait.
    """
    return paper_walks.nominal("cipm", "slow")


def _errors(walk, noise: ImuNoise, orientation_filter: OrientationFilter | None):  # type: ignore[no-untyped-def]
    """COM-in-odom error [m] and COM velocity error [m/s] per sample, IMU through ``noise``."""
    imu = ImuModel(noise)
    estimator = StateEstimator(KINEMATICS, left_sole_in_odom=walk.plan.left_foot_position[0])
    estimates = []
    for k in range(len(walk)):
        truth = ImuSample(
            walk.base_orientation[k], walk.imu_angular_velocity[k], walk.imu_linear_acceleration[k]
        )
        measured = imu.measure(truth)
        t = float(walk.time[k])
        orientation = (
            measured.orientation
            if orientation_filter is None
            else orientation_filter.update(t, measured.orientation, measured.angular_velocity)
        )
        estimates.append(estimator.update(t, walk.joint_positions[k], orientation))
    velocity = np.array([e.com_velocity_in_world for e in estimates])[1:]
    truth_velocity = np.diff(walk.com_position, axis=0) / np.diff(walk.time)[:, None]
    position = np.array([e.com_position_in_odom for e in estimates])
    return (
        np.linalg.norm(position - walk.com_position, axis=1),
        np.linalg.norm(velocity - truth_velocity, axis=1),
    )


def _report(label: str, position, velocity) -> None:  # type: ignore[no-untyped-def]
    print(
        f"{label}: COM in odom max {position.max() * 1e3:.2f} mm (median"
        f" {np.median(position) * 1e3:.2f}); velocity median {np.median(velocity):.4f}, p95"
        f" {np.percentile(velocity, 95):.4f}, worst {velocity.max():.4f} m/s"
    )


@pytest.mark.slow
def test_perfect_imu_orientation_feeds_the_estimator(walk) -> None:  # type: ignore[no-untyped-def]
    """Zero noise, the IMU orientation as it comes: COM within 3 mm, velocity p95 < 0.03 m/s."""
    position, velocity = _errors(walk, ImuNoise(), None)
    _report("perfect IMU", position, velocity)
    assert position.max() < 0.003
    assert np.median(velocity) < 0.03 and np.percentile(velocity, 95) < 0.03
    assert velocity.max() < 0.05
    # The filter passes a perfect IMU through (its gyro integration is the simulator's).
    filtered_position, filtered_velocity = _errors(walk, ImuNoise(), OrientationFilter())
    np.testing.assert_allclose(filtered_position, position, atol=1e-5)
    np.testing.assert_allclose(filtered_velocity, velocity, atol=2e-3)


@pytest.mark.slow
def test_noisy_imu_through_the_orientation_filter(walk) -> None:  # type: ignore[no-untyped-def]
    """0.002 rad orientation + 0.01 rad/s gyro noise, filtered: COM < 3 mm, velocity p95 < 0.03.

    Without the filter the same noise makes the one-sample velocity useless (median above
    0.2 m/s): 0.002 rad on the ~0.3 m lever is 0.6 mm per 2 ms sample.
    """
    position, velocity = _errors(walk, SMALL_NOISE, OrientationFilter())
    _report("noisy IMU, filtered", position, velocity)
    assert position.max() < 0.003
    assert np.median(velocity) < 0.03 and np.percentile(velocity, 95) < 0.03
    assert velocity.max() < 0.05
    raw_position, raw_velocity = _errors(walk, SMALL_NOISE, None)
    _report("noisy IMU, unfiltered", raw_position, raw_velocity)
    assert np.median(raw_velocity) > 0.2


@pytest.mark.slow
def test_gyro_bias_costs_little_through_the_filter(walk) -> None:  # type: ignore[no-untyped-def]
    """A 0.01 rad/s gyro bias per axis on top: the orientation error stays ~ bias x 0.1 s."""
    noise = dataclasses.replace(SMALL_NOISE, gyro_bias=(0.01, -0.01, 0.01))
    position, velocity = _errors(walk, noise, OrientationFilter())
    _report("noisy IMU with gyro bias, filtered", position, velocity)
    assert position.max() < 0.003
    assert np.percentile(velocity, 95) < 0.03


def _quaternion(axis: np.ndarray, angle: float) -> np.ndarray:
    return np.array([*(np.asarray(axis) * math.sin(angle / 2)), math.cos(angle / 2)])


def test_filter_integrates_the_gyro_and_converges_to_the_orientation() -> None:
    """Constant rate with a matching orientation: exact; a constant offset decays with tau."""
    rate = np.array([0.0, 0.0, 0.5])  # [rad/s] about z
    dt = 0.002
    settings = OrientationFilterSettings(time_constant=0.1)
    exact = OrientationFilter(settings)
    for k in range(200):
        q = _quaternion(np.array([0.0, 0.0, 1.0]), 0.5 * k * dt)
        np.testing.assert_allclose(exact.update(k * dt, q, rate), q, atol=1e-12)
    # Start 0.1 rad off (first sample taken as measured), then measure the truth: the error
    # falls by e each time constant.
    converging = OrientationFilter(settings)
    converging.update(0.0, _quaternion(np.array([1.0, 0.0, 0.0]), 0.1), np.zeros(3))
    upright = np.array([0.0, 0.0, 0.0, 1.0])
    for k in range(1, 51):
        out = converging.update(k * dt, upright, np.zeros(3))
    angle = 2.0 * math.acos(min(1.0, abs(float(out[3]))))
    assert angle == pytest.approx(0.1 * (0.1 / (0.1 + dt)) ** 50, rel=1e-6)
    # After a gap longer than max_time_step the measurement is taken as it is.
    converging.update(1.0, upright, np.zeros(3))
    np.testing.assert_allclose(
        converging.update(2.0, _quaternion(np.array([0.0, 1.0, 0.0]), 0.3), np.zeros(3)),
        _quaternion(np.array([0.0, 1.0, 0.0]), 0.3),
    )


def test_filter_refuses_bad_samples_and_settings() -> None:
    """Bad quaternions, NaN rates and time going back: MessageError; bad tau: ParameterError."""
    orientation_filter = OrientationFilter()
    upright = np.array([0.0, 0.0, 0.0, 1.0])
    orientation_filter.update(0.0, upright, np.zeros(3))
    with pytest.raises(MessageError, match="norm"):
        orientation_filter.update(0.002, np.array([0.0, 0.0, 0.0, 2.0]), np.zeros(3))
    with pytest.raises(MessageError, match="NaN"):
        orientation_filter.update(0.002, upright, np.array([0.0, math.nan, 0.0]))
    with pytest.raises(MessageError, match="not after"):
        orientation_filter.update(0.0, upright, np.zeros(3))
    np.testing.assert_allclose(orientation_filter.update(0.002, upright, np.zeros(3)), upright)
    for fields in ({"time_constant": 0.0}, {"time_constant": math.nan}, {"max_time_step": -1.0}):
        with pytest.raises(ParameterError, match=next(iter(fields))):
            OrientationFilterSettings(**fields)  # type: ignore[arg-type]
