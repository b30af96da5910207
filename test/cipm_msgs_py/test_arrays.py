"""Pure array containers and checks of cipm_msgs_py.arrays."""

from __future__ import annotations

import numpy as np
import pytest

from cipm_core.errors import MessageError
from cipm_core.gait.trajectory import SupportPhase, WalkTrajectory
from cipm_msgs_py.arrays import (
    JointStateSample,
    JointTrajectoryArrays,
    ReferenceChunk,
    check_not_in_past,
    joint_order,
    sec_nanosec_to_seconds,
    seconds_to_sec_nanosec,
)
from cipm_msgs_py.names import JOINT_NAMES, NUM_JOINTS


def test_stamp_split_is_exact_on_the_physics_grid() -> None:
    """Times on the 2 ms grid map to exactly k * 2e6 ns for a long walk."""
    for k in (0, 1, 499, 500, 10_001, 123_457):
        sec, nanosec = seconds_to_sec_nanosec(k * 0.002)
        assert sec * 1_000_000_000 + nanosec == k * 2_000_000


def test_stamp_round_trip() -> None:
    """Splitting then joining a time returns the time to 1 ns."""
    for t in (0.0, 0.123456789, 12.5, 1e6 + 0.25):
        assert sec_nanosec_to_seconds(*seconds_to_sec_nanosec(t)) == pytest.approx(t, abs=1e-9)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -0.001, 2.0**31])
def test_stamp_rejects_invalid_times(bad: float) -> None:
    """NaN, inf, negative and int32-overflowing times cannot become stamps."""
    with pytest.raises(MessageError):
        seconds_to_sec_nanosec(bad)


def test_joint_order_identity_returns_none() -> None:
    """Names already in the contract order need no reordering."""
    assert joint_order(JOINT_NAMES) is None


def test_joint_order_reorders_a_permutation() -> None:
    """A permutation of the names yields the index that restores the contract order."""
    received = list(reversed(JOINT_NAMES))
    idx = joint_order(received)
    assert idx is not None
    assert [received[i] for i in idx] == list(JOINT_NAMES)


@pytest.mark.parametrize(
    "names",
    [
        JOINT_NAMES[:-1],
        (*JOINT_NAMES[:-1], "l_knee"),
        (*JOINT_NAMES[:-1], "r_ankle_yaw"),
        (*JOINT_NAMES, "extra"),
    ],
)
def test_joint_order_rejects_wrong_names(names: tuple[str, ...]) -> None:
    """Missing, repeated, unknown or extra joint names are rejected."""
    with pytest.raises(MessageError):
        joint_order(names)


def test_check_not_in_past() -> None:
    """A reference starting before now minus the tolerance is rejected; later ones pass."""
    check_not_in_past("chunk", 1.0, 1.0)
    check_not_in_past("chunk", 0.999, 1.0, tolerance=0.002)
    with pytest.raises(MessageError, match="in the past"):
        check_not_in_past("chunk", 0.99, 1.0, tolerance=0.002)


def test_joint_state_sample_rejects_nan() -> None:
    """A NaN effort makes the sample invalid."""
    effort = np.zeros(NUM_JOINTS)
    effort[3] = np.nan
    with pytest.raises(MessageError, match="non-finite"):
        JointStateSample(0.0, np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS), effort)


def test_joint_state_sample_require_detects_missing_effort() -> None:
    """require('effort') raises when no efforts were sent."""
    sample = JointStateSample(0.0, np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS), np.zeros(0))
    sample.require("position", "velocity")
    with pytest.raises(MessageError, match="effort"):
        sample.require("effort")


def test_joint_trajectory_arrays_validate_shapes_and_times() -> None:
    """Wrong widths and non-increasing times are rejected; times are start + offsets."""
    tfs = np.array([0.0, 0.002, 0.004])
    chunk = JointTrajectoryArrays(1.0, tfs, np.zeros((3, NUM_JOINTS)))
    np.testing.assert_allclose(chunk.times, 1.0 + tfs)
    assert chunk.end_time == pytest.approx(1.004)
    with pytest.raises(MessageError):
        JointTrajectoryArrays(1.0, tfs, np.zeros((3, NUM_JOINTS - 1)))
    with pytest.raises(MessageError):
        JointTrajectoryArrays(1.0, np.array([0.0, 0.002, 0.002]), np.zeros((3, NUM_JOINTS)))
    with pytest.raises(MessageError):
        JointTrajectoryArrays(1.0, tfs, np.zeros((3, NUM_JOINTS)), np.zeros((2, NUM_JOINTS)))


def _walk(n: int = 50, dt: float = 0.002) -> WalkTrajectory:
    time = 0.5 + dt * np.arange(n)
    com = np.stack([0.1 * time, 0.01 * np.sin(time), np.full(n, 0.21)], axis=1)
    left = np.stack([0.3 * time**2, np.full(n, 0.03), np.zeros(n)], axis=1)
    right = np.stack([np.zeros(n), np.full(n, -0.03), np.zeros(n)], axis=1)
    return WalkTrajectory(
        dt=dt,
        time=time,
        com_position=com,
        com_velocity=np.gradient(com, dt, axis=0),
        com_acceleration=np.zeros((n, 3)),
        zmp_reference=np.stack([time, np.zeros(n), np.zeros(n)], axis=1),
        left_foot_position=left,
        right_foot_position=right,
        left_foot_velocity=np.stack([0.6 * time, np.zeros(n), np.zeros(n)], axis=1),
        right_foot_velocity=np.zeros((n, 3)),
        support_phase=np.full(n, SupportPhase.RIGHT, dtype=np.int8),
        step_index=np.zeros(n, dtype=np.int64),
        model="cipm",
    )


def test_reference_chunk_from_walk_copies_the_slice() -> None:
    """A chunk cut from a walk starts at the slice's first time and copies its samples."""
    walk = _walk()
    chunk = ReferenceChunk.from_walk_trajectory(walk, 10, 30)
    assert len(chunk) == 20
    assert chunk.start_time == walk.time[10]
    assert chunk.time_from_start[0] == 0.0
    np.testing.assert_array_equal(chunk.com_position, walk.com_position[10:30])
    np.testing.assert_array_equal(chunk.left_foot_velocity, walk.left_foot_velocity[10:30])
    np.testing.assert_array_equal(chunk.zmp_position, walk.zmp_reference[10:30])


def test_reference_chunk_derivatives_by_differences() -> None:
    """Foot acceleration and ZMP velocity come out as the differences of linear data."""
    chunk = ReferenceChunk.from_walk_trajectory(_walk())
    np.testing.assert_allclose(chunk.acceleration[:, 1, 0], 0.6, rtol=1e-9)
    np.testing.assert_allclose(chunk.velocity[:, 3, 0], 1.0, rtol=1e-9)
    np.testing.assert_allclose(chunk.acceleration[:, 3], 0.0, atol=1e-6)


def test_reference_chunk_rejects_empty_slice() -> None:
    """An empty slice cannot be a chunk."""
    with pytest.raises(MessageError, match="empty"):
        ReferenceChunk.from_walk_trajectory(_walk(), 20, 20)


def test_stamp_to_seconds_is_the_nearest_double() -> None:
    """A stamp on the 2 ms grid reads back as the same double as k * 0.002 written out."""
    assert sec_nanosec_to_seconds(0, 600_000_000) == 0.6
    assert sec_nanosec_to_seconds(3, 680_000_000) == 3.68
