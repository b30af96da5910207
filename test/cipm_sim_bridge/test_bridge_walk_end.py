"""sim_bridge_node says "walk over" only where the planner said its walk ends.

The bridge (mock backend: no physics) in one process with a peer that publishes a standing
chunk (a velocity-mode planner's: both feet down, the COM at rest) and joint commands that
cover it. The simulation reaching the end of that plan is the planner running late, not the
end of the walk, until /gait/walk_end says the walk ends there.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from cipm_core.gait import CipmParameters, GaitParameters, GaitPlanner
from cipm_msgs_py import names
from cipm_msgs_py.arrays import JointTrajectoryArrays, ReferenceChunk
from cipm_sim_bridge.backend import SimulationConfig
from cipm_sim_bridge.mock_backend import MockBackend

pytestmark = pytest.mark.ros

START = 1.0  # [s] the standing chunk's first sample (after the bridge's start-up clock)


def _mock(config: SimulationConfig) -> MockBackend:
    return MockBackend(config.dt)


class Harness:
    """The bridge and a peer that publishes the plan, its commands and the walk end."""

    def __init__(self, context: Any) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Header
        from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

        from cipm_msgs_py.qos import qos_for
        from cipm_sim_bridge.sim_bridge_node import SimBridgeNode

        self.node = SimBridgeNode(context=context, backend_factory=_mock)
        self.peer = rclpy.create_node("walk_end_peer", context=context)
        self.commands = self.peer.create_publisher(
            JointTrajectory, names.JOINT_COMMANDS_TOPIC, qos_for(names.JOINT_COMMANDS_TOPIC))
        self.references = self.peer.create_publisher(
            MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC,
            qos_for(names.GAIT_REFERENCE_TOPIC))
        self.walk_end = self.peer.create_publisher(
            Header, names.WALK_END_TOPIC, qos_for(names.WALK_END_TOPIC))
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        assert self.spin_until(lambda: self.commands.get_subscription_count() > 0)
        self._header = Header

    def spin_until(self, condition: Any, timeout: float = 20.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.0 if self.node.ready_to_step() else 0.01)
            self.node.advance()
            if condition():
                return True
        return False

    def send_standing_chunk(self) -> float:
        """A standing chunk and its commands (zero joint angles: the mock follows anything).

        Returns:
            The time of the chunk's last sample [s].
        """
        from cipm_msgs_py import convert

        planner = GaitPlanner(GaitParameters(), CipmParameters(), start_time=START,
                              continuous=True)
        chunk = planner.plan_next_chunk()
        reference = ReferenceChunk.from_walk_trajectory(chunk)
        assert reference.ends_at_rest
        self.references.publish(convert.reference_chunk_to_msg(reference))
        times = chunk.time - chunk.time[0]
        zeros = np.zeros((len(times), 12))
        self.commands.publish(convert.joint_trajectory_to_msg(
            JointTrajectoryArrays(float(chunk.time[0]), times, zeros, zeros)))
        return reference.end_time

    def status(self) -> str:
        return self.node.walk_status(time.monotonic())[1]

    def say_walk_ends(self, at: float) -> None:
        from cipm_msgs_py.convert import seconds_to_time_msg

        header = self._header()
        header.stamp = seconds_to_time_msg(at)
        self.walk_end.publish(header)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=0.0)
        self.peer.destroy_node()
        self.node.destroy_node()


@pytest.fixture
def harness(ros_context: Any) -> Iterator[Harness]:
    h = Harness(ros_context)
    yield h
    h.close()


def test_the_end_of_a_standing_plan_is_not_the_end_of_the_walk(harness: Harness) -> None:
    """At the end of a plan at rest with no walk end announced: not "walk over"."""
    end = harness.send_standing_chunk()
    assert harness.spin_until(lambda: harness.node.sim_time >= end - 1e-9)
    harness.spin_until(lambda: False, timeout=0.2)
    assert harness.node.sim_time == pytest.approx(end)
    assert not harness.status().startswith("walk over"), harness.status()


def test_the_end_the_planner_announced_is_walk_over(harness: Harness) -> None:
    """/gait/walk_end at the plan's end: the bridge says the walk is over, at that time."""
    end = harness.send_standing_chunk()
    assert harness.spin_until(lambda: harness.node.sim_time >= end - 1e-9)
    harness.say_walk_ends(end + 0.8)  # somewhere else: still not the end
    harness.spin_until(lambda: False, timeout=0.2)
    assert not harness.status().startswith("walk over")
    harness.say_walk_ends(end)
    assert harness.spin_until(lambda: harness.status().startswith("walk over"))
    assert f"at {end:.3f} s" in harness.status()
