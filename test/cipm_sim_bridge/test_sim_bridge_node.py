"""sim_bridge_node: command buffering, lockstep stepping, published topics, bad input, exit 0."""

from __future__ import annotations

import functools
import math
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import robot_model

from cipm_core.errors import ParameterError, SimulationError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    WalkTrajectory,
    plan_walk,
)
from cipm_core.gait.trajectory import SupportPhase
from cipm_core.wholebody.walk_ik import WalkJointPlan as JointPlan
from cipm_core.wholebody.walk_ik import solve_walk_trajectory_ik
from cipm_msgs_py import names
from cipm_msgs_py.arrays import JointTrajectoryArrays, ReferenceChunk
from cipm_sim_bridge.backend import SimulationConfig
from cipm_sim_bridge.mock_backend import MockBackend
from cipm_sim_bridge.sim_bridge_node import (
    BridgeSettings,
    CommandBuffer,
    PushParameters,
    StepBlock,
)

DT = 0.002  # [s]
START = 1.0  # [s] sim time the test walk starts (the bridge's start-up clock runs before)


@functools.cache
def walk() -> tuple[WalkTrajectory, JointPlan]:
    plan = plan_walk(GaitParameters(num_steps=4), CipmParameters(), start_time=START,
                     feasibility=POINT_MASS_ONLY)
    return plan, solve_walk_trajectory_ik(robot_model.kinematics(), plan)


def command_chunk(start: int, stop: int) -> JointTrajectoryArrays:
    """Samples [start, stop) of the planned walk's joint trajectory as a command chunk."""
    plan, joints = walk()
    return JointTrajectoryArrays(
        start_time=float(plan.time[start]),
        time_from_start=plan.time[start:stop] - plan.time[start],
        positions=joints.positions[start:stop],
        velocities=joints.velocities[start:stop],
    )


# ------------------------------------------------------------------ pure parts


def test_command_buffer_interpolates_and_holds_the_ends() -> None:
    """Between points the command is interpolated; before the first and after the last, held."""
    buffer = CommandBuffer(12)
    times = np.array([0.0, 0.1])
    positions = np.vstack([np.zeros(12), np.ones(12)])
    buffer.add(JointTrajectoryArrays(1.0, times, positions))
    assert buffer.at(1.025)[0] == pytest.approx(np.full(12, 0.25))
    assert buffer.at(0.5)[0] == pytest.approx(np.zeros(12))
    assert buffer.at(2.0)[0] == pytest.approx(np.ones(12))
    assert buffer.covers(1.1) and not buffer.covers(1.1 + DT)
    assert buffer.at(1.05)[1] == pytest.approx(np.zeros(12))  # no velocities sent: zero


def test_command_buffer_new_chunk_replaces_the_future() -> None:
    """A chunk replaces the buffered points from its first point on, keeps the earlier ones."""
    buffer = CommandBuffer(12)
    buffer.add(JointTrajectoryArrays(0.0, np.arange(10) * DT, np.zeros((10, 12))))
    buffer.add(JointTrajectoryArrays(5 * DT, np.arange(3) * DT, np.ones((3, 12))))
    assert buffer.last_time == pytest.approx(7 * DT)
    assert buffer.at(4 * DT)[0] == pytest.approx(np.zeros(12))
    assert buffer.at(6 * DT)[0] == pytest.approx(np.ones(12))
    buffer.discard_before(6 * DT)
    assert buffer.first_time == pytest.approx(5 * DT)  # kept for interpolation
    assert buffer.at(6 * DT)[0] == pytest.approx(np.ones(12))


def test_empty_command_buffer_raises() -> None:
    """Asking an empty buffer for a command is an error, not a silent zero posture."""
    with pytest.raises(SimulationError, match="no joint command"):
        CommandBuffer(12).at(0.0)


@pytest.mark.parametrize(
    "settings",
    [
        {"real_time_factor": 0.0},
        {"monitor_max_lag": -1.0},
        {"state_publish_every": 0},
        {"initial_base_x": math.nan},
    ],
)
def test_invalid_bridge_settings_raise(settings: dict[str, Any]) -> None:
    """Out-of-range bridge settings are refused with a ParameterError."""
    with pytest.raises(ParameterError):
        BridgeSettings(**settings)


def test_push_parameters_map_to_an_external_push() -> None:
    """A push with a duration becomes an ExternalPush; duration 0 means no push."""
    push = PushParameters(start_time=1.0, duration=0.1, force=(10.0, 0.0, 0.0)).to_push()
    assert push.end_time == pytest.approx(1.1) and push.link_name == "torso"
    PushParameters()  # no push: valid
    with pytest.raises(ParameterError):
        PushParameters(duration=-0.1)


# ------------------------------------------------------------------ the node


class Harness:
    """The bridge node plus a peer node that publishes commands and records the outputs."""

    def __init__(self, context: Any, backend_factory: Any = None, **overrides: Any) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String
        from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

        from cipm_msgs_py.qos import qos_for
        from cipm_sim_bridge.sim_bridge_node import SimBridgeNode

        options: dict[str, Any] = {} if backend_factory is None else {
            "backend_factory": backend_factory
        }
        self.node = SimBridgeNode(
            context=context,
            parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()],
            **options,
        )
        self.peer = rclpy.create_node("sim_bridge_test_peer", context=context)
        self.received: dict[str, list[Any]] = {}
        for topic, msg_type in (
            (names.JOINT_STATES_TOPIC, JointState),
            (names.CLOCK_TOPIC, Clock),
            (names.ROBOT_DESCRIPTION_TOPIC, String),
            (names.ODOM_TOPIC, Odometry),
        ):
            self.received[topic] = []
            self.peer.create_subscription(
                msg_type, topic, self.received[topic].append, qos_for(topic)
            )
        self.commands = self.peer.create_publisher(
            JointTrajectory, names.JOINT_COMMANDS_TOPIC, qos_for(names.JOINT_COMMANDS_TOPIC)
        )
        self.references = self.peer.create_publisher(
            MultiDOFJointTrajectory,
            names.GAIT_REFERENCE_TOPIC,
            qos_for(names.GAIT_REFERENCE_TOPIC),
        )
        self.totals = self.peer.create_publisher(
            DiagnosticArray, names.ENERGY_TOTALS_TOPIC, qos_for(names.ENERGY_TOTALS_TOPIC)
        )
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        assert self.spin_until(lambda: self.commands.get_subscription_count() > 0)

    def spin_until(self, condition: Any, timeout: float = 20.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.0 if self.node.ready_to_step() else 0.01)
            self.node.advance()
            if condition():
                return True
        return False

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, timeout=seconds)

    def send(self, start: int, stop: int, reference: bool = True) -> None:
        from cipm_msgs_py import convert

        plan, _ = walk()
        if reference:
            self.references.publish(
                convert.reference_chunk_to_msg(
                    ReferenceChunk.from_walk_trajectory(plan, start, stop)
                )
            )
        self.commands.publish(convert.joint_trajectory_to_msg(command_chunk(start, stop)))

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=0.0)
        self.peer.destroy_node()
        self.node.destroy_node()


@pytest.fixture
def harness(ros_context: Any) -> Iterator[Harness]:
    h = Harness(ros_context)
    yield h
    h.close()


@pytest.mark.ros
def test_lockstep_steps_exactly_to_the_end_of_the_commands(harness: Harness) -> None:
    """In lockstep the simulator stops at the last commanded time and publishes every step."""
    assert harness.node.step_count == 0
    harness.send(0, 301)  # 0 .. 0.6 s
    assert harness.spin_until(lambda: harness.node.step_count == 300)
    harness.spin_for(0.3)
    assert harness.node.step_count == 300  # never past the commands
    assert harness.spin_until(lambda: len(harness.received[names.JOINT_STATES_TOPIC]) == 301)
    states = harness.received[names.JOINT_STATES_TOPIC]
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in states]
    assert stamps == pytest.approx(START + np.arange(301) * DT, abs=1e-9)  # every step
    last = states[-1]
    assert tuple(last.name) == names.JOINT_NAMES
    assert len(last.effort) == 12 and max(abs(e) for e in last.effort) > 0.05
    clocks = harness.received[names.CLOCK_TOPIC]
    assert clocks[-1].clock.sec + clocks[-1].clock.nanosec * 1e-9 == pytest.approx(START + 0.6)
    assert "<robot" in harness.received[names.ROBOT_DESCRIPTION_TOPIC][0].data
    odom = harness.received[names.ODOM_TOPIC][-1]
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
    # More commands, more steps.
    harness.send(301, 401)
    assert harness.spin_until(lambda: harness.node.step_count == 400)


@pytest.mark.ros
def test_stabilizer_waits_for_the_support_phase(harness: Harness) -> None:
    """With the stabiliser on, lockstep also needs the planned phase for the step."""
    harness.send(0, 101, reference=False)
    harness.spin_for(0.5)
    assert harness.node.step_count == 0
    harness.send(0, 101)
    assert harness.spin_until(lambda: harness.node.step_count == 100)


@pytest.mark.ros
def test_bad_commands_are_rejected_and_never_reach_the_simulator(harness: Harness) -> None:
    """NaN, wrong joint names or count and chunks in the past are counted and dropped."""
    from cipm_msgs_py import convert

    harness.send(0, 101)
    assert harness.spin_until(lambda: harness.node.step_count == 100)
    good = convert.joint_trajectory_to_msg(command_chunk(101, 201))
    nan = convert.joint_trajectory_to_msg(command_chunk(101, 201))
    nan.points[7].positions[3] = math.nan
    renamed = convert.joint_trajectory_to_msg(command_chunk(101, 201))
    renamed.joint_names[0] = "neck"
    short = convert.joint_trajectory_to_msg(command_chunk(101, 201))
    short.joint_names = short.joint_names[:11]
    past = convert.joint_trajectory_to_msg(command_chunk(10, 60))
    for msg in (nan, renamed, short, past):
        harness.node._on_commands(msg)
    assert harness.node.rejected[names.JOINT_COMMANDS_TOPIC] == 4
    harness.spin_for(0.2)
    assert harness.node.step_count == 100  # nothing of them was used
    plan, _ = walk()
    reference = ReferenceChunk.from_walk_trajectory(plan, 101, 201)
    harness.node._on_reference(convert.reference_chunk_to_msg(reference))
    harness.node._on_commands(good)
    assert harness.spin_until(lambda: harness.node.step_count == 200)


@pytest.mark.ros
def test_runs_are_deterministic(ros_context: Any) -> None:
    """Two bridges fed the same commands publish identical joint torques."""
    efforts = []
    for _ in range(2):
        h = Harness(ros_context)
        try:
            h.send(0, 401)
            assert h.spin_until(lambda h=h: len(h.received[names.JOINT_STATES_TOPIC]) == 401)
            efforts.append(np.array([m.effort for m in h.received[names.JOINT_STATES_TOPIC]]))
        finally:
            h.close()
    assert np.array_equal(efforts[0], efforts[1])


@pytest.mark.ros
def test_lockstep_is_paced_by_the_energy_monitor(ros_context: Any) -> None:
    """With a monitor reporting, the simulator runs at most monitor_max_lag ahead of it."""
    from diagnostic_msgs.msg import DiagnosticArray

    from cipm_msgs_py import convert

    h = Harness(ros_context, monitor_max_lag=0.1)
    try:
        assert h.spin_until(lambda: h.node.count_publishers(names.ENERGY_TOTALS_TOPIC) > 0)
        h.send(0, 401)
        h.spin_for(0.5)
        assert h.node.step_count == 50  # 0.1 s ahead of a monitor that reported nothing
        report = DiagnosticArray()
        report.header.stamp = convert.seconds_to_time_msg(START + 0.3)
        h.totals.publish(report)
        assert h.spin_until(lambda: h.node.step_count == 200)
        h.spin_for(0.2)
        assert h.node.step_count == 200
    finally:
        h.close()


@pytest.mark.ros
def test_real_time_mode_holds_the_last_command(ros_context: Any) -> None:
    """In real time the simulator goes on when commands run out, holding the last one."""
    h = Harness(ros_context, lockstep=False, real_time_factor=4.0)
    try:
        h.send(0, 51)  # 0.1 s of commands
        assert h.spin_until(lambda: h.node.step_count >= 150, timeout=10.0)
        assert h.node.held_steps >= 100
    finally:
        h.close()


@pytest.mark.ros
def test_invalid_parameter_is_refused_and_the_node_keeps_its_value(harness: Harness) -> None:
    """A bad stabiliser gain and a change of a read-only simulator setting are refused."""
    from rclpy.parameter import Parameter

    node = harness.node
    result = node.set_parameters([Parameter("stabilizer.tilt_gain", value=-1.0)])[0]
    assert not result.successful and "tilt_gain" in result.reason
    assert node.get_parameter("stabilizer.tilt_gain").value == pytest.approx(0.6)
    assert not node.set_parameters([Parameter("dt", value=0.001)])[0].successful
    ok = node.set_parameters([Parameter("stabilizer.tilt_gain", value=0.5)])[0]
    assert ok.successful
    assert node.describe_parameter("real_time_factor").floating_point_range[0].to_value == 100.0
    assert node.describe_parameter("solver_iterations").read_only
    harness.send(0, 51)
    assert harness.spin_until(lambda: node.step_count == 50)


@pytest.mark.ros
def test_counterweight_is_a_run_time_parameter_with_its_range(harness: Harness) -> None:
    """stabilizer.swing_abduction_gain: 0 at start, 0..20, a change reaches the stabiliser."""
    from rclpy.parameter import Parameter

    node = harness.node
    assert node.get_parameter("stabilizer.swing_abduction_gain").value == 0.0
    described = node.describe_parameter("stabilizer.swing_abduction_gain")
    assert described.floating_point_range[0].to_value == 20.0
    assert not node.set_parameters(
        [Parameter("stabilizer.swing_abduction_gain", value=25.0)])[0].successful
    assert node.set_parameters(
        [Parameter("stabilizer.swing_abduction_gain", value=8.0)])[0].successful
    assert node._stabilizer.config.swing_abduction_gain == 8.0


@pytest.mark.ros
def test_main_exits_zero_on_sigint(ros_env: dict[str, str]) -> None:
    """The sim_bridge_node executable exits with status 0 on SIGINT."""
    env = dict(ros_env)
    code = "from cipm_sim_bridge.sim_bridge_node import main; raise SystemExit(main())"
    process = subprocess.Popen(
        [sys.executable, "-c", code],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert process.stdout is not None
        deadline = time.monotonic() + 30.0
        line = ""
        while time.monotonic() < deadline and "PyBullet ready" not in line:
            line = process.stdout.readline()
        assert "PyBullet ready" in line
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=20.0) == 0
    finally:
        if process.poll() is None:
            process.kill()


@pytest.mark.ros
def test_reused_state_messages_carry_each_steps_own_state(ros_context: Any) -> None:
    """Every /odom and /com/measured sample received is the state of the step it is stamped.

    The bridge refills one message object per topic; each published sample must still carry
    the state of its own step, not the state of a later refill.
    """
    from geometry_msgs.msg import PointStamped

    from cipm_msgs_py.qos import qos_for
    from cipm_sim_bridge.sim_bridge_node import base_twist_in_base

    h = Harness(ros_context, state_publish_every=1)
    com: list[Any] = []
    h.peer.create_subscription(
        PointStamped, names.COM_MEASURED_TOPIC, com.append, qos_for(names.COM_MEASURED_TOPIC)
    )
    states: dict[int, Any] = {}  # step -> the observation published for it
    publish = h.node._publish

    def recording_publish(observation: Any) -> None:
        states[observation.step_count] = observation
        publish(observation)

    h.node._publish = recording_publish
    try:
        h.send(0, 101)
        assert h.spin_until(lambda: h.node.step_count == 100)
        h.spin_for(0.5)
        odom = h.received[names.ODOM_TOPIC]
        assert len(odom) >= 10 and len(com) >= 10  # (keep-last 10: a burst drops some)

        def step_of(msg: Any) -> int:
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            return round((t - START) / DT)

        for msg in odom:
            observation = states[step_of(msg)]
            pose, twist = msg.pose.pose, msg.twist.twist
            assert [pose.position.x, pose.position.y, pose.position.z] == (
                observation.base_position_in_world.tolist()
            )
            o = pose.orientation
            assert [o.x, o.y, o.z, o.w] == observation.base_orientation_in_world.tolist()
            linear, angular = base_twist_in_base(observation)
            assert [twist.linear.x, twist.linear.y, twist.linear.z] == linear.tolist()
            assert [twist.angular.x, twist.angular.y, twist.angular.z] == angular.tolist()
            assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
        for msg in com:
            expected = states[step_of(msg)].com_position_in_world.tolist()
            assert [msg.point.x, msg.point.y, msg.point.z] == expected
            assert msg.header.frame_id == "odom"
        assert len({step_of(m) for m in odom}) == len(odom)  # one sample per step
    finally:
        h.close()


def mock_backend(config: SimulationConfig) -> MockBackend:
    return MockBackend(config.dt)


@pytest.mark.ros
def test_node_with_the_mock_backend_steps_and_publishes_every_command(ros_context: Any) -> None:
    """Policy + node + an injected backend: one backend step and one sample per command."""
    h = Harness(ros_context, backend_factory=mock_backend)
    try:
        backend = h.node.backend
        assert isinstance(backend, MockBackend)
        h.send(0, 201)
        assert h.spin_until(lambda: len(h.received[names.JOINT_STATES_TOPIC]) == 201)
        h.spin_for(0.2)
        assert h.node.step_count == 200 and len(backend.commands) == 200
        assert h.node.waits[StepBlock.COMMANDS] > 0  # it waited at the end of the commands
        states = h.received[names.JOINT_STATES_TOPIC]
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in states]
        assert stamps == pytest.approx(START + np.arange(201) * DT, abs=1e-9)
        _, joints = walk()
        # The mock's pelvis stays upright on flat feet: the stabiliser's ankle terms vanish,
        # so double-support targets are the commands themselves.
        plan = walk()[0]
        double = [k for k in range(1, 201) if plan.support_phase[k] == int(SupportPhase.DOUBLE)]
        assert double
        for k in double:
            assert np.allclose(backend.commands[k - 1].positions, joints.positions[k])
        # The published sample is the backend's state, bit for bit.
        torques = [m.effort for m in states[1:]]
        mock_torques = [10.0 * (c.positions - q) for c, q in zip(
            backend.commands, [np.array(m.position) for m in states[:-1]], strict=True
        )]
        assert np.array_equal(np.array(torques), np.array(mock_torques))
    finally:
        h.close()


@functools.cache
def heel_toe_walk() -> tuple[WalkTrajectory, JointPlan]:
    from cipm_core.gait.foot_motion import HEEL_TOE

    plan = plan_walk(
        GaitParameters(num_steps=4), CipmParameters(), start_time=START, foot_rotation=HEEL_TOE,
        feasibility=POINT_MASS_ONLY
    )
    return plan, solve_walk_trajectory_ik(robot_model.kinematics(), plan)


@pytest.mark.ros
def test_the_stabiliser_gets_the_feet_of_the_heel_toe_reference(harness: Harness) -> None:
    """Each step's stabiliser call has both feet's contact states and pitches, by the rule."""
    from cipm_msgs_py import convert

    plan, joints = heel_toe_walk()
    seen: list[tuple[Any, Any, Any]] = []
    stabilizer = harness.node._stabilizer
    correct = stabilizer.correct

    def recording(observation: Any, positions: Any, phase: Any, contacts: Any, pitch: Any) -> Any:
        seen.append((int(phase), contacts, pitch))
        return correct(observation, positions, phase, contacts, pitch)

    stabilizer.correct = recording  # type: ignore[method-assign]
    # Past the first toe-off and heel-strike, within the 2 s the bridge runs ahead of the
    # harness's (silent) energy-totals publisher.
    edges = np.concatenate([plan.left_contact, plan.right_contact])
    first = [int(np.flatnonzero(edges == state)[0]) % len(plan) for state in (1, 2)]
    stop = max(first) + 30
    assert stop < 1000
    chunk = ReferenceChunk.from_walk_trajectory(plan, 0, stop)
    harness.references.publish(convert.reference_chunk_to_msg(chunk))
    harness.commands.publish(
        convert.joint_trajectory_to_msg(
            JointTrajectoryArrays(
                float(plan.time[0]), plan.time[:stop] - plan.time[0],
                joints.positions[:stop], joints.velocities[:stop],
            )
        )
    )
    assert harness.spin_until(lambda: harness.node.step_count == stop - 1)
    # Step k ends at sample k + 1.
    contacts = np.stack([chunk.left_contact, chunk.right_contact], axis=1)
    assert [c for _, c, _ in seen] == [tuple(row) for row in contacts[1:stop].tolist()]
    # The pitch went over the wire as a quaternion about y.
    pitches = np.array([p for _, _, p in seen])
    assert pitches == pytest.approx(chunk.foot_pitch[1:stop], abs=1e-12)
    assert [phase for phase, _, _ in seen] == chunk.support_phase[1:stop].tolist()
    assert {state for _, c, _ in seen for state in c} == {0, 1, 2, 3}  # flat, toe, heel, swing


@pytest.mark.ros
def test_imu_messages_are_the_backends_imu_through_the_noise(ros_context: Any) -> None:
    """/imu/data: the mock's IMU exactly (perfect), every imu_publish_every steps, base_link."""
    from sensor_msgs.msg import Imu

    from cipm_msgs_py import convert
    from cipm_msgs_py.qos import qos_for

    h = Harness(ros_context, backend_factory=mock_backend, imu_publish_every=4)
    imu: list[Any] = []
    h.peer.create_subscription(Imu, names.IMU_TOPIC, imu.append, qos_for(names.IMU_TOPIC))
    try:
        assert h.spin_until(lambda: h.node._imu_pub.get_subscription_count() > 0)
        h.send(0, 101)
        assert h.spin_until(lambda: h.node.step_count == 100)
        assert h.spin_until(lambda: len(imu) == 26)  # steps 0, 4, ..., 100
        h.spin_for(0.2)
        assert len(imu) == 26
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in imu]
        assert stamps == pytest.approx(START + 4 * DT * np.arange(26), abs=1e-9)
        for msg in imu:
            reading = convert.imu_from_msg(msg)
            assert reading.frame_id == "base_link"
            assert reading.orientation.tolist() == [0.0, 0.0, 0.0, 1.0]
            assert reading.angular_velocity.tolist() == [0.0, 0.0, 0.0]
            assert reading.linear_acceleration.tolist() == [0.0, 0.0, 9.81]
            assert list(msg.orientation_covariance) == [0.0] * 9
    finally:
        h.close()


@pytest.mark.ros
def test_imu_noise_parameters_are_read_only_and_validated(ros_context: Any) -> None:
    """imu.* are declared from ImuNoise (ranges, read-only); a bad start value is refused."""
    from rclpy.exceptions import InvalidParameterValueException
    from rclpy.parameter import Parameter

    h = Harness(
        ros_context, backend_factory=mock_backend,
        **{"imu.gyro_noise_std": 0.01, "imu.seed": 3, "imu.gyro_bias": [0.0, 0.0, 0.02]},
    )
    try:
        assert h.node.imu_noise.gyro_noise_std == 0.01 and h.node.imu_noise.seed == 3
        assert h.node.imu_noise.gyro_bias == (0.0, 0.0, 0.02)
        descriptor = h.node.describe_parameter("imu.gyro_noise_std")
        assert descriptor.read_only and "rad/s" in descriptor.description
        assert descriptor.floating_point_range[0].to_value == 1.0
        [result] = h.node.set_parameters([Parameter("imu.gyro_noise_std", value=0.02)])
        assert not result.successful
        assert h.node.imu_noise.gyro_noise_std == 0.01
    finally:
        h.close()
    # Out of the declared range: refused by rclpy (in range, ImuNoise checks the rest).
    with pytest.raises(InvalidParameterValueException, match="orientation_noise_std"):
        Harness(ros_context, backend_factory=mock_backend, **{"imu.orientation_noise_std": 0.9})
    with pytest.raises(ParameterError, match="gyro_bias"):
        Harness(ros_context, backend_factory=mock_backend, **{"imu.gyro_bias": [0.0, 2.0, 0.0]})
