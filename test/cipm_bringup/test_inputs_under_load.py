"""Every input topic takes rclpy's default QoS; a flood of bad messages changes nothing.

* A publisher with rclpy's default profile (reliable, volatile, keep last 10: what
  ``ros2 topic pub`` uses) matches every node subscribing to each input topic, and a reference
  chunk published that way drives the IK node, the bridge and the energy monitor.
* A lockstep walk under a 1 kHz flood of malformed ``/joint_commands`` and ``/gait/reference``
  (from a default-QoS and a latched publisher each) gives the same energy totals, to 1e-9, as
  the same walk undisturbed (the suite's shared ``lockstep_walk``, test/helpers/ros_harness.py):
  the bridge drains its queues every wake-up and bad messages never push good chunks out.
"""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from ros_harness import CONFIG_DIR, run_lockstep_walk

from cipm_core.energy import MEASURES
from cipm_core.gait import POINT_MASS_ONLY
from cipm_msgs_py import names
from cipm_msgs_py.qos import qos_for
from cipm_tools.clock import ClockFollower
from cipm_tools.runner import ProcessGroup, walk_specs

pytestmark = pytest.mark.slow

FLOOD = 6000  # malformed messages, both topics together: 3 s at 1 kHz each

# (topic, nodes that subscribe to it)
INPUTS = {
    names.CMD_VEL_TOPIC: [names.PLANNER_NODE],
    names.GAIT_REFERENCE_TOPIC: [
        names.IK_NODE, names.SIM_BRIDGE_NODE, names.ENERGY_MONITOR_NODE,
    ],
    names.JOINT_COMMANDS_TOPIC: [names.SIM_BRIDGE_NODE],
    names.ENERGY_TOTALS_TOPIC: [names.SIM_BRIDGE_NODE],
    names.JOINT_STATES_TOPIC: [names.ENERGY_MONITOR_NODE],
    names.ODOM_TOPIC: [names.ENERGY_MONITOR_NODE],
    names.SUPPORT_PHASE_TOPIC: [names.ENERGY_MONITOR_NODE],
}


def _types() -> dict[str, Any]:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import UInt8
    from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

    return {
        names.CMD_VEL_TOPIC: Twist,
        names.GAIT_REFERENCE_TOPIC: MultiDOFJointTrajectory,
        names.JOINT_COMMANDS_TOPIC: JointTrajectory,
        names.ENERGY_TOTALS_TOPIC: DiagnosticArray,
        names.JOINT_STATES_TOPIC: JointState,
        names.ODOM_TOPIC: Odometry,
        names.SUPPORT_PHASE_TOPIC: UInt8,
    }


def _wait(clock: ClockFollower, condition: Any, what: str, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        clock.spin(0.05)


def test_default_qos_publishers_reach_every_input_topic(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """Matched by every subscribing node; a default-QoS reference chunk walks the pipeline."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile

    from cipm_core.gait.online import OnlineWalk
    from cipm_core.gait.parameters import CipmParameters, GaitParameters
    from cipm_core.robot.description import default_robot_dimensions
    from cipm_msgs_py import convert
    from cipm_msgs_py.arrays import ReferenceChunk

    # The planner is there for /cmd_vel but does not start walking: this test plans.
    specs = {s.name: s for s in walk_specs(
        "cipm", "slow", CONFIG_DIR, steps=4,
        extra_parameters={names.PLANNER_NODE: {"start_delay": 55.0}},
    )}
    group = ProcessGroup(ros_env, tmp_path / "logs")
    clock = ClockFollower(ros_env, "input_qos_test")
    totals: list[Any] = []
    clock.node.create_subscription(
        DiagnosticArray, names.ENERGY_TOTALS_TOPIC, totals.append,
        qos_for(names.ENERGY_TOTALS_TOPIC),
    )
    types = _types()
    default = QoSProfile(depth=10)  # rclpy's default profile
    publishers = {t: clock.node.create_publisher(types[t], t, default) for t in INPUTS}
    try:
        for name in (names.SIM_BRIDGE_NODE, names.IK_NODE, names.ENERGY_MONITOR_NODE,
                     names.PLANNER_NODE):
            group.start(specs[name])
        _wait(clock, lambda: all(
            publishers[t].get_subscription_count() >= len(n) for t, n in INPUTS.items()
        ), "every input topic to match a default-QoS publisher")
        for topic, subscribers in INPUTS.items():
            assert publishers[topic].get_subscription_count() == len(subscribers), topic
        _wait(clock, lambda: clock.latest_time >= 0.0, "the bridge's start-up clock")
        # One reference chunk, sent with the default profile, starts the IK -> bridge ->
        # monitor chain (the first step, after a start that leaves 1 s for the match).
        gait = GaitParameters.for_robot(default_robot_dimensions())
        start = clock.latest_time + 1.0
        walk = OnlineWalk(gait, CipmParameters(), start, steps_ahead=1,
                          feasibility=POINT_MASS_ONLY)
        [chunk, *_] = walk.advance(start)
        reference = ReferenceChunk.from_walk_trajectory(chunk)
        publishers[names.GAIT_REFERENCE_TOPIC].publish(convert.reference_chunk_to_msg(reference))
        end = reference.end_time
        _wait(clock, lambda: clock.latest_time >= end - 0.01, f"the bridge to step to {end} s")

        def integrated() -> float:
            if not totals:
                return 0.0
            values = {v.key: v.value for v in totals[-1].status[0].values}
            return float(values.get("samples", "0"))

        _wait(clock, lambda: integrated() > 100, "the monitor to integrate the joint states")
    finally:
        group.stop()
        clock.close()
    for name in INPUTS[names.GAIT_REFERENCE_TOPIC]:  # the twin's expected event is no warning
        log = (tmp_path / "logs" / f"{name}.log").read_text()
        assert "offering incompatible QoS" not in log, name


class _Flood:
    """Malformed chunks on /joint_commands and /gait/reference at ``rate`` each, in a thread.

    The flood starts when the sim clock passes ``start`` and ends once it has sent ``count``
    messages (both topics together; ``count / (2 rate)`` wall seconds on a machine that keeps
    up with the rate, longer on a loaded one: a count, not a duration, so that the flood is as
    large however slowly the machine runs).
    """

    def __init__(
        self, env: dict[str, str], start: float, count: int, rate: float = 1000.0
    ) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.qos import QoSProfile
        from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]))
        self.node = rclpy.create_node("flood", context=self.context)
        self.period = 1.0 / rate
        self.start, self.count = start, count
        self.sent = 0
        self.started_at = math.nan  # sim time when the flood began [s]
        self._sim_time = math.nan
        from rosgraph_msgs.msg import Clock

        self.node.create_subscription(
            Clock, names.CLOCK_TOPIC, self._on_clock, qos_for(names.CLOCK_TOPIC)
        )
        self._stop = threading.Event()
        default = QoSProfile(depth=10)
        self._publishers = [
            (self.node.create_publisher(JointTrajectory, t, q), self._bad_commands)
            for t, q in ((names.JOINT_COMMANDS_TOPIC, default),
                         (names.JOINT_COMMANDS_TOPIC, qos_for(names.JOINT_COMMANDS_TOPIC)))
        ] + [
            (self.node.create_publisher(MultiDOFJointTrajectory, t, q), self._bad_reference)
            for t, q in ((names.GAIT_REFERENCE_TOPIC, default),
                         (names.GAIT_REFERENCE_TOPIC, qos_for(names.GAIT_REFERENCE_TOPIC)))
        ]
        self._thread = threading.Thread(target=self._run, daemon=True)

    @staticmethod
    def _bad_commands(k: int) -> Any:
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

        msg = JointTrajectory()
        msg.header.stamp.sec = 1000 + k % 7
        if k % 3 == 0:
            msg.joint_names = ["not_a_joint"] * len(names.JOINT_NAMES)
        else:
            msg.joint_names = list(names.JOINT_NAMES)
        for j in range(3):
            point = JointTrajectoryPoint()
            point.positions = [math.nan if k % 3 == 1 else 0.1] * len(names.JOINT_NAMES)
            if k % 3 == 2:
                point.positions = [0.0] * (len(names.JOINT_NAMES) - 1)  # wrong count
            point.time_from_start.nanosec = 2_000_000 * j
            msg.points.append(point)
        return msg

    @staticmethod
    def _bad_reference(k: int) -> Any:
        from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

        msg = MultiDOFJointTrajectory()
        msg.header.stamp.sec = 1000 + k % 7
        msg.joint_names = ["com", "left_foot"] if k % 2 else ["a", "b", "c", "d"]
        msg.points.append(MultiDOFJointTrajectoryPoint())
        return msg

    def _on_clock(self, msg: Any) -> None:
        self._sim_time = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def _run(self) -> None:
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self.node)
        while not self._stop.is_set() and not self._sim_time >= self.start:
            executor.spin_once(timeout_sec=0.01)
        self.started_at = self._sim_time
        executor.remove_node(self.node)
        k = 0
        next_time = time.monotonic()
        while not self._stop.is_set() and self.sent < self.count:
            for publisher, make in self._publishers[k % 2::2]:
                publisher.publish(make(k))
                self.sent += 1
            k += 1
            next_time += self.period
            delay = next_time - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    def __enter__(self) -> _Flood:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.node.destroy_node()
        import rclpy

        rclpy.try_shutdown(context=self.context)


@contextlib.contextmanager
def _busy_cores(count: int) -> Iterator[None]:
    """``count`` processes that each keep a core busy, for as long as the context lasts.

    At the lowest priority (nice 19): the cores are busy whenever the walk leaves them a
    moment, and the suite's other worker, whose tests have their own time limits, keeps its
    share.
    """
    busy = [subprocess.Popen([sys.executable, "-c", "import os; os.nice(19)\nwhile True: pass"])
            for _ in range(count)]
    try:
        yield
    finally:
        for process in busy:
            process.kill()
            process.wait()


def test_a_flood_of_bad_chunks_leaves_a_lockstep_walk_unchanged(
    ros_env: dict[str, str], tmp_path: Path, lockstep_walk: dict[str, Any]
) -> None:
    """6000 malformed commands and references from 1 s on (1 kHz per topic): totals to 1e-9.

    Both cores are kept busy meanwhile (two more processes at nice 19, beside the suite's other
    worker), and the runner's freeze detection is its default (3 s without progress in sim
    time): it must not fire. The
    undisturbed walk is the suite's shared lockstep walk (same configuration).
    """
    quiet = lockstep_walk
    with _busy_cores(os.cpu_count() or 2), _Flood(ros_env, start=1.0, count=FLOOD) as flood:
        flooded = run_lockstep_walk(ros_env, tmp_path / "flooded")
    # Mid-walk (the walk ends at about 4.9 s of sim time). The flood's node sees its first
    # /clock only once DDS has matched it with the bridge: on a loaded machine (CI) that
    # came at 2.85 s once; the flood then still covers the walk's last two seconds.
    assert flood.started_at < 3.5
    assert flood.sent == FLOOD  # all of it while the walk ran: 3 s at 1 kHz on each topic
    for data in (quiet, flooded):
        assert (data["gaps"], data["duplicates"], data["out_of_order"]) == (0, 0, 0)
    assert flooded["samples"] == quiet["samples"] > 1000
    for measure in MEASURES:
        assert flooded["total"][measure] == pytest.approx(quiet["total"][measure], rel=1e-9)
        np.testing.assert_allclose(
            list(flooded["per_joint"][measure].values()),
            list(quiet["per_joint"][measure].values()), rtol=1e-9, atol=1e-12,
        )
    assert flooded["distance_m"] == pytest.approx(quiet["distance_m"], rel=1e-9)
    bridge_log = (tmp_path / "flooded" / "logs" / f"{names.SIM_BRIDGE_NODE}.log").read_text()
    assert "rejected /joint_commands message" in bridge_log  # the flood did arrive
