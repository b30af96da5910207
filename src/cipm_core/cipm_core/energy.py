"""Energy accounting of a walk from joint-state samples (pure library, no rclpy).

Measures, per joint and in total (``MEASURES``, all integrated over time):

============================ ======= ====================================================
name                          unit    integrand
============================ ======= ====================================================
``abs_torque_integral``       N·m·s   ``|tau|`` (the paper's measure, eq. 9: motor current
                                      taken proportional to torque)
``abs_mechanical_work``       J       ``|tau * omega|``
``positive_mechanical_work``  J       ``max(tau * omega, 0)`` (work the motors put in)
``copper_loss``               J       ``R * i^2`` with ``i = tau / (k_t * N)``
``electrical_energy``         J       ``max(P, 0)``, ``P = tau * omega + R * i^2``: energy
                                      drawn from the supply, no regeneration (hobby servo
                                      drivers do not feed braking energy back)
``electrical_energy_net``     J       ``P``: the same with ideal regeneration
============================ ======= ====================================================

Integration rule: **backward rectangle** (zero-order hold). A simulator holds each joint torque
constant over its physics step and reports it at the end of the step, so sample ``k``
(time ``t_k``) stands for the interval ``(t_{k-1}, t_k]``: its integrand is weighted by
``t_k - t_{k-1}``. For ``|tau|`` this is exact for a zero-order-hold torque. The first sample
after a start or a reset has no predecessor: it only starts the clock (weight 0).
:func:`integrate_offline` applies the same rule to whole arrays, so an online run and an
offline integration of the simulator's own torques agree to rounding.

Stamp anomalies (compared on a 1 ns grid, the resolution of a ROS stamp):

* **duplicate**: same stamp as the last accepted sample: skipped, counted;
* **out of order**: earlier than the last accepted sample: skipped, counted;
* **gap**: ``t_k - t_{k-1} > expected_dt * (1 + gap_tolerance)``: counted, and its length
  beyond ``expected_dt`` added to ``gap_time``. With ``integrate_gaps`` (default) the sample is
  weighted by the whole interval: the torque held over the missing samples is the best
  estimate of what they carried, and leaving the interval out would bias every total low.
  Without it the sample is weighted by ``expected_dt`` only (the missing samples contribute
  nothing). Either way the count says the totals are not from a complete record.

Support phases: each sample may carry a ``SupportPhase`` value (0 double, 1 left, 2 right) or
``PHASE_UNKNOWN`` (-1); totals are also kept per bucket ``double``, ``single`` and
``unknown`` (``PHASE_BUCKETS``), using the phase of the sample (the phase that was active over
the interval the sample closes). The callers take the phases from the reference feet's
contact states (:func:`cipm_core.robot.support.support_phase_of_contacts`): with heel-strike
and toe-off, a foot rotating on its toe or heel edge still supports, so its time counts as
double support, as the plan has it.

Cost of transport: ``E / (m g d)`` for any measure in joules, with ``d`` the horizontal
distance between the first and the last base position given (straight-line displacement,
so lateral sway does not count as distance walked).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cipm_core.constants import GRAVITY, PHYSICS_DT
from cipm_core.errors import MessageError, ParameterError
from cipm_core.robot.description import default_robot_dimensions
from cipm_core.types import FloatArray
from cipm_core.validation import check_dataclass_fields, float_array, integer

MEASURES: Final[tuple[str, ...]] = (
    "abs_torque_integral",
    "abs_mechanical_work",
    "positive_mechanical_work",
    "copper_loss",
    "electrical_energy",
    "electrical_energy_net",
)
MEASURE_UNITS: Final[dict[str, str]] = {
    "abs_torque_integral": "N·m·s",
    "abs_mechanical_work": "J",
    "positive_mechanical_work": "J",
    "copper_loss": "J",
    "electrical_energy": "J",
    "electrical_energy_net": "J",
}
PHASE_BUCKETS: Final[tuple[str, ...]] = ("double", "single", "unknown")
PHASE_UNKNOWN: Final[int] = -1
_DOUBLE, _SINGLE, _UNKNOWN = range(len(PHASE_BUCKETS))
_STAMP_RESOLUTION = 1e-9  # [s] a ROS stamp counts nanoseconds


def _finite_positive(name: str, value: float, allow_zero: bool = False) -> None:
    if not math.isfinite(value) or value < 0.0 or (value == 0.0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ParameterError(f"{name} = {value}; it must be finite and {bound}")


@dataclass(frozen=True)
class MotorModel:
    """DC motor behind a gearbox, the same for every joint.

    The defaults are those of a 6 N·m class smart servo (Dynamixel MX-64 data: 12 V, stall
    6.0 N·m at 4.1 A, 200:1 gear): ``k_t * N = 6.0 / 4.1 = 1.46 N·m/A`` at the output shaft,
    ``R = 12 V / 4.1 A = 2.9 ohm``. A 1 N·m joint torque then costs 1.36 W of copper loss.

    Attributes:
        resistance: Winding resistance R [ohm], > 0.
        torque_constant: Motor torque constant k_t at the motor shaft [N·m/A], > 0.
        gear_ratio: Gear reduction N (motor turns per joint turn) [-], > 0.
    """

    resistance: float = 2.9  # [ohm]
    torque_constant: float = 0.0073  # [N·m/A]
    gear_ratio: float = 200.0  # [-]

    def __post_init__(self) -> None:
        check_dataclass_fields(self)
        _finite_positive("motor resistance", self.resistance)
        _finite_positive("motor torque_constant", self.torque_constant)
        _finite_positive("motor gear_ratio", self.gear_ratio)

    @property
    def output_torque_constant(self) -> float:
        """Joint torque per motor current, ``k_t * N`` [N·m/A]."""
        return self.torque_constant * self.gear_ratio

    def current(self, joint_torque: ArrayLike) -> FloatArray:
        """Motor current that produces a joint torque [A] (losses in the gear neglected).

        Args:
            joint_torque: Joint torque [N·m], any shape.

        Returns:
            Current ``tau / (k_t * N)`` [A], same shape.
        """
        return np.asarray(joint_torque, dtype=np.float64) / self.output_torque_constant


@dataclass(frozen=True)
class EnergyConfig:
    """Settings of the energy integration.

    Attributes:
        joint_count: Number of joints per sample, > 0.
        expected_dt: Nominal sample period (the physics step) [s], > 0.
        gap_tolerance: A sample interval longer than ``expected_dt * (1 + gap_tolerance)``
            is a gap [-], >= 0.
        integrate_gaps: Weight a sample after a gap by the whole interval (True) or by
            ``expected_dt`` only (False).
        robot_mass: Total robot mass for the cost of transport [kg], > 0; default: the
            project's URDF (:func:`cipm_core.robot.description.default_robot_dimensions`).
        gravity: Gravitational acceleration for the cost of transport [m/s^2], > 0.
        motor: Motor constants of every joint.
    """

    joint_count: int = 12
    expected_dt: float = PHYSICS_DT  # [s]
    gap_tolerance: float = 0.5  # [-]
    integrate_gaps: bool = True
    robot_mass: float = field(default_factory=lambda: default_robot_dimensions().mass)  # [kg]
    gravity: float = GRAVITY  # [m/s^2]
    motor: MotorModel = field(default_factory=MotorModel)

    def __post_init__(self) -> None:
        check_dataclass_fields(self)
        if not isinstance(self.motor, MotorModel):
            raise ParameterError(f"motor {self.motor!r} must be a MotorModel")
        if self.joint_count < 1:
            raise ParameterError(f"joint_count = {self.joint_count}; it must be >= 1")
        _finite_positive("expected_dt", self.expected_dt)
        _finite_positive("gap_tolerance", self.gap_tolerance, allow_zero=True)
        _finite_positive("robot_mass", self.robot_mass)
        _finite_positive("gravity", self.gravity)

    @property
    def gap_threshold(self) -> float:
        """Interval above which a gap is reported [s]."""
        return self.expected_dt * (1.0 + self.gap_tolerance)


def power_integrands(
    velocity: ArrayLike, effort: ArrayLike, motor: MotorModel
) -> FloatArray:
    """Evaluate every measure's integrand for samples of joint velocity and torque.

    Args:
        velocity: Joint velocities, shape (..., J) [rad/s].
        effort: Joint torques, same shape [N·m].
        motor: Motor constants.

    Returns:
        Integrands, shape (..., len(MEASURES), J), in ``MEASURES`` order
        ([N·m] for the first, [W] for the others).
    """
    omega = np.asarray(velocity, dtype=np.float64)
    tau = np.asarray(effort, dtype=np.float64)
    mechanical = tau * omega
    copper = motor.resistance * np.square(motor.current(tau))
    electrical = mechanical + copper
    return np.stack(
        [
            np.abs(tau),
            np.abs(mechanical),
            np.maximum(mechanical, 0.0),
            copper,
            np.maximum(electrical, 0.0),
            electrical,
        ],
        axis=-2,
    )


def _bucket_of(phase: NDArray[np.int64]) -> NDArray[np.int64]:
    """Map SupportPhase values (0, 1, 2, -1) to bucket indices (double, single, unknown)."""
    bucket = np.full(phase.shape, _UNKNOWN, dtype=np.int64)
    bucket[phase == 0] = _DOUBLE
    bucket[(phase == 1) | (phase == 2)] = _SINGLE
    return bucket


@dataclass(frozen=True)
class EnergyTotals:
    """A snapshot of the integrated energy.

    Attributes:
        by_phase: Totals, shape (len(PHASE_BUCKETS), len(MEASURES), J), units per
            ``MEASURE_UNITS``.
        phase_duration: Integrated time per phase bucket, shape (len(PHASE_BUCKETS),) [s].
        joint_names: Joint names, length J (may be empty if unknown).
        samples: Samples accepted.
        duplicates: Samples skipped because their stamp repeated the last one.
        out_of_order: Samples skipped because their stamp was earlier than the last one.
        gaps: Intervals longer than the gap threshold.
        gap_time: Sum over gaps of the interval length beyond ``expected_dt`` [s].
        first_time: Stamp of the first accepted sample [s] (NaN if none).
        last_time: Stamp of the last accepted sample [s] (NaN if none).
        distance: Horizontal distance between the first and last base positions [m].
        robot_mass: Robot mass used for the cost of transport [kg].
        gravity: Gravity used for the cost of transport [m/s^2].
    """

    by_phase: FloatArray
    phase_duration: FloatArray
    joint_names: tuple[str, ...]
    samples: int
    duplicates: int
    out_of_order: int
    gaps: int
    gap_time: float
    first_time: float
    last_time: float
    distance: float
    robot_mass: float
    gravity: float

    @property
    def per_joint(self) -> FloatArray:
        """Totals over all phases, shape (len(MEASURES), J)."""
        return np.asarray(self.by_phase.sum(axis=0), dtype=np.float64)

    @property
    def duration(self) -> float:
        """Integrated time [s] (sum of the sample weights)."""
        return float(self.phase_duration.sum())

    def joint(self, measure: str) -> FloatArray:
        """Per-joint totals of one measure, shape (J,).

        Raises:
            KeyError: If the measure is not one of ``MEASURES``.
        """
        return np.asarray(self.per_joint[_measure_index(measure)], dtype=np.float64)

    def total(self, measure: str, phase: str | None = None) -> float:
        """Sum over joints of one measure, over all phases or one bucket.

        Args:
            measure: One of ``MEASURES``.
            phase: ``None`` for all phases, else one of ``PHASE_BUCKETS``.

        Raises:
            KeyError: If the measure or the phase is unknown.
        """
        index = _measure_index(measure)
        if phase is None:
            return float(self.by_phase[:, index].sum())
        if phase not in PHASE_BUCKETS:
            raise KeyError(f"phase {phase!r} unknown; allowed: {PHASE_BUCKETS}")
        return float(self.by_phase[PHASE_BUCKETS.index(phase), index].sum())

    def cost_of_transport(self, measure: str = "electrical_energy") -> float:
        """Dimensionless cost of transport ``E / (m g d)`` of an energy measure.

        Args:
            measure: A measure in joules (not ``abs_torque_integral``).

        Returns:
            The cost of transport, NaN if no distance was walked.

        Raises:
            KeyError: If the measure is unknown or not an energy.
        """
        if MEASURE_UNITS.get(measure) != "J":
            raise KeyError(f"{measure!r} is not an energy measure; use one in joules")
        if self.distance <= 0.0:
            return math.nan
        return self.total(measure) / (self.robot_mass * self.gravity * self.distance)

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible summary: counts, totals per measure, joint and phase, CoT."""
        names = self.joint_names or tuple(f"joint_{k}" for k in range(self.by_phase.shape[2]))
        per_joint = self.per_joint
        return {
            "samples": self.samples,
            "duplicates": self.duplicates,
            "out_of_order": self.out_of_order,
            "gaps": self.gaps,
            "gap_time_s": self.gap_time,
            "first_time_s": None if math.isnan(self.first_time) else self.first_time,
            "last_time_s": None if math.isnan(self.last_time) else self.last_time,
            "duration_s": self.duration,
            "phase_duration_s": dict(
                zip(PHASE_BUCKETS, self.phase_duration.tolist(), strict=True)
            ),
            "distance_m": self.distance,
            "robot_mass_kg": self.robot_mass,
            "units": dict(MEASURE_UNITS),
            "total": {m: self.total(m) for m in MEASURES},
            "total_by_phase": {
                p: {m: self.total(m, p) for m in MEASURES} for p in PHASE_BUCKETS
            },
            "per_joint": {
                m: dict(zip(names, per_joint[i].tolist(), strict=True))
                for i, m in enumerate(MEASURES)
            },
            "cost_of_transport": {
                m: _none_if_nan(self.cost_of_transport(m))
                for m in MEASURES
                if MEASURE_UNITS[m] == "J"
            },
        }


def _none_if_nan(value: float) -> float | None:
    return None if math.isnan(value) else value


def _measure_index(measure: str) -> int:
    try:
        return MEASURES.index(measure)
    except ValueError:
        raise KeyError(f"measure {measure!r} unknown; allowed: {MEASURES}") from None


@dataclass(frozen=True)
class SampleReport:
    """What happened to the samples of one ``add_samples`` call.

    Attributes:
        accepted: Samples integrated.
        duplicates: Samples skipped as duplicates.
        out_of_order: Samples skipped as out of order.
        gaps: Gaps found before accepted samples.
    """

    accepted: int
    duplicates: int
    out_of_order: int
    gaps: int


class EnergyIntegrator:
    """Running integration of joint-state samples (see the module docstring for the rules).

    Args:
        config: Integration settings and motor constants.
        joint_names: Names of the joints, for summaries (length ``config.joint_count``).

    Raises:
        ParameterError: If the joint names do not match the joint count.
    """

    def __init__(
        self, config: EnergyConfig | None = None, joint_names: tuple[str, ...] = ()
    ) -> None:
        if config is not None and not isinstance(config, EnergyConfig):
            raise ParameterError(f"config {config!r} must be an EnergyConfig or None")
        self._config = config or EnergyConfig()
        if not isinstance(joint_names, tuple) or not all(
            isinstance(name, str) for name in joint_names
        ):
            raise ParameterError(f"joint_names {joint_names!r} must be a tuple of str")
        if joint_names and len(joint_names) != self._config.joint_count:
            raise ParameterError(
                f"{len(joint_names)} joint names for joint_count {self._config.joint_count}"
            )
        self._joint_names = tuple(joint_names)
        self.reset()

    @property
    def config(self) -> EnergyConfig:
        """The settings in use."""
        return self._config

    def reconfigure(self, config: EnergyConfig) -> None:
        """Use new settings from the next sample on; the totals so far are kept.

        Raises:
            ParameterError: If the joint count changes (the totals would not fit).
        """
        if not isinstance(config, EnergyConfig):
            raise ParameterError(f"config {config!r} must be an EnergyConfig")
        if config.joint_count != self._config.joint_count:
            raise ParameterError(
                f"joint_count cannot change from {self._config.joint_count} to"
                f" {config.joint_count} while integrating; reset with a new integrator"
            )
        self._config = config

    def reset(self) -> None:
        """Zero all totals and counters and forget the last stamp and the start position."""
        j = self._config.joint_count
        self._by_phase = np.zeros((len(PHASE_BUCKETS), len(MEASURES), j))
        self._phase_duration = np.zeros(len(PHASE_BUCKETS))
        self._samples = 0
        self._duplicates = 0
        self._out_of_order = 0
        self._gaps = 0
        self._gap_time = 0.0
        self._first_time = math.nan
        self._last_time = math.nan
        self._start_position: FloatArray | None = None
        self._position: FloatArray | None = None

    def update_position(self, base_position: ArrayLike) -> None:
        """Record the base position for the distance walked (first call = start).

        Args:
            base_position: Base position in the world frame, shape (2,) or (3,) [m];
                only x and y are used.

        Raises:
            MessageError: If the position is not finite or too short.
        """
        try:
            xy = float_array("base position", base_position, (None,), MessageError)[:2]
        except MessageError:
            xy = np.full(1, np.nan)
        if xy.shape != (2,) or not np.all(np.isfinite(xy)):
            raise MessageError(f"base position {base_position!r} must hold finite x and y")
        if self._start_position is not None and not np.all(
            np.isfinite(xy - self._start_position)
        ):
            raise MessageError(
                f"base position {base_position!r} is too far from the start "
                f"{self._start_position} m: the distance walked overflows"
            )
        if self._start_position is None:
            self._start_position = xy.copy()
        self._position = xy.copy()

    def add_sample(
        self, time: float, velocity: ArrayLike, effort: ArrayLike, phase: int = PHASE_UNKNOWN
    ) -> SampleReport:
        """Integrate one sample.

        Args:
            time: Sample stamp [s].
            velocity: Joint velocities, shape (J,) [rad/s].
            effort: Joint torques, shape (J,) [N·m].
            phase: ``SupportPhase`` value active over the interval the sample closes, or
                ``PHASE_UNKNOWN``.

        Returns:
            What happened to the sample.

        Raises:
            MessageError: If a value is not finite or a shape is wrong (nothing is integrated).
        """
        j = self._config.joint_count
        return self.add_samples(
            float_array("time", [time] if not isinstance(time, (str, bytes)) else time,
                        (1,), MessageError, finite=False),
            float_array("velocity", velocity, (j,), MessageError, finite=False)[np.newaxis],
            float_array("effort", effort, (j,), MessageError, finite=False)[np.newaxis],
            np.array([integer("phase", phase, MessageError)], dtype=np.int64),
        )

    def add_samples(
        self,
        times: ArrayLike,
        velocities: ArrayLike,
        efforts: ArrayLike,
        phases: ArrayLike | None = None,
    ) -> SampleReport:
        """Integrate a batch of samples in arrival order (vectorised; same result as one by one).

        Args:
            times: Stamps, shape (N,) [s], in arrival order.
            velocities: Joint velocities, shape (N, J) [rad/s].
            efforts: Joint torques, shape (N, J) [N·m].
            phases: ``SupportPhase`` values, shape (N,), or ``None`` for unknown.

        Returns:
            What happened to the batch.

        Raises:
            MessageError: If any value is not finite or a shape is wrong (nothing of the
                batch is integrated).
        """
        j = self._config.joint_count
        t = float_array("times", times, (None,), MessageError, finite=False)
        n = t.shape[0]
        omega = float_array("velocities", velocities, (n, j), MessageError, finite=False)
        tau = float_array("efforts", efforts, (n, j), MessageError, finite=False)
        if n < 0 or omega.shape != (n, j) or tau.shape != (n, j):
            raise MessageError(
                f"batch shapes times {t.shape}, velocities {omega.shape}, efforts {tau.shape};"
                f" expected (N,), (N, {j}), (N, {j})"
            )
        if phases is None:
            phase = np.full(n, PHASE_UNKNOWN, dtype=np.int64)
        else:
            raw = float_array("phases", phases, (None,) * max(np.ndim(phases), 1), MessageError)
            if not np.all(np.isin(raw, (PHASE_UNKNOWN, 0, 1, 2))):
                raise MessageError(
                    f"phases must be SupportPhase values 0, 1, 2 or {PHASE_UNKNOWN} (unknown)"
                )
            phase = raw.astype(np.int64)
        if phase.shape != (n,):
            raise MessageError(f"phases have shape {phase.shape}; expected ({n},)")
        for name, values in (("times", t), ("velocities", omega), ("efforts", tau)):
            if not np.all(np.isfinite(values)):
                raise MessageError(f"{name} contain NaN or inf; samples must be finite")
        if n == 0:
            return SampleReport(0, 0, 0, 0)

        # Stamp classification: the last accepted stamp before sample k is the running
        # maximum of the earlier stamps (and of the last stamp of the previous batches),
        # because a skipped stamp is never above it.
        previous = np.empty(n)
        previous[0] = self._last_time if self._samples else -math.inf
        if n > 1:
            previous[1:] = np.maximum.accumulate(t[:-1])
            previous[1:] = np.maximum(previous[1:], previous[0])
        duplicate = np.abs(t - previous) < 0.5 * _STAMP_RESOLUTION
        out_of_order = (t < previous) & ~duplicate
        accepted = ~(duplicate | out_of_order)
        t_acc = t[accepted]
        n_acc = t_acc.shape[0]
        gaps = 0
        if n_acc:
            weights = np.empty(n_acc)
            first_time = self._first_time
            gap_time = self._gap_time
            if self._samples:
                weights[0] = t_acc[0] - self._last_time
            else:
                weights[0] = 0.0
                first_time = float(t_acc[0])
            weights[1:] = np.diff(t_acc)
            gap = weights > self._config.gap_threshold
            gaps = int(np.count_nonzero(gap))
            if gaps:
                gap_time += float(np.sum(weights[gap] - self._config.expected_dt))
                if not self._config.integrate_gaps:
                    weights[gap] = self._config.expected_dt
            integrand = power_integrands(omega[accepted], tau[accepted], self._config.motor)
            bucket = _bucket_of(phase[accepted])
            by_phase = self._by_phase.copy()
            phase_duration = self._phase_duration.copy()
            for b in range(len(PHASE_BUCKETS)):
                mask = bucket == b
                if np.any(mask):
                    w = weights[mask]
                    by_phase[b] += np.einsum("n,nmj->mj", w, integrand[mask])
                    phase_duration[b] += float(w.sum())
            if not (
                np.all(np.isfinite(by_phase))
                and np.all(np.isfinite(phase_duration))
                and math.isfinite(gap_time)
            ):
                raise MessageError(
                    "the integrated energy overflows (not finite): joint velocities or torques "
                    f"up to {np.max(np.abs(omega)):.3g} rad/s and {np.max(np.abs(tau)):.3g} N·m "
                    "are far beyond any joint's; nothing of the batch is integrated"
                )
            self._by_phase = by_phase
            self._phase_duration = phase_duration
            self._first_time = first_time
            self._gap_time = gap_time
            self._last_time = float(t_acc[-1])
            self._samples += n_acc
            self._gaps += gaps
        dup = int(np.count_nonzero(duplicate))
        ooo = int(np.count_nonzero(out_of_order))
        self._duplicates += dup
        self._out_of_order += ooo
        return SampleReport(n_acc, dup, ooo, gaps)

    def totals(self) -> EnergyTotals:
        """Snapshot of the totals so far (copies; the integrator keeps running)."""
        distance = 0.0
        if self._start_position is not None and self._position is not None:
            distance = float(np.linalg.norm(self._position - self._start_position))
        return EnergyTotals(
            by_phase=self._by_phase.copy(),
            phase_duration=self._phase_duration.copy(),
            joint_names=self._joint_names,
            samples=self._samples,
            duplicates=self._duplicates,
            out_of_order=self._out_of_order,
            gaps=self._gaps,
            gap_time=self._gap_time,
            first_time=self._first_time,
            last_time=self._last_time,
            distance=distance,
            robot_mass=self._config.robot_mass,
            gravity=self._config.gravity,
        )


def integrate_offline(
    times: ArrayLike,
    velocities: ArrayLike,
    efforts: ArrayLike,
    config: EnergyConfig | None = None,
    phases: ArrayLike | None = None,
) -> EnergyTotals:
    """Integrate a complete record at once with the same rule as :class:`EnergyIntegrator`.

    Args:
        times: Stamps, shape (N,) [s].
        velocities: Joint velocities, shape (N, J) [rad/s].
        efforts: Joint torques, shape (N, J) [N·m].
        config: Settings (``joint_count`` must be J); defaults to ``EnergyConfig()`` with
            the joint count of the data.
        phases: ``SupportPhase`` values, shape (N,), or ``None``.

    Returns:
        The totals.

    Raises:
        MessageError: A wrong shape (expected vs got), a non-numeric or non-finite value, or
            an energy that overflows.
        ParameterError: ``config`` is not an EnergyConfig.
    """
    efforts_array = float_array("efforts", efforts, (None, None), MessageError, finite=False)
    if config is None:
        config = EnergyConfig(joint_count=max(int(efforts_array.shape[-1]), 1))
    integrator = EnergyIntegrator(config)
    integrator.add_samples(times, velocities, efforts_array, phases)
    return integrator.totals()
