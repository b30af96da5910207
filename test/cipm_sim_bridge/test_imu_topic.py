"""sim_bridge_node as a process publishes the pelvis IMU on /imu/data (sensor_msgs/Imu).

The bridge (PyBullet, lockstep, stabiliser off) is given 1.2 s of a standing posture; the probe
collects /imu/data and /joint_states and checks what a consumer relies on: frame ``base_link``,
one message per physics step stamped like that step's joint state, unit quaternions, the
specific force of a robot standing still (|a| ~ 9.81 m/s^2, +z up) and covariances from the
``imu.*`` noise parameters.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from ros_harness import CONFIG_DIR, Probe
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory

from cipm_msgs_py import convert, names
from cipm_msgs_py.arrays import JointTrajectoryArrays
from cipm_msgs_py.qos import qos_for
from cipm_tools.runner import NodeSpec, ProcessGroup

DT = 0.002  # [s]
START = 0.2  # [s] sim time of the first command (after the bridge's start-up clock)
STEPS = 600  # 1.2 s standing


def _standing_posture() -> np.ndarray:
    """Knees bent 0.8 rad, hip and ankle pitch sharing it: flat feet under the pelvis."""
    q = np.zeros(len(names.JOINT_NAMES))
    for side in ("l", "r"):
        q[names.JOINT_NAMES.index(f"{side}_hip_pitch")] = -0.4
        q[names.JOINT_NAMES.index(f"{side}_knee")] = 0.8
        q[names.JOINT_NAMES.index(f"{side}_ankle_pitch")] = -0.4
    return q


def _run_bridge(nodes: ProcessGroup, probe: Probe, **parameters: Any) -> tuple[list, list]:
    """Start the bridge, command STEPS steps of standing, return (/imu/data, /joint_states)."""
    nodes.start(
        NodeSpec(
            name=names.SIM_BRIDGE_NODE,
            package="cipm_sim_bridge",
            executable="sim_bridge_node",
            params_files=(CONFIG_DIR / "sim_bridge.yaml",),
            parameters={
                "startup_wait": 0.0,
                "min_state_subscribers": 1,
                "stabilizer.enabled": False,
                **parameters,
            },
        )
    )
    imu = probe.collect(Imu, names.IMU_TOPIC, qos_for(names.IMU_TOPIC))
    states = probe.collect(JointState, names.JOINT_STATES_TOPIC, qos_for(names.JOINT_STATES_TOPIC))
    commands = probe.node.create_publisher(
        JointTrajectory, names.JOINT_COMMANDS_TOPIC, qos_for(names.JOINT_COMMANDS_TOPIC)
    )
    probe.wait_for_topics({names.IMU_TOPIC: names.TOPIC_TYPES[names.IMU_TOPIC]})
    probe.spin_until(lambda: commands.get_subscription_count() > 0, 30.0, "bridge subscription")
    posture = np.tile(_standing_posture(), (STEPS + 1, 1))
    chunk = JointTrajectoryArrays(
        START, np.arange(STEPS + 1) * DT, posture, np.zeros_like(posture)
    )
    commands.publish(convert.joint_trajectory_to_msg(chunk))
    probe.spin_until(
        lambda: len(imu) >= STEPS + 1 and len(states) >= STEPS + 1, 60.0, "every IMU sample"
    )
    probe.spin_for(0.2)
    return imu, states


def _stamp(msg: Any) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_imu_is_published_every_step_with_sane_content(nodes: ProcessGroup, probe: Probe) -> None:
    """Perfect IMU: base_link, stamps = the joint states', unit quaternion, +g standing."""
    imu, states = _run_bridge(nodes, probe)
    assert len(imu) == len(states) == STEPS + 1
    assert {m.header.frame_id for m in imu} == {names.BASE_FRAME}
    stamps = np.array([_stamp(m) for m in imu])
    np.testing.assert_allclose(stamps, START + np.arange(STEPS + 1) * DT, atol=1e-9)
    assert np.all(np.diff(stamps) > 0.0)
    np.testing.assert_array_equal(stamps, [_stamp(m) for m in states])
    readings = [convert.imu_from_msg(m) for m in imu]  # validates: finite, unit quaternion
    quaternions = np.array(
        [[m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w] for m in imu]
    )
    np.testing.assert_allclose(np.linalg.norm(quaternions, axis=1), 1.0, atol=1e-9)
    accel = np.array([r.linear_acceleration for r in readings])
    gyro = np.array([r.angular_velocity for r in readings])
    np.testing.assert_array_equal(accel[0], [0.0, 0.0, 9.81])  # the robot placed at rest
    settled = slice(STEPS // 2, None)  # the last 0.6 s
    magnitude = np.linalg.norm(accel[settled], axis=1)
    assert float(np.mean(magnitude)) == pytest.approx(9.81, abs=0.05)
    assert np.abs(magnitude - 9.81).max() < 0.5
    assert float(np.mean(accel[settled, 2])) == pytest.approx(9.81, abs=0.05)  # +z up
    assert np.abs(gyro[settled]).max() < 0.01
    for r in readings:  # a perfect IMU: zero covariance
        assert not r.orientation_variance.any() and not r.linear_acceleration_variance.any()


def test_noise_parameters_give_the_covariances_and_keep_the_mean(
    nodes: ProcessGroup, probe: Probe
) -> None:
    """imu.* noise: covariance diagonals = std^2; the mean specific force stays +g."""
    imu, _ = _run_bridge(
        nodes,
        probe,
        **{
            "imu.orientation_noise_std": 0.002,
            "imu.gyro_noise_std": 0.01,
            "imu.accel_noise_std": 0.05,
            "imu.accel_bias": [0.0, 0.0, 0.1],
            "imu.seed": 5,
        },
    )
    readings = [convert.imu_from_msg(m) for m in imu]
    for r in readings[:10]:
        np.testing.assert_allclose(r.orientation_variance, 0.002**2)
        np.testing.assert_allclose(r.angular_velocity_variance, 0.01**2)
        np.testing.assert_allclose(r.linear_acceleration_variance, 0.05**2)
    cov = np.array(imu[0].linear_acceleration_covariance).reshape(3, 3)
    np.testing.assert_allclose(cov, np.diag([0.05**2] * 3))
    accel = np.array([r.linear_acceleration for r in readings])[STEPS // 2 :]
    assert float(np.mean(accel[:, 2])) == pytest.approx(9.81 + 0.1, abs=0.05)
    gyro = np.array([r.angular_velocity for r in readings])[STEPS // 2 :]
    assert float(np.std(gyro)) == pytest.approx(0.01, rel=0.15)
