"""Pairing of joint-encoder samples with pelvis attitudes by stamp (no rclpy).

The state estimator (:class:`cipm_core.robot.estimation.StateEstimator`) needs, per sample,
the joint angles (``/joint_states``) and the pelvis orientation of the same instant (the IMU's
``/imu/data``, or the simulator's ``/odom`` for ground truth). The two arrive on their own
topics, in either order and not always both: :class:`StampPairing` keeps each half until the
other half of its stamp comes, hands the pair on once, in stamp order, and says of every joint
state it gives up why (:class:`Unpaired`).

The rules, on stamps in integer nanoseconds (exact on a physics grid):

* A joint state and an attitude of one stamp are a pair as soon as the second of them comes.
  A pair at or before the last stamp handed on is not handed on (``OUT_OF_ORDER``): paired
  samples leave in strictly increasing stamp order.
* Handing a pair on gives up the joint states still waiting at older stamps (``SUPERSEDED``):
  their attitudes can no longer be used in order.
* A joint state whose attitude has not come when a joint state more than ``wait_ns`` newer
  than it arrives is given up (``NO_ATTITUDE``: the IMU is missing or late).
* At most ``capacity`` joint states and ``capacity`` attitudes wait; beyond that the oldest
  joint state is given up (``EVICTED``) and the oldest attitude dropped. A joint state of a
  stamp that already has one waiting replaces it (``DUPLICATE``).
* An attitude at or before the last stamp handed on is dropped (its joint state, if it ever
  comes, waits and is given up by the rules above).
* Time starts at 0: a stamp below 0 is never handed on (as if a pair at -1 ns had been).

Every joint state is so either handed on in a pair, or reported unpaired exactly once, or
still waiting (:attr:`StampPairing.waiting_joint_stamps`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from cipm_core.errors import MessageError, ParameterError
from cipm_core.types import FloatArray

#: Joint states (and attitudes) kept while waiting for the other half of their stamp.
PAIRING_CAPACITY = 64
#: A joint state whose attitude has not come when a joint state this much newer arrives is
#: given up [ns]: 5 ms (the feedback loop falls back and its stamp goes on; below the
#: bridge's ``feedback_max_lag``, so the bridge's pacing, which waits for that stamp, is never
#: held up by a missing IMU).
PAIRING_WAIT_NS = 5_000_000


class Unpaired(enum.Enum):
    """Why a joint state was given up without an attitude."""

    NO_ATTITUDE = "no attitude"
    """No attitude of its stamp by the time a joint state more than the wait newer came."""
    OUT_OF_ORDER = "out of order"
    """Both halves came, at or before the last stamp handed on."""
    SUPERSEDED = "superseded"
    """A pair of a newer stamp was handed on while it waited."""
    EVICTED = "evicted"
    """More than the capacity of joint states waited; it was the oldest."""
    DUPLICATE = "duplicate"
    """A joint state of the same stamp came while it waited and replaced it."""


@dataclass(frozen=True)
class PairedSample:
    """A joint state and the pelvis attitude of its stamp.

    Attributes:
        stamp_ns: The common stamp [ns].
        joint_positions: Joint angles, as added (contract order, shape (12,)) [rad].
        pelvis_orientation: Pelvis orientation, as added (x, y, z, w), shape (4,).
    """

    stamp_ns: int
    joint_positions: FloatArray
    pelvis_orientation: FloatArray


@dataclass(frozen=True)
class UnpairedSample:
    """A joint state given up.

    Attributes:
        stamp_ns: Its stamp [ns].
        reason: Why.
    """

    stamp_ns: int
    reason: Unpaired


@dataclass(frozen=True)
class PairingOutcome:
    """What one added sample did.

    Attributes:
        paired: The pair it completed, to use now; None if none.
        unpaired: The joint states it made the pairing give up, each once.
    """

    paired: PairedSample | None = None
    unpaired: tuple[UnpairedSample, ...] = ()

    def stamps(self, reason: Unpaired) -> tuple[int, ...]:
        """The stamps [ns] of the joint states given up for ``reason``, in the order given up."""
        return tuple(u.stamp_ns for u in self.unpaired if u.reason is reason)


def _stamp(stamp_ns: object) -> int:
    if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, (int, np.integer)):
        raise MessageError(f"stamp_ns {stamp_ns!r} must be an integer number of nanoseconds")
    return int(stamp_ns)


class StampPairing:
    """Joint states + attitudes -> pairs of one stamp, in stamp order (module docstring).

    Args:
        capacity: Joint states, and attitudes, kept waiting at most (>= 1).
        wait_ns: How much newer a joint state may come before an older one still without its
            attitude is given up [ns] (>= 0).

    Raises:
        ParameterError: A capacity below 1 or a negative wait.
    """

    def __init__(self, capacity: int = PAIRING_CAPACITY, wait_ns: int = PAIRING_WAIT_NS) -> None:
        for name, value, least in (("capacity", capacity, 1), ("wait_ns", wait_ns, 0)):
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ParameterError(f"{name} {value!r} must be an integer >= {least}")
        self.capacity = capacity
        self.wait_ns = wait_ns
        self._joint_states: dict[int, FloatArray] = {}  # stamp [ns] -> joint positions
        self._attitudes: dict[int, FloatArray] = {}  # stamp [ns] -> pelvis quaternion
        self._last_paired_ns = -1  # [ns] time starts at 0

    @property
    def last_paired_ns(self) -> int:
        """The stamp of the last pair handed on [ns]; -1 before the first."""
        return self._last_paired_ns

    @property
    def waiting_joint_stamps(self) -> tuple[int, ...]:
        """Stamps of the joint states waiting for their attitude [ns], oldest first."""
        return tuple(sorted(self._joint_states))

    def add_joint_state(self, stamp_ns: int, joint_positions: FloatArray) -> PairingOutcome:
        """A joint-encoder sample: paired with a waiting attitude of its stamp, else kept.

        Args:
            stamp_ns: Its stamp [ns].
            joint_positions: Joint angles (contract order, shape (12,)) [rad], kept as given.

        Returns:
            The pair it completed, or the joint states given up while it is kept.

        Raises:
            MessageError: A stamp that is not an integer (nothing changes).
        """
        key = _stamp(stamp_ns)
        attitude = self._attitudes.pop(key, None)
        if attitude is not None:
            return self._pair(key, joint_positions, attitude)
        unpaired: list[UnpairedSample] = []
        if key in self._joint_states:
            unpaired.append(UnpairedSample(key, Unpaired.DUPLICATE))
        self._joint_states[key] = joint_positions
        stale = sorted(k for k in self._joint_states if key - k > self.wait_ns)
        for old in stale:
            del self._joint_states[old]
            unpaired.append(UnpairedSample(old, Unpaired.NO_ATTITUDE))
        while len(self._joint_states) > self.capacity:
            oldest = min(self._joint_states)
            del self._joint_states[oldest]
            unpaired.append(UnpairedSample(oldest, Unpaired.EVICTED))
        return PairingOutcome(unpaired=tuple(unpaired))

    def add_attitude(self, stamp_ns: int, pelvis_orientation: FloatArray) -> PairingOutcome:
        """A pelvis attitude: paired with a waiting joint state of its stamp, else kept.

        Args:
            stamp_ns: Its stamp [ns].
            pelvis_orientation: Pelvis orientation (x, y, z, w), shape (4,), kept as given.

        Returns:
            The pair it completed, if any.

        Raises:
            MessageError: A stamp that is not an integer (nothing changes).
        """
        key = _stamp(stamp_ns)
        positions = self._joint_states.pop(key, None)
        if positions is not None:
            return self._pair(key, positions, pelvis_orientation)
        if key > self._last_paired_ns:
            self._attitudes[key] = pelvis_orientation
            while len(self._attitudes) > self.capacity:
                del self._attitudes[min(self._attitudes)]
        return PairingOutcome()

    def _pair(self, key: int, positions: FloatArray, attitude: FloatArray) -> PairingOutcome:
        """Both halves of stamp ``key`` are here: hand them on if in order."""
        if key <= self._last_paired_ns:
            return PairingOutcome(unpaired=(UnpairedSample(key, Unpaired.OUT_OF_ORDER),))
        self._last_paired_ns = key
        older = sorted(k for k in self._joint_states if k < key)
        for old in older:
            del self._joint_states[old]
        return PairingOutcome(
            paired=PairedSample(key, positions, attitude),
            unpaired=tuple(UnpairedSample(k, Unpaired.SUPERSEDED) for k in older),
        )


__all__ = [
    "PAIRING_CAPACITY",
    "PAIRING_WAIT_NS",
    "PairedSample",
    "PairingOutcome",
    "StampPairing",
    "Unpaired",
    "UnpairedSample",
]
