"""state_publisher_node as a process: /tf and /tf_static from /joint_states and /odom.

The probe plays the bridge: it publishes joint states every 2 ms and odometry every 20 ms
(stamps on the physics grid, random angles and base poses) and checks, over real DDS, that
/tf_static holds the fixed joints, that /tf holds odom -> base_link and every movable link at
20 Hz of the stamps, and that the received transforms chained from odom are the library's
forward kinematics of what was sent.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import robot_model
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from ros_harness import CONFIG_DIR, Probe
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from cipm_core.robot import load_robot_description
from cipm_core.robot.transforms import FrameTransform, compose_to_frames
from cipm_msgs_py import convert, names
from cipm_msgs_py.arrays import seconds_to_sec_nanosec
from cipm_msgs_py.qos import qos_for
from cipm_tools.runner import NodeSpec, ProcessGroup, run_walk, walk_specs

DT = 0.002
STEPS = 150  # 0 .. 0.298 s: /tf at 0, 0.05, ..., 0.25 s
DESCRIPTION = load_robot_description()
KINEMATICS = robot_model.kinematics()
MOVING = {j.child for j in DESCRIPTION.joints if j.movable}
FIXED = {j.child for j in DESCRIPTION.joints if not j.movable}


def _spec(**parameters: Any) -> NodeSpec:
    return NodeSpec(
        name=names.STATE_PUBLISHER_NODE,
        package="cipm_sim_bridge",
        executable="state_publisher_node",
        params_files=(CONFIG_DIR / "robot.yaml", CONFIG_DIR / "state_publisher.yaml"),
        parameters={"use_sim_time": False, **parameters},
    )


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _frame_transform(msg: Any) -> FrameTransform:
    t, r = msg.transform.translation, msg.transform.rotation
    return FrameTransform(msg.header.frame_id, msg.child_frame_id, (t.x, t.y, t.z),
                          (r.x, r.y, r.z, r.w))


def _odometry(time: float, position: np.ndarray, quaternion: np.ndarray) -> Odometry:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = seconds_to_sec_nanosec(time)
    msg.header.frame_id, msg.child_frame_id = names.ODOM_FRAME, names.BASE_FRAME
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = position.tolist()
    o.x, o.y, o.z, o.w = quaternion.tolist()
    return msg


class _Bridge:
    """The probe's publishers and collectors of the state publisher's topics."""

    def __init__(self, probe: Probe) -> None:
        node = probe.node
        self.probe = probe
        self.states = node.create_publisher(
            JointState, names.JOINT_STATES_TOPIC, qos_for(names.JOINT_STATES_TOPIC)
        )
        self.odom = node.create_publisher(Odometry, names.ODOM_TOPIC, qos_for(names.ODOM_TOPIC))
        self.tf: list[TFMessage] = probe.collect(
            TFMessage, names.TF_TOPIC, qos_for(names.TF_TOPIC)
        )
        self.tf_static: list[TFMessage] = probe.collect(
            TFMessage, names.TF_STATIC_TOPIC, qos_for(names.TF_STATIC_TOPIC)
        )

    def wait_matched(self, joint_states: bool = True) -> None:
        def matched() -> bool:
            subscribers = [self.odom] + ([self.states] if joint_states else [])
            return all(p.get_subscription_count() > 0 for p in subscribers) and (
                names.TF_TOPIC in self.probe.topic_types()
            )

        self.probe.spin_until(matched, 30.0, "the state publisher's subscriptions and /tf")
        self.probe.spin_for(0.3)  # the probe's /tf subscription matches the node's publisher

    def transforms(self) -> list[Any]:
        return [t for msg in self.tf for t in msg.transforms]


@pytest.fixture
def walk_inputs() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Stamps, joint angles (N, 12), base positions (N, 3) and quaternions (N, 4)."""
    rng = np.random.default_rng(5)
    times = DT * np.arange(STEPS)
    q = rng.uniform(KINEMATICS.lower_limits, KINEMATICS.upper_limits, (STEPS, 12))
    base = np.column_stack([0.1 * times, 0.01 * np.sin(times), 0.25 + 0.0 * times])
    quaternions = Rotation.random(STEPS, random_state=5).as_quat()
    return times, q, base, quaternions


def test_tf_holds_every_link_with_the_forward_kinematics(
    nodes: ProcessGroup, probe: Probe, walk_inputs: tuple[np.ndarray, ...]
) -> None:
    """Every URDF link below odom; chained from odom they are forward_kinematics' frames."""
    times, q, base, quaternions = walk_inputs
    nodes.start(_spec())
    bridge = _Bridge(probe)
    probe.spin_until(lambda: bool(bridge.tf_static), 30.0, "/tf_static (transient local)")
    bridge.wait_matched()
    for k, time in enumerate(times):
        bridge.states.publish(convert.joint_state_to_msg(time, q[k], np.zeros(12), np.zeros(12)))
        if k % 10 == 0:
            bridge.odom.publish(_odometry(time, base[k], quaternions[k]))
    expected_stamps = [50_000_000 * k for k in range(6)]

    def complete() -> bool:
        joint = {_stamp_ns(t) for t in bridge.transforms() if t.child_frame_id != "base_link"}
        odom = {_stamp_ns(t) for t in bridge.transforms() if t.child_frame_id == "base_link"}
        return joint >= set(expected_stamps) and odom >= {0, 100_000_000, 200_000_000}

    probe.spin_until(complete, 30.0, "/tf at every 50 ms of the stamps")
    probe.spin_for(0.3)  # nothing more may come

    # /tf_static: the fixed joints, as in the URDF.
    [static] = bridge.tf_static
    assert {t.child_frame_id for t in static.transforms} == FIXED == {"l_sole", "r_sole"}
    for t in static.transforms:
        joint = DESCRIPTION.parent_joint(t.child_frame_id)
        assert t.header.frame_id == joint.parent
        got = t.transform.translation
        np.testing.assert_array_equal([got.x, got.y, got.z], joint.origin_xyz)

    # /tf: one message of 12 joint transforms per 50 ms of joint-state stamps, and
    # odom -> base_link per 50 ms of odometry stamps (odometry every 20 ms: 0, 60, 100, ...).
    joint_messages = [m for m in bridge.tf if m.transforms[0].child_frame_id != "base_link"]
    odom_messages = [m for m in bridge.tf if m.transforms[0].child_frame_id == "base_link"]
    assert [_stamp_ns(m.transforms[0]) for m in joint_messages] == expected_stamps
    assert [_stamp_ns(m.transforms[0]) for m in odom_messages] == [
        0, 60_000_000, 100_000_000, 160_000_000, 200_000_000, 260_000_000
    ]
    for m in joint_messages:
        assert {t.child_frame_id for t in m.transforms} == MOVING
        assert len({_stamp_ns(t) for t in m.transforms}) == 1
    every_child = {t.child_frame_id for t in bridge.transforms()} | FIXED
    assert every_child == set(DESCRIPTION.link_names)
    assert {t.header.frame_id for t in odom_messages[0].transforms} == {"odom"}

    # Chained from odom at the stamps both streams have: forward kinematics of what was sent.
    static_transforms = [_frame_transform(t) for t in static.transforms]
    for stamp in (0, 100_000_000, 200_000_000):
        k = round(stamp * 1e-9 / DT)
        [joints] = [m for m in joint_messages if _stamp_ns(m.transforms[0]) == stamp]
        [odom] = [m for m in odom_messages if _stamp_ns(m.transforms[0]) == stamp]
        received = [_frame_transform(t) for t in (*odom.transforms, *joints.transforms)]
        poses = compose_to_frames(received + static_transforms, "odom")
        rotation = Rotation.from_quat(quaternions[k]).as_matrix()
        frames = KINEMATICS.forward_kinematics(base[k][None], q[k][None], rotation[None])
        assert set(poses) == {"odom", *frames.names}
        for name in frames.names:
            np.testing.assert_allclose(poses[name][0], frames.position(name)[0], atol=1e-12)
            np.testing.assert_allclose(poses[name][1], frames.rotation(name)[0], atol=1e-12)
        for t in received:
            assert abs(math.hypot(*t.rotation_xyzw) - 1.0) < 1e-12


def test_bad_input_is_refused_and_the_next_good_sample_is_published(
    nodes: ProcessGroup, probe: Probe
) -> None:
    """Missing joints, wrong lengths, NaN and bad odometry are refused; the node goes on."""
    process = nodes.start(_spec())
    bridge = _Bridge(probe)
    bridge.wait_matched()
    good = convert.joint_state_to_msg(0.0, np.zeros(12), np.zeros(12), np.zeros(12))
    missing = JointState(name=list(names.JOINT_NAMES[:11]), position=[0.0] * 11)
    short = JointState(name=list(names.JOINT_NAMES), position=[0.0] * 11)
    nan = JointState(name=list(names.JOINT_NAMES), position=[math.nan] + [0.0] * 11)
    no_position = JointState(name=list(names.JOINT_NAMES))
    for k, msg in enumerate((missing, short, nan, no_position)):
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1, 2_000_000 * k
        bridge.states.publish(msg)
    good.header.stamp.sec, good.header.stamp.nanosec = 1, 8_000_000  # same 50 ms period
    bridge.states.publish(good)
    bad_norm = _odometry(1.0, np.zeros(3), np.array([0.0, 0.0, 0.0, 2.0]))
    other_frame = _odometry(1.002, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    other_frame.child_frame_id = "torso"
    nan_pose = _odometry(1.004, np.array([math.nan, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))
    for msg in (bad_norm, other_frame, nan_pose):
        bridge.odom.publish(msg)
    bridge.odom.publish(_odometry(1.006, np.ones(3), np.array([0.0, 0.0, 0.0, 1.0])))
    probe.spin_until(lambda: len(bridge.tf) >= 2, 30.0, "the good samples on /tf")
    probe.spin_for(0.3)
    assert len(bridge.tf) == 2
    stamps = sorted(_stamp_ns(m.transforms[0]) for m in bridge.tf)
    assert stamps == [1_006_000_000, 1_008_000_000]
    assert process.poll() is None
    log = process.log_text()
    assert log.count("refused /joint_states") == 1  # throttled: once a second
    assert log.count("refused /odom") == 1
    for reason in ("unit quaternion",):
        assert reason in log


def test_publish_frequency_is_a_ranged_parameter_and_changes_the_rate(
    nodes: ProcessGroup, probe: Probe
) -> None:
    """publish_frequency has a FloatingPointRange; 100 Hz gives /tf every 10 ms of stamps."""
    nodes.start(_spec())
    bridge = _Bridge(probe)
    bridge.wait_matched()
    [result] = probe.set_parameters(
        names.STATE_PUBLISHER_NODE, [Parameter("publish_frequency", value=5000.0)]
    )
    assert not result.successful
    [result] = probe.set_parameters(
        names.STATE_PUBLISHER_NODE, [Parameter("publish_frequency", value=100.0)]
    )
    assert result.successful
    for k in range(50):
        bridge.states.publish(
            convert.joint_state_to_msg(DT * k, np.zeros(12), np.zeros(12), np.zeros(12))
        )
    probe.spin_until(lambda: len(bridge.tf) >= 10, 30.0, "/tf at 100 Hz")
    probe.spin_for(0.3)
    assert [_stamp_ns(m.transforms[0]) for m in bridge.tf] == [10_000_000 * k for k in range(10)]


def test_without_joint_transforms_only_odom_to_base_link(
    nodes: ProcessGroup, probe: Probe
) -> None:
    """publish_joint_transforms false (robot_state_publisher has the joints): no /tf_static."""
    nodes.start(_spec(publish_joint_transforms=False))
    bridge = _Bridge(probe)
    bridge.wait_matched(joint_states=False)
    bridge.odom.publish(_odometry(0.0, np.ones(3), np.array([0.0, 0.0, 0.0, 1.0])))
    probe.spin_until(lambda: bool(bridge.tf), 30.0, "odom -> base_link")
    probe.spin_for(0.3)
    assert [t.child_frame_id for t in bridge.transforms()] == ["base_link"]
    assert not bridge.tf_static
    assert probe.node.get_publishers_info_by_topic(names.TF_STATIC_TOPIC) == []
    assert probe.node.get_subscriptions_info_by_topic(names.JOINT_STATES_TOPIC) == []


@pytest.mark.slow
def test_beside_a_walking_bridge(ros_env: dict[str, str], tmp_path: Path) -> None:
    """cipm_walk --tf: every link on /tf during a real walk, a sole on the ground throughout."""
    import threading

    extra = {names.SIM_BRIDGE_NODE: {"min_state_subscribers": 2}}  # the monitor and us
    specs = walk_specs("lipm", "fast", CONFIG_DIR, steps=3, extra_parameters=extra, tf=True)
    probe = Probe()
    bridge = _Bridge(probe)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            probe.executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin)
    spinner.start()
    try:
        result = run_walk(specs, ros_env, tmp_path / "logs", timeout=300.0)
    finally:
        stop.set()
        spinner.join()
        probe.close()
    assert result.ok, (result.reason, result.incomplete, result.exit_codes)
    assert result.exit_codes[names.STATE_PUBLISHER_NODE] == 0
    log = (tmp_path / "logs" / f"{names.STATE_PUBLISHER_NODE}.log").read_text()
    assert "refused" not in log
    [static] = bridge.tf_static
    assert {t.child_frame_id for t in static.transforms} == FIXED
    by_stamp: dict[int, list[FrameTransform]] = {}
    for t in bridge.transforms():
        by_stamp.setdefault(_stamp_ns(t), []).append(_frame_transform(t))
    static_transforms = [_frame_transform(t) for t in static.transforms]
    complete = 0
    for stamp, transforms in sorted(by_stamp.items()):
        if len(transforms) != len(MOVING) + 1:  # odom and joints at this stamp
            continue
        complete += 1
        poses = compose_to_frames(transforms + static_transforms, "odom")
        assert set(poses) == {"odom", *DESCRIPTION.link_names}, stamp
        lowest_sole = min(poses["l_sole"][0][2], poses["r_sole"][0][2])
        assert abs(lowest_sole) < 0.005, (stamp, lowest_sole)
    assert complete >= 10  # a 3-step walk of ~2.6 s: both streams on every 100 ms
