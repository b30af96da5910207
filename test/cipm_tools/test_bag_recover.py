"""A bag whose writer died is made readable again, up to its last flushed message."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from cipm_msgs_py import names
from cipm_tools.bag_recover import main, read_mcap, recover_bag
from cipm_tools.bagio import BagWriter, TopicQos

TOPIC = names.JOINT_STATES_TOPIC


def _killed_copy(writer: BagWriter, target: Path, cut: int = 0) -> Path:
    """What a SIGKILL leaves: the bag directory as it is on disk now (no metadata.yaml)."""
    shutil.copytree(writer.path, target)
    (target / "metadata.yaml").unlink(missing_ok=True)
    if cut:
        mcap = next(target.glob("*.mcap"))
        mcap.write_bytes(mcap.read_bytes()[:-cut])
    return target


def _payload(k: int) -> bytes:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    msg = store.types["sensor_msgs/msg/JointState"](
        header=store.types["std_msgs/msg/Header"](
            stamp=store.types["builtin_interfaces/msg/Time"](sec=k, nanosec=0), frame_id=""
        ),
        name=["a"], position=np.array([float(k)]), velocity=np.zeros(0), effort=np.zeros(0),
    )
    return bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def _read(bag: Path) -> list[tuple[str, int, bytes]]:
    with AnyReader([bag]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def test_flushed_messages_survive_a_kill(tmp_path: Path) -> None:
    """Everything written before the last flush is in the recovered bag, with its QoS and data."""
    writer = BagWriter(tmp_path / "live", custom_data={"cipm.model": "cipm"})
    writer.add_topic(TOPIC, "sensor_msgs/msg/JointState", TopicQos(transient_local=True))
    for k in range(100):
        writer.write(TOPIC, _payload(k), k * 1000)
    writer.flush()
    for k in range(100, 130):  # written, never flushed: lost in the kill
        writer.write(TOPIC, _payload(k), k * 1000)
    killed = _killed_copy(writer, tmp_path / "killed")
    writer.close()
    with pytest.raises(Exception):  # noqa: B017 - rosbags cannot open it, whatever it raises
        _read(killed)
    result = recover_bag(killed)
    assert result.messages == 100 and result.damaged == tmp_path / "killed.damaged"
    messages = _read(killed)
    assert [t for _, t, _ in messages] == [k * 1000 for k in range(100)]
    assert all(data == _payload(k) for k, (_, _, data) in enumerate(messages))
    with AnyReader([killed]) as reader:
        assert "transient_local" in str(reader.connections[0].ext.offered_qos_profiles).lower()
    assert "cipm.model: cipm" in (killed / "metadata.yaml").read_text()


def test_a_record_cut_by_the_kill_is_dropped(tmp_path: Path) -> None:
    """A truncated last chunk is dropped; the complete chunks before it are kept."""
    writer = BagWriter(tmp_path / "live")
    writer.add_topic(TOPIC, "sensor_msgs/msg/JointState")
    for batch in range(3):
        for k in range(batch * 10, batch * 10 + 10):
            writer.write(TOPIC, _payload(k), k)
        writer.flush()
    killed = _killed_copy(writer, tmp_path / "killed", cut=400)  # into the last chunk
    writer.close()
    content = read_mcap(next(killed.glob("*.mcap")))
    assert not content.complete and content.dropped_bytes > 0
    assert len(content.messages) == 20
    assert recover_bag(killed).messages == 20
    assert len(_read(killed)) == 20


def test_complete_bag_is_left_alone_and_errors_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A bag with metadata.yaml is not touched; a directory without an mcap file exits 2."""
    with BagWriter(tmp_path / "ok") as writer:
        writer.add_topic(TOPIC, "sensor_msgs/msg/JointState")
        writer.write(TOPIC, _payload(1), 1)
    assert main([str(tmp_path / "ok")]) == 0
    assert "left as it is" in capsys.readouterr().out
    (tmp_path / "empty").mkdir()
    assert main([str(tmp_path / "empty")]) == 2
    assert "exactly one .mcap" in capsys.readouterr().err


@pytest.mark.ros
def test_sigkilled_recorder_keeps_all_but_the_last_second(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """cipm_record SIGKILLed mid-stream: recovered bag holds every message up to 1 s before."""
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from cipm_msgs_py.qos import qos_for

    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    node = Node("recover_test_publisher", context=context)
    bag, ready = tmp_path / "bag", tmp_path / "ready"
    recorder = subprocess.Popen(
        [sys.executable, "-m", "cipm_tools.recorder", "-o", str(bag), "--ready-file", str(ready),
         "--no-sim-time", "--topics", TOPIC],
        env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    sent: list[float] = []  # wall time of each message k
    try:
        pub = node.create_publisher(JointState, TOPIC, qos_for(TOPIC))
        deadline = time.monotonic() + 30.0
        while not ready.exists() or pub.get_subscription_count() == 0:
            assert time.monotonic() < deadline, "recorder never subscribed"
            time.sleep(0.05)
        start = time.monotonic()
        k = 0
        while time.monotonic() - start < 3.0:
            msg = JointState()
            msg.header.stamp.sec = k
            msg.name = ["a"]
            msg.position = [float(k)]
            pub.publish(msg)
            sent.append(time.monotonic())
            k += 1
            time.sleep(0.002)
        killed_at = time.monotonic()
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=10)
    finally:
        if recorder.poll() is None:
            recorder.kill()
        node.destroy_node()
        rclpy.shutdown(context=context)
    assert recorder.returncode == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()
    recover = [sys.executable, "-m", "cipm_tools.bag_recover", str(bag)]
    assert subprocess.run(recover, check=False).returncode == 0
    with AnyReader([bag]) as reader:
        kept = [
            reader.deserialize(raw, c.msgtype).header.stamp.sec
            for c, _, raw in reader.messages()
        ]
    assert kept == list(range(len(kept))), "messages lost or reordered before the last flush"
    must_have = sum(1 for t in sent if t <= killed_at - 1.0)
    assert len(kept) >= must_have > 0
