"""Sampled walking trajectories: the data type every part of cipm exchanges.

A :class:`WalkTrajectory` holds arrays sampled at a fixed ``dt`` (no Python lists of
objects). Frames follow REP-103: x forward, y left, z up, SI units, in the ``odom``/world
frame whose origin lies on the ground midway between the feet at the start of the walk.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cipm_core.errors import ParameterError
from cipm_core.phases import FOOT_AT_REST, ContactState, SupportPhase
from cipm_core.types import FloatArray
from cipm_core.validation import float_array, real


def foot_supports(
    foot_position: FloatArray, foot_velocity: FloatArray, tolerance: float = FOOT_AT_REST
) -> NDArray[np.bool_]:
    """Whether a flat reference foot supports at each sample: sole on the ground and at rest.

    The flat-foot case of :func:`cipm_core.robot.support.foot_contact_states` (FLAT or SWING),
    the contact a walk's flat feet default to.

    Args:
        foot_position: Sole position in the world, shape (N, 3) [m].
        foot_velocity: Sole velocity in the world, shape (N, 3) [m/s].
        tolerance: Largest height [m] and speed [m/s] of a supporting foot.

    Returns:
        Shape (N,).

    Raises:
        ParameterError: A wrong shape (expected vs got), a non-numeric value, or a
            tolerance that is not a finite number >= 0 (a NaN sample does not support).
    """
    if not real("tolerance", tolerance, "m") >= 0.0:
        raise ParameterError(f"tolerance {tolerance} must be >= 0")
    position = float_array("foot_position", foot_position, (None, 3), finite=False)
    velocity = float_array("foot_velocity", foot_velocity, position.shape, finite=False)
    squared = velocity * velocity
    # np.linalg.norm's sum, in the order numpy reduces three columns (left to right).
    speed = np.sqrt(squared[:, 0] + squared[:, 1] + squared[:, 2])
    return (position[..., 2] <= tolerance) & (speed <= tolerance)


def plan_ends_at_rest(last_phase: int, last_com_velocity: FloatArray) -> bool:
    """Whether a reference ends the way a planned walk ends: standing on both feet, at rest.

    The planner's last chunk closes the walk with a double support that brings the COM to
    rest; a reference whose last sample is anything else was cut off in mid-walk.

    Args:
        last_phase: ``SupportPhase`` of the last reference sample (from its feet's contact
            states, :func:`cipm_core.robot.support.support_phase_of_contacts`).
        last_com_velocity: Reference COM velocity at that sample, shape (3,) [m/s].
    """
    speed = float(np.linalg.norm(np.asarray(last_com_velocity, dtype=float)))
    return last_phase == SupportPhase.DOUBLE and speed <= FOOT_AT_REST


class SupportPhaseTimeline:
    """Support phase by absolute time, from reference chunks that arrive ahead of time.

    The bridge (for its stabiliser) and the energy monitor (for its single/double split) keep
    one each, filled with the support phase of every reference chunk (its feet's contact
    states, :func:`cipm_core.robot.support.support_phase_of_contacts`).
    """

    _TIME_EPSILON = 1e-9  # [s] sample times that differ by less are the same time

    def __init__(self) -> None:
        self._times = np.empty(0)
        self._phases: NDArray[np.int8] = np.empty(0, dtype=np.int8)

    @property
    def last_time(self) -> float:
        """Time of the latest buffered sample [s]; -inf when empty."""
        return float(self._times[-1]) if self._times.shape[0] else -float("inf")

    def add(self, times: FloatArray, phases: NDArray[np.int8]) -> None:
        """Buffer the phases of a chunk; they replace the samples from its first time on.

        Args:
            times: Absolute sample times, increasing, shape (N,) [s].
            phases: ``SupportPhase`` values, shape (N,).
        """
        times = np.asarray(times, dtype=float)
        phases = np.asarray(phases, dtype=np.int8)
        if times.ndim != 1 or times.shape != phases.shape or not times.size:
            raise ParameterError(
                f"support phases need matching non-empty 1-D times and phases; got shapes"
                f" {times.shape} and {phases.shape}"
            )
        keep = self._times < times[0] - self._TIME_EPSILON
        self._times = np.concatenate([self._times[keep], times])
        self._phases = np.concatenate([self._phases[keep], phases])

    def covers(self, time: float) -> bool:
        """Whether the timeline has the phase up to ``time`` [s]."""
        return self.last_time >= time - self._TIME_EPSILON

    def at(self, time: float) -> int:
        """Phase of the latest sample at or before ``time`` (double support before any)."""
        k = int(self._times.searchsorted(time + self._TIME_EPSILON)) - 1
        return int(self._phases[k]) if k >= 0 else int(SupportPhase.DOUBLE)

    def discard_before(self, time: float) -> None:
        """Drop samples no longer needed for times >= ``time``."""
        k = int(self._times.searchsorted(time + self._TIME_EPSILON)) - 2
        if k > 0:
            self._times = self._times[k:]
            self._phases = self._phases[k:]


_PITCH_FIELDS = (
    "left_foot_pitch",
    "right_foot_pitch",
    "left_foot_pitch_rate",
    "right_foot_pitch_rate",
)
_CONTACT_FIELDS = ("left_contact", "right_contact")


@dataclass(frozen=True)
class Footstep:
    """One foot placement.

    Attributes:
        index: Step number in the walk, 0 for the first foot placed.
        side: ``SupportPhase.LEFT`` or ``SupportPhase.RIGHT``: the foot that is placed.
        position_in_world: Sole-frame origin on the ground, shape (3,) [m].
        time: Time at which the foot lands [s].
    """

    index: int
    side: SupportPhase
    position_in_world: FloatArray
    time: float


@dataclass(frozen=True)
class WalkTrajectory:
    """A walk sampled at a fixed period.

    All arrays share the first dimension N (number of samples). Positions are in the world
    frame. A foot keeps a zero yaw (the robot has no hip yaw) and may pitch about the world
    y axis (heel-strike and toe-off, :mod:`cipm_core.gait.foot_motion`), so a foot pose is
    its sole-frame origin plus ``Ry(pitch)``; the flat-foot gait has zero pitch throughout.

    Attributes:
        dt: Sample period [s].
        time: Sample times, shape (N,) [s], ``time[k] = time[0] + k * dt``.
        com_position: COM position, shape (N, 3) [m].
        com_velocity: COM velocity, shape (N, 3) [m/s].
        com_acceleration: COM acceleration, shape (N, 3) [m/s^2].
        zmp_reference: Reference ZMP on the ground, shape (N, 3) [m] (z = 0). In single
            support it is the pendulum pivot.
        left_foot_position: Left sole-frame origin, shape (N, 3) [m].
        right_foot_position: Right sole-frame origin, shape (N, 3) [m].
        left_foot_velocity: Left sole-frame origin velocity, shape (N, 3) [m/s].
        right_foot_velocity: Right sole-frame origin velocity, shape (N, 3) [m/s].
        support_phase: ``SupportPhase`` values as int8, shape (N,).
        step_index: Index of the step each sample belongs to, shape (N,) int.
        footsteps: Foot placements in time order, including the two initial feet.
        model: Name of the pendulum model used in single support ("lipm", "cipm", "ipm").
        left_foot_pitch: Left sole pitch about the world y axis, shape (N,) [rad]; + toe
            down (on the toe edge), - toe up (on the heel edge). Zeros if None.
        right_foot_pitch: Right sole pitch, shape (N,) [rad]. Zeros if None.
        left_foot_pitch_rate: Its rate, shape (N,) [rad/s]. Zeros if None.
        right_foot_pitch_rate: Shape (N,) [rad/s]. Zeros if None.
        left_contact: ``ContactState`` of the left foot per sample as int8, shape (N,). If
            None: FLAT where the foot supports by the flat-foot rule (:func:`foot_supports`),
            SWING elsewhere.
        right_contact: The same for the right foot.
    """

    dt: float
    time: FloatArray
    com_position: FloatArray
    com_velocity: FloatArray
    com_acceleration: FloatArray
    zmp_reference: FloatArray
    left_foot_position: FloatArray
    right_foot_position: FloatArray
    left_foot_velocity: FloatArray
    right_foot_velocity: FloatArray
    support_phase: NDArray[np.int8]
    step_index: NDArray[np.int64]
    footsteps: tuple[Footstep, ...] = field(default_factory=tuple)
    model: str = ""
    left_foot_pitch: FloatArray = None  # type: ignore[assignment]
    right_foot_pitch: FloatArray = None  # type: ignore[assignment]
    left_foot_pitch_rate: FloatArray = None  # type: ignore[assignment]
    right_foot_pitch_rate: FloatArray = None  # type: ignore[assignment]
    left_contact: NDArray[np.int8] = None  # type: ignore[assignment]
    right_contact: NDArray[np.int8] = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        n = self.time.shape[0]
        for name in (
            "com_position",
            "com_velocity",
            "com_acceleration",
            "zmp_reference",
            "left_foot_position",
            "right_foot_position",
            "left_foot_velocity",
            "right_foot_velocity",
        ):
            shape = getattr(self, name).shape
            if shape != (n, 3):
                raise ParameterError(f"{name} has shape {shape}; expected ({n}, 3)")
        for name in _PITCH_FIELDS:
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(n))
        for name, position, velocity in (
            ("left_contact", self.left_foot_position, self.left_foot_velocity),
            ("right_contact", self.right_foot_position, self.right_foot_velocity),
        ):
            if getattr(self, name) is None:
                supports = foot_supports(position, velocity)
                contact = np.where(supports, ContactState.FLAT, ContactState.SWING)
                object.__setattr__(self, name, contact.astype(np.int8))
        for name in ("support_phase", "step_index", *_PITCH_FIELDS, *_CONTACT_FIELDS):
            shape = getattr(self, name).shape
            if shape != (n,):
                raise ParameterError(f"{name} has shape {shape}; expected ({n},)")

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.time[-1] - self.time[0])

    @property
    def flat_feet(self) -> bool:
        """Whether both soles stay flat (zero pitch) over the whole walk."""
        return not (np.any(self.left_foot_pitch) or np.any(self.right_foot_pitch))

    def single_support_mask(self) -> NDArray[np.bool_]:
        """Boolean mask of the samples in single support, shape (N,)."""
        return self.support_phase != SupportPhase.DOUBLE

    def after(self, time: float) -> WalkTrajectory:
        """The samples later than ``time`` (a replanned chunk's part still to come).

        Args:
            time: Samples at or before it are left out [s].

        Returns:
            The tail, with the same footsteps.

        Raises:
            ParameterError: No sample is later than ``time``.
        """
        first = int(np.searchsorted(self.time, time + 1e-9, side="left"))
        if first >= len(self):
            raise ParameterError(f"no sample after {time} s (the chunk ends {self.time[-1]} s)")
        names = [f.name for f in dataclasses.fields(self)
                 if isinstance(getattr(self, f.name), np.ndarray)]
        return dataclasses.replace(self, **{n: getattr(self, n)[first:] for n in names})

    @classmethod
    def concatenate(cls, chunks: Sequence[WalkTrajectory]) -> WalkTrajectory:
        """Join consecutive chunks into one trajectory.

        Args:
            chunks: Chunks in time order, with the same ``dt`` and ``model``, each starting one
                ``dt`` after the previous one ends.

        Returns:
            The joined trajectory; its footsteps are those of all chunks, in order.

        Raises:
            ParameterError: No chunks, a different dt, or a gap or overlap in time.
        """
        if not chunks:
            raise ParameterError("concatenate needs at least one chunk")
        dt = chunks[0].dt
        for before, after in zip(chunks[:-1], chunks[1:], strict=True):
            if after.dt != dt:
                raise ParameterError(f"chunk dt {after.dt} s differs from {dt} s")
            gap = after.time[0] - before.time[-1]
            if abs(gap - dt) > 1e-9 * max(1.0, abs(after.time[0])):
                raise ParameterError(
                    f"chunks do not continue on the dt grid: gap {gap} s, expected dt {dt} s"
                )

        def join(name: str) -> NDArray[Any]:
            return np.concatenate([getattr(c, name) for c in chunks], axis=0)

        return cls(
            dt=dt,
            time=join("time"),
            com_position=join("com_position"),
            com_velocity=join("com_velocity"),
            com_acceleration=join("com_acceleration"),
            zmp_reference=join("zmp_reference"),
            left_foot_position=join("left_foot_position"),
            right_foot_position=join("right_foot_position"),
            left_foot_velocity=join("left_foot_velocity"),
            right_foot_velocity=join("right_foot_velocity"),
            support_phase=join("support_phase"),
            step_index=join("step_index"),
            footsteps=tuple(f for c in chunks for f in c.footsteps),
            model=chunks[0].model,
            **{name: join(name) for name in (*_PITCH_FIELDS, *_CONTACT_FIELDS)},
        )
