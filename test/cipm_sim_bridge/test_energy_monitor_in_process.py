"""energy_monitor_node in this process: robot mass from the URDF, the pending batch.

The suite's isolated DDS domain (test/conftest.py: ros_context); a peer node in the same
context publishes /joint_states and both are spun by one executor.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from urdf_variants import modified_urdf

from cipm_core.energy import EnergyIntegrator, integrate_offline
from cipm_core.robot.description import default_robot_dimensions, load_robot_dimensions
from cipm_msgs_py import convert, names
from cipm_msgs_py.qos import qos_for
from cipm_sim_bridge.energy_monitor_node import EnergyMonitorNode

DT = 0.002


class Harness:
    """A monitor, a /joint_states publisher and one executor for both."""

    def __init__(self, context: Any, **parameters: Any) -> None:
        overrides = [Parameter("use_sim_time", value=False)]
        overrides += [Parameter(k, value=v) for k, v in parameters.items()]
        self.node = EnergyMonitorNode(context=context, parameter_overrides=overrides)
        import rclpy

        self.peer = rclpy.create_node("energy_monitor_test_peer", context=context)
        self.pub = self.peer.create_publisher(
            JointState, names.JOINT_STATES_TOPIC, qos_for(names.JOINT_STATES_TOPIC)
        )
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        self.spin_until(lambda: self.pub.get_subscription_count() > 0, "subscription")

    def spin_until(self, condition: Callable[[], bool], what: str, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out waiting for {what}")
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=0.0)
        self.node.destroy_node()
        self.peer.destroy_node()


@pytest.fixture
def make_harness(ros_context: Any) -> Iterator[Callable[..., Harness]]:
    made: list[Harness] = []

    def make(**parameters: Any) -> Harness:
        made.append(Harness(ros_context, **parameters))
        return made[-1]

    yield make
    for harness in made:
        harness.close()


def _record(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    return DT * np.arange(n), rng.normal(size=(n, 12)), rng.normal(size=(n, 12))


def _publish(h: Harness, times: np.ndarray, vel: np.ndarray, eff: np.ndarray) -> None:
    for k in range(times.shape[0]):
        h.pub.publish(convert.joint_state_to_msg(times[k], np.zeros(12), vel[k], eff[k]))


def test_robot_mass_is_the_urdfs_and_not_a_parameter(
    make_harness: Callable[..., Harness], tmp_path: Path
) -> None:
    """robot_mass (cost of transport) is the total mass of the URDF at urdf_path."""
    default = make_harness()
    assert default.node.energy_config.robot_mass == default_robot_dimensions().mass
    assert not default.node.has_parameter("robot_mass")
    assert default.node.describe_parameter("urdf_path").read_only
    urdf = modified_urdf(tmp_path)
    heavier = make_harness(urdf_path=str(urdf))
    mass = heavier.node.energy_config.robot_mass
    assert mass == load_robot_dimensions(urdf).mass
    assert mass == pytest.approx(default_robot_dimensions().mass + 1.0, abs=1e-12)
    assert heavier.node.summary()["energy_config"]["robot_mass"] == mass


def test_callback_only_queues_and_batch_equals_sample_by_sample(
    make_harness: Callable[..., Harness],
) -> None:
    """A long batch_wait: messages wait unintegrated; one batch gives the offline totals."""
    h = make_harness(batch_wait=1.0, publish_every=100_000, idle_publish_period=60.0)
    n = 200
    times, vel, eff = _record(n)
    _publish(h, times, vel, eff)
    h.spin_until(lambda: h.node.received == n, "every message")
    assert h.node.pending == n  # received, not integrated: the callback did no work
    totals = h.node.totals()  # integrates the pending batch first
    assert h.node.pending == 0
    offline = integrate_offline(times, vel, eff)
    assert totals.samples == n
    np.testing.assert_allclose(totals.per_joint, offline.per_joint, rtol=1e-12, atol=0.0)
    stepwise = EnergyIntegrator(h.node.energy_config, names.JOINT_NAMES)
    for k in range(n):
        stepwise.add_sample(times[k], vel[k], eff[k])
    np.testing.assert_allclose(totals.per_joint, stepwise.totals().per_joint, rtol=1e-12)


def test_batch_timer_integrates_without_any_reader(make_harness: Callable[..., Harness]) -> None:
    """The batch timer (batch_wait) integrates the pending messages on its own."""
    h = make_harness(batch_wait=0.02)
    times, vel, eff = _record(50)
    _publish(h, times, vel, eff)
    h.spin_until(lambda: h.node.received == 50, "every message")
    h.spin_until(lambda: h.node.pending == 0, "the batch timer")
    assert h.node.totals().samples == 50


def test_without_any_phase_the_first_samples_wait_once(
    make_harness: Callable[..., Harness],
) -> None:
    """No chunk and no phase message yet: samples wait reference_wait, then count unknown."""
    h = make_harness(batch_wait=0.0, reference_wait=0.3)
    times, vel, eff = _record(30)
    for k in range(30):
        h.pub.publish(convert.joint_state_to_msg(times[k], np.zeros(12), vel[k], eff[k]))
    h.spin_until(lambda: h.node.received == 30, "every message")
    assert h.node.pending == 30  # waiting: the planner may not be discovered yet
    h.spin_until(lambda: h.node.pending == 0, "the end of the wait")
    summary = h.node.summary()
    assert summary["samples"] == 30
    assert summary["phase_duration_s"]["unknown"] == pytest.approx(29 * DT)


def test_batch_wait_zero_integrates_on_arrival(make_harness: Callable[..., Harness]) -> None:
    """batch_wait = 0: nothing stays pending; bad messages are rejected alone.

    (reference_wait = 0: without a planner the first samples would otherwise wait for a
    phase, see test_energy_monitor_node.py.)
    """
    h = make_harness(batch_wait=0.0, reference_wait=0.0)
    times, vel, eff = _record(30)
    for k in range(30):
        msg = convert.joint_state_to_msg(times[k], np.zeros(12), vel[k], eff[k])
        if k == 7:
            msg.effort[2] = float("nan")
        h.pub.publish(msg)
    h.spin_until(lambda: h.node.received == 30, "every message")
    assert h.node.pending == 0
    summary = h.node.summary()
    assert summary["samples"] == 29
    assert summary["rejected_messages"][names.JOINT_STATES_TOPIC] == 1


def test_reset_integrates_what_arrived_before_it(make_harness: Callable[..., Harness]) -> None:
    """Pending samples received before a reset count in the totals the reset reports."""
    from std_srvs.srv import Trigger

    h = make_harness(batch_wait=1.0)
    times, vel, eff = _record(40)
    _publish(h, times, vel, eff)
    h.spin_until(lambda: h.node.received == 40, "every message")
    assert h.node.pending == 40
    client = h.peer.create_client(Trigger, names.ENERGY_RESET_SERVICE)
    h.spin_until(client.service_is_ready, "the reset service")
    future = client.call_async(Trigger.Request())
    h.spin_until(future.done, "the reset response")
    response = future.result()
    assert response is not None
    assert response.success and "after 40 samples" in response.message
    assert h.node.totals().samples == 0
