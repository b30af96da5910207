"""Synthetic walking-run bags for the report tests (rosbags serialisation + BagWriter).

The run: 12 joints sampled every DT from t = 0; torques and velocities are known closed-form
functions; the left reference foot never moves, the right one moves (non-zero reference
velocity) for SWING_START < t <= SWING_END, so the support-phase rule (a foot on the ground and
at rest supports) gives single support (left) exactly for the samples with
SWING_START < t <= SWING_END. The pelvis moves forward at a constant speed at a fixed height.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

from cipm_core.robot import default_urdf_path
from cipm_msgs_py import names
from cipm_tools.bagio import BagWriter

DT = 0.002  # [s]
SAMPLES = 600
SWING_START = 0.3  # [s]
SWING_END = 0.6  # [s]
BASE_HEIGHT = 0.25  # [m]
BASE_SPEED = 0.1  # [m/s]
DROPPED_SAMPLE = 400  # the joint state that is left out (a gap)

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types


def effort(k: int, j: int) -> float:
    """Torque of joint j at sample k [N·m]: sign changes, so |.| matters."""
    t = k * DT
    return (j + 1) * 0.1 * math.sin(2.0 * math.pi * 1.3 * t + 0.4 * j) + 0.01 * (j - 5)


def velocity(k: int, j: int) -> float:
    """Joint velocity of joint j at sample k [rad/s]."""
    t = k * DT
    return 0.5 * math.cos(2.0 * math.pi * 0.7 * t + 0.3 * j)


def joint_samples(drop_sample: bool = True, stop: int = SAMPLES) -> list[int]:
    """Indices of the joint-state samples in the bag (one dropped unless told otherwise)."""
    return [k for k in range(stop) if not (drop_sample and k == DROPPED_SAMPLE)]


def _time(seconds: float) -> Any:
    ns = round(seconds * 1e9)
    return T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _duration(seconds: float) -> Any:
    ns = round(seconds * 1e9)
    return T["builtin_interfaces/msg/Duration"](
        sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
    )


def _header(seconds: float, frame: str = "odom") -> Any:
    return T["std_msgs/msg/Header"](stamp=_time(seconds), frame_id=frame)


def _vec(x: float, y: float, z: float) -> Any:
    return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def right_foot_x(t: float) -> float:
    """Reference right-foot x [m]: still, then moving for SWING_START < t < SWING_END."""
    return 0.5 * min(max(t - SWING_START, 0.0), SWING_END - SWING_START)


def joint_state(
    k: int, joint_order: Iterable[str] = names.JOINT_NAMES, effort_scale: float = 1.0
) -> Any:
    """The JointState of sample k, joints in ``joint_order``, efforts times ``effort_scale``."""
    order = list(joint_order)
    index = [names.JOINT_NAMES.index(n) for n in order]
    return T["sensor_msgs/msg/JointState"](
        header=_header(k * DT, ""),
        name=order,
        position=np.zeros(len(order)),
        velocity=np.array([velocity(k, j) for j in index]),
        effort=np.array([effort_scale * effort(k, j) for j in index]),
    )


def right_foot_speed(k: int) -> float:
    """Reference right-foot forward speed at sample k [m/s]: 0.5 while it swings."""
    return 0.5 if round(SWING_START / DT) < k <= round(SWING_END / DT) else 0.0


def reference_chunk(start: int, stop: int) -> Any:
    """A /gait/reference chunk holding samples start..stop-1."""
    points = []
    for k in range(start, stop):
        t = k * DT
        positions = [
            (0.02 + 0.1 * t, 0.03, 0.21),  # com
            (0.0, 0.03, 0.0),  # left foot
            (right_foot_x(t), -0.03, 0.0),  # right foot
            (0.0, 0.03, 0.0),  # zmp
        ]
        transforms = [
            T["geometry_msgs/msg/Transform"](
                translation=_vec(*p),
                rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            )
            for p in positions
        ]
        twist = T["geometry_msgs/msg/Twist"]
        zero = [twist(linear=_vec(0, 0, 0), angular=_vec(0, 0, 0))] * 4
        velocities = list(zero)
        velocities[2] = twist(linear=_vec(right_foot_speed(k), 0, 0), angular=_vec(0, 0, 0))
        points.append(
            T["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"](
                transforms=transforms,
                velocities=velocities,
                accelerations=zero,
                time_from_start=_duration((k - start) * DT),
            )
        )
    return T["trajectory_msgs/msg/MultiDOFJointTrajectory"](
        header=_header(start * DT),
        joint_names=list(names.REFERENCE_POINT_NAMES),
        points=points,
    )


def odometry(k: int) -> Any:
    """The /odom message of sample k (upright pelvis moving forward)."""
    t = k * DT
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=BASE_SPEED * t, y=0.0, z=BASE_HEIGHT),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    twist = T["geometry_msgs/msg/Twist"](linear=_vec(BASE_SPEED, 0, 0), angular=_vec(0, 0, 0))
    return T["nav_msgs/msg/Odometry"](
        header=_header(t),
        child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
    )


def com_point(k: int) -> Any:
    """The /com/measured message of sample k."""
    t = k * DT
    return T["geometry_msgs/msg/PointStamped"](
        header=_header(t), point=T["geometry_msgs/msg/Point"](x=0.02 + 0.1 * t, y=0.0, z=0.2)
    )


def write_run_bag(
    path: Path,
    *,
    model: str = "cipm",
    step_length: float = 0.1,
    step_period: float = 0.8,
    shuffled_joints: bool = False,
    with_meta: bool = True,
    effort_scale: float = 1.0,
    drop_sample: bool = True,
    stop: int = SAMPLES,
    reference_stop: int = SAMPLES,
    feet: str | None = None,
) -> Path:
    """Write the synthetic run to a new bag at ``path`` and return the path.

    ``drop_sample`` leaves out joint state DROPPED_SAMPLE (a gap); ``stop`` ends the joint
    states, odometry and COM there (a simulation that froze); ``reference_stop`` cuts the
    reference (a planner that stopped: the reference then ends in mid-walk).
    """
    meta = (
        {
            "cipm.model": model,
            "cipm.step_length": str(step_length),
            "cipm.step_period": str(step_period),
        }
        if with_meta
        else {}
    )
    if feet is not None:
        meta["cipm.feet"] = feet
    order = list(reversed(names.JOINT_NAMES)) if shuffled_joints else list(names.JOINT_NAMES)
    with BagWriter(path, custom_data=meta) as bag:
        for topic in (
            names.ROBOT_DESCRIPTION_TOPIC,
            names.JOINT_STATES_TOPIC,
            names.ODOM_TOPIC,
            names.COM_MEASURED_TOPIC,
            names.GAIT_REFERENCE_TOPIC,
        ):
            bag.add_topic(topic, names.TOPIC_TYPES[topic])

        def put(topic: str, msg: Any, seconds: float) -> None:
            data = TS.serialize_cdr(msg, names.TOPIC_TYPES[topic])
            bag.write(topic, data, round(seconds * 1e9))

        urdf = T["std_msgs/msg/String"](data=default_urdf_path().read_text())
        put(names.ROBOT_DESCRIPTION_TOPIC, urdf, 0.0)
        put(names.GAIT_REFERENCE_TOPIC, reference_chunk(0, min(320, reference_stop)), 0.0)
        if reference_stop > 300:
            put(names.GAIT_REFERENCE_TOPIC, reference_chunk(300, reference_stop), 0.0)
        samples = set(joint_samples(drop_sample, stop))
        for k in range(stop):
            if k in samples:
                put(names.JOINT_STATES_TOPIC, joint_state(k, order, effort_scale), k * DT)
            put(names.ODOM_TOPIC, odometry(k), k * DT)
            put(names.COM_MEASURED_TOPIC, com_point(k), k * DT)
    return path
