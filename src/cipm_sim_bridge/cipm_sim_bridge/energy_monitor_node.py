"""energy_monitor_node: integrates every /joint_states sample into energy totals.

Subscribes:
    ``/joint_states`` (sensor_msgs/JointState, reliable, 5000 deep: no sample is lost),
    ``/odom`` (nav_msgs/Odometry: the base position, for the distance walked),
    ``/gait/reference`` (trajectory_msgs/MultiDOFJointTrajectory, transient local) and
    ``/gait/support_phase`` (std_msgs/UInt8, latched): the phase split;
    ``/gait/walk_end`` (std_msgs/Header, latched): the planner's announcement that
    its walk is planned to its stop, for the walk's end.
Publishes:
    ``/energy/totals`` (diagnostic_msgs/DiagnosticArray): running totals per joint, per phase
    and in total, with the sample, gap, duplicate, out-of-order and rejected-message counts;
    every ``publish_every`` samples, and once more within ``idle_publish_period`` wall seconds
    of the last sample so the final totals are always on the wire.
Services:
    ``/energy/reset`` (std_srvs/Trigger): zero the totals.

The integration itself is :mod:`cipm_core.energy` (see there for the rule and how gaps,
duplicates and out-of-order stamps are handled); the robot mass of the cost of transport is
the total mass of the URDF at ``urdf_path`` (empty: the project's own). The support phase of
a sample is looked up by its stamp in the planned feet of the /gait/reference chunks
(published ahead of time; ``ReferenceChunk.support_phase``: the contact states of the pitched
feet, a foot on its toe or heel edge supports, a foot off the ground or moving swings, with
flat feet the flat-foot rule; the same rule and code as the simulator's stabiliser,
:class:`cipm_core.gait.trajectory.SupportPhaseTimeline`), so the split is exact and the same
in every run, for the heel-toe gait too. The chunks reach the monitor on another path than
the samples, so a sample no chunk covers yet waits for its chunk (at most ``reference_wait``
wall seconds, while a planner publishes chunks or nothing has told the phase yet): the split
does not depend on which message came first. A sample still uncovered takes the last
/gait/support_phase message received before it (the planner's phase, on change, so exact
only up to the delivery latency), and is ``unknown`` before any.

The walk's end: once the planner has announced that its walk is planned to its stop and the
latest reference chunk ends at rest, a sample stamped after that chunk's end is the robot
standing after the walk (the simulator goes on in real time): it is counted
(``after_walk_samples``, and the time it reaches) but not integrated, so the totals are the
walk's, the same whether the simulation stops at the end (lockstep with ``exit_after_walk``)
or goes on (real time, or standing after a lockstep walk). The first such sample is logged.

Batching: integrating one sample costs about as much as integrating a hundred in one numpy
call, so the /joint_states callback only appends the message to a pending batch; the batch
is integrated in one :meth:`EnergyIntegrator.add_samples` call every ``batch_wait`` wall
seconds (a steady-clock timer), as soon as it holds ``_MAX_BATCH`` messages, and before the
totals are published, read, reset or summarised. Each message of a batch is still checked
alone, so a bad one is rejected and counted alone; the totals are the same as integrating
sample by sample. No callback sleeps or blocks.

Shutdown: on SIGINT or SIGTERM the node first handles the samples DDS has already delivered
(until none arrived for ``drain_quiet_time`` wall seconds, at most ``drain_timeout``), then
integrates the pending batch, publishes the totals, writes the JSON summary to
``summary_path`` (if not empty) and exits 0.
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
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.task import Future
from rclpy.timer import Timer
from sensor_msgs.msg import JointState
from std_msgs.msg import Header, UInt8
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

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
from cipm_core.robot.description import load_robot_dimensions
from cipm_msgs_py import convert, fastcdr, names
from cipm_msgs_py.log_throttle import LogThrottle
from cipm_msgs_py.node_main import run_node
from cipm_msgs_py.params import declare_parameters_from_dataclass
from cipm_msgs_py.qos import qos_for
from cipm_msgs_py.subscriptions import subscribe_input
from cipm_sim_bridge.wire import JointStateWire

HARDWARE_ID = "cipm_biped"
_VALID_PHASES = (0, 1, 2)
# Pending /joint_states messages that are integrated at once without waiting for the batch
# timer: bounds the work of one callback and the memory of a burst.
_MAX_BATCH = 500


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
        batch_wait: Longest time a received /joint_states message waits in the pending batch
            before the batch is integrated in one call (wall clock, the period of the batch
            timer) [s], >= 0; 0 integrates every message as it arrives. Nothing sleeps: the
            callback only appends. The totals do not depend on it.
        urdf_path: URDF whose total mass is the robot mass of the cost of transport; empty
            for the project's own (read at start-up).
        reference_wait: Longest a /joint_states sample that no /gait/reference chunk covers
            yet waits for the chunk that does, while a planner publishes them or while no
            chunk and no phase message has arrived at all (wall clock) [s], >= 0; 0 never
            waits. The chunks take another path than the samples (planner
            -> monitor, not planner -> IK -> simulator -> monitor), so one can come late, for
            instance to a monitor that matched the planner after the walk began. A sample
            still uncovered after the wait takes the /gait/support_phase rule.
    """

    summary_path: str = ""
    publish_every: int = 250  # [samples] 2 Hz at the 2 ms physics step (pacing needs no more)
    idle_publish_period: float = 0.5  # [s] wall clock
    drain_quiet_time: float = 0.3  # [s] wall clock
    drain_timeout: float = 3.0  # [s] wall clock
    batch_wait: float = 0.01  # [s] wall clock, ~15 samples at 1500 steps/s
    urdf_path: str = ""
    reference_wait: float = 2.0  # [s] wall clock

    def __post_init__(self) -> None:
        if self.publish_every < 1:
            raise ParameterError(f"publish_every = {self.publish_every}; it must be >= 1")
        for name in ("idle_publish_period", "drain_quiet_time", "drain_timeout"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ParameterError(f"{name} = {value} s; it must be finite and > 0")
        for name in ("batch_wait", "reference_wait"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ParameterError(f"{name} = {value} s; it must be finite and >= 0")


ENERGY_RANGES = {
    "joint_count": (names.NUM_JOINTS, names.NUM_JOINTS),
    "expected_dt": (1e-4, 0.1),
    "gap_tolerance": (0.0, 100.0),
    "gravity": (0.1, 30.0),
    "motor.resistance": (1e-3, 1000.0),
    "motor.torque_constant": (1e-6, 10.0),
    "motor.gear_ratio": (1.0, 10000.0),
}
# Not parameters: the robot mass is the URDF's (``urdf_path``), never a second number.
ENERGY_EXCLUDED = ("robot_mass",)
MONITOR_RANGES = {
    "publish_every": (1, 100_000),
    "idle_publish_period": (0.01, 60.0),
    "drain_quiet_time": (0.01, 60.0),
    "drain_timeout": (0.01, 600.0),
    "batch_wait": (0.0, 1.0),
    "reference_wait": (0.0, 60.0),
}


def _fmt(value: float) -> str:
    """Readable and round-trippable enough for ``ros2 topic echo`` (the JSON has full floats)."""
    return f"{value:.9g}"


def totals_to_diagnostics(
    totals: EnergyTotals,
    rejected: dict[str, int],
    stamp_time: float,
    after_walk: tuple[int, float] = (0, math.nan),
) -> DiagnosticArray:
    """Build the /energy/totals DiagnosticArray.

    Statuses: ``energy/total`` (every measure summed over joints, counts, distance, cost of
    transport), one ``energy/phase/<bucket>`` per phase bucket and one ``energy/joint/<name>``
    per joint. Level WARN when samples were skipped, lost or rejected, else OK.

    Args:
        totals: The snapshot.
        rejected: Rejected-message counts per topic.
        stamp_time: Header stamp [s] (the last sample's time).
        after_walk: Samples after the walk's end (counted, not integrated) and the latest
            one's time [s].

    Returns:
        The diagnostic_msgs/DiagnosticArray.
    """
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
    values += [
        KeyValue(key="after_walk_samples", value=str(after_walk[0])),
        KeyValue(key="after_walk_until [s]", value=_fmt(after_walk[1])),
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


class EnergyMonitorNode(Node):
    """Energy monitor: a thin wrapper of :class:`EnergyIntegrator` (see the module docstring).

    Args:
        context: rclpy context; the default one if None.
        parameter_overrides: Start-up parameter values (besides the command line's).
    """

    def __init__(
        self,
        *,
        context: Context | None = None,
        parameter_overrides: list[Parameter] | None = None,
    ) -> None:
        super().__init__(
            names.ENERGY_MONITOR_NODE, context=context, parameter_overrides=parameter_overrides
        )
        self._throttle = LogThrottle()  # throttled lines: decided before they are built
        self._settings = declare_parameters_from_dataclass(
            self, "", MonitorSettings(), ranges=MONITOR_RANGES, read_only=("urdf_path",),
            on_change=self._on_settings,
        )
        robot_mass = load_robot_dimensions(self._settings.value.urdf_path).mass
        self._energy_params = declare_parameters_from_dataclass(
            self, "", EnergyConfig(joint_count=names.NUM_JOINTS, robot_mass=robot_mass),
            ranges=ENERGY_RANGES, read_only=("joint_count",), exclude=ENERGY_EXCLUDED,
            on_change=self._on_energy_config,
        )
        self._integrator = EnergyIntegrator(self._energy_params.value, names.JOINT_NAMES)
        self._phase = PHASE_UNKNOWN
        self._planned_phases = SupportPhaseTimeline()
        self._planned_from = math.inf  # [s] first time the reference chunks cover
        self._plan_wait_since = math.nan  # [s] monotonic: a sample waits for its chunk since
        self._late_start_checked = False
        self._first_sample_time = math.nan  # [s] first sample this monitor integrated
        self._plan_end = -math.inf  # [s] latest end of the reference chunks
        self._plan_at_rest = False  # whether the chunk that ends there ends at rest
        self._walk_planned = False  # the planner announced its walk planned to its stop
        self._after_walk = 0  # samples after the walk's end, counted, not integrated
        self._after_walk_until = math.nan  # [s] the latest of them
        self._rejected = {
            names.JOINT_STATES_TOPIC: 0,
            names.ODOM_TOPIC: 0,
            names.SUPPORT_PHASE_TOPIC: 0,
            names.GAIT_REFERENCE_TOPIC: 0,
        }
        self._unpublished = 0
        self._received = 0
        # Received, not yet integrated: each message with the phase message current at arrival.
        self._pending: list[tuple[bytes, int]] = []
        self._wire = JointStateWire(names.JOINT_NAMES)
        self._pub = self.create_publisher(
            DiagnosticArray, names.ENERGY_TOTALS_TOPIC, qos_for(names.ENERGY_TOTALS_TOPIC)
        )
        self.create_subscription(
            JointState, names.JOINT_STATES_TOPIC, self._on_joint_state,
            qos_for(names.JOINT_STATES_TOPIC),
            raw=True,  # serialized bytes, read a batch at a time with numpy (wire.py)
        )
        self.create_subscription(
            Odometry, names.ODOM_TOPIC, self._on_odom, qos_for(names.ODOM_TOPIC)
        )
        # Latched inputs also take volatile publishers (ros2 topic pub): subscriptions.py.
        subscribe_input(self, UInt8, names.SUPPORT_PHASE_TOPIC, self._on_phase)
        subscribe_input(
            self, MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC, self._on_reference,
            raw=True,  # serialized bytes, read with numpy (fastcdr)
        )
        subscribe_input(self, Header, names.WALK_END_TOPIC, self._on_walk_end)
        self.create_service(Trigger, names.ENERGY_RESET_SERVICE, self._on_reset)
        self._idle_timer: Timer | None = None
        self._batch_timer: Timer | None = None
        self._start_timers(self._settings.value)

    @property
    def received(self) -> int:
        """Joint-state messages received so far (accepted, skipped or rejected)."""
        return self._received

    @property
    def walk_end(self) -> float:
        """Sim time the walk ends at [s] (inf while its end is not known).

        The end of the latest reference chunk once the planner announced its walk planned to
        its stop and that chunk ends at rest.
        """
        return self._plan_end if self._walk_planned and self._plan_at_rest else math.inf

    @property
    def after_walk_samples(self) -> int:
        """Samples stamped after the walk's end: counted, not integrated."""
        return self._after_walk

    @property
    def pending(self) -> int:
        """Joint-state messages received but not integrated yet."""
        return len(self._pending)

    @property
    def settings(self) -> MonitorSettings:
        """Current node settings."""
        return self._settings.value

    @property
    def energy_config(self) -> EnergyConfig:
        """Current energy model (its robot_mass is the URDF's total mass)."""
        return self._integrator.config

    def _start_timers(self, settings: MonitorSettings) -> None:
        """(Re)create the wall-clock timers with the periods of ``settings``."""
        for timer in (self._idle_timer, self._batch_timer):
            if timer is not None:
                self.destroy_timer(timer)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._idle_timer = self.create_timer(
            settings.idle_publish_period, self._on_idle_timer, clock=steady
        )
        self._batch_timer = (
            self.create_timer(settings.batch_wait, self._integrate_planned, clock=steady)
            if settings.batch_wait > 0.0
            else None
        )

    def _on_settings(self, settings: MonitorSettings) -> None:
        self.integrate_pending()  # batch_wait 0 from now on means nothing may stay pending
        self._start_timers(settings)

    def _on_energy_config(self, config: EnergyConfig) -> None:
        self.integrate_pending()  # samples received before the change use the old model
        self._integrator.reconfigure(config)

    def _reject(self, topic: str, error: MessageError) -> None:
        self._rejected[topic] += 1
        if self._throttle.ready(f"rejected {topic}", 1.0):
            self.get_logger().warning(
                f"rejected {topic} message #{self._rejected[topic]}: {error}"
            )

    def _on_joint_state(self, msg: bytes) -> None:
        # One executor wake-up per message; the work is done per batch (integrate_pending).
        self._received += 1
        self._pending.append((msg, self._phase))
        if math.isfinite(self._plan_wait_since):
            return  # the pending samples wait for their chunk: the timers try again
        if self.settings.batch_wait == 0.0 or len(self._pending) >= _MAX_BATCH:
            self._integrate_planned()

    def _integrate_planned(self) -> None:
        """:meth:`integrate_pending` up to the first sample still waiting for its chunk."""
        self.integrate_pending(wait_for_plan=True)

    def _waits_for_plan(self, time_s: float) -> bool:
        """Whether a sample no chunk covers yet waits (``reference_wait``) for its chunk.

        The wait is counted from the first uncovered sample until a sample is covered again:
        after it, the uncovered samples that follow do not wait once more.
        """
        wait = self.settings.reference_wait
        since = self._plan_wait_since  # NaN: no wait yet; -inf: this gap's wait is over
        if wait <= 0.0 or since == -math.inf:
            return False
        now = time.monotonic()
        if math.isnan(since):
            # Wait while a planner is there, or while nothing at all tells the phase yet (no
            # chunk, no phase message): the planner may not be discovered yet.
            told = math.isfinite(self._planned_from) or self._phase != PHASE_UNKNOWN
            if told and self.count_publishers(names.GAIT_REFERENCE_TOPIC) == 0:
                return False
            self._plan_wait_since = now
            return True
        if now - since < wait:
            return True
        self._plan_wait_since = -math.inf
        self.get_logger().warning(
            f"no /gait/reference chunk covers the sample at {time_s:.3f} s after"
            f" {wait:.1f} s (reference_wait): it takes the /gait/support_phase message"
        )
        return False

    def integrate_pending(self, wait_for_plan: bool = False) -> None:
        """Integrate the pending /joint_states messages in one ``add_samples`` call.

        Each message is checked on its own, so a bad one is rejected and counted alone and
        never takes the rest of the batch with it; the totals are those of integrating the
        messages one by one. Publishes the totals when ``publish_every`` accepted samples
        have not been published yet.

        Args:
            wait_for_plan: Stop at the first sample that no reference chunk covers yet and
                keep it and the later ones pending, for at most ``reference_wait`` (the
                batch and idle timers); otherwise integrate everything (a reset, a summary).
        """
        if not self._pending:
            return
        batch, self._pending = self._pending, []
        times: list[float] = []
        velocities = []
        efforts = []
        phases: list[int] = []
        # The bridge's messages all have one wire form: read those in one numpy pass, and
        # every other message (other names, NaN, a stamp out of range) the rclpy way, which
        # also says what is wrong with it.
        walk_end = self.walk_end
        fast = self._wire.decode_batch([message for message, _ in batch])
        stamps = (fast.sec * 1_000_000_000 + fast.nanosec) / 1_000_000_000  # nearest doubles
        k = 0
        for index, ((message, phase_message), read) in enumerate(
            zip(batch, fast.read, strict=True)
        ):
            if read:
                time_s, velocity, effort = float(stamps[k]), fast.velocity[k], fast.effort[k]
                k += 1
                if self._covered(time_s):
                    self._plan_wait_since = math.nan  # the plan has caught up
                elif (wait_for_plan and time_s <= walk_end + 1e-9
                        and self._waits_for_plan(time_s)):
                    self._pending[:0] = batch[index:]
                    break
            else:
                try:
                    sample = convert.joint_state_from_msg(
                        deserialize_message(message, JointState)
                    )
                    sample.require("velocity", "effort")
                except MessageError as error:
                    self._reject(names.JOINT_STATES_TOPIC, error)
                    continue
                except Exception as error:  # rclpy raises plain exceptions for bad bytes
                    self._reject(
                        names.JOINT_STATES_TOPIC,
                        MessageError(f"{len(message)} bytes are not a JointState: {error}"),
                    )
                    continue
                time_s, velocity, effort = sample.time, sample.velocity, sample.effort
            if time_s > walk_end + 1e-9:
                self._after_walk += 1
                self._after_walk_until = float(np.fmax(time_s, self._after_walk_until))
                if self._after_walk == 1:
                    self.get_logger().info(
                        f"the walk ended at {walk_end:.3f} s: the totals are the walk's; the"
                        " samples after it (the robot standing) are counted, not integrated"
                    )
                continue
            times.append(time_s)
            velocities.append(velocity)
            efforts.append(effort)
            phases.append(self._phase_at(time_s, phase_message))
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
            if self._throttle.ready("sequence", 1.0):
                self.get_logger().warning(
                    f"joint states up to {times[-1]:.6f} s: duplicates {report.duplicates},"
                    f" out of order {report.out_of_order}, gaps {report.gaps}"
                )
        self._unpublished += report.accepted
        self._check_late_start(times[0])
        if self._unpublished >= self.settings.publish_every:
            self._publish()

    def _on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose.position
        try:
            self._integrator.update_position((p.x, p.y))
        except MessageError as error:
            self._reject(names.ODOM_TOPIC, error)

    def _on_phase(self, msg: UInt8) -> None:
        if msg.data not in _VALID_PHASES:
            self._reject(
                names.SUPPORT_PHASE_TOPIC,
                MessageError(f"support phase {msg.data}; allowed {_VALID_PHASES}"),
            )
            return
        self._phase = int(msg.data)

    def _on_reference(self, msg: bytes) -> None:
        try:
            chunk = fastcdr.reference_chunk_from_wire(msg)
        except MessageError as error:
            self._reject(names.GAIT_REFERENCE_TOPIC, error)
            return
        self._planned_phases.add(chunk.times, chunk.support_phase)
        self._planned_from = min(self._planned_from, chunk.start_time)
        if chunk.end_time >= self._plan_end - 1e-9:
            self._plan_end, self._plan_at_rest = chunk.end_time, chunk.ends_at_rest
        self._check_late_start()
        if self._pending and math.isfinite(self._plan_wait_since):
            self._integrate_planned()  # the samples waiting for this chunk

    def _on_walk_end(self, msg: Header) -> None:
        """The planner's announcement that its walk is planned to its stop (/gait/walk_end)."""
        del msg  # the end is the latest reference chunk's (walk_end)
        self._walk_planned = True

    def _covered(self, sample_time: float) -> bool:
        """Whether the reference chunks received so far plan the sample time [s]."""
        return (self._planned_from - 1e-9 <= sample_time
                and self._planned_phases.covers(sample_time))

    def _phase_at(self, sample_time: float, phase_message: int) -> int:
        """Planned phase at a sample time [s]; else the phase message current at its arrival."""
        if self._covered(sample_time):
            phase = self._planned_phases.at(sample_time)
            self._planned_phases.discard_before(sample_time)
            return phase
        return phase_message

    def _on_idle_timer(self) -> None:
        self._integrate_planned()
        # Until its first sample, a monitor says every idle period that it is there and has
        # integrated nothing (stamp 0): a simulator paced by an earlier monitor that died
        # then counts from now instead of waiting for that monitor's stamp for ever.
        if self._unpublished or self._integrator.totals().samples == 0:
            self._publish()

    def _on_reset(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        del request
        self.integrate_pending()  # samples received before the reset belong to the old totals
        before = self._integrator.totals()
        self._integrator.reset()
        self._after_walk, self._after_walk_until = 0, math.nan
        for topic in self._rejected:
            self._rejected[topic] = 0
        response.success = True
        response.message = (
            f"energy totals reset after {before.samples} samples"
            f" ({before.total('abs_torque_integral'):.6g} N·m·s)"
        )
        self.get_logger().info(response.message)
        self._publish()
        return response

    def totals(self) -> EnergyTotals:
        """Snapshot of the integrated totals (the pending batch integrated first)."""
        self.integrate_pending()
        return self._integrator.totals()

    def publish_totals(self) -> None:
        """Integrate the pending batch, then publish the running totals on /energy/totals."""
        self.integrate_pending()
        self._publish()

    def _publish(self) -> None:
        totals = self._integrator.totals()
        stamp = 0.0 if math.isnan(totals.last_time) else totals.last_time
        self._pub.publish(totals_to_diagnostics(
            totals, dict(self._rejected), stamp, (self._after_walk, self._after_walk_until)
        ))
        self._unpublished = 0

    @property
    def missed_before_first_sample(self) -> float:
        """Planned walk time before this monitor's first sample [s] (0 if it saw the start).

        Non-zero for a monitor started (or restarted) after the walk began: the reference
        chunks (transient local) tell it when the walk started, its first /joint_states
        sample when it started counting.
        """
        first = self._first_sample_time
        if math.isnan(first) or not math.isfinite(self._planned_from):
            return 0.0
        return max(0.0, first - self._planned_from)

    def _check_late_start(self, first_time: float = math.nan) -> None:
        """Say once that the walk began before this monitor's first sample.

        Called with each integrated batch and each reference chunk: the replayed chunk
        history may arrive after the first samples, and in any order.
        """
        if math.isnan(self._first_sample_time):
            self._first_sample_time = first_time
        if self._late_start_checked or math.isnan(self._first_sample_time):
            return
        first_time = self._first_sample_time
        missed = self.missed_before_first_sample
        if missed > 1.5 * self._integrator.config.expected_dt:
            self._late_start_checked = True
            self.get_logger().warning(
                f"first /joint_states sample at {first_time:.3f} s, but the planned walk began"
                f" at {self._planned_from:.3f} s: these totals miss {missed:.3f} s of it (this"
                " monitor started late or was restarted)"
            )

    def summary(self) -> dict[str, Any]:
        """JSON-compatible summary: the totals plus the rejected-message counts."""
        result = self.totals().to_dict()
        result["missed_before_first_sample_s"] = self.missed_before_first_sample
        result["rejected_messages"] = dict(self._rejected)
        result["joint_states_received"] = self._received
        result["walk_end_s"] = None if math.isinf(self.walk_end) else self.walk_end
        result["after_walk_samples"] = self._after_walk
        result["after_walk_until_s"] = (
            None if math.isnan(self._after_walk_until) else self._after_walk_until
        )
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
        path_text = self.settings.summary_path
        if not path_text:
            return None
        path = Path(path_text).expanduser()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + f".tmp{os.getpid()}")
        tmp.write_text(json.dumps(self.summary(), indent=2, sort_keys=True) + "\n")
        tmp.replace(path)
        self.get_logger().info(f"energy summary written to {path}")
        return path


def spin_and_drain(node: EnergyMonitorNode, executor: Executor, stop: threading.Event) -> None:
    """Integrate until a stop is requested, then drain what DDS has already delivered.

    Args:
        node: The energy monitor node.
        executor: A rclpy executor holding the node.
        stop: Set by SIGINT / SIGTERM.
    """
    # Up to 0.1 s of callbacks per call (the stop flag is looked at in between): one Python
    # round trip per 0.1 s instead of one per /joint_states message.
    never = Future()
    while not stop.is_set() and rclpy.ok(context=executor.context):
        executor.spin_until_future_complete(never, timeout_sec=0.1)
    settings = node.settings
    deadline = time.monotonic() + settings.drain_timeout
    last_count, quiet_since = node.received, time.monotonic()
    while rclpy.ok(context=executor.context) and time.monotonic() < deadline:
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
    return run_node(
        EnergyMonitorNode, args, spin=spin_and_drain, finish=_finish,
        executor_factory=EventsExecutor,
    )


def _finish(node: EnergyMonitorNode) -> None:
    node.write_summary()


if __name__ == "__main__":
    raise SystemExit(main())
