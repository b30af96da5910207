"""energy_monitor_node as a process: totals, reset, rejected input, parameters, summary."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from ros_harness import CONFIG_DIR, Probe
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from cipm_core.energy import integrate_offline
from cipm_msgs_py import convert, names
from cipm_msgs_py.qos import qos_for
from cipm_tools.runner import NodeSpec, ProcessGroup

N = 1500
DT = 0.002


def _monitor(summary: Path, **parameters: Any) -> NodeSpec:
    return NodeSpec(
        name=names.ENERGY_MONITOR_NODE,
        package="cipm_sim_bridge",
        executable="energy_monitor_node",
        params_files=(CONFIG_DIR / "robot.yaml", CONFIG_DIR / "energy_monitor.yaml"),
        parameters={"use_sim_time": False, "summary_path": str(summary), **parameters},
    )


def _total(msg: DiagnosticArray) -> dict[str, str]:
    [status] = [s for s in msg.status if s.name == "energy/total"]
    return {kv.key: kv.value for kv in status.values}


def _record(n: int = N) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(11)
    return DT * np.arange(n), rng.normal(size=(n, 12)), rng.normal(size=(n, 12))


@pytest.fixture
def started(nodes: ProcessGroup, probe: Probe, tmp_path: Path) -> tuple[Any, list[Any], Path]:
    """A running monitor, a matched /joint_states publisher and the /energy/totals list."""
    summary = tmp_path / "energy.json"
    nodes.start(_monitor(summary))
    pub = probe.node.create_publisher(
        JointState, names.JOINT_STATES_TOPIC, qos_for(names.JOINT_STATES_TOPIC)
    )
    totals = probe.collect(
        DiagnosticArray, names.ENERGY_TOTALS_TOPIC, qos_for(names.ENERGY_TOTALS_TOPIC)
    )
    probe.spin_until(lambda: pub.get_subscription_count() > 0, 30.0, "monitor subscription")
    topic = names.ENERGY_TOTALS_TOPIC
    probe.wait_for_topics({topic: names.TOPIC_TYPES[topic]})
    return pub, totals, summary


def _publish(pub: Any, times: np.ndarray, velocities: np.ndarray, efforts: np.ndarray) -> None:
    position = np.zeros(12)
    for k in range(times.shape[0]):
        pub.publish(convert.joint_state_to_msg(times[k], position, velocities[k], efforts[k]))


def test_totals_equal_offline_integration_and_summary_is_written(
    started: tuple[Any, list[Any], Path], probe: Probe, nodes: ProcessGroup
) -> None:
    """A 1500-sample burst is integrated completely: totals = offline rule, zero gaps."""
    pub, totals, summary = started
    times, velocities, efforts = _record()
    _publish(pub, times, velocities, efforts)
    probe.spin_until(
        lambda: bool(totals) and _total(totals[-1])["samples"] == str(N), 30.0, "all samples"
    )
    assert nodes.processes[names.ENERGY_MONITOR_NODE].stop() == 0
    data = json.loads(summary.read_text())
    offline = integrate_offline(times, velocities, efforts)
    assert (data["samples"], data["gaps"], data["duplicates"], data["out_of_order"]) == (
        N, 0, 0, 0
    )
    for measure in ("abs_torque_integral", "positive_mechanical_work", "electrical_energy"):
        assert data["total"][measure] == pytest.approx(offline.total(measure), rel=1e-12)
    joint = data["per_joint"]["abs_torque_integral"]["l_knee"]
    assert joint == pytest.approx(offline.joint("abs_torque_integral")[4], rel=1e-12)


def test_totals_are_readable_diagnostics(
    started: tuple[Any, list[Any], Path], probe: Probe
) -> None:
    """/energy/totals has a total, three phase and twelve joint statuses with unit keys."""
    pub, totals, _ = started
    _publish(pub, *_record(100))
    probe.spin_until(lambda: bool(totals) and _total(totals[-1])["samples"] == "100", 20.0)
    status_names = [s.name for s in totals[-1].status]
    assert status_names[0] == "energy/total"
    assert {f"energy/joint/{j}" for j in names.JOINT_NAMES} <= set(status_names)
    assert {"energy/phase/double", "energy/phase/single"} <= set(status_names)
    values = _total(totals[-1])
    assert float(values["abs_torque_integral [N·m·s]"]) > 0.0
    assert values["gaps"] == "0"


def test_malformed_joint_states_are_rejected_and_counted(
    started: tuple[Any, list[Any], Path], probe: Probe
) -> None:
    """NaN efforts, 11 joints and missing efforts are counted, not integrated; node lives."""
    pub, totals, _ = started
    times, velocities, efforts = _record(50)
    _publish(pub, times, velocities, efforts)
    bad_nan = convert.joint_state_to_msg(1.0, np.zeros(12), np.zeros(12), np.zeros(12))
    bad_nan.effort[3] = float("nan")
    short = convert.joint_state_to_msg(
        1.1, np.zeros(11), np.zeros(11), np.zeros(11), names=names.JOINT_NAMES[:11]
    )
    no_effort = convert.joint_state_to_msg(1.2, np.zeros(12), np.zeros(12))
    for msg in (bad_nan, short, no_effort):
        pub.publish(msg)
    _publish(pub, times[-1] + DT * np.arange(1, 11), velocities[:10], efforts[:10])

    def done() -> bool:
        return bool(totals) and _total(totals[-1])["samples"] == "60"

    probe.spin_until(done, 20.0, "60 good samples after the bad ones")
    values = _total(totals[-1])
    assert values[f"rejected {names.JOINT_STATES_TOPIC}"] == "3"
    assert totals[-1].status[0].level == b"\x01"  # WARN


def test_duplicates_and_stale_stamps_are_reported(
    started: tuple[Any, list[Any], Path], probe: Probe
) -> None:
    """A repeated stamp and an older stamp are counted and skipped."""
    pub, totals, _ = started
    times, velocities, efforts = _record(40)
    _publish(pub, times, velocities, efforts)
    _publish(pub, times[[39, 10]], velocities[:2], efforts[:2])
    _publish(pub, times[-1] + DT * np.arange(1, 11), velocities[:10], efforts[:10])
    probe.spin_until(lambda: bool(totals) and _total(totals[-1])["samples"] == "50", 20.0)
    values = _total(totals[-1])
    assert (values["duplicates"], values["out_of_order"], values["gaps"]) == ("1", "1", "0")


def test_reset_service_zeroes_the_totals(
    started: tuple[Any, list[Any], Path], probe: Probe
) -> None:
    """/energy/reset answers success and the next totals start from zero."""
    pub, totals, _ = started
    _publish(pub, *_record(100))
    probe.spin_until(lambda: bool(totals) and _total(totals[-1])["samples"] == "100", 20.0)
    response = probe.call(Trigger, names.ENERGY_RESET_SERVICE, Trigger.Request())
    assert response.success
    assert "100 samples" in response.message
    probe.spin_until(lambda: _total(totals[-1])["samples"] == "0", 10.0, "reset totals")
    assert float(_total(totals[-1])["abs_torque_integral [N·m·s]"]) == 0.0


def test_invalid_parameters_are_rejected_with_reason(
    started: tuple[Any, list[Any], Path], probe: Probe
) -> None:
    """Bad sets fail with a reason and change nothing; a valid set applies; node keeps going."""
    name = names.ENERGY_MONITOR_NODE
    results = probe.set_parameters(
        name,
        [
            Parameter("motor.resistance", value=-1.0),
            Parameter("expected_dt", value=5.0),
            Parameter("joint_count", value=11),
            Parameter("publish_every", value=0),
        ],
    )
    assert [r.successful for r in results] == [False] * 4
    assert all(r.reason for r in results)
    assert "out of range" in results[0].reason
    assert "read-only" in results[2].reason
    [value] = probe.get_parameters(name, ["motor.resistance"])
    assert value.double_value == 2.9
    [ok] = probe.set_parameters(name, [Parameter("motor.resistance", value=3.5)])
    assert ok.successful
    [value] = probe.get_parameters(name, ["motor.resistance"])
    assert value.double_value == 3.5
    pub, totals, _ = started
    _publish(pub, *_record(20))
    probe.spin_until(lambda: bool(totals) and _total(totals[-1])["samples"] == "20", 20.0)


def _reference_publisher(probe: Probe) -> Any:
    """A /gait/reference publisher on the probe (the planner's QoS)."""
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    return probe.node.create_publisher(
        MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC, qos_for(names.GAIT_REFERENCE_TOPIC)
    )


def _swing_chunk(n: int = 200) -> Any:
    """A chunk from 1.0 s whose samples 50..149 have the left foot in the air."""
    from cipm_msgs_py.arrays import LEFT_FOOT, ReferenceChunk

    position = np.zeros((n, 4, 3))
    position[50:150, LEFT_FOOT, 2] = 0.02  # left foot in the air: right single support
    return ReferenceChunk(1.0, DT * np.arange(n), position, np.zeros_like(position),
                          np.zeros_like(position))


def _assert_split_by_the_swing(summary: Path) -> None:
    """The summary splits :func:`_swing_chunk`'s 200 samples by its planned feet."""
    phases = json.loads(summary.read_text())["phase_duration_s"]
    # sample k closes (t_{k-1}, t_k]: samples 50..149 are single support, 1..49, 150..199 double
    assert phases["single"] == pytest.approx(100 * DT)
    assert phases["double"] == pytest.approx(99 * DT)
    assert phases["unknown"] == 0.0


def test_phase_split_follows_the_planned_feet(
    started: tuple[Any, list[Any], Path], probe: Probe, nodes: ProcessGroup
) -> None:
    """Samples inside a planned swing of the left foot count as single support, by stamp."""
    pub, totals, summary = started
    chunk = _swing_chunk()
    n = chunk.times.size
    reference = _reference_publisher(probe)
    reference.publish(convert.reference_chunk_to_msg(chunk))
    probe.spin_for(1.0)  # transient local: the monitor gets it even if it matches later
    rng = np.random.default_rng(5)
    _publish(pub, chunk.times, rng.normal(size=(n, 12)), rng.normal(size=(n, 12)))
    probe.spin_until(lambda: bool(totals) and _total(totals[-1])["samples"] == str(n), 20.0)
    assert nodes.processes[names.ENERGY_MONITOR_NODE].stop() == 0
    _assert_split_by_the_swing(summary)


def test_samples_before_their_chunk_wait_for_it(
    started: tuple[Any, list[Any], Path], probe: Probe, nodes: ProcessGroup
) -> None:
    """Samples that arrive before their chunk are split by the chunk, not by arrival order."""
    pub, totals, summary = started
    chunk = _swing_chunk()
    n = chunk.times.size
    reference = _reference_publisher(probe)
    probe.spin_until(lambda: reference.get_subscription_count() > 0, 30.0, "monitor reader")
    probe.spin_for(0.5)  # the monitor's graph knows the planner-to-be
    rng = np.random.default_rng(7)
    _publish(pub, chunk.times, rng.normal(size=(n, 12)), rng.normal(size=(n, 12)))
    probe.spin_for(0.5)
    assert not totals or _total(totals[-1])["samples"] == "0"  # all wait for the chunk
    reference.publish(convert.reference_chunk_to_msg(chunk))
    probe.spin_until(lambda: bool(totals) and _total(totals[-1])["samples"] == str(n), 20.0)
    assert nodes.processes[names.ENERGY_MONITOR_NODE].stop() == 0
    _assert_split_by_the_swing(summary)


def test_samples_no_chunk_covers_are_integrated_after_the_wait(
    nodes: ProcessGroup, probe: Probe, tmp_path: Path
) -> None:
    """Samples no chunk covers wait reference_wait once, then take the support-phase rule.

    A planner (a /gait/reference publisher) is there but plans none of them: after the wait
    they count as unknown (no /gait/support_phase message either), and the log says so once.
    """
    summary = tmp_path / "energy.json"
    nodes.start(_monitor(summary, reference_wait=0.5))
    pub = probe.node.create_publisher(
        JointState, names.JOINT_STATES_TOPIC, qos_for(names.JOINT_STATES_TOPIC)
    )
    reference = _reference_publisher(probe)
    totals = probe.collect(
        DiagnosticArray, names.ENERGY_TOTALS_TOPIC, qos_for(names.ENERGY_TOTALS_TOPIC)
    )
    probe.spin_until(
        lambda: pub.get_subscription_count() > 0 and reference.get_subscription_count() > 0,
        30.0, "monitor subscriptions",
    )
    probe.spin_for(0.5)  # the monitor's graph knows the reference publisher
    times, velocities, efforts = _record(200)
    _publish(pub, times, velocities, efforts)
    probe.spin_until(lambda: bool(totals) and _total(totals[-1])["samples"] == "200", 20.0)
    assert nodes.processes[names.ENERGY_MONITOR_NODE].stop() == 0
    phases = json.loads(summary.read_text())["phase_duration_s"]
    assert phases["unknown"] == pytest.approx(199 * DT)
    log = nodes.processes[names.ENERGY_MONITOR_NODE].log_text()
    assert log.count("(reference_wait)") == 1, log


def test_bad_messages_inside_a_drained_burst_are_rejected_alone(
    started: tuple[Any, list[Any], Path], probe: Probe, nodes: ProcessGroup
) -> None:
    """Bad messages amid a burst are rejected one by one; the good rest equals offline."""
    pub, totals, summary = started
    n = 600
    times, velocities, efforts = _record(n)
    bad_at = {100, 101, 350, 599}
    position = np.zeros(12)
    for k in range(n):
        msg = convert.joint_state_to_msg(times[k], position, velocities[k], efforts[k])
        if k in bad_at:
            msg.velocity[k % 12] = float("inf")
        pub.publish(msg)
    good = np.array([k not in bad_at for k in range(n)])
    expected = str(int(good.sum()))
    probe.spin_until(
        lambda: bool(totals) and _total(totals[-1])["samples"] == expected, 30.0, "good samples"
    )
    assert nodes.processes[names.ENERGY_MONITOR_NODE].stop() == 0
    data = json.loads(summary.read_text())
    offline = integrate_offline(times[good], velocities[good], efforts[good])
    assert data["joint_states_received"] == n
    assert data["rejected_messages"][names.JOINT_STATES_TOPIC] == len(bad_at)
    assert data["gaps"] == offline.gaps == 2  # the holes the rejects at 100-101 and 350 leave
    for measure in ("abs_torque_integral", "positive_mechanical_work", "electrical_energy"):
        assert data["total"][measure] == pytest.approx(offline.total(measure), rel=1e-12)


def test_odometry_burst_gives_distance_from_first_to_last_good_pose(
    started: tuple[Any, list[Any], Path], probe: Probe, nodes: ProcessGroup
) -> None:
    """A burst of /odom poses is applied in order; a NaN pose is rejected alone."""
    from nav_msgs.msg import Odometry

    pub, totals, summary = started
    odom = probe.node.create_publisher(Odometry, names.ODOM_TOPIC, qos_for(names.ODOM_TOPIC))
    probe.spin_until(lambda: odom.get_subscription_count() > 0, 30.0, "monitor /odom")
    xs = 0.001 * np.arange(300)
    for k, x in enumerate(xs):
        msg = Odometry()
        msg.pose.pose.position.x = float(x)
        msg.pose.pose.position.y = float("nan") if k in (0, 150, 299) else 0.5
        odom.publish(msg)
    times, velocities, efforts = _record(20)  # afterwards, so /odom is in when totals report
    _publish(pub, times, velocities, efforts)
    probe.spin_until(lambda: bool(totals) and _total(totals[-1])["samples"] == "20", 20.0)
    assert nodes.processes[names.ENERGY_MONITOR_NODE].stop() == 0
    data = json.loads(summary.read_text())
    assert data["rejected_messages"][names.ODOM_TOPIC] == 3
    assert data["distance_m"] == pytest.approx(xs[298] - xs[1], rel=1e-12)
