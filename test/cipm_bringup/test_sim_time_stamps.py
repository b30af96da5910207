"""Every stamp on every topic of a walk is sim time, also after the walk, while the robot stands.

The five nodes (with /tf, the closed loop on so that /gait/feedback_stamp exists too) walk four
steps; an rclpy node subscribes to every topic of the contract (volatile and latched, with
their QoS), walks each message's fields and collects every builtin_interfaces/Time in it. Sim
time in this walk stays below a minute; a wall-clock stamp (about 1.8e9 s) would be far above.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import pytest
from ros_harness import CONFIG_DIR

from cipm_msgs_py import names
from cipm_msgs_py.qos import qos_for
from cipm_tools.clock import ClockFollower
from cipm_tools.runner import ProcessGroup, walk_specs

pytestmark = pytest.mark.slow

NO_STAMP = {"std_msgs/msg/String", "std_msgs/msg/UInt8", "geometry_msgs/msg/Twist"}
# Published only when something goes wrong (a chunk the IK cannot follow): none in this walk.
ON_EVENT = {names.REFERENCE_REJECTIONS_TOPIC}


def _message_type(name: str) -> Any:
    """``pkg/msg/Type`` -> the message class."""
    import importlib

    package, _, type_name = name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), type_name)


def _stamps(msg: Any, found: list[float]) -> None:
    """Every builtin_interfaces/Time in a message, recursively [s]."""
    from builtin_interfaces.msg import Time

    if isinstance(msg, Time):
        found.append(msg.sec + 1e-9 * msg.nanosec)
        return
    for field in getattr(msg, "get_fields_and_field_types", dict)():
        value = getattr(msg, field)
        if isinstance(value, (list, tuple)):
            for item in value:
                if hasattr(item, "get_fields_and_field_types"):
                    _stamps(item, found)
        elif hasattr(value, "get_fields_and_field_types"):
            _stamps(value, found)


def test_every_stamp_on_every_topic_is_sim_time(ros_env: dict[str, str], tmp_path: Path) -> None:
    topics = {**names.TOPIC_TYPES, **names.OPTIONAL_TOPIC_TYPES}
    specs = walk_specs(
        "cipm", "fast", CONFIG_DIR, steps=4, tf=True, exit_after_walk=False,
        extra_parameters={names.PLANNER_NODE: {"feedback.enabled": "true"}},
    )
    clock = ClockFollower(ros_env, "stamp_probe")
    stamps: dict[str, list[float]] = {topic: [] for topic in topics}
    walk_over = []

    def collect(topic: str) -> Any:
        def callback(msg: Any) -> None:
            _stamps(msg, stamps[topic])
            if topic == names.DIAGNOSTICS_TOPIC and any(
                s.message.startswith("walk over") for s in msg.status
            ):
                walk_over.append(time.monotonic())
        return callback

    for topic, type_name in topics.items():
        if type_name not in NO_STAMP:
            clock.node.create_subscription(
                _message_type(type_name), topic, collect(topic), qos_for(topic)
            )
    group = ProcessGroup(ros_env, tmp_path / "logs")
    try:
        for spec in specs:
            group.start(spec)
        deadline = time.monotonic() + 240.0
        while not walk_over or time.monotonic() < walk_over[0] + 3.0:  # 3 s of standing
            assert time.monotonic() < deadline, "the walk did not end within 240 s"
            assert not group.exited(), group.exited()
            clock.spin(0.1)
        latest = clock.latest_time
    finally:
        codes = group.stop()
        clock.close()
    assert all(code == 0 for code in codes.values()), codes
    assert latest > 5.0  # sim time went on after the walk's end (3.68 s)
    silent = [t for t, type_name in topics.items()
              if type_name not in NO_STAMP and t not in ON_EVENT and not stamps[t]]
    assert not silent, f"no message on {silent}"
    for topic, values in stamps.items():
        if not values:
            continue
        assert all(math.isfinite(v) and 0.0 <= v <= latest + 5.0 for v in values), (
            topic, min(values), max(values), latest,
        )
