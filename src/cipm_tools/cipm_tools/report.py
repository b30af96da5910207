"""Energy report and Fig. 5 / Fig. 6 from rosbag2 bags of walking runs (pure library + CLI).

Any rosbag2 bag (mcap or sqlite3) that holds the contract's topics works, whether it was
written by :mod:`cipm_tools.recorder` or by ``ros2 bag record`` on a real robot or another
simulator; it is read with ``rosbags.highlevel.AnyReader``.

Usage::

    python -m cipm_tools.report BAG [BAG ...] --out DIR [--no-figures]

What is computed per run (a bag), see :class:`RunSummary`:
    * the time integral of |torque| (the paper's energy measure, its eq. 9) of the hip roll,
      hip pitch, knee, ankle (pitch + roll), waist joints (both legs together) and of all
      joints, in single support, in double support and over the whole run [N·m·s];
    * mechanical work, the integral of |torque * joint velocity| over all joints [J];
    * copper loss, electrical energy and cost of transport (:func:`integrate_run`, the energy
      library :mod:`cipm_core.energy` that the energy monitor uses);
    * whether the robot fell, the distance walked.

Rules (stated once, used everywhere):
    * Time base: ``header.stamp`` of each ``/joint_states`` message (sim time).
    * Integration: :mod:`cipm_core.energy` (backward rectangle: sample k stands for the
      interval (t[k-1], t[k]], the torque a physics step reports is the one it applied during
      that step), so an integral is ``sum_k |tau[k]| (t[k] - t[k-1])`` and the phase of that
      interval is the phase at t[k]. Single-support and double-support integrals add up
      exactly to the total. Duplicated or out-of-order stamps are skipped, gaps counted.
    * Support phase (:func:`support_phase_from_reference`): from the reference feet in
      ``/gait/reference`` by the one rule of cipm,
      :func:`cipm_core.robot.support.foot_contact_states` and
      :func:`~cipm_core.robot.support.support_phase_of_contacts` (a foot supports when its
      reference sole, or for a pitched foot its toe or heel edge, is on the ground and at
      rest), the rule the simulator's stabiliser and the energy monitor use too. This uses only
      stamped data, so a bag recorded without sim time works too. Bags without
      ``/gait/reference`` fall back to ``/gait/support_phase`` at its bag timestamps (a
      sample before the first message is double support).
    * Fall: the pelvis (``/odom``) drops below :attr:`ReportConfig.fall_height_fraction` of its
      initial height or tilts more than :attr:`ReportConfig.fall_tilt` at any time.
    * Complete walk (:func:`walk_end`): the reference ends at rest (the planner planned the
      walk to its stop: both feet supporting, COM at rest), ``/joint_states`` reach that end,
      the robot did not fall and no ``/joint_states`` sample is missing. A run that froze,
      fell or lost samples is *incomplete*: the table says why, and ``cipm_report`` exits 3.
    * Distance walked: horizontal distance of the pelvis between the first and the last
      ``/odom`` sample.
    * Model, step length and period of a run: from the bag's ``custom_data`` (keys
      :data:`META_KEYS`, written by the recorder and the experiment command); otherwise
      inferred from the reference (:func:`infer_model`, :func:`infer_step`).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from matplotlib.figure import Figure
from numpy.typing import NDArray
from rosbags.highlevel import AnyReader

from cipm_core.energy import (
    MEASURES,
    PHASE_BUCKETS,
    EnergyConfig,
    EnergyIntegrator,
    EnergyTotals,
    MotorModel,
)
from cipm_core.errors import CipmError, MessageError, ParameterError
from cipm_core.gait.trajectory import ContactState, SupportPhase
from cipm_core.robot import load_robot_description, parse_urdf
from cipm_core.robot.support import foot_contact_states, support_phase_of_contacts
from cipm_core.types import FloatArray
from cipm_msgs_py import names
from cipm_msgs_py.arrays import COM, LEFT_FOOT, RIGHT_FOOT, ReferenceChunk
from cipm_msgs_py.fastcdr import reference_chunk_from_cdr
from cipm_tools.bagio import jazzy_typestore
from cipm_tools.walk_check import (
    FALL_HEIGHT_FRACTION,
    FALL_TILT,
    fell,
    plan_ends_at_rest,
    tilt_from_quaternion,
    walk_end_reason,
)

#: ``custom_data`` keys of a bag that name the run (written by the recorder's ``--meta``).
META_KEYS: Mapping[str, str] = {
    "model": "cipm.model",
    "step_length": "cipm.step_length",
    "step_period": "cipm.step_period",
    "label": "cipm.label",
    "feet": "cipm.feet",
}

#: Joint groups of the table: group name -> joints (both legs together).
JOINT_GROUPS: Mapping[str, tuple[str, ...]] = {
    "hip_roll": ("l_hip_roll", "r_hip_roll"),
    "hip_pitch": ("l_hip_pitch", "r_hip_pitch"),
    "knee": ("l_knee", "r_knee"),
    "ankle": ("l_ankle_pitch", "l_ankle_roll", "r_ankle_pitch", "r_ankle_roll"),
    "waist": ("waist_pitch", "waist_roll"),
    "total": tuple(names.JOINT_NAMES),
}

#: Phases of the table: name -> label.
PHASES: Mapping[str, str] = {"ssp": "single support", "dsp": "double support", "all": "whole run"}

#: How the table names each gait's blocks (the flat-foot blocks carry no label, as before).
FEET_LABELS: Mapping[str, str] = {"flat": "flat feet", "heeltoe": "heel-strike and toe-off"}

_MONITOR_TAU_KEY = "energy/total/abs_torque_integral [N·m·s]"  # in /energy/totals
_TIME_MATCH = 1e-6  # [s] stamps closer than this are the same instant (physics dt is ms)


@dataclass(frozen=True)
class ReportConfig:
    """Thresholds of the report.

    Attributes:
        fall_height_fraction: The robot fell if the pelvis height drops below this fraction of
            its initial height [1].
        fall_tilt: The robot fell if the pelvis tilts more than this from upright [rad].
        gap_factor: A ``/joint_states`` interval longer than this many median intervals counts
            as a gap (a lost message) [1].
        motor: Motor constants for the electrical energy (same for every joint).
    """

    fall_height_fraction: float = FALL_HEIGHT_FRACTION  # [1]
    fall_tilt: float = FALL_TILT  # [rad]
    gap_factor: float = 1.5  # [1]
    motor: MotorModel = field(default_factory=MotorModel)

    def __post_init__(self) -> None:
        if not (0.0 < self.fall_height_fraction < 1.0):
            raise ParameterError(
                f"fall_height_fraction {self.fall_height_fraction} must lie in (0, 1)"
            )
        if not (0.0 < self.fall_tilt < math.pi):
            raise ParameterError(f"fall_tilt {self.fall_tilt} rad must lie in (0, pi)")
        if not (self.gap_factor > 1.0 and math.isfinite(self.gap_factor)):
            raise ParameterError(f"gap_factor {self.gap_factor} must be finite and > 1")


@dataclass(frozen=True)
class RunData:
    """The recorded signals of one run, as arrays (what the analysis needs from a bag).

    Attributes:
        path: The bag directory.
        meta: The bag's ``custom_data``.
        joint_names: Joint order of the joint arrays (the contract's order).
        joint_time: ``/joint_states`` header stamps, shape (N,) [s].
        joint_position: Joint angles, shape (N, J) [rad].
        joint_velocity: Joint velocities, shape (N, J) [rad/s].
        joint_effort: Joint torques, shape (N, J) [N·m].
        odom_time: ``/odom`` stamps, shape (M,) [s].
        base_position: Pelvis position in ``odom``, shape (M, 3) [m].
        base_orientation: Pelvis orientation quaternion (x, y, z, w), shape (M, 4).
        com_time: ``/com/measured`` stamps, shape (C,) [s].
        com_position: Measured whole-body COM in ``odom``, shape (C, 3) [m].
        reference_time: Merged ``/gait/reference`` point times, shape (R,) [s].
        reference_position: Reference points (com, left_foot, right_foot, zmp) in ``odom``,
            shape (R, 4, 3) [m].
        reference_velocity: Their velocities in ``odom``, shape (R, 4, 3) [m/s].
        phase_message_time: ``/gait/support_phase`` bag timestamps, shape (P,) [s].
        phase_message_value: ``/gait/support_phase`` values, shape (P,).
        robot_mass: Total mass from ``/robot_description``, None if the bag has no URDF [kg].
        energy_totals: Key/values of the last ``/energy/totals`` message (numbers only).
        reference_foot_pitch: Reference sole pitch of the (left, right) foot about the world
            y axis, shape (R, 2) [rad] (+ toe down); zeros (flat feet) if None.
        reference_foot_pitch_rate: Its rate, shape (R, 2) [rad/s]; zeros if None.
    """

    path: Path
    meta: Mapping[str, str]
    joint_names: tuple[str, ...]
    joint_time: FloatArray
    joint_position: FloatArray
    joint_velocity: FloatArray
    joint_effort: FloatArray
    odom_time: FloatArray
    base_position: FloatArray
    base_orientation: FloatArray
    com_time: FloatArray
    com_position: FloatArray
    reference_time: FloatArray
    reference_position: FloatArray
    reference_velocity: FloatArray
    phase_message_time: FloatArray
    phase_message_value: NDArray[np.int64]
    robot_mass: float | None
    energy_totals: Mapping[str, float] = field(default_factory=dict)
    reference_foot_pitch: FloatArray = None  # type: ignore[assignment]
    reference_foot_pitch_rate: FloatArray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        rows = self.reference_time.shape[0]
        for name in ("reference_foot_pitch", "reference_foot_pitch_rate"):
            value = getattr(self, name)
            array = np.zeros((rows, 2)) if value is None else np.asarray(value, dtype=float)
            if array.shape != (rows, 2):
                raise MessageError(f"{name} has shape {array.shape}; expected ({rows}, 2)")
            object.__setattr__(self, name, array)

    @property
    def name(self) -> str:
        """The run's label: ``custom_data`` label, else the bag directory name."""
        return self.meta.get(META_KEYS["label"], self.path.name)


def _stamp(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def _empty(*shape: int) -> FloatArray:
    return np.zeros((0, *shape)) if shape else np.zeros(0)


def _merge_reference(
    chunks: list[ReferenceChunk],
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Concatenate reference chunks; where chunks overlap, the one received last wins.

    Returns:
        Times, shape (R,) [s], positions and velocities, shape (R, 4, 3) [m], [m/s], and
        the feet's pitches and pitch rates, shape (R, 2) [rad], [rad/s].
    """
    if not chunks:
        return _empty(), _empty(4, 3), _empty(4, 3), _empty(2), _empty(2)
    times = np.concatenate([c.times for c in chunks])
    points = np.concatenate([c.position for c in chunks])
    velocities = np.concatenate([c.velocity for c in chunks])
    pitch = np.concatenate([c.foot_pitch for c in chunks])
    pitch_rate = np.concatenate([c.foot_pitch_rate for c in chunks])
    received = np.concatenate([np.full(len(c), i) for i, c in enumerate(chunks)])
    keys = np.round(times * 1e9).astype(np.int64)
    order = np.lexsort((received, keys))
    keys_sorted = keys[order]
    last_of_group = np.append(keys_sorted[1:] != keys_sorted[:-1], True)
    keep = order[last_of_group]
    return times[keep], points[keep], velocities[keep], pitch[keep], pitch_rate[keep]


def _joint_arrays(
    messages: list[Any], bag_times: list[float], joint_names: Sequence[str]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    n, j = len(messages), len(joint_names)
    time = np.empty(n)
    position = np.full((n, j), np.nan)
    velocity = np.full((n, j), np.nan)
    effort = np.full((n, j), np.nan)
    index_cache: dict[tuple[str, ...], NDArray[np.int64]] = {}
    for k, msg in enumerate(messages):
        key = tuple(msg.name)
        order = index_cache.get(key)
        if order is None:
            missing = [name for name in joint_names if name not in key]
            if missing:
                raise MessageError(f"/joint_states lacks joints {missing}; it has {list(key)}")
            order = np.array([key.index(name) for name in joint_names])
            index_cache[key] = order
        time[k] = _stamp(msg.header.stamp)
        for target, values in (
            (position, msg.position),
            (velocity, msg.velocity),
            (effort, msg.effort),
        ):
            if len(values) == len(key):
                target[k] = np.asarray(values, dtype=float)[order]
    if n > 1 and np.all(time == time[0]):
        # No header stamps (all equal): fall back to the bag timestamps.
        time = np.asarray(bag_times, dtype=float)
    return time, position, velocity, effort


def _diagnostic_numbers(msg: Any) -> dict[str, float]:
    values: dict[str, float] = {}
    for status in msg.status:
        for item in status.values:
            try:
                number = float(item.value)
            except ValueError:
                continue
            key = f"{status.name}/{item.key}" if status.name else item.key
            values[key] = number
    return values


def _robot_mass(urdf_text: str) -> float | None:
    try:
        return float(parse_urdf(urdf_text).total_mass)
    except CipmError:
        return None


def read_custom_data(path: str | Path) -> dict[str, str]:
    """The ``custom_data`` of a rosbag2 bag's ``metadata.yaml`` (empty if none)."""
    meta_path = Path(path) / "metadata.yaml"
    if not meta_path.is_file():
        return {}
    info = yaml.safe_load(meta_path.read_text()).get("rosbag2_bagfile_information", {})
    return {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}


def load_run(path: str | Path) -> RunData:
    """Read the signals of one run from a rosbag2 bag directory.

    Args:
        path: The bag directory (holding ``metadata.yaml``).

    Returns:
        The run's arrays; topics absent from the bag give empty arrays.

    Raises:
        MessageError: The bag has no ``/joint_states`` or they lack contract joints.
    """
    path = Path(path)
    joint_names = tuple(names.JOINT_NAMES)
    joint_msgs: list[Any] = []
    joint_bag_times: list[float] = []
    odom: list[tuple[float, tuple[float, ...], tuple[float, ...]]] = []
    com: list[tuple[float, tuple[float, float, float]]] = []
    chunks: list[ReferenceChunk] = []
    phases: list[tuple[float, int]] = []
    urdf_text: str | None = None
    energy: dict[str, float] = {}
    wanted = {
        names.JOINT_STATES_TOPIC,
        names.ODOM_TOPIC,
        names.COM_MEASURED_TOPIC,
        names.GAIT_REFERENCE_TOPIC,
        names.SUPPORT_PHASE_TOPIC,
        names.ROBOT_DESCRIPTION_TOPIC,
        names.ENERGY_TOTALS_TOPIC,
    }
    meta = read_custom_data(path)
    with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
        connections = [c for c in reader.connections if c.topic in wanted]
        for conn, bag_time, raw in reader.messages(connections=connections):
            topic = conn.topic
            if topic == names.GAIT_REFERENCE_TOPIC:  # the one decoder of reference chunks
                chunks.append(reference_chunk_from_cdr(raw))
                continue
            msg: Any = reader.deserialize(raw, conn.msgtype)
            if topic == names.JOINT_STATES_TOPIC:
                joint_msgs.append(msg)
                joint_bag_times.append(bag_time * 1e-9)
            elif topic == names.ODOM_TOPIC:
                p, q = msg.pose.pose.position, msg.pose.pose.orientation
                odom.append((_stamp(msg.header.stamp), (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)))
            elif topic == names.COM_MEASURED_TOPIC:
                pt = msg.point
                com.append((_stamp(msg.header.stamp), (pt.x, pt.y, pt.z)))
            elif topic == names.SUPPORT_PHASE_TOPIC:
                phases.append((bag_time * 1e-9, int(msg.data)))
            elif topic == names.ROBOT_DESCRIPTION_TOPIC:
                urdf_text = str(msg.data)
            elif topic == names.ENERGY_TOTALS_TOPIC:
                energy = _diagnostic_numbers(msg)
    if not joint_msgs:
        raise MessageError(f"bag {path} holds no {names.JOINT_STATES_TOPIC} messages")
    jt, jp, jv, je = _joint_arrays(joint_msgs, joint_bag_times, joint_names)
    ref_time, ref_position, ref_velocity, ref_pitch, ref_pitch_rate = _merge_reference(chunks)
    odom.sort(key=lambda item: item[0])
    com.sort(key=lambda item: item[0])
    return RunData(
        path=path,
        meta=meta,
        joint_names=joint_names,
        joint_time=jt,
        joint_position=jp,
        joint_velocity=jv,
        joint_effort=je,
        odom_time=np.array([o[0] for o in odom]),
        base_position=np.array([o[1] for o in odom]).reshape(-1, 3),
        base_orientation=np.array([o[2] for o in odom]).reshape(-1, 4),
        com_time=np.array([c[0] for c in com]),
        com_position=np.array([c[1] for c in com]).reshape(-1, 3),
        reference_time=ref_time,
        reference_position=ref_position,
        reference_velocity=ref_velocity,
        phase_message_time=np.array([p[0] for p in phases]),
        phase_message_value=np.array([p[1] for p in phases], dtype=np.int64),
        robot_mass=_robot_mass(urdf_text) if urdf_text else None,
        energy_totals=energy,
        reference_foot_pitch=ref_pitch,
        reference_foot_pitch_rate=ref_pitch_rate,
    )


def reference_contacts(run: RunData) -> tuple[NDArray[np.int8], NDArray[np.int8]]:
    """``ContactState`` of the left and right reference foot per sample, by the one rule.

    Args:
        run: The run (its merged ``/gait/reference``).

    Returns:
        Left and right contact states, shape (R,) each
        (:func:`cipm_core.robot.support.foot_contact_states`).
    """
    position, velocity = run.reference_position, run.reference_velocity
    pitch, rate = run.reference_foot_pitch, run.reference_foot_pitch_rate
    return (
        foot_contact_states(
            position[:, LEFT_FOOT], velocity[:, LEFT_FOOT], pitch[:, 0], rate[:, 0]
        ),
        foot_contact_states(
            position[:, RIGHT_FOOT], velocity[:, RIGHT_FOOT], pitch[:, 1], rate[:, 1]
        ),
    )


def support_phase_from_reference(run: RunData) -> NDArray[np.int8]:
    """Support phase of each reference sample of a run, by the one rule of cipm.

    Args:
        run: The run (its merged ``/gait/reference``).

    Returns:
        ``SupportPhase`` values, shape (R,), from both feet's contact states
        (:func:`cipm_core.robot.support.support_phase_of_contacts`: a foot on its toe or
        heel edge supports, a flat one by its sole).
    """
    return support_phase_of_contacts(*reference_contacts(run))


def phase_at(run: RunData, times: FloatArray) -> NDArray[np.int8]:
    """Support phase at the given times, by the module's rule (reference feet, else topic).

    Args:
        run: The run.
        times: Query times, shape (N,) [s].

    Returns:
        ``SupportPhase`` values, shape (N,); DOUBLE outside the reference (standing).
    """
    if run.reference_time.size:
        ref_phase = support_phase_from_reference(run)
        # Stamps of the same instant may differ by float rounding: match within _TIME_MATCH.
        query = times + _TIME_MATCH
        k = np.searchsorted(run.reference_time, query, side="right") - 1
        out = np.full(times.shape, SupportPhase.DOUBLE, dtype=np.int8)
        inside = (k >= 0) & (times <= run.reference_time[-1] + _TIME_MATCH)
        out[inside] = ref_phase[k[inside]]
        return out
    if run.phase_message_time.size:
        k = np.searchsorted(run.phase_message_time, times + _TIME_MATCH, side="right") - 1
        out = np.full(times.shape, SupportPhase.DOUBLE, dtype=np.int8)
        out[k >= 0] = run.phase_message_value[k[k >= 0]].astype(np.int8)
        return out
    raise MessageError(
        f"bag {run.path} has neither {names.GAIT_REFERENCE_TOPIC} nor "
        f"{names.SUPPORT_PHASE_TOPIC}: the support phase is unknown"
    )


def infer_model(run: RunData) -> str:
    """The pendulum model of a run, from its reference COM and ZMP in single support.

    In single support LIPM keeps z constant, CIPM keeps (x - xp)^2 + z^2 constant, IPM keeps
    |COM - p| constant; the model whose invariant varies least (relative spread per single
    support, median over the walk) is the answer.

    Returns:
        ``"lipm"``, ``"cipm"``, ``"ipm"``, or ``"unknown"`` without a reference.
    """
    if not run.reference_time.size:
        return "unknown"
    phase = support_phase_from_reference(run)
    single = phase != SupportPhase.DOUBLE
    rel = run.reference_position[:, 0] - run.reference_position[:, 3]
    invariants = {
        "lipm": rel[:, 2],
        "cipm": np.hypot(rel[:, 0], rel[:, 2]),
        "ipm": np.linalg.norm(rel, axis=1),
    }
    edges = np.flatnonzero(np.diff(single.astype(np.int8)) != 0) + 1
    segments = [s for s in np.split(np.arange(single.size), edges) if s.size > 4 and single[s[0]]]
    if not segments:
        return "unknown"
    spreads = {
        model: float(
            np.median([np.ptp(value[s]) / max(np.mean(value[s]), 1e-9) for s in segments])
        )
        for model, value in invariants.items()
    }
    return min(spreads, key=lambda m: spreads[m])


def infer_step(run: RunData) -> tuple[float, float]:
    """Step length and period of a run from its reference feet (medians over the walk).

    The period is the median time between successive single-support starts, the step length
    the median forward distance between successive foot landings.

    Returns:
        ``(step_length [m], step_period [s])``, NaN where the reference does not tell.
    """
    if not run.reference_time.size:
        return math.nan, math.nan
    phase = support_phase_from_reference(run)
    single = phase != SupportPhase.DOUBLE
    starts = np.flatnonzero(np.diff(single.astype(np.int8)) == 1) + 1
    ends = np.flatnonzero(np.diff(single.astype(np.int8)) == -1) + 1
    period = float(np.median(np.diff(run.reference_time[starts]))) if starts.size > 1 else math.nan
    if ends.size < 2:
        return math.nan, period
    landed = []
    for k in ends:
        # The foot that was swinging before sample k (the one not on the ground at k-1).
        foot = 2 if phase[k - 1] == SupportPhase.LEFT else 1
        landed.append(run.reference_position[k, foot, 0])
    length = float(np.median(np.diff(landed)))
    return length, period


@dataclass(frozen=True)
class RunSummary:
    """The table row of one run.

    Attributes:
        name: Run label.
        bag: The bag directory.
        model: Pendulum model (``lipm``, ``cipm``, ``ipm``, or ``unknown``).
        step_length: Step length S [m].
        step_period: Step period T [s].
        duration: Time span of ``/joint_states`` [s].
        samples: Number of ``/joint_states`` samples.
        gaps: ``/joint_states`` intervals longer than ``gap_factor`` median intervals (lost
            messages, 0 for a complete recording).
        torque_integral: ``(group, phase)`` -> time integral of |torque| [N·m·s]; groups
            :data:`JOINT_GROUPS`, phases :data:`PHASES`.
        mechanical_work: Integral of |torque * joint velocity| over all joints, None when the
            joint states carry no velocities [J].
        positive_work: Integral of max(torque * joint velocity, 0) over all joints [J].
        copper_loss: Integral of R i^2 over all joints (motor model of the config) [J].
        electrical_energy: Integral of max(tau omega + R i^2, 0) over all joints (no
            regeneration; :mod:`cipm_core.energy`), None without velocities [J].
        distance: Horizontal pelvis displacement, first to last ``/odom`` sample [m].
        cost_of_transport: ``electrical_energy / (m g distance)``, None if unknown [1].
        fell: Whether the robot fell (None without ``/odom``).
        fall_time: First time the fall rule held [s], None if it did not fall.
        min_base_height: Lowest pelvis height [m].
        max_tilt: Largest pelvis tilt from upright [rad].
        robot_mass: Robot mass used for the cost of transport [kg].
        monitor_totals: The energy monitor's last ``/energy/totals`` key/values.
        finished: Whether the walk reached its planned end (:func:`walk_end`).
        end_reason: Why it did not, empty when it did.
        feet: The gait: ``flat`` (the paper's) or ``heeltoe`` (bag metadata; ``flat`` if
            absent).
        stance_knee: ``"mid"`` / ``"ends"`` -> mean stance-knee bend over the single
            supports, at mid-stance and at their first and last samples [rad] (measured
            ``/joint_states``); empty without single supports.
    """

    name: str
    bag: str
    model: str
    step_length: float
    step_period: float
    duration: float
    samples: int
    gaps: int
    torque_integral: Mapping[tuple[str, str], float]
    mechanical_work: float | None
    positive_work: float | None
    copper_loss: float
    electrical_energy: float | None
    distance: float | None
    cost_of_transport: float | None
    fell: bool | None
    fall_time: float | None
    min_base_height: float | None
    max_tilt: float | None
    robot_mass: float | None
    monitor_totals: Mapping[str, float] = field(default_factory=dict)
    finished: bool = True
    end_reason: str = ""
    feet: str = "flat"
    stance_knee: Mapping[str, float] = field(default_factory=dict)

    @property
    def incomplete(self) -> str:
        """Why the run is not a complete walk (froze, fell, lost samples); empty if it is."""
        reasons = [self.end_reason] if not self.finished else []
        if self.fell:
            reasons.append(f"fell at {self.fall_time:.3f} s")
        if self.gaps:
            reasons.append(f"lost /joint_states samples ({self.gaps} gaps)")
        return "; ".join(reasons)

    @property
    def speed(self) -> float:
        """Planned walking speed S / T [m/s]."""
        return self.step_length / self.step_period

    def metrics(self) -> dict[str, float | None]:
        """The table's quantities as a flat name -> value mapping (names carry units)."""
        out: dict[str, float | None] = {}
        for (group, phase), value in self.torque_integral.items():
            out[f"tau_int_{group}_{phase}_Nms"] = value
        out["mechanical_work_J"] = self.mechanical_work
        out["positive_work_J"] = self.positive_work
        out["copper_loss_J"] = self.copper_loss
        out["electrical_energy_J"] = self.electrical_energy
        out["cost_of_transport"] = self.cost_of_transport
        out["distance_m"] = self.distance
        out["fell"] = None if self.fell is None else float(self.fell)
        out["complete"] = float(not self.incomplete)
        out["max_tilt_deg"] = None if self.max_tilt is None else math.degrees(self.max_tilt)
        out["min_base_height_m"] = self.min_base_height
        out["monitor_tau_int_total_Nms"] = self.monitor_totals.get(_MONITOR_TAU_KEY)
        for where in ("mid", "ends"):
            bend = self.stance_knee.get(where)
            out[f"stance_knee_{where}_deg"] = None if bend is None else math.degrees(bend)
        return out


def integrate_run(run: RunData, config: ReportConfig | None = None) -> EnergyTotals:
    """Integrate a run's joint states with the energy library, phase by the report's rule.

    The same :class:`~cipm_core.energy.EnergyIntegrator` as the energy monitor, so the
    numbers agree with ``/energy/totals`` when both see the same samples and phases. The
    expected sample period is the median ``/joint_states`` interval; the robot mass is the
    one of ``/robot_description`` (the project's URDF when the bag has none).

    Args:
        run: The run.
        config: Thresholds and motor constants; defaults if None.

    Returns:
        The totals; distance from the first and last ``/odom`` pelvis positions.
    """
    config = config or ReportConfig()
    time = run.joint_time
    dt = np.diff(time)
    positive_dt = dt[dt > 0.0]
    expected_dt = float(np.median(positive_dt)) if positive_dt.size else 0.002
    mass = run.robot_mass
    if mass is None:
        mass = float(load_robot_description().total_mass)
    energy_config = EnergyConfig(
        joint_count=len(run.joint_names),
        expected_dt=expected_dt,
        gap_tolerance=config.gap_factor - 1.0,
        robot_mass=mass,
        motor=config.motor,
    )
    integrator = EnergyIntegrator(energy_config, run.joint_names)
    integrator.add_samples(
        time,
        np.nan_to_num(run.joint_velocity),
        np.nan_to_num(run.joint_effort),
        phase_at(run, time),
    )
    if run.odom_time.size:
        integrator.update_position(run.base_position[0])
        integrator.update_position(run.base_position[-1])
    return integrator.totals()


def _fall(
    run: RunData, config: ReportConfig
) -> tuple[bool | None, float | None, float | None, float | None]:
    if not run.odom_time.size:
        return None, None, None, None
    height = run.base_position[:, 2]
    q = run.base_orientation
    tilt = tilt_from_quaternion(q[:, 0], q[:, 1])
    fallen = fell(
        height[0], height, tilt,
        height_fraction=config.fall_height_fraction, max_tilt=config.fall_tilt,
    )
    fall_time = float(run.odom_time[np.argmax(fallen)]) if fallen.any() else None
    return bool(fallen.any()), fall_time, float(height.min()), float(tilt.max())


def walk_end(run: RunData) -> tuple[bool, str]:
    """Whether a run reached the planned end of its walk (:mod:`cipm_tools.walk_check`).

    Args:
        run: The run.

    Returns:
        ``(finished, reason)``; the reason is empty when finished.
    """
    if not run.reference_time.size:
        reason = walk_end_reason(math.nan, False, float(run.joint_time[-1]))
    else:
        at_rest = plan_ends_at_rest(
            int(support_phase_from_reference(run)[-1]), run.reference_velocity[-1, COM]
        )
        reason = walk_end_reason(
            float(run.reference_time[-1]), at_rest, float(run.joint_time[-1])
        )
    return not reason, reason


def summarize(run: RunData, config: ReportConfig | None = None) -> RunSummary:
    """Compute the table row of one run (rules in the module docstring).

    Args:
        run: The run's signals.
        config: Thresholds; defaults if None.

    Returns:
        The run's summary.
    """
    config = config or ReportConfig()
    time = run.joint_time
    totals = integrate_run(run, config)
    columns = [run.joint_names.index(j) for j in names.JOINT_NAMES]
    measure = MEASURES.index("abs_torque_integral")
    buckets = {
        "ssp": [PHASE_BUCKETS.index("single")],
        "dsp": [PHASE_BUCKETS.index("double")],
        "all": list(range(len(PHASE_BUCKETS))),
    }
    per_joint = {
        p: totals.by_phase[b][:, measure][:, columns].sum(axis=0) for p, b in buckets.items()
    }
    torque_integral = {
        (group, p): float(sum(per_joint[p][names.JOINT_NAMES.index(j)] for j in joints))
        for group, joints in JOINT_GROUPS.items()
        for p in PHASES
    }
    has_velocity = bool(np.all(np.isfinite(run.joint_velocity)))
    fell, fall_time, min_height, max_tilt = _fall(run, config)
    distance = totals.distance if run.odom_time.size else None
    model = run.meta.get(META_KEYS["model"]) or infer_model(run)
    length, period = infer_step(run)
    if META_KEYS["step_length"] in run.meta:
        length = float(run.meta[META_KEYS["step_length"]])
    if META_KEYS["step_period"] in run.meta:
        period = float(run.meta[META_KEYS["step_period"]])
    finished, end_reason = walk_end(run)
    stance_knee = stance_knee_bend(run)
    energy_j = totals.total("electrical_energy") if has_velocity else None
    cot = totals.cost_of_transport() if has_velocity and distance else None
    return RunSummary(
        name=run.name,
        bag=str(run.path),
        model=model,
        step_length=length,
        step_period=period,
        duration=float(time[-1] - time[0]),
        samples=int(time.size),
        gaps=totals.gaps,
        torque_integral=torque_integral,
        mechanical_work=totals.total("abs_mechanical_work") if has_velocity else None,
        positive_work=totals.total("positive_mechanical_work") if has_velocity else None,
        copper_loss=totals.total("copper_loss"),
        electrical_energy=energy_j,
        distance=distance,
        cost_of_transport=None if cot is None or math.isnan(cot) else cot,
        fell=fell,
        fall_time=fall_time,
        min_base_height=min_height,
        max_tilt=max_tilt,
        robot_mass=totals.robot_mass,
        monitor_totals=dict(run.energy_totals),
        finished=finished,
        end_reason=end_reason,
        feet=run.meta.get(META_KEYS["feet"], "flat"),
        stance_knee=stance_knee,
    )


def stance_knee_bend(run: RunData) -> dict[str, float]:
    """Mean measured stance-knee bend over the single supports of a run [rad].

    A single support is a maximal run of ``/joint_states`` samples in the same single-support
    phase (:func:`phase_at`); its stance knee is the knee of that leg. ``"mid"`` is the bend
    at the run's middle sample (mid-stance), ``"ends"`` the mean of its first and last
    samples, each averaged over the runs.

    Returns:
        ``{"mid": ..., "ends": ...}``, empty if the run has no single support.
    """
    if run.joint_time.size == 0 or "l_knee" not in run.joint_names:
        return {}
    phase = phase_at(run, run.joint_time)
    knees = {
        SupportPhase.LEFT: run.joint_position[:, run.joint_names.index("l_knee")],
        SupportPhase.RIGHT: run.joint_position[:, run.joint_names.index("r_knee")],
    }
    cuts = np.flatnonzero(np.diff(phase) != 0) + 1
    mids, ends = [], []
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, phase.size], strict=True):
        side = int(phase[a])
        if side == SupportPhase.DOUBLE or b - a < 3:
            continue
        knee = knees[SupportPhase(side)]
        mids.append(float(knee[(a + b - 1) // 2]))
        ends.append(0.5 * float(knee[a] + knee[b - 1]))
    if not mids:
        return {}
    return {"mid": float(np.mean(mids)), "ends": float(np.mean(ends))}


@dataclass(frozen=True)
class Comparison:
    """The ratio numerator / denominator of every quantity, for the runs of one step.

    Attributes:
        step_length: Step length S of both runs [m].
        step_period: Step period T of both runs [s].
        numerator: Name of the numerator run (e.g. the CIPM run).
        denominator: Name of the denominator run (e.g. the LIPM run).
        label: ``"<numerator model>/<denominator model>"``.
        ratios: Quantity name (as in :meth:`RunSummary.metrics`) -> ratio, None where a value is
            missing or the denominator is 0 [1].
    """

    step_length: float
    step_period: float
    numerator: str
    denominator: str
    label: str
    ratios: Mapping[str, float | None]
    feet: str = "flat"


def _step_key(summary: RunSummary) -> tuple[float, float, str]:
    return round(summary.step_length, 4), round(summary.step_period, 4), summary.feet


def _speed_order(item: tuple[tuple[float, float, str], Any]) -> tuple[int, float]:
    """Blocks in order of gait (flat first), then speed."""
    (length, period, feet), _ = item
    return (0 if feet == "flat" else 1), length / period


def compare(
    summaries: Sequence[RunSummary], numerator: str = "cipm", denominator: str = "lipm"
) -> list[Comparison]:
    """Pair the runs of each (step length, period, gait) and divide their quantities.

    Args:
        summaries: Runs; for each (S, T, feet) the first run of each model is used.
        numerator: Model of the numerator run.
        denominator: Model of the denominator run.

    Returns:
        One comparison per (S, T) that has both models, in order of speed.
    """
    by_step: dict[tuple[float, float, str], dict[str, RunSummary]] = {}
    for summary in summaries:
        by_step.setdefault(_step_key(summary), {}).setdefault(summary.model, summary)
    out = []
    for (length, period, feet), runs in sorted(by_step.items(), key=_speed_order):
        if numerator not in runs or denominator not in runs:
            continue
        num, den = runs[numerator].metrics(), runs[denominator].metrics()
        ratios: dict[str, float | None] = {}
        for key, value in num.items():
            base = den.get(key)
            ok = (
                value is not None and base is not None and base != 0.0
                and key not in ("fell", "complete")
            )
            ratios[key] = value / base if ok else None  # type: ignore[operator]
        out.append(
            Comparison(
                length,
                period,
                runs[numerator].name,
                runs[denominator].name,
                f"{numerator}/{denominator}",
                ratios,
                feet,
            )
        )
    return out


_ROW_LABELS: Mapping[str, str] = {
    "hip_roll": "hip roll",
    "hip_pitch": "hip pitch",
    "knee": "knee",
    "ankle": "ankles",
    "waist": "waist",
    "total": "all joints",
}


def _table_rows() -> list[tuple[str, str]]:
    rows = []
    for group, label in _ROW_LABELS.items():
        for phase, short in (("ssp", "SSP"), ("dsp", "DSP"), ("all", "all")):
            rows.append((f"tau_int_{group}_{phase}_Nms", f"int |tau| {label}, {short} [N·m·s]"))
    rows += [
        ("mechanical_work_J", "mechanical work |tau*w| [J]"),
        ("positive_work_J", "positive mechanical work [J]"),
        ("copper_loss_J", "copper loss R i^2 [J]"),
        ("electrical_energy_J", "electrical energy [J]"),
        ("cost_of_transport", "cost of transport [1]"),
        ("distance_m", "distance walked [m]"),
        ("max_tilt_deg", "max pelvis tilt [deg]"),
        ("fell", "fell"),
        ("complete", "walk complete"),
        ("monitor_tau_int_total_Nms", "energy monitor: int |tau| [N·m·s]"),
        ("stance_knee_mid_deg", "stance knee bend, mid-stance [deg]"),
        ("stance_knee_ends_deg", "stance knee bend, SSP ends [deg]"),
    ]
    return rows


def _fmt(value: float | None, key: str) -> str:
    if value is None:
        return "-"
    if key in ("fell", "complete"):
        return "yes" if value else "no"
    return f"{value:.4g}"


def format_table(summaries: Sequence[RunSummary], comparisons: Sequence[Comparison]) -> str:
    """The report table as aligned text: one block per (S, T), runs as columns.

    Args:
        summaries: The runs.
        comparisons: Ratios from :func:`compare` (a ratio column per comparison of the block).

    Returns:
        The table, lines separated by newlines.
    """
    by_step: dict[tuple[float, float, str], list[RunSummary]] = {}
    for summary in summaries:
        by_step.setdefault(_step_key(summary), []).append(summary)
    order = {"cipm": 0, "lipm": 1, "ipm": 2}
    lines: list[str] = []
    rows = _table_rows()
    width = max(len(label) for _, label in rows) + 2
    for (length, period, feet), runs in sorted(by_step.items(), key=_speed_order):
        runs = sorted(runs, key=lambda r: (order.get(r.model, 9), r.name))
        ratios = [
            c
            for c in comparisons
            if (round(c.step_length, 4), round(c.step_period, 4), c.feet)
            == (length, period, feet)
        ]
        models = [r.model for r in runs]
        heads = [r.model if models.count(r.model) == 1 else f"{r.model}:{r.name}" for r in runs]
        heads += [c.label for c in ratios]
        colw = max(12, *(len(h) + 2 for h in heads))
        gait = "" if feet == "flat" else f", {FEET_LABELS.get(feet, feet)}"
        lines.append(
            f"v = {length / period:.3f} m/s  (S = {length:.3f} m, T = {period:.2f} s{gait})"
        )
        lines.append("quantity".ljust(width) + "".join(h.rjust(colw) for h in heads))
        lines.append("-" * (width + colw * len(heads)))
        metrics = [r.metrics() for r in runs]
        for key, label in rows:
            cells = [_fmt(m.get(key), key) for m in metrics]
            cells += [
                "" if key in ("fell", "complete") else _fmt(c.ratios.get(key), "") for c in ratios
            ]
            lines.append(label.ljust(width) + "".join(c.rjust(colw) for c in cells))
        gaps = ", ".join(f"{r.name}: {r.samples} samples, {r.gaps} gaps" for r in runs)
        lines.append(f"/joint_states: {gaps}")
        lines += [f"walk incomplete: {r.name}: {r.incomplete}" for r in runs if r.incomplete]
        lines.append("")
    return "\n".join(lines)


def _json_value(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def summary_dict(
    summaries: Sequence[RunSummary],
    comparisons: Sequence[Comparison],
    config: ReportConfig | None = None,
) -> dict[str, Any]:
    """The machine-readable summary (what :func:`write_summary` writes as JSON)."""
    runs = []
    for s in summaries:
        runs.append(
            {
                "name": s.name,
                "bag": s.bag,
                "model": s.model,
                "feet": s.feet,
                "step_length_m": _json_value(s.step_length),
                "step_period_s": _json_value(s.step_period),
                "speed_mps": _json_value(s.speed),
                "duration_s": s.duration,
                "samples": s.samples,
                "gaps": s.gaps,
                "fell": s.fell,
                "fall_time_s": s.fall_time,
                "finished": s.finished,
                "incomplete": s.incomplete,
                "robot_mass_kg": s.robot_mass,
                "metrics": {k: _json_value(v) for k, v in s.metrics().items()},
                "monitor_totals": dict(s.monitor_totals),
            }
        )
    ratios = [
        {
            "label": c.label,
            "feet": c.feet,
            "step_length_m": c.step_length,
            "step_period_s": c.step_period,
            "numerator": c.numerator,
            "denominator": c.denominator,
            "ratios": {k: _json_value(v) for k, v in c.ratios.items()},
        }
        for c in comparisons
    ]
    return {"rules": rules_text(config), "runs": runs, "comparisons": ratios}


def rules_text(config: ReportConfig | None = None) -> dict[str, str]:
    """The report's rules in words (stored with the summary so the numbers can be read)."""
    config = config or ReportConfig()
    return {
        "time_base": "header.stamp of /joint_states",
        "integration": "sum_k |x[k]| (t[k] - t[k-1]); interval phase = phase at t[k]",
        "support_phase": "from /gait/reference feet: a foot is on the ground when its reference "
        "moved <= 1e-7 m since the previous sample; single support = exactly one foot down",
        "fall": f"pelvis below {config.fall_height_fraction} x initial height or tilt > "
        f"{math.degrees(config.fall_tilt):.0f} deg at any time",
        "electrical": f"P = tau omega + R (tau / (k_t N))^2 per joint, no regeneration; "
        f"R = {config.motor.resistance} ohm, k_t N = {config.motor.output_torque_constant:.3f} "
        "N·m/A",
        "distance": "horizontal pelvis displacement, first to last /odom sample",
    }


def write_summary(
    out_dir: str | Path,
    summaries: Sequence[RunSummary],
    comparisons: Sequence[Comparison],
    config: ReportConfig | None = None,
) -> tuple[Path, Path]:
    """Write ``summary.json`` and ``summary.csv`` (one row per run, then one per ratio).

    Returns:
        The two paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    json_path = out / "summary.json"
    json_path.write_text(json.dumps(summary_dict(summaries, comparisons, config), indent=2) + "\n")
    csv_path = out / "summary.csv"
    keys = [k for k, _ in _table_rows()]
    with csv_path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            ["name", "model", "feet", "step_length_m", "step_period_s", "speed_mps", *keys]
        )
        for s in summaries:
            m = s.metrics()
            writer.writerow(
                [
                    s.name,
                    s.model,
                    s.feet,
                    s.step_length,
                    s.step_period,
                    s.speed,
                    *("" if m.get(k) is None else m[k] for k in keys),
                ]
            )
        for c in comparisons:
            writer.writerow(
                [
                    f"{c.numerator}/{c.denominator}",
                    c.label,
                    c.feet,
                    c.step_length,
                    c.step_period,
                    c.step_length / c.step_period,
                    *("" if c.ratios.get(k) is None else c.ratios[k] for k in keys),
                ]
            )
    return json_path, csv_path


#: Line colour of each model in the figures (the paper's Fig. 6: CIPM red, LIPM blue).
MODEL_COLORS: Mapping[str, str] = {"cipm": "tab:red", "lipm": "tab:blue", "ipm": "tab:green"}

_FIG6_JOINTS: tuple[tuple[str, str], ...] = (
    ("l_hip_roll", "hip roll"),
    ("l_hip_pitch", "hip pitch"),
    ("l_knee", "knee"),
)


def _speed_groups(
    runs: Sequence[tuple[RunSummary, RunData]],
) -> list[tuple[tuple[float, float, str], list[tuple[RunSummary, RunData]]]]:
    groups: dict[tuple[float, float, str], list[tuple[RunSummary, RunData]]] = {}
    for summary, data in runs:
        groups.setdefault(_step_key(summary), []).append((summary, data))
    order = {"cipm": 0, "lipm": 1, "ipm": 2}
    return [
        (key, sorted(group, key=lambda r: order.get(r[0].model, 9)))
        for key, group in sorted(groups.items(), key=_speed_order)
    ]


def _gait_suffix(feet: str) -> str:
    return "" if feet == "flat" else f", {FEET_LABELS.get(feet, feet)}"


def _still_feet(data: RunData) -> FloatArray:
    """Distinct positions where a reference foot stands flat (the footsteps), shape (K, 3) [m].

    A foot rotating on its toe or heel edge moves its sole origin; only the FLAT samples
    (with flat feet: every supporting sample) mark a footstep.
    """
    if not data.reference_time.size:
        return _empty(3)
    feet = []
    for index, contact in zip((LEFT_FOOT, RIGHT_FOOT), reference_contacts(data), strict=True):
        foot = data.reference_position[:, index]
        still = foot[contact == ContactState.FLAT]
        keys = np.unique(np.round(still / 1e-4).astype(np.int64), axis=0)
        feet.append(keys * 1e-4)
    return np.concatenate(feet)


def _save(fig: Figure, path: str | Path) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    return out


def plot_com_paths(runs: Sequence[tuple[RunSummary, RunData]], path: str | Path) -> Path:
    """Write Fig. 5 (:func:`com_paths_figure`) as a PNG and return its path."""
    return _save(com_paths_figure(runs), path)


def com_paths_figure(runs: Sequence[tuple[RunSummary, RunData]]) -> Figure:
    """Fig. 5: COM paths in the world frame for each speed, top and side views.

    Solid: the measured whole-body COM (``/com/measured``, the pelvis ``/odom`` if absent);
    dashed: the reference COM (``/gait/reference``). Grey squares: footsteps.

    Args:
        runs: (summary, data) of every run; one column per (S, T).

    Returns:
        The figure (matplotlib, no pyplot state).
    """
    groups = _speed_groups(runs)
    fig = Figure(figsize=(6.0 * len(groups), 8.0), layout="constrained")
    axes = fig.subplots(2, len(groups), squeeze=False)
    for col, ((length, period, gait), group) in enumerate(groups):
        top, side = axes[0, col], axes[1, col]
        feet = _still_feet(group[0][1])
        if feet.size:
            top.plot(feet[:, 0], feet[:, 1], "s", color="0.6", ms=5, label="footsteps")
        for summary, data in group:
            color = MODEL_COLORS.get(summary.model, "k")
            if data.com_time.size:
                measured, what = data.com_position, "COM"
            else:
                measured, what = data.base_position, "pelvis"
            paths = []
            if measured.size:
                paths.append((measured, "-", 1.4, f"measured {what}"))
            if data.reference_time.size:
                paths.append((data.reference_position[:, 0], "--", 1.0, "reference COM"))
            for path, style, width, kind in paths:
                for view, column in ((top, 1), (side, 2)):  # y (top view), z (side view)
                    view.plot(
                        path[:, 0],
                        path[:, column],
                        style,
                        color=color,
                        lw=width,
                        label=f"{summary.model.upper()} {kind}",
                    )
        title = (
            f"v = {length / period:.3f} m/s (S = {length:.2f} m, T = {period:.2f} s"
            f"{_gait_suffix(gait)})"
        )
        top.set_title(f"top view, {title}")
        top.set_xlabel("x (forward) [m]")
        top.set_ylabel("y (left) [m]")
        side.set_title(f"side view, {title}")
        side.set_xlabel("x (forward) [m]")
        side.set_ylabel("z (height) [m]")
        for ax in (top, side):
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc="best")
    fig.suptitle(
        "Fig. 5: COM paths in the world frame (odom), CIPM red, LIPM blue, IPM green;\n"
        "solid = measured in simulation, dashed = reference of the planner"
    )
    return fig


def _window(data: RunData, summary: RunSummary, steps: int) -> tuple[float, float]:
    """A window of ``steps`` step periods starting at a single support in mid-walk [s]."""
    time = data.joint_time
    phase = phase_at(data, time)
    single = phase != SupportPhase.DOUBLE
    starts = time[np.flatnonzero(np.diff(single.astype(np.int8)) == 1) + 1]
    period = summary.step_period if math.isfinite(summary.step_period) else 0.8
    if starts.size == 0:
        mid = 0.5 * (time[0] + time[-1])
        return mid - 0.5 * steps * period, mid + 0.5 * steps * period
    start = float(starts[max(starts.size // 2 - 1, 0)]) - 0.25 * period
    return start, start + steps * period


def plot_joint_torques(
    runs: Sequence[tuple[RunSummary, RunData]], path: str | Path, steps: int = 3
) -> Path:
    """Write Fig. 6 (:func:`joint_torques_figure`) as a PNG and return its path."""
    return _save(joint_torques_figure(runs, steps), path)


def joint_torques_figure(runs: Sequence[tuple[RunSummary, RunData]], steps: int = 3) -> Figure:
    """Fig. 6: left hip roll, hip pitch and knee torque over a few steps, each speed a column.

    CIPM red, LIPM blue (IPM green); grey bands: double support (of the first run of the
    column, by the report's phase rule).

    Args:
        runs: (summary, data) of every run.
        steps: Number of step periods shown.

    Returns:
        The figure (matplotlib, no pyplot state).
    """
    groups = _speed_groups(runs)
    fig = Figure(figsize=(6.0 * len(groups), 8.0), layout="constrained")
    axes = fig.subplots(len(_FIG6_JOINTS), len(groups), squeeze=False, sharex="col")
    for col, ((length, period, gait), group) in enumerate(groups):
        first_summary, first = group[0]
        t0, t1 = _window(first, first_summary, steps)
        time = first.joint_time
        double = phase_at(first, time) == SupportPhase.DOUBLE
        edges = np.flatnonzero(np.diff(double.astype(np.int8)) != 0) + 1
        for row, (joint, label) in enumerate(_FIG6_JOINTS):
            ax = axes[row, col]
            for segment in np.split(np.arange(time.size), edges):
                if segment.size and double[segment[0]]:
                    lo, hi = time[segment[0]], time[segment[-1]]
                    if hi >= t0 and lo <= t1:
                        ax.axvspan(max(lo, t0), min(hi, t1), color="0.88", lw=0)
            for summary, data in group:
                j = data.joint_names.index(joint)
                inside = (data.joint_time >= t0) & (data.joint_time <= t1)
                ax.plot(
                    data.joint_time[inside],
                    data.joint_effort[inside, j],
                    lw=1.0,
                    color=MODEL_COLORS.get(summary.model, "k"),
                    label=summary.model.upper(),
                )
            ax.set_ylabel(f"{label} torque [N·m]")
            ax.grid(True, alpha=0.3)
            ax.set_xlim(t0, t1)
            if row == 0:
                ax.set_title(
                    f"v = {length / period:.3f} m/s (S = {length:.2f} m, "
                    f"T = {period:.2f} s{_gait_suffix(gait)}), left leg"
                )
                ax.legend(
                    fontsize=8, loc="upper right", title="grey: double support", title_fontsize=7
                )
            if row == len(_FIG6_JOINTS) - 1:
                ax.set_xlabel("simulation time [s]")
    fig.suptitle(
        f"Fig. 6: left hip roll, hip pitch and knee torque over {steps} steps in mid-walk,\n"
        "CIPM red vs LIPM blue (IPM green where run), from /joint_states effort"
    )
    return fig


@dataclass(frozen=True)
class ReportResult:
    """What :func:`run_report` produced.

    Attributes:
        summaries: One per bag, in the order given.
        comparisons: CIPM/LIPM (and IPM/LIPM) ratios per (S, T).
        table: The printed table.
        files: Name -> path of every file written.
    """

    summaries: tuple[RunSummary, ...]
    comparisons: tuple[Comparison, ...]
    table: str
    files: Mapping[str, Path]


def run_report(
    bags: Sequence[str | Path],
    out_dir: str | Path,
    *,
    figures: bool = True,
    config: ReportConfig | None = None,
) -> ReportResult:
    """Read bags, compute the table, write summary files and figures.

    Args:
        bags: Bag directories, one run each.
        out_dir: Directory for ``table.txt``, ``summary.json``, ``summary.csv``,
            ``fig5_com_paths.png`` and ``fig6_joint_torques.png``.
        figures: Write the figures.
        config: Thresholds; defaults if None.

    Returns:
        Summaries, comparisons, the table text and the files written.
    """
    data = [load_run(bag) for bag in bags]
    summaries = [summarize(d, config) for d in data]
    comparisons = compare(summaries, "cipm", "lipm") + compare(summaries, "ipm", "lipm")
    table = format_table(summaries, comparisons)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    files["table"] = out / "table.txt"
    files["table"].write_text(table + "\n")
    files["json"], files["csv"] = write_summary(out, summaries, comparisons, config)
    if figures:
        pairs = list(zip(summaries, data, strict=True))
        files["fig5"] = plot_com_paths(pairs, out / "fig5_com_paths.png")
        files["fig6"] = plot_joint_torques(pairs, out / "fig6_joint_torques.png")
    return ReportResult(tuple(summaries), tuple(comparisons), table, files)


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface of the report."""
    parser = argparse.ArgumentParser(
        prog="python -m cipm_tools.report",
        description="Energy table, summary and Fig. 5/6 from rosbag2 bags of walking runs.",
    )
    parser.add_argument("bags", nargs="+", help="bag directories (one run each)")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--no-figures", action="store_true", help="skip Fig. 5 and Fig. 6")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the report CLI; returns the process exit code."""
    args = build_parser().parse_args(argv)
    try:
        result = run_report(args.bags, args.out, figures=not args.no_figures)
    except (CipmError, FileNotFoundError) as err:
        print(f"report: {err}", file=sys.stderr)
        return 2
    print(result.table)
    for name, path in result.files.items():
        print(f"wrote {name}: {path}")
    incomplete = [s for s in result.summaries if s.incomplete]
    for summary in incomplete:
        print(f"report: walk incomplete: {summary.name}: {summary.incomplete}", file=sys.stderr)
    return 3 if incomplete else 0


if __name__ == "__main__":
    raise SystemExit(main())
