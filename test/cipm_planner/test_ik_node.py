"""Tests of the IK node: one chunk in, joint commands out; bad chunks rejected and counted."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from cipm_core.errors import MessageError, ParameterError
from cipm_core.gait import POINT_MASS_ONLY
from cipm_msgs_py import names
from cipm_msgs_py.arrays import ReferenceChunk
from cipm_planner.ik_node import (
    IkNodeParameters,
    chunk_period,
    solve_reference_chunk,
    track_reference_chunk,
)

DT = 0.002  # [s]


def reference_chunk(start: float = 1.0, n: int = 300, com_height: float = 0.20) -> ReferenceChunk:
    """A right-foot swing over a left stance, as the planner would send it."""
    s = np.linspace(0.0, 1.0, n)
    com = np.c_[0.1 * s - 0.05, 0.02 * np.sin(np.pi * s), com_height + 0.01 * np.sin(np.pi * s)]
    left = np.c_[np.zeros(n), np.full(n, 0.03), np.zeros(n)]
    right = np.c_[-0.1 + 0.2 * s, np.full(n, -0.03), 0.025 * np.sin(np.pi * s) ** 2]
    zmp = np.c_[np.zeros(n), np.full(n, 0.03), np.zeros(n)]
    position = np.stack((com, left, right, zmp), axis=1)
    tfs = np.arange(n) * DT
    velocity = np.gradient(position, DT, axis=0)
    acceleration = np.gradient(velocity, DT, axis=0)
    return ReferenceChunk(start, tfs, position, velocity, acceleration)


def test_solve_reference_chunk_keeps_times_and_reaches_the_feet(kinematics):
    """The command chunk has the reference's times and its FK puts the soles on the targets."""
    chunk = reference_chunk()
    commands = solve_reference_chunk(kinematics, chunk, IkNodeParameters())
    assert commands.start_time == chunk.start_time
    np.testing.assert_array_equal(commands.time_from_start, chunk.time_from_start)
    from cipm_core.wholebody.walk_ik import place_pelvis

    pelvis, _ = place_pelvis(
        kinematics, chunk.com_position, chunk.left_foot_position, chunk.right_foot_position
    )
    frames = kinematics.forward_kinematics(pelvis, commands.positions)
    np.testing.assert_allclose(frames.position("l_sole"), chunk.left_foot_position, atol=1e-9)
    np.testing.assert_allclose(frames.position("r_sole"), chunk.right_foot_position, atol=1e-9)
    assert commands.velocities is not None


def test_a_pitched_reference_chunk_is_solved_with_its_foot_pitch(kinematics):
    """A chunk whose feet pitch is solved with the chunk's pitches.

    Its joints are those of solve_walk_ik given the pitches (heel-strike and toe-off), and
    their FK soles carry those pitches.
    """
    from heel_toe_walks import paper_walk

    from cipm_core.wholebody.walk_ik import solve_walk_ik

    walk = paper_walk("cipm", "slow", heel_toe=True)
    rows = slice(400, 700)  # the first heel-strike and the toe-off after it
    zmp = walk.zmp_reference[rows]
    feet = (walk.left_foot_position, walk.right_foot_position)
    position = np.stack((walk.com_position[rows], feet[0][rows], feet[1][rows], zmp), axis=1)
    velocity = np.gradient(position, DT, axis=0)
    pitch = np.stack((walk.left_foot_pitch[rows], walk.right_foot_pitch[rows]), axis=1)
    chunk = ReferenceChunk(1.0, np.arange(300) * DT, position, velocity,
                           np.gradient(velocity, DT, axis=0), foot_pitch=pitch)
    assert not chunk.flat_feet
    commands = solve_reference_chunk(kinematics, chunk, IkNodeParameters())
    expected = solve_walk_ik(
        kinematics, chunk.com_position, chunk.left_foot_position, chunk.right_foot_position, DT,
        time=chunk.times, com_tolerance=IkNodeParameters().com_tolerance,
        left_foot_pitch=pitch[:, 0], right_foot_pitch=pitch[:, 1],
    )
    assert np.array_equal(commands.positions, expected.positions)
    frames = kinematics.forward_kinematics(expected.pelvis_position, commands.positions)
    for side, column in (("l", 0), ("r", 1)):
        rotation = frames.rotation(f"{side}_sole")
        assert np.abs(np.arcsin(-rotation[:, 2, 0]) - pitch[:, column]).max() < 1e-9
    assert np.abs(pitch).max() > 0.2


def test_uneven_sampling_is_malformed():
    """Points not every dt raise MessageError."""
    chunk = reference_chunk()
    tfs = chunk.time_from_start.copy()
    tfs[10] += 0.0005
    uneven = ReferenceChunk(
        chunk.start_time, tfs, chunk.position, chunk.velocity, chunk.acceleration
    )
    with pytest.raises(MessageError, match="evenly spaced"):
        chunk_period(uneven)


def planner_chunks(num_steps: int = 3) -> list[ReferenceChunk]:
    """The /gait/reference chunks of a short fast LIPM walk, as the planner sends them."""
    from cipm_core.gait import GaitParameters, GaitPlanner, LipmParameters

    planner = GaitPlanner(
        GaitParameters(step_length=0.12, step_period=0.6, num_steps=num_steps),
        LipmParameters(com_height=0.205),
        start_time=1.0, feasibility=POINT_MASS_ONLY,
    )
    chunks = []
    while not planner.finished:
        chunks.append(ReferenceChunk.from_walk_trajectory(planner.plan_next_chunk()))
    return chunks


def test_tracked_chunks_keep_the_multibody_zmp_on_the_plan(kinematics):
    """Tracked chunk by chunk, the joined IK motion's multibody ZMP stays on the plan.

    Within 0.5 mm of the planned ZMP in single support, each chunk handing over to the next.
    """
    from cipm_core.robot import multibody_zmp
    from cipm_core.wholebody import solve_walk_ik

    chunks = planner_chunks()
    parameters = IkNodeParameters(multibody_zmp_tracking=True)
    handover = None
    corrected = []
    for chunk in chunks:
        tracked, result = track_reference_chunk(kinematics, chunk, parameters, handover)
        handover = result.handover
        corrected.append(tracked)
        np.testing.assert_array_equal(tracked.times, chunk.times)
        np.testing.assert_array_equal(tracked.position[:, 1:], chunk.position[:, 1:])
        solve_reference_chunk(kinematics, tracked, parameters)  # within the URDF limits
    com = np.concatenate([c.com_position for c in corrected])
    left = np.concatenate([c.left_foot_position for c in chunks])
    right = np.concatenate([c.right_foot_position for c in chunks])
    joints = solve_walk_ik(kinematics, com, left, right, DT)
    zmp = multibody_zmp(kinematics, joints.pelvis_position, joints.positions, DT)
    planned = np.concatenate([c.zmp_position for c in chunks])
    single = np.concatenate([c.support_phase for c in chunks]) != 0
    error = np.linalg.norm((zmp - planned)[:, :2], axis=1)[single]
    assert error.max() <= 0.5e-3


def test_node_parameters_reject_bad_values():
    """Non-positive tolerance, zero iterations, negative past tolerance raise ParameterError."""
    for bad in ({"com_tolerance": 0.0}, {"max_iterations": 0}, {"past_tolerance": -1.0}):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            IkNodeParameters(**bad)


@pytest.fixture
def ik_node(ros_context: Any) -> Iterator[Any]:
    from rclpy.parameter import Parameter

    from cipm_planner.ik_node import IkNode

    node = IkNode(
        context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)]
    )
    yield node
    node.destroy_node()


def _spin_until(executor: Any, condition: Any, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if condition():
            return True
    return False


@pytest.mark.ros
def test_chunk_over_dds_becomes_joint_commands(ros_context: Any, ik_node: Any) -> None:
    """A /gait/reference chunk yields one /joint_commands message: 12 joints, same stamps."""
    from rclpy.executors import SingleThreadedExecutor
    from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

    from cipm_msgs_py import convert
    from cipm_msgs_py.qos import qos_for

    peer = __import__("rclpy").create_node("ik_node_test_peer", context=ros_context)
    received: list[JointTrajectory] = []
    peer.create_subscription(
        JointTrajectory,
        names.JOINT_COMMANDS_TOPIC,
        received.append,
        qos_for(names.JOINT_COMMANDS_TOPIC),
    )
    publisher = peer.create_publisher(
        MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC, qos_for(names.GAIT_REFERENCE_TOPIC)
    )
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(ik_node)
    executor.add_node(peer)
    try:
        assert _spin_until(executor, lambda: publisher.get_subscription_count() > 0)
        chunk = reference_chunk(start=2.5)
        publisher.publish(convert.reference_chunk_to_msg(chunk))

        # match our chunk by its stamp: other tests may share the machine
        def ours() -> list[JointTrajectory]:
            return [m for m in received if m.header.stamp.sec == 2 and m.header.stamp.nanosec]

        assert _spin_until(executor, lambda: len(ours()) == 1)
        message = ours()[0]
        commands = convert.joint_trajectory_from_msg(message)
        assert tuple(message.joint_names) == names.JOINT_NAMES
        assert commands.start_time == pytest.approx(2.5)
        np.testing.assert_allclose(commands.time_from_start, chunk.time_from_start, atol=1e-9)
        assert commands.velocities is not None
        assert ik_node.solved >= 1
    finally:
        executor.shutdown(timeout_sec=0.0)
        peer.destroy_node()


@pytest.mark.ros
def test_bad_chunks_are_rejected_counted_and_the_node_goes_on(ik_node: Any) -> None:
    """NaN, wrong names and unreachable chunks are counted per reason; a good one still works."""
    from cipm_msgs_py import convert

    nan_msg = convert.reference_chunk_to_msg(reference_chunk())
    nan_msg.points[3].transforms[0].translation.x = float("nan")
    ik_node.on_reference(nan_msg)
    names_msg = convert.reference_chunk_to_msg(reference_chunk())
    names_msg.joint_names = ["com", "left_foot", "right_foot", "cop"]
    ik_node.on_reference(names_msg)
    short_msg = convert.reference_chunk_to_msg(reference_chunk())
    short_msg.points[5].transforms = short_msg.points[5].transforms[:3]
    ik_node.on_reference(short_msg)
    ik_node.on_reference(convert.reference_chunk_to_msg(reference_chunk(com_height=0.3)))
    assert ik_node.rejected == {"malformed": 3, "unreachable": 1}
    ik_node.on_reference(convert.reference_chunk_to_msg(reference_chunk()))
    assert ik_node.solved == 1


@pytest.mark.ros
def test_chunk_in_the_past_is_rejected(ros_context: Any, ik_node: Any) -> None:
    """At sim time 10 s: a chunk over by then is stale history, one that began is malformed."""
    from rclpy.time import Time

    from cipm_msgs_py import convert

    ik_node.get_clock().set_ros_time_override(
        Time(seconds=10, clock_type=ik_node.get_clock().clock_type)
    )
    ik_node.on_reference(convert.reference_chunk_to_msg(reference_chunk(start=1.0)))
    assert ik_node.rejected == {"stale": 1}  # replayed history: skipped, not an error
    ik_node.on_reference(convert.reference_chunk_to_msg(reference_chunk(start=9.9)))
    assert ik_node.rejected == {"stale": 1, "malformed": 1}  # began 0.1 s ago
    ik_node.on_reference(convert.reference_chunk_to_msg(reference_chunk(start=10.5)))
    assert ik_node.solved == 1


@pytest.mark.ros
def test_parameters_are_declared_with_descriptions_and_ranges(ik_node: Any) -> None:
    """Every IK parameter is declared with a description; numeric ones with a range."""
    descriptor = ik_node.describe_parameter("com_tolerance")
    assert "[m]" in descriptor.description or "COM" in descriptor.description
    assert descriptor.floating_point_range[0].from_value > 0.0
    assert ik_node.describe_parameter("max_iterations").integer_range[0].from_value == 1
    assert ik_node.describe_parameter("urdf_path").read_only
    assert ik_node.get_parameter("multibody_zmp_tracking").value is False
    assert "ZMP" in ik_node.describe_parameter("multibody_zmp_tracking").description
    assert ik_node.describe_parameter("zmp_tracking.iterations").integer_range[0].from_value == 1


@pytest.mark.ros
def test_node_with_zmp_tracking_solves_a_walk_chunk_by_chunk(ik_node: Any) -> None:
    """With multibody_zmp_tracking set at run time the node solves every chunk of a walk.

    Each correction is handed over to the next chunk, and no chunk is rejected.
    """
    from rclpy.parameter import Parameter

    from cipm_msgs_py import convert

    ik_node.set_parameters([Parameter("multibody_zmp_tracking", value=True)])
    assert ik_node.parameters.multibody_zmp_tracking
    chunks = planner_chunks()
    for chunk in chunks:
        ik_node.on_reference(convert.reference_chunk_to_msg(chunk))
    assert ik_node.solved == len(chunks)
    assert not ik_node.rejected
    assert ik_node._zmp_handover_before(chunks[-1]) is not None


@pytest.mark.ros
def test_main_exits_zero_on_sigint(ros_env: dict[str, str]) -> None:
    """The ik_node executable exits with status 0 on SIGINT."""
    env = dict(ros_env)
    process = subprocess.Popen(
        [sys.executable, "-c", "from cipm_planner.ik_node import main; raise SystemExit(main())"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 20.0
        # wait for the start-up log line before interrupting
        assert process.stdout is not None
        line = ""
        while time.monotonic() < deadline and "IK for" not in line:
            line = process.stdout.readline()
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=20.0) == 0
    finally:
        if process.poll() is None:
            process.kill()
