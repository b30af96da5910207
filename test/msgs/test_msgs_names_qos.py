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


def test_readme_topic_table_has_every_topic_with_its_qos() -> None:
    """The README's topic table gives every topic's QoS as cipm_msgs_py.qos has it."""
    readme = CONTRACT.parents[1] / "README.md"
    rows = [
        [cell.strip() for cell in line.split("|")[1:-1]]
        for line in readme.read_text().splitlines()
        if line.startswith("| `/")
    ]
    table = {}
    for topic_cell, _type, _publisher, qos_text, _content in (r for r in rows if len(r) == 5):
        for topic in topic_cell.replace("`", "").split(", "):
            table[topic] = qos_text
    reliability = {ReliabilityPolicy.RELIABLE: "reliable", ReliabilityPolicy.BEST_EFFORT:
                   "best effort"}
    durability = {DurabilityPolicy.VOLATILE: "volatile",
                  DurabilityPolicy.TRANSIENT_LOCAL: "transient local"}
    for topic, profile in qos.TOPIC_QOS.items():
        expected = (
            f"{reliability[profile.reliability]}, {durability[profile.durability]},"
            f" {profile.depth}"
        )
        assert table.get(topic) == expected, topic
