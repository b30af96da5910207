"""The recorder node as a process: no message lost, latched topics kept, clean SIGINT exit."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from cipm_core.errors import MessageError
from cipm_msgs_py import names

pytestmark = pytest.mark.ros

COUNT = 10000  # published as fast as possible: far beyond 500 Hz lockstep rates


def _wait_for(path: Path, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{path} did not appear within {timeout} s")
        time.sleep(0.05)


def _recorded_topics(bag: Path) -> set[str]:
    """Topics with at least one message in the flushed part of the bag being written."""
    from cipm_tools.bag_recover import read_mcap

    files = sorted(bag.glob("*.mcap"))
    if not files:
        return set()
    try:
        content = read_mcap(files[0])
    except MessageError:  # the writer has not flushed the mcap header yet
        return set()
    return {content.channels[channel][0] for channel, _, _ in content.messages}


def _wait_until_recorded(bag: Path, topic: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while topic not in _recorded_topics(bag):
        if time.monotonic() > deadline:
            raise TimeoutError(f"{topic} not in the bag {timeout} s after the recorder matched")
        time.sleep(0.1)


def test_recorder_keeps_every_message(ros_env: dict[str, str], tmp_path: Path) -> None:
    """A burst of joint states is recorded completely and in order, SIGINT exits 0.

    Also the latched URDF published before the recorder started reaches the bag. DDS hands a
    late joiner the stored sample when both sides have matched, which under load can be a
    heartbeat period (3 s in Fast DDS) after the publisher saw the match: the test waits for
    it in the recorder's flushed file (bounded) before it stops the recorder.
    """
    import rclpy
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from cipm_msgs_py.qos import qos_for

    rclpy.init()
    node = Node("recorder_test_publisher")
    try:
        description = node.create_publisher(
            String, names.ROBOT_DESCRIPTION_TOPIC, qos_for(names.ROBOT_DESCRIPTION_TOPIC)
        )
        description.publish(String(data="<robot name='test'/>"))
        joints = node.create_publisher(
            JointState, names.JOINT_STATES_TOPIC, qos_for(names.JOINT_STATES_TOPIC)
        )
        clock = node.create_publisher(Clock, names.CLOCK_TOPIC, qos_for(names.JOINT_STATES_TOPIC))
        bag = tmp_path / "bag"
        ready = tmp_path / "ready"
        recorder = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "cipm_tools.recorder",
                "-o",
                str(bag),
                "--ready-file",
                str(ready),
                "--meta",
                "cipm.model=cipm",
            ],
            env=ros_env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            _wait_for(ready, 30.0)
            deadline = time.monotonic() + 20.0
            while (
                joints.get_subscription_count() == 0 or description.get_subscription_count() == 0
            ):
                assert time.monotonic() < deadline, "recorder never matched the publishers"
                time.sleep(0.05)
            for k in range(1, COUNT + 1):
                stamp = Clock()
                stamp.clock.sec, stamp.clock.nanosec = divmod(k * 2_000_000, 1_000_000_000)
                clock.publish(stamp)
                msg = JointState()
                msg.header.stamp = stamp.clock
                msg.name = list(names.JOINT_NAMES)
                msg.effort = [float(k)] * len(names.JOINT_NAMES)
                joints.publish(msg)
            time.sleep(1.0)
            _wait_until_recorded(bag, names.ROBOT_DESCRIPTION_TOPIC, 15.0)
        finally:
            recorder.send_signal(signal.SIGINT)
            _, err = recorder.communicate(timeout=30)
        assert recorder.returncode == 0, err
    finally:
        node.destroy_node()
        rclpy.shutdown()

    assert (bag / "metadata.yaml").is_file(), err
    efforts, bag_times, urdf = [], [], []
    with AnyReader([bag]) as reader:
        for conn, stamp_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == names.JOINT_STATES_TOPIC:
                efforts.append(msg.effort[0])
                bag_times.append(stamp_ns)
            elif conn.topic == names.ROBOT_DESCRIPTION_TOPIC:
                urdf.append(msg.data)
    assert efforts == [float(k) for k in range(1, COUNT + 1)]
    assert urdf == ["<robot name='test'/>"], err
    # Bag timestamps are sim time from /clock: never beyond the last clock published.
    assert 0 <= min(bag_times) and max(bag_times) <= COUNT * 2_000_000
    assert np.all(np.diff(bag_times) >= 0)
