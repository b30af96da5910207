"""energy_monitor_node: integrates every /joint_states sample into energy totals.

Subscribes:
    ``/joint_states`` (sensor_msgs/JointState, reliable, 5000 deep: no sample is lost),
    ``/odom`` (nav_msgs/Odometry: the base position, for the distance walked),
    ``/gait/reference`` (trajectory_msgs/MultiDOFJointTrajectory, transient local) and
    ``/gait/support_phase`` (std_msgs/UInt8, latched): the phase split.
Publishes:
    ``/energy/totals`` (diagnostic_msgs/DiagnosticArray): running totals per joint, per phase
    and in total, with the sample, gap, duplicate, out-of-order and rejected-message counts;
    every ``publish_every`` samples, and once more within ``idle_publish_period`` wall seconds
    of the last sample so the final totals are always on the wire.
Services:
    ``/energy/reset`` (std_srvs/Trigger): zero the totals.

The integration itself is :mod:`cipm_core.energy` (see there for the rule and how gaps,
duplicates and out-of-order stamps are handled). The support phase of a sample is looked up
by its stamp in the planned feet of the /gait/reference chunks (published ahead of time; a
foot off the ground or moving swings: the same rule and code as the simulator's stabiliser,
:func:`cipm_core.gait.trajectory.support_phase_of_feet`), so the split is exact and the same in
every run. A sample no chunk covers takes the last /gait/support_phase message received (the
planner's phase, on change, so exact only up to the delivery latency), and is ``unknown``
before any.

Shutdown: on SIGINT or SIGTERM the node first handles the samples DDS has already delivered
(until none arrived for ``drain_quiet_time`` wall seconds, at most ``drain_timeout``), then
writes the JSON summary to ``summary_path`` (if not empty) and exits 0.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cipm_core.energy import (
    MEASURE_UNITS,
    MEASURES,
    PHASE_BUCKETS,
    PHASE_UNKNOWN,
    EnergyConfig,
    EnergyIntegrator,
    EnergyTotals,
)
from cipm_core.errors import MessageError, ParameterError
from cipm_core.gait.trajectory import SupportPhaseTimeline
from cipm_msgs_py import convert, fastcdr, names
from cipm_msgs_py.node_main import run_node
from cipm_msgs_py.params import declare_parameters_from_dataclass
from cipm_msgs_py.qos import qos_for

HARDWARE_ID = "cipm_biped"
_VALID_PHASES = (0, 1, 2)
# Joint-state messages taken from the subscription queue per executor wake-up, beyond the one
# the executor delivered: bounds the time one callback blocks the other subscriptions.
_MAX_DRAIN = 500


@dataclass(frozen=True)
class MonitorSettings:
    """Behaviour of the energy monitor node (the energy model is :class:`EnergyConfig`).

    Attributes:
        summary_path: File the JSON summary is written to at shutdown; empty for none.
        publish_every: Publish the totals after this many accepted samples [-], >= 1.
        idle_publish_period: Wall-clock period of the check that publishes the totals when
            samples arrived since the last publication [s], > 0.
        drain_quiet_time: At shutdown, stop draining once no sample arrived for this long
            (wall clock) [s], > 0.
        drain_timeout: At shutdown, drain for at most this long (wall clock) [s], > 0.
        batch_wait: After a wake-up that emptied the /joint_states queue, wait this long
            (wall clock) so the next wake-up takes a batch [s], >= 0; 0 disables. Executor
            wake-ups, not samples, dominate the node's CPU; the totals do not depend on it.
    """

    summary_path: str = ""
    publish_every: int = 50  # [samples] 10 Hz at the 2 ms physics step
    idle_publish_period: float = 0.5  # [s] wall clock
    drain_quiet_time: float = 0.3  # [s] wall clock
    drain_timeout: float = 3.0  # [s] wall clock
    batch_wait: float = 0.01  # [s] wall clock, ~15 samples at 1500 steps/s

    def __post_init__(self) -> None:
        if self.publish_every < 1:
            raise ParameterError(f"publish_every = {self.publish_every}; it must be >= 1")
        for name in ("idle_publish_period", "drain_quiet_time", "drain_timeout"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ParameterError(f"{name} = {value} s; it must be finite and > 0")
        if not math.isfinite(self.batch_wait) or self.batch_wait < 0.0:
            raise ParameterError(f"batch_wait = {self.batch_wait} s; it must be finite and >= 0")


ENERGY_RANGES = {
    "joint_count": (names.NUM_JOINTS, names.NUM_JOINTS),
    "expected_dt": (1e-4, 0.1),
    "gap_tolerance": (0.0, 100.0),
    "robot_mass": (0.1, 500.0),
    "gravity": (0.1, 30.0),
    "motor.resistance": (1e-3, 1000.0),
    "motor.torque_constant": (1e-6, 10.0),
    "motor.gear_ratio": (1.0, 10000.0),
}
MONITOR_RANGES = {
    "publish_every": (1, 100_000),
    "idle_publish_period": (0.01, 60.0),
    "drain_quiet_time": (0.01, 60.0),
    "drain_timeout": (0.01, 600.0),
    "batch_wait": (0.0, 1.0),
}


def _fmt(value: float) -> str:
    """Readable and round-trippable enough for ``ros2 topic echo`` (the JSON has full floats)."""
    return f"{value:.9g}"


def totals_to_diagnostics(
    totals: EnergyTotals, rejected: dict[str, int], stamp_time: float
) -> Any:
    """Build the /energy/totals DiagnosticArray.

    Statuses: ``energy/total`` (every measure summed over joints, counts, distance, cost of
    transport), one ``energy/phase/<bucket>`` per phase bucket and one ``energy/joint/<name>``
    per joint. Level WARN when samples were skipped, lost or rejected, else OK.

    Args:
        totals: The snapshot.
        rejected: Rejected-message counts per topic.
        stamp_time: Header stamp [s] (the last sample's time).

    Returns:
        The diagnostic_msgs/DiagnosticArray.
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    anomalies = totals.gaps + totals.duplicates + totals.out_of_order + sum(rejected.values())
    level = DiagnosticStatus.WARN if anomalies else DiagnosticStatus.OK
    array = DiagnosticArray()
    array.header.stamp = convert.seconds_to_time_msg(max(stamp_time, 0.0))
    counts = (
        f"{totals.samples} samples over {totals.duration:.3f} s; gaps {totals.gaps},"
        f" duplicates {totals.duplicates}, out of order {totals.out_of_order},"
        f" rejected {sum(rejected.values())}"
    )
    values = [
        KeyValue(key=f"{m} [{MEASURE_UNITS[m]}]", value=_fmt(totals.total(m))) for m in MEASURES
    ]
    values += [
        KeyValue(key="samples", value=str(totals.samples)),
        KeyValue(key="duration [s]", value=_fmt(totals.duration)),
        KeyValue(key="first_time [s]", value=_fmt(totals.first_time)),
        KeyValue(key="last_time [s]", value=_fmt(totals.last_time)),
        KeyValue(key="gaps", value=str(totals.gaps)),
        KeyValue(key="gap_time [s]", value=_fmt(totals.gap_time)),
        KeyValue(key="duplicates", value=str(totals.duplicates)),
        KeyValue(key="out_of_order", value=str(totals.out_of_order)),
        KeyValue(key="distance [m]", value=_fmt(totals.distance)),
    ]
    values += [KeyValue(key=f"rejected {topic}", value=str(n)) for topic, n in rejected.items()]
    values += [
        KeyValue(key=f"cost_of_transport {m}", value=_fmt(totals.cost_of_transport(m)))
        for m in MEASURES
        if MEASURE_UNITS[m] == "J"
    ]
    array.status.append(
        DiagnosticStatus(
            level=level, name="energy/total", message=counts, hardware_id=HARDWARE_ID,
            values=values,
        )
    )
    for k, bucket in enumerate(PHASE_BUCKETS):
        phase_values = [KeyValue(key="duration [s]", value=_fmt(totals.phase_duration[k]))]
        phase_values += [
            KeyValue(key=f"{m} [{MEASURE_UNITS[m]}]", value=_fmt(totals.total(m, bucket)))
            for m in MEASURES
        ]
        array.status.append(
            DiagnosticStatus(
                level=DiagnosticStatus.OK, name=f"energy/phase/{bucket}",
                message=f"{bucket} support", hardware_id=HARDWARE_ID, values=phase_values,
            )
        )
    per_joint = totals.per_joint
    for j, joint in enumerate(totals.joint_names):
        array.status.append(
            DiagnosticStatus(
                level=DiagnosticStatus.OK, name=f"energy/joint/{joint}", message=joint,
                hardware_id=HARDWARE_ID,
                values=[
                    KeyValue(key=f"{m} [{MEASURE_UNITS[m]}]", value=_fmt(per_joint[i, j]))
                    for i, m in enumerate(MEASURES)
                ],
            )
        )
    return array


def _make_node_class() -> type:
    """Define the node class (deferred so that importing this module needs no rclpy)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import UInt8
    from std_srvs.srv import Trigger
    from trajectory_msgs.msg import MultiDOFJointTrajectory


    class EnergyMonitorNode(Node):
        """Energy monitor: a thin wrapper of :class:`EnergyIntegrator`."""

        def __init__(self, **kwargs: Any) -> None:
            super().__init__(names.ENERGY_MONITOR_NODE, **kwargs)
            self._energy_params = declare_parameters_from_dataclass(
                self, "", EnergyConfig(joint_count=names.NUM_JOINTS), ranges=ENERGY_RANGES,
                read_only=("joint_count",), on_change=self._on_energy_config,
            )
            self._settings = declare_parameters_from_dataclass(
                self, "", MonitorSettings(), ranges=MONITOR_RANGES
            )
            self._integrator = EnergyIntegrator(self._energy_params.value, names.JOINT_NAMES)
            self._phase = PHASE_UNKNOWN
            self._planned_phases = SupportPhaseTimeline()
            self._planned_from = math.inf  # [s] first time the reference chunks cover
            self._rejected = {
                names.JOINT_STATES_TOPIC: 0,
                names.ODOM_TOPIC: 0,
                names.SUPPORT_PHASE_TOPIC: 0,
                names.GAIT_REFERENCE_TOPIC: 0,
            }
            self._unpublished = 0
            self._last_sample_wall = time.monotonic()
            self._received = 0
            self._pub = self.create_publisher(
                DiagnosticArray, names.ENERGY_TOTALS_TOPIC, qos_for(names.ENERGY_TOTALS_TOPIC)
            )
            self._joint_state_subscription = self.create_subscription(
                JointState, names.JOINT_STATES_TOPIC, self._on_joint_state,
                qos_for(names.JOINT_STATES_TOPIC),
            )
            self._odom_subscription = self.create_subscription(
                Odometry, names.ODOM_TOPIC, self._on_odom, qos_for(names.ODOM_TOPIC)
            )
            self.create_subscription(
                UInt8, names.SUPPORT_PHASE_TOPIC, self._on_phase,
                qos_for(names.SUPPORT_PHASE_TOPIC),
            )
            self.create_subscription(
                MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC, self._on_reference,
                qos_for(names.GAIT_REFERENCE_TOPIC),
                raw=True,  # serialized bytes, read with numpy (fastcdr)
            )
            self.create_service(Trigger, names.ENERGY_RESET_SERVICE, self._on_reset)
            self._idle_timer = self.create_timer(
                self._settings.value.idle_publish_period, self._on_idle_timer,
                clock=Clock(clock_type=ClockType.STEADY_TIME),
            )

        @property
        def received(self) -> int:
            """Joint-state messages received so far (accepted, skipped or rejected)."""
            return self._received

        @property
        def settings(self) -> MonitorSettings:
            """Current node settings."""
            return self._settings.value

        def _on_energy_config(self, config: EnergyConfig) -> None:
            self._integrator.reconfigure(config)

        def _reject(self, topic: str, error: MessageError) -> None:
            self._rejected[topic] += 1
            self.get_logger().warning(
                f"rejected {topic} message #{self._rejected[topic]}: {error}",
                throttle_duration_sec=1.0,
            )

        def _on_joint_state(self, msg: Any) -> None:
            # One executor wake-up per sample costs more than integrating it: take what DDS
            # has already queued and integrate it as one batch (same totals as one by one).
            messages = self._drain(self._joint_state_subscription, msg)
            if len(messages) <= _MAX_DRAIN and self._settings.value.batch_wait > 0.0:
                time.sleep(self._settings.value.batch_wait)  # the queue is empty: let it fill
            self._received += len(messages)
            self._last_sample_wall = time.monotonic()
            times: list[float] = []
            velocities = []
            efforts = []
            phases: list[int] = []
            for message in messages:
                # Each message is checked on its own so a bad one is rejected and counted
                # alone and never takes the rest of the batch with it.
                try:
                    sample = convert.joint_state_from_msg(message)
                    sample.require("velocity", "effort")
                except MessageError as error:
                    self._reject(names.JOINT_STATES_TOPIC, error)
                    continue
                times.append(sample.time)
                velocities.append(sample.velocity)
                efforts.append(sample.effort)
                phases.append(self._phase_at(sample.time))
            if not times:
                return
            try:
                report = self._integrator.add_samples(
                    np.array(times), np.array(velocities), np.array(efforts), np.array(phases)
                )
            except MessageError as error:
                self._reject(names.JOINT_STATES_TOPIC, error)
                return
            if report.duplicates or report.out_of_order or report.gaps:
                self.get_logger().warning(
                    f"joint states up to {times[-1]:.6f} s: duplicates {report.duplicates},"
                    f" out of order {report.out_of_order}, gaps {report.gaps}",
                    throttle_duration_sec=1.0,
                )
            self._unpublished += report.accepted
            if self._unpublished >= self._settings.value.publish_every:
                self.publish_totals()

        def _on_odom(self, msg: Any) -> None:
            # /odom comes once per physics step too: applied in order, one wake-up per batch.
            for message in self._drain(self._odom_subscription, msg):
                p = message.pose.pose.position
                try:
                    self._integrator.update_position((p.x, p.y))
                except MessageError as error:
                    self._reject(names.ODOM_TOPIC, error)

        @staticmethod
        def _drain(subscription: Any, first: Any) -> list[Any]:
            """The message the executor delivered and up to ``_MAX_DRAIN`` already queued."""
            messages = [first]
            for _ in range(_MAX_DRAIN):
                taken = subscription.handle.take_message(subscription.msg_type, False)
                if taken is None:
                    break
                messages.append(taken[0])
            return messages

        def _on_phase(self, msg: Any) -> None:
            if msg.data not in _VALID_PHASES:
                self._reject(
                    names.SUPPORT_PHASE_TOPIC,
                    MessageError(f"support phase {msg.data}; allowed {_VALID_PHASES}"),
                )
                return
            self._phase = int(msg.data)

        def _on_reference(self, msg: Any) -> None:
            try:
                chunk = fastcdr.reference_chunk_from_wire(msg)
            except MessageError as error:
                self._reject(names.GAIT_REFERENCE_TOPIC, error)
                return
            self._planned_phases.add(chunk.times, chunk.support_phase)
            self._planned_from = min(self._planned_from, chunk.start_time)

        def _phase_at(self, time: float) -> int:
            """Planned phase at a sample time; the last phase message where none is planned."""
            if self._planned_from - 1e-9 <= time and self._planned_phases.covers(time):
                phase = self._planned_phases.at(time)
                self._planned_phases.discard_before(time)
                return phase
            return self._phase

        def _on_idle_timer(self) -> None:
            if self._unpublished:
                self.publish_totals()

        def _on_reset(self, request: Any, response: Any) -> Any:
            before = self._integrator.totals()
            self._integrator.reset()
            for topic in self._rejected:
                self._rejected[topic] = 0
            response.success = True
            response.message = (
                f"energy totals reset after {before.samples} samples"
                f" ({before.total('abs_torque_integral'):.6g} N·m·s)"
            )
            self.get_logger().info(response.message)
            self.publish_totals()
            return response

        def totals(self) -> EnergyTotals:
            """Snapshot of the integrated totals."""
            return self._integrator.totals()

        def publish_totals(self) -> None:
            """Publish the running totals on /energy/totals."""
            totals = self._integrator.totals()
            stamp = 0.0 if math.isnan(totals.last_time) else totals.last_time
            self._pub.publish(totals_to_diagnostics(totals, dict(self._rejected), stamp))
            self._unpublished = 0

        def summary(self) -> dict[str, Any]:
            """JSON-compatible summary: the totals plus the rejected-message counts."""
            result = self._integrator.totals().to_dict()
            result["rejected_messages"] = dict(self._rejected)
            result["joint_states_received"] = self._received
            config = self._integrator.config
            result["energy_config"] = {
                "expected_dt": config.expected_dt,
                "gap_tolerance": config.gap_tolerance,
                "integrate_gaps": config.integrate_gaps,
                "robot_mass": config.robot_mass,
                "gravity": config.gravity,
                "motor": {
                    "resistance": config.motor.resistance,
                    "torque_constant": config.motor.torque_constant,
                    "gear_ratio": config.motor.gear_ratio,
                },
            }
            return result

        def write_summary(self) -> Path | None:
            """Write the JSON summary to ``summary_path`` (atomically); None if not set."""
            path_text = self._settings.value.summary_path
            if not path_text:
                return None
            path = Path(path_text).expanduser()
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(path.name + f".tmp{os.getpid()}")
            tmp.write_text(json.dumps(self.summary(), indent=2, sort_keys=True) + "\n")
            tmp.replace(path)
            self.get_logger().info(f"energy summary written to {path}")
            return path

    return EnergyMonitorNode


def make_node(**node_options: Any) -> Any:
    """Create an energy monitor node (rclpy must be initialised).

    Args:
        **node_options: Passed to ``rclpy.node.Node`` (``context``, ``parameter_overrides``).

    Returns:
        The node.
    """
    return _make_node_class()(**node_options)


def spin_and_drain(node: Any, executor: Any, stop: threading.Event) -> None:
    """Integrate until a stop is requested, then drain what DDS has already delivered.

    Args:
        node: The energy monitor node.
        executor: A rclpy executor holding the node.
        stop: Set by SIGINT / SIGTERM.
    """
    import rclpy

    while not stop.is_set() and rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
    settings = node.settings
    deadline = time.monotonic() + settings.drain_timeout
    last_count, quiet_since = node.received, time.monotonic()
    while rclpy.ok() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        if node.received != last_count:
            last_count, quiet_since = node.received, time.monotonic()
        elif time.monotonic() - quiet_since >= settings.drain_quiet_time:
            break
    node.publish_totals()


def main(args: list[str] | None = None) -> int:
    """Run the energy monitor until SIGINT/SIGTERM, drain, write the summary, exit 0.

    Args:
        args: Command-line arguments (ROS arguments such as ``--ros-args -p ...``).

    Returns:
        0 on a clean shutdown.
    """
    return run_node(make_node, args, spin=spin_and_drain, finish=lambda node: node.write_summary())

if __name__ == "__main__":
    raise SystemExit(main())
