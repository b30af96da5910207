"""The tf2_msgs of the environment (vendored build, third_party/tf2_msgs) is Jazzy's TFMessage.

A publisher and a subscriber in different processes exchange it over Fast DDS, and the graph
shows the type name and type hash that RViz, Foxglove and tf2_ros of a Jazzy install use.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from geometry_msgs.msg import TransformStamped
from ros_harness import Probe, python_node
from tf2_msgs.msg import TFMessage

from cipm_tools.runner import ProcessGroup

PEER = Path(__file__).resolve().parent / "tf_echo_peer.py"
# The type hash of tf2_msgs/msg/TFMessage in ROS 2 Jazzy (its TFMessage.json).
JAZZY_TF_MESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"


def _hash_text(type_hash: object) -> str:
    return f"RIHS{type_hash.version:02d}_{bytes(type_hash.value).hex()}"  # type: ignore[attr-defined]


def test_tf_message_from_another_process_arrives(probe: Probe, nodes: ProcessGroup) -> None:
    """A TFMessage published by a child process is received here, with the Jazzy type hash."""
    nodes.start(python_node("tf_publisher", PEER, "publish"))
    received = probe.collect(TFMessage, "/tf_test", 10)
    probe.spin_until(lambda: bool(received), 30.0, "a TFMessage from the child process")
    [(parent0, child0, x0), (parent1, child1, x1)] = [
        (t.header.frame_id, t.child_frame_id, t.transform.translation.x)
        for t in received[0].transforms
    ]
    assert (parent0, child0, x0, parent1, child1, x1) == (
        "odom", "base_link", 1.5, "base_link", "torso", 0.25
    )
    [info] = probe.node.get_publishers_info_by_topic("/tf_test")
    assert info.topic_type == "tf2_msgs/msg/TFMessage"
    assert _hash_text(info.topic_type_hash) == JAZZY_TF_MESSAGE_HASH


def test_tf_message_published_here_reaches_another_process(
    probe: Probe, ros_env: dict[str, str]
) -> None:
    """The other direction: a child process echoes the first TFMessage it receives."""
    echo = subprocess.Popen(
        [sys.executable, str(PEER), "echo"], env=ros_env, stdout=subprocess.PIPE, text=True
    )
    try:
        pub = probe.node.create_publisher(TFMessage, "/tf_test", 10)
        probe.spin_until(lambda: pub.get_subscription_count() > 0, 30.0, "the echo subscriber")
        msg = TFMessage(transforms=[TransformStamped(child_frame_id="l_sole")])
        msg.transforms[0].header.frame_id = "l_foot"
        msg.transforms[0].transform.translation.x = -0.5
        probe.spin_until(
            lambda: pub.publish(msg) is None and echo.poll() is not None, 30.0, "the echo"
        )
        out, _ = echo.communicate(timeout=10.0)
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
    assert echo.returncode == 0
    assert json.loads(out.strip().splitlines()[-1]) == [["l_foot", "l_sole", -0.5]]
