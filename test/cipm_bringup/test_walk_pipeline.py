"""The four nodes as processes on real DDS: topics, clock, joint states, energy, bad input, exit.

One short CIPM walk (fast preset, 10 steps) is started once for the module; the tests run in
file order while it walks, then stop it. The probe holds the lockstep simulation at
``HOLD_TIME`` through the simulator's own pacing input (``/gait/feedback_stamp``, as a planner
with its closed loop on does) until the tests that poke the live nodes are done, so the walk
cannot end under them however fast or slow the machine runs it. The probe records every
/joint_states sample the simulator publishes, so the energy monitor's summary can be checked
against an offline integration of the simulator's own torques, and injects malformed messages
and invalid parameters, after which every node must still be running and finally exit 0 on
SIGINT.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.parameter import Parameter
from ros_harness import CONFIG_DIR, Probe
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from cipm_core.energy import MEASURES, EnergyConfig, integrate_offline
from cipm_msgs_py import convert, names
from cipm_msgs_py.arrays import JointTrajectoryArrays, ReferenceChunk
from cipm_msgs_py.qos import qos_for
from cipm_tools.runner import WALK_NODES, ProcessGroup, walk_specs

pytestmark = pytest.mark.slow

STEPS = 10
DT = 0.002
HOLD_TIME = 1.5  # [s] sim time the walk waits at while the live nodes are poked


@dataclass
class Pipeline:
    """The running walk and what the probe has seen of it."""

    group: ProcessGroup
    probe: Probe
    summary: Path
    clock: list[Any]
    totals: list[Any]
    states: list[Any] = field(default_factory=list)
    exit_codes: dict[str, int] = field(default_factory=dict)
    hold_until: list[float] = field(default_factory=lambda: [HOLD_TIME])

    def release(self) -> None:
        """Let the simulation walk on to the end (the held stamp moves past any walk)."""
        self.hold_until[0] = 1.0e6

    def alive(self) -> bool:
        """Every node runs, but the simulator, which ends by itself (exit 0) after the walk."""
        exited = self.group.exited()
        return not exited or exited == {names.SIM_BRIDGE_NODE: 0}

    def sim_time(self) -> float:
        """Latest /clock reading [s]."""
        return convert.time_msg_to_seconds(self.clock[-1].clock) if self.clock else math.nan

    def energy_total(self, measure: str = "abs_torque_integral") -> float:
        """Latest published total of a measure."""
        [status] = [s for s in self.totals[-1].status if s.name == "energy/total"]
        values = {kv.key: kv.value for kv in status.values}
        return float(next(v for k, v in values.items() if k.startswith(measure + " ")))

    def log(self, node: str) -> str:
        """The output of a node so far."""
        return self.group.processes[node].log_text()


@pytest.fixture(scope="module")
def pipeline(
    ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Pipeline]:
    """Start the probe's subscriptions, then the four nodes; stop whatever is left at the end."""
    tmp = tmp_path_factory.mktemp("pipeline")
    probe = Probe()
    clock = probe.collect(Clock, names.CLOCK_TOPIC, qos_for(names.CLOCK_TOPIC))
    totals = probe.collect(
        DiagnosticArray, names.ENERGY_TOTALS_TOPIC, qos_for(names.ENERGY_TOTALS_TOPIC)
    )
    states = probe.collect(
        JointState, names.JOINT_STATES_TOPIC, qos_for(names.JOINT_STATES_TOPIC)
    )
    hold_until = [HOLD_TIME]
    hold = probe.node.create_publisher(
        Header, names.FEEDBACK_STAMP_TOPIC, qos_for(names.FEEDBACK_STAMP_TOPIC)
    )

    def publish_hold() -> None:
        # Again and again: a stamp sent before the simulator matched the probe is lost.
        sec, nanosec = divmod(round(hold_until[0] * 1e9), 1_000_000_000)
        msg = Header()
        msg.stamp.sec, msg.stamp.nanosec = int(sec), int(nanosec)
        hold.publish(msg)

    probe.node.create_timer(0.2, publish_hold)
    group = ProcessGroup(ros_env, log_dir=tmp / "logs")
    summary = tmp / "energy.json"
    # The probe must match the simulator's /joint_states before the first sample (volatile
    # QoS): a longer start-up wait, checked below by the first stamps.
    extra = {names.SIM_BRIDGE_NODE: {"startup_wait": 4.0, "min_state_subscribers": 2}}
    for spec in walk_specs(
        "cipm", "fast", CONFIG_DIR, steps=STEPS, summary_path=summary, extra_parameters=extra
    ):
        group.start(spec)
    pipe = Pipeline(group, probe, summary, clock, totals, states, hold_until=hold_until)
    try:
        yield pipe
    finally:
        group.stop(timeout=15.0)
        probe.close()


def test_every_documented_topic_exists_with_its_type(pipeline: Pipeline) -> None:
    """All contract topics appear in the graph with their documented types; /energy/reset too."""
    pipeline.probe.wait_for_topics(dict(names.TOPIC_TYPES), timeout=60.0)
    types = pipeline.probe.topic_types()
    for topic, msg_type in names.TOPIC_TYPES.items():
        assert types[topic] == [msg_type], (topic, types[topic])
    reset = names.ENERGY_RESET_SERVICE

    def services() -> dict[str, list[str]]:
        return dict(pipeline.probe.node.get_service_names_and_types())

    pipeline.probe.spin_until(lambda: reset in services(), 30.0, reset)
    assert services()[reset] == [names.SERVICE_TYPES[reset]]


def test_clock_advances(pipeline: Pipeline) -> None:
    """/clock moves forward once the walk runs, never back, in many readings to the hold."""
    probe = pipeline.probe
    probe.spin_until(lambda: pipeline.sim_time() >= HOLD_TIME, 60.0, "the walk to the hold")
    times = [convert.time_msg_to_seconds(m.clock) for m in pipeline.clock]
    assert all(b >= a for a, b in zip(times, times[1:], strict=False))
    walking = {t for t in times if 0.0 < t <= HOLD_TIME}
    assert min(walking) < HOLD_TIME - 0.5 and len(walking) >= 5, sorted(walking)


def test_joint_states_carry_twelve_named_joints_with_efforts(pipeline: Pipeline) -> None:
    """Every /joint_states sample names the 12 contract joints and has 12 finite efforts."""
    pipeline.probe.spin_until(lambda: len(pipeline.states) > 100, 30.0, "joint states")
    for msg in pipeline.states[:100]:
        assert tuple(msg.name) == names.JOINT_NAMES
        effort = np.asarray(msg.effort)
        assert effort.shape == (12,) and np.all(np.isfinite(effort))
        assert len(msg.position) == len(msg.velocity) == 12
    efforts = np.array([m.effort for m in pipeline.states[:100]])
    assert np.abs(efforts).max() > 0.01  # the robot carries its weight


def test_energy_totals_grow(pipeline: Pipeline) -> None:
    """The published |torque| integral increases while the robot walks."""
    probe = pipeline.probe
    probe.spin_until(lambda: bool(pipeline.totals), 30.0, "/energy/totals")
    first = pipeline.energy_total()
    probe.spin_until(lambda: pipeline.energy_total() > first, 30.0, "the totals to grow")
    assert pipeline.energy_total("electrical_energy") > 0.0


def test_malformed_messages_are_rejected_and_the_nodes_keep_running(pipeline: Pipeline) -> None:
    """NaN commands, wrong joint names, past chunks, NaN cmd_vel, 11-joint states: all refused."""
    probe = pipeline.probe
    node = probe.node

    def pub(msg_type: Any, topic: str) -> Any:
        return node.create_publisher(msg_type, topic, qos_for(topic))

    commands = pub(JointTrajectory, names.JOINT_COMMANDS_TOPIC)
    reference = pub(MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC)
    cmd_vel = pub(Twist, names.CMD_VEL_TOPIC)
    joint_states = pub(JointState, names.JOINT_STATES_TOPIC)
    probe.spin_until(
        lambda: all(p.get_subscription_count() > 0 for p in (commands, reference, cmd_vel)),
        30.0,
        "subscribers of the injected topics",
    )
    now = pipeline.sim_time()
    # /joint_commands: a NaN position, and a chunk that starts in the past.
    nan_chunk = convert.joint_trajectory_to_msg(
        JointTrajectoryArrays(now + 5.0, np.array([0.0, DT]), np.zeros((2, 12)))
    )
    nan_chunk.points[1].positions[4] = float("nan")
    past_chunk = convert.joint_trajectory_to_msg(
        JointTrajectoryArrays(max(now - 0.5, 0.0), np.array([0.0, DT]), np.zeros((2, 12)))
    )
    # /gait/reference: three points named instead of four.
    shape = (3, 4, 3)
    bad_reference = convert.reference_chunk_to_msg(
        ReferenceChunk(now + 5.0, DT * np.arange(3), *np.zeros((3, *shape)))
    )
    bad_reference.joint_names = ["com", "left_foot", "right_foot", "ankle"]
    # /joint_states: eleven joints.
    short = convert.joint_state_to_msg(
        now, np.zeros(11), np.zeros(11), np.zeros(11), names=names.JOINT_NAMES[:11]
    )
    twist = Twist()  # (a zero command would stop the walk)
    twist.linear.x = float("nan")
    cmd_vel.publish(twist)  # first: the planner only takes commands while steps remain
    reference.publish(bad_reference)
    joint_states.publish(short)
    # The NaN chunk goes out again every 1.1 s until the simulator reports its rejection: a
    # publisher that sees the subscription may still be unknown to the subscriber for a
    # moment under load, and a message sent in that moment never arrives. Every copy is
    # rejected; the rejections are logged at most once a second.
    deadline = time.monotonic() + 20.0
    while "rejected /joint_commands message #" not in pipeline.log(names.SIM_BRIDGE_NODE):
        assert time.monotonic() < deadline, "timed out waiting for the NaN command's rejection"
        commands.publish(nan_chunk)
        probe.spin_for(1.1)
    rejected_before_past_chunk = pipeline.log(names.SIM_BRIDGE_NODE).count(
        "rejected /joint_commands message #"
    )
    probe.spin_for(1.1)  # past the log throttle of the last NaN rejection
    commands.publish(past_chunk)

    def reported() -> bool:
        sim_log = pipeline.log(names.SIM_BRIDGE_NODE)
        return (
            sim_log.count("rejected /joint_commands message #") > rejected_before_past_chunk
            and "in the past" in sim_log
            and "rejected /gait/reference" in pipeline.log(names.IK_NODE)
            and "cmd_vel refused" in pipeline.log(names.PLANNER_NODE)
        )

    try:
        probe.spin_until(reported, 20.0, "the rejections in the node logs")
    except pytest.fail.Exception:
        tails = {n: pipeline.log(n)[-1500:] for n in WALK_NODES}
        pytest.fail(f"rejections not all logged: {json.dumps(tails, indent=1)}")
    # The simulator still serves /clock (advancing while the walk lasts, republished while it
    # waits afterwards) and no node has exited.
    seen = len(pipeline.clock)
    probe.spin_until(lambda: len(pipeline.clock) > seen, 30.0, "/clock after bad input")
    assert pipeline.alive()
    for topic_publisher in (commands, reference, cmd_vel, joint_states):
        node.destroy_publisher(topic_publisher)


def test_invalid_parameters_are_rejected_with_reasons(pipeline: Pipeline) -> None:
    """Invalid sets on every node return successful=False and a reason; values are kept."""
    probe = pipeline.probe
    cases = {
        names.PLANNER_NODE: [Parameter("gait.step_length", value=0.5)],
        names.IK_NODE: [Parameter("max_iterations", value=0)],
        names.SIM_BRIDGE_NODE: [
            Parameter("dt", value=0.001),
            Parameter("stabilizer.tilt_gain", value=7.0),
        ],
        names.ENERGY_MONITOR_NODE: [Parameter("motor.resistance", value=-1.0)],
    }
    for node, parameters in cases.items():
        before = probe.get_parameters(node, [p.name for p in parameters])
        results = probe.set_parameters(node, parameters)
        for parameter, result in zip(parameters, results, strict=True):
            assert not result.successful, (node, parameter.name)
            assert result.reason, (node, parameter.name)
        after = probe.get_parameters(node, [p.name for p in parameters])
        assert after == before, node
    [step] = probe.get_parameters(names.PLANNER_NODE, ["gait.step_length"])
    assert step.double_value == 0.12
    assert pipeline.alive()


def test_walk_finishes_and_every_node_exits_0_on_sigint(pipeline: Pipeline) -> None:
    """The simulator ends at the walk's end by itself (exit 0); SIGINT then ends the rest (0)."""
    probe = pipeline.probe
    pipeline.release()
    bridge = pipeline.group.processes[names.SIM_BRIDGE_NODE]
    probe.spin_until(lambda: bridge.poll() is not None, 180.0, "the simulator's end")
    assert pipeline.group.exited() == {names.SIM_BRIDGE_NODE: 0}
    # Let the probe drain what it has been sent.
    probe.spin_for(1.0)
    order = [n for n in reversed(WALK_NODES) if n != names.ENERGY_MONITOR_NODE]
    codes = pipeline.group.stop([*order, names.ENERGY_MONITOR_NODE], timeout=20.0)
    pipeline.exit_codes.update(codes)
    assert codes == dict.fromkeys(WALK_NODES, 0)


def test_energy_summary_equals_offline_integration_of_the_simulator_torques(
    pipeline: Pipeline,
) -> None:
    """The monitor lost no sample: zero gaps and its totals = offline integration (0.1 %)."""
    if pipeline.exit_codes.get(names.ENERGY_MONITOR_NODE) != 0:
        pytest.skip("the energy monitor did not exit cleanly (see the previous test)")
    data = json.loads(pipeline.summary.read_text())
    # The probe's record of what the simulator published (without the probe's own 11-joint
    # message): complete on the 2 ms grid.
    states = [m for m in pipeline.states if len(m.name) == 12]
    assert len(pipeline.states) - len(states) == 1
    times = np.array([convert.time_msg_to_seconds(m.header.stamp) for m in states])
    assert np.all(np.diff(times) > 0)
    np.testing.assert_allclose(np.diff(times), DT, atol=1e-9)
    velocities = np.array([m.velocity for m in states])
    efforts = np.array([m.effort for m in states])
    offline = integrate_offline(times, velocities, efforts, EnergyConfig())
    assert times[0] == data["first_time_s"], "the probe or the monitor missed the start"
    assert (data["gaps"], data["duplicates"], data["out_of_order"]) == (0, 0, 0)
    assert data["samples"] == len(times)
    assert data["rejected_messages"][names.JOINT_STATES_TOPIC] == 1  # the 11-joint one
    for measure in MEASURES:
        assert data["total"][measure] == pytest.approx(offline.total(measure), rel=1e-3)
    assert data["total"]["abs_torque_integral"] == pytest.approx(
        offline.total("abs_torque_integral"), rel=1e-9
    )
    assert data["distance_m"] > 0.5  # about (STEPS - 1) * 0.12 m planned
