"""Names and QoS tables of cipm_msgs_py agree with docs/contract.md and with each other."""

from __future__ import annotations

from pathlib import Path

import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from cipm_msgs_py import names, qos

CONTRACT = Path(__file__).resolve().parents[2] / "docs" / "contract.md"


def test_every_topic_has_a_qos_profile() -> None:
    """The type tables and the QoS table cover the same topics."""
    assert set(names.TOPIC_TYPES) | set(names.OPTIONAL_TOPIC_TYPES) == set(qos.TOPIC_QOS)
    assert not set(names.TOPIC_TYPES) & set(names.OPTIONAL_TOPIC_TYPES)


def test_topics_match_the_contract_table() -> None:
    """Every topic row of docs/contract.md is in (OPTIONAL_)TOPIC_TYPES with the same type."""
    lines = CONTRACT.read_text().splitlines()
    rows = [line.split("|") for line in lines if line.startswith("| `/")]
    documented = {}
    for row in rows:
        topic, msg_type = row[1].strip(" `"), row[2].strip()
        if "(service)" in msg_type:
            assert names.SERVICE_TYPES[topic] == msg_type.split()[0].replace("/", "/srv/")
        else:
            documented[topic] = msg_type.replace("/", "/msg/")
    assert documented == {**names.TOPIC_TYPES, **names.OPTIONAL_TOPIC_TYPES}


def test_joint_names_match_the_contract() -> None:
    """JOINT_NAMES is the contract's order of 12 joints."""
    text = CONTRACT.read_text()
    block = text.split("## Joint names")[1].split("`")[1]
    assert tuple(n.strip() for n in block.replace("\n", " ").split(",")) == names.JOINT_NAMES
    assert names.NUM_JOINTS == 12


def test_joint_states_qos_is_reliable_and_deep() -> None:
    """/joint_states must not drop samples: reliable, >= 5 s of 2 ms samples queued."""
    profile = qos.qos_for(names.JOINT_STATES_TOPIC)
    assert profile.reliability == ReliabilityPolicy.RELIABLE
    assert profile.depth * 0.002 >= 5.0


def test_robot_description_is_latched() -> None:
    """/robot_description is transient local, as robot_state_publisher expects."""
    assert qos.qos_for(names.ROBOT_DESCRIPTION_TOPIC).durability == (
        DurabilityPolicy.TRANSIENT_LOCAL
    )


def test_unknown_topic_raises() -> None:
    """Asking the QoS of a topic that is not ours raises KeyError naming the known ones."""
    with pytest.raises(KeyError, match="not a cipm topic"):
        qos.qos_for("/not_a_cipm_topic")


def test_tf_qos_is_tf2_ros_broadcasters() -> None:
    """/tf: reliable, volatile, depth 100; /tf_static: reliable, transient local, depth 1."""
    tf = qos.qos_for(names.TF_TOPIC)
    assert (tf.reliability, tf.durability, tf.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, 100
    )
    static = qos.qos_for(names.TF_STATIC_TOPIC)
    assert (static.reliability, static.durability, static.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1
    )


README = CONTRACT.parents[1] / "README.md"


def test_readme_qos_column_is_the_profiles() -> None:
    """The README topic table's QoS column (R/BE, V/TL, depth) is what qos.py publishes with."""
    from rclpy.qos import HistoryPolicy

    rows = [
        [cell.strip() for cell in line.split("|")]
        for line in README.read_text().splitlines()
        if line.startswith("| `/") and "(service)" not in line
    ]
    seen = set()
    for row in rows:
        qos_cell = row[4].split(" (")[0].split()
        reliability = {"R": ReliabilityPolicy.RELIABLE, "BE": ReliabilityPolicy.BEST_EFFORT}
        durability = {"V": DurabilityPolicy.VOLATILE, "TL": DurabilityPolicy.TRANSIENT_LOCAL}
        for topic in (t.strip(" `") for t in row[1].split(",")):
            profile = qos.qos_for(topic)
            assert profile.reliability == reliability[qos_cell[0]], topic
            assert profile.durability == durability[qos_cell[1]], topic
            assert profile.history == HistoryPolicy.KEEP_LAST and profile.depth == int(
                qos_cell[2]
            ), topic
            seen.add(topic)
    assert seen == set(qos.TOPIC_QOS)


def test_every_latched_input_has_a_keep_all_or_latched_reader() -> None:
    """Chunk topics are read keep-all; reader profiles never ask more durability than sent."""
    from rclpy.qos import HistoryPolicy

    for topic in (names.GAIT_REFERENCE_TOPIC, names.JOINT_COMMANDS_TOPIC):
        reader = qos.reader_qos_for(topic)
        assert reader.history == HistoryPolicy.KEEP_ALL
        assert reader.durability == qos.qos_for(topic).durability
    assert qos.reader_qos_for(names.CLOCK_TOPIC) == qos.qos_for(names.CLOCK_TOPIC)
