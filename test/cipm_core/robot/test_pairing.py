"""Pairing of joint states with pelvis attitudes by stamp (cipm_core.robot.pairing)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cipm_core.errors import MessageError, ParameterError
from cipm_core.robot.pairing import (
    PAIRING_CAPACITY,
    PAIRING_WAIT_NS,
    PairingOutcome,
    StampPairing,
    Unpaired,
)

MS = 1_000_000  # [ns]
STEP_NS = 2 * MS  # the bridge's physics step


def joints(stamp_ns: int) -> np.ndarray:
    """Joint angles that name their stamp, shape (12,) [rad]."""
    return np.full(12, float(stamp_ns))


def attitude(stamp_ns: int) -> np.ndarray:
    """A quaternion (x, y, z, w) that names its stamp in x, shape (4,)."""
    return np.array([float(stamp_ns), 0.0, 0.0, 1.0])


def test_a_joint_state_pairs_with_an_attitude_that_came_first() -> None:
    """An attitude waits; the joint state of its stamp completes the pair."""
    pairing = StampPairing()
    assert pairing.add_attitude(10 * MS, attitude(10 * MS)) == PairingOutcome()
    outcome = pairing.add_joint_state(10 * MS, joints(10 * MS))
    assert outcome.paired is not None and outcome.unpaired == ()
    assert outcome.paired.stamp_ns == 10 * MS
    np.testing.assert_array_equal(outcome.paired.joint_positions, joints(10 * MS))
    np.testing.assert_array_equal(outcome.paired.pelvis_orientation, attitude(10 * MS))
    assert pairing.last_paired_ns == 10 * MS


def test_an_attitude_pairs_with_a_joint_state_that_came_first() -> None:
    """A joint state waits; the attitude of its stamp completes the pair."""
    pairing = StampPairing()
    assert pairing.add_joint_state(10 * MS, joints(10 * MS)).paired is None
    assert pairing.waiting_joint_stamps == (10 * MS,)
    outcome = pairing.add_attitude(10 * MS, attitude(10 * MS))
    assert outcome.paired is not None and outcome.paired.stamp_ns == 10 * MS
    assert pairing.waiting_joint_stamps == ()


def test_a_joint_state_is_given_up_only_beyond_the_wait() -> None:
    """No attitude: given up when a joint state more than the wait newer comes, not at it."""
    pairing = StampPairing(wait_ns=5 * MS)
    pairing.add_joint_state(10 * MS, joints(10 * MS))
    assert pairing.add_joint_state(15 * MS, joints(15 * MS)).unpaired == ()
    outcome = pairing.add_joint_state(15 * MS + 1, joints(15 * MS + 1))
    assert outcome.stamps(Unpaired.NO_ATTITUDE) == (10 * MS,)
    assert pairing.waiting_joint_stamps == (15 * MS, 15 * MS + 1)


def test_a_pair_at_or_before_the_last_one_is_out_of_order() -> None:
    """Both halves of a stamp not after the last pair handed on: reported, not handed on."""
    pairing = StampPairing()
    pairing.add_joint_state(20 * MS, joints(20 * MS))
    pairing.add_attitude(20 * MS, attitude(20 * MS))
    pairing.add_joint_state(20 * MS, joints(20 * MS))  # the same stamp again
    outcome = pairing.add_attitude(20 * MS, attitude(20 * MS))
    assert outcome.paired is None
    assert outcome.stamps(Unpaired.OUT_OF_ORDER) == (20 * MS,)


def test_a_pair_gives_up_the_older_joint_states_waiting() -> None:
    """Joint states older than a pair handed on are given up as superseded."""
    pairing = StampPairing()
    pairing.add_joint_state(2 * MS, joints(2 * MS))
    pairing.add_joint_state(4 * MS, joints(4 * MS))
    pairing.add_attitude(6 * MS, attitude(6 * MS))
    outcome = pairing.add_joint_state(6 * MS, joints(6 * MS))
    assert outcome.paired is not None and outcome.paired.stamp_ns == 6 * MS
    assert outcome.stamps(Unpaired.SUPERSEDED) == (2 * MS, 4 * MS)
    assert pairing.waiting_joint_stamps == ()


def test_an_attitude_at_or_before_the_last_pair_is_dropped() -> None:
    """A late attitude is not kept: its joint state, coming after it, waits alone."""
    pairing = StampPairing()
    pairing.add_attitude(10 * MS, attitude(10 * MS))
    pairing.add_joint_state(10 * MS, joints(10 * MS))
    pairing.add_attitude(8 * MS, attitude(8 * MS))
    assert pairing.add_joint_state(8 * MS, joints(8 * MS)) == PairingOutcome()
    assert pairing.waiting_joint_stamps == (8 * MS,)


def test_a_negative_stamp_is_never_handed_on() -> None:
    """Time starts at 0: a pair stamped before it is out of order, a stamp of 0 pairs."""
    pairing = StampPairing()
    pairing.add_joint_state(-1, joints(-1))
    assert pairing.add_attitude(-1, attitude(-1)).stamps(Unpaired.OUT_OF_ORDER) == (-1,)
    pairing.add_joint_state(0, joints(0))
    assert pairing.add_attitude(0, attitude(0)).paired is not None


def test_the_oldest_joint_state_beyond_the_capacity_is_evicted() -> None:
    """More than ``capacity`` joint states waiting: the oldest goes, reported as evicted."""
    pairing = StampPairing(capacity=3, wait_ns=10**12)
    for k in range(3):
        assert pairing.add_joint_state(k * MS, joints(k * MS)).unpaired == ()
    outcome = pairing.add_joint_state(3 * MS, joints(3 * MS))
    assert outcome.stamps(Unpaired.EVICTED) == (0,)
    assert pairing.waiting_joint_stamps == (MS, 2 * MS, 3 * MS)


def test_the_oldest_attitude_beyond_the_capacity_is_dropped() -> None:
    """More than ``capacity`` attitudes waiting: the oldest's joint state finds none."""
    pairing = StampPairing(capacity=2)
    for k in range(3):
        pairing.add_attitude(k * MS, attitude(k * MS))
    assert pairing.add_joint_state(0, joints(0)).paired is None
    assert pairing.add_joint_state(MS, joints(MS)).paired is not None


def test_a_second_joint_state_of_a_stamp_replaces_the_first() -> None:
    """The waiting joint state is given up as a duplicate; the new one pairs."""
    pairing = StampPairing()
    pairing.add_joint_state(4 * MS, joints(1))
    assert pairing.add_joint_state(4 * MS, joints(2)).stamps(Unpaired.DUPLICATE) == (4 * MS,)
    outcome = pairing.add_attitude(4 * MS, attitude(4 * MS))
    assert outcome.paired is not None
    np.testing.assert_array_equal(outcome.paired.joint_positions, joints(2))


def test_the_defaults_are_the_planners() -> None:
    """64 samples kept, 5 ms of wait."""
    pairing = StampPairing()
    assert (pairing.capacity, pairing.wait_ns) == (PAIRING_CAPACITY, PAIRING_WAIT_NS)
    assert (PAIRING_CAPACITY, PAIRING_WAIT_NS) == (64, 5 * MS)


@pytest.mark.parametrize("arguments", [{"capacity": 0}, {"wait_ns": -1}, {"capacity": True},
                                       {"wait_ns": 0.5}])
def test_bad_settings_are_refused(arguments: dict[str, object]) -> None:
    """A capacity below 1, a negative wait, or a non-integer raises ParameterError."""
    with pytest.raises(ParameterError):
        StampPairing(**arguments)  # type: ignore[arg-type]


@pytest.mark.parametrize("stamp", [1.0, True, "5"])
def test_a_stamp_that_is_not_an_integer_is_refused(stamp: object) -> None:
    """Stamps are integer nanoseconds: anything else raises MessageError, nothing changes."""
    pairing = StampPairing()
    with pytest.raises(MessageError):
        pairing.add_joint_state(stamp, joints(0))  # type: ignore[arg-type]
    with pytest.raises(MessageError):
        pairing.add_attitude(stamp, attitude(0))  # type: ignore[arg-type]
    assert pairing.waiting_joint_stamps == ()


# One event: (True: a joint state, False: an attitude; stamp in physics steps).
events = st.lists(st.tuples(st.booleans(), st.integers(0, 40)), max_size=80)


@settings(max_examples=300, deadline=None)
@given(events=events, capacity=st.integers(1, 8), wait_steps=st.integers(0, 6))
def test_every_joint_state_is_paired_or_reported_once(
    events: list[tuple[bool, int]], capacity: int, wait_steps: int
) -> None:
    """Any arrival order, samples missing or repeated: each joint state is accounted once.

    Each joint state added is exactly one of: handed on with the attitude of its stamp,
    reported unpaired once, still waiting. Pairs leave in strictly increasing stamp order;
    one given up for lack of an attitude had a joint state more than the wait newer come.
    """
    pairing = StampPairing(capacity=capacity, wait_ns=wait_steps * STEP_NS)
    added: list[int] = []  # joint-state stamps, in the order added
    accounted: list[int] = []
    paired: list[int] = []
    for is_joint, step in events:
        stamp = step * STEP_NS
        if is_joint:
            added.append(stamp)
            outcome = pairing.add_joint_state(stamp, joints(stamp))
        else:
            outcome = pairing.add_attitude(stamp, attitude(stamp))
        if outcome.paired is not None:
            sample = outcome.paired
            np.testing.assert_array_equal(sample.joint_positions, joints(sample.stamp_ns))
            np.testing.assert_array_equal(sample.pelvis_orientation, attitude(sample.stamp_ns))
            paired.append(sample.stamp_ns)
            accounted.append(sample.stamp_ns)
        for given_up in outcome.unpaired:
            accounted.append(given_up.stamp_ns)
            if given_up.reason is Unpaired.NO_ATTITUDE:
                assert max(added) - given_up.stamp_ns > pairing.wait_ns
    accounted.extend(pairing.waiting_joint_stamps)
    assert sorted(accounted) == sorted(added)
    assert paired == sorted(set(paired))
    assert len(pairing.waiting_joint_stamps) <= capacity


@st.composite
def two_streams(draw: st.DrawFn) -> tuple[int, list[tuple[bool, int]]]:
    """Joint states and attitudes of the same stamps, each stream in stamp order.

    Interleaved any way with the attitudes at most the wait behind and at most the capacity
    ahead; returns (wait [steps], events).
    """
    count = draw(st.integers(1, 60))
    wait_steps = draw(st.integers(0, 4))
    capacity = PAIRING_CAPACITY
    order: list[tuple[bool, int]] = []
    joint, imu = 0, 0
    while joint < count or imu < count:
        # The next joint state may come if no attitude older than it by more than the wait
        # is still missing; the next attitude if fewer than the capacity wait.
        joint_ok = joint < count and imu >= joint - wait_steps
        imu_ok = imu < count and imu - joint < capacity
        take_joint = joint_ok and (not imu_ok or draw(st.booleans()))
        if take_joint:
            order.append((True, joint))
            joint += 1
        else:
            order.append((False, imu))
            imu += 1
    return wait_steps, order


@settings(max_examples=300, deadline=None)
@given(streams=two_streams())
def test_arrival_order_within_the_window_does_not_matter(
    streams: tuple[int, list[tuple[bool, int]]],
) -> None:
    """Within the wait and the capacity, the order of arrival does not matter.

    Two in-order streams, interleaved in any way: every joint state is paired with the
    attitude of its stamp, in stamp order, none given up.
    """
    wait_steps, order = streams
    pairing = StampPairing(wait_ns=wait_steps * STEP_NS)
    paired: list[int] = []
    for is_joint, step in order:
        stamp = step * STEP_NS
        add = pairing.add_joint_state if is_joint else pairing.add_attitude
        outcome = add(stamp, joints(stamp) if is_joint else attitude(stamp))
        assert outcome.unpaired == ()
        if outcome.paired is not None:
            np.testing.assert_array_equal(outcome.paired.pelvis_orientation, attitude(stamp))
            paired.append(outcome.paired.stamp_ns)
    count = sum(1 for is_joint, _ in order if is_joint)
    assert paired == [k * STEP_NS for k in range(count)]
