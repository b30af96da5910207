"""Experiment command: models x walks, simulated, recorded as bags, reported and plotted.

Usage::

    python -m cipm_tools.experiment [CONFIG.yaml|CONFIG.json] [--out DIR]
        [--pipeline ros|offline] [--steps N] [--engine pybullet|mujoco]
        [--solver-iterations N] [--no-sweep] [--no-fig4]
        [--workers N | --scheduler ADDRESS]

Without a config file it runs the paper's experiment (:data:`PAPER_CONFIG`): CIPM, LIPM and
IPM at 0.125 m/s (S = 0.10 m, T = 0.8 s) and 0.2 m/s (S = 0.12 m, T = 0.6 s), 20 steps,
2 ms physics step.

For every walk (S, T) the LIPM height and the CIPM / IPM radius come from the fairness rule
(:func:`cipm_core.fairness.fair_heights`) unless the config fixes them. Every case (model x
walk) is run by one of two pipelines and recorded as a rosbag2 bag (mcap):

* ``ros``: the four-node pipeline (:mod:`cipm_tools.runner`: planner, IK, PyBullet
  bridge, energy monitor as processes, lockstep on sim time) with the recorder
  (:mod:`cipm_tools.recorder`) started first, in its own ROS domain;
* ``offline``: the same library calls in one process (:mod:`cipm_tools.offline_walk`),
  the result written to a bag with the contract's topics and types (:func:`write_walk_bag`).

Then :func:`cipm_tools.report.run_report` reads the bags (table, JSON/CSV summary, Fig. 5,
Fig. 6); Fig. 4 and the fairness sweep come from :mod:`cipm_tools.figures` (the sweep's
simulated torque integrals from offline walks over h and r).

The sweeps' simulated walks are independent; they run through a
:class:`cipm_tools.distributed.WalkExecutor`: by default on a local Dask cluster of one worker
process per core (at most 8; serially on a one-core machine), ``workers: 0`` serially in this
process, ``scheduler: tcp://host:8786`` on a running Dask cluster. The numbers are the same
either way (each walk is a deterministic lockstep simulation of its own).

Config keys (all optional; JSON, or YAML with the same structure)::

    output_dir: results/experiment
    pipeline: offline            # or ros
    models: [cipm, lipm, ipm]
    walks:                       # explicit (S, T) pairs ...
      - {step_length: 0.10, step_period: 0.8}
      - {speed: 0.2, step_period: 0.6}      # S = v T
    step_lengths: [0.08, 0.10]   # ... and/or a grid S x T (added to walks)
    step_periods: [0.6, 0.8]
    steps: 20
    sizes: {lipm: 0.205, cipm: 0.207}       # fixed h / r instead of the fairness rule
    knee_margin_deg: 15.0        # the fairness rule's margin
    feet: [flat, heeltoe]        # gaits: flat feet (the paper's) and/or heel-strike + toe-off
    heel_toe:                    # the heel-toe gait (every model the same), default:
      {toe_off_angle_deg: 8, heel_strike_angle_deg: 12, toe_off_before: 0.05,
       toe_off_after: 0.2, heel_strike_before: 0.2, heel_strike_after: 0.06,
       min_support_margin: 0.005}
    sweep: true                  # fairness sweep figure (library + simulation)
    sweep_points: 4              # simulated h and r values per walk (plus the rule's)
    fig4: true
    domain_id: null              # ROS domain of the ros pipeline (default from the pid)
    timeout: 600                 # [s] wall-clock limit of one ros run
    workers: null                # sweep walks: local Dask workers (0 serial; null one per core)
    scheduler: null              # or a Dask scheduler's address, e.g. tcp://host:8786
    engine: pybullet             # physics engine of every simulated walk (or mujoco)
    solver_iterations: null      # contact solver iterations (null: the engine's default, 50)
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cipm_core.energy import (
    MEASURE_UNITS,
    MEASURES,
    PHASE_BUCKETS,
    EnergyConfig,
    integrate_offline,
)
from cipm_core.errors import CipmError, ParameterError, SimulationError
from cipm_core.fairness import (
    FairHeights,
    FairnessRule,
    fair_heights,
    highest_feasible,
)
from cipm_core.gait import (
    MODEL_NAMES,
    MODELS,
    POINT_MASS_ONLY,
    GaitParameters,
    model_parameters,
    plan_walk,
)
from cipm_core.gait.foot_motion import HEEL_TOE, FootRotationParameters
from cipm_core.phases import SupportPhase
from cipm_core.robot import (
    RobotKinematics,
    default_urdf_path,
    load_robot_description,
    parse_urdf,
)
from cipm_core.robot.support import support_phase_of_contacts
from cipm_core.wholebody.feasibility import KNEE_MARGIN_DEG
from cipm_msgs_py import names
from cipm_msgs_py.arrays import ReferenceChunk, seconds_to_sec_nanosec
from cipm_msgs_py.fastcdr import reference_chunk_to_cdr
from cipm_sim_bridge.backend import ENGINES, SimulationConfig, heel_toe_simulation
from cipm_tools import runner
from cipm_tools.bagio import BagWriter, jazzy_typestore
from cipm_tools.clock import ClockFollower
from cipm_tools.distributed import WalkExecutor
from cipm_tools.figures import (
    RotationSweep,
    SizeSweep,
    fig4_curves,
    fig4_figure,
    library_sweep,
    rotation_sweep_figure,
    save_figure,
    sweep_figure,
    sweep_grid,
)
from cipm_tools.offline_walk import run_planned_walk
from cipm_tools.report import run_report

DEFAULT_MODELS: tuple[str, ...] = ("cipm", "lipm", "ipm")  # the table's column order
_STARTUP_WAIT = 3.0  # [s] wall: sim_bridge_node's wait before the clock starts (default 0.5)
_ROS_ATTEMPTS = 2  # a ROS run whose bag misses joint states is run once more
PIPELINES: tuple[str, ...] = ("ros", "offline")


@dataclass(frozen=True)
class Walk:
    """One walk of the experiment.

    Attributes:
        step_length: S [m].
        step_period: T [s].
    """

    step_length: float  # [m]
    step_period: float  # [s]

    def __post_init__(self) -> None:
        for name in ("step_length", "step_period"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name} {value} must be finite and > 0")

    @property
    def speed(self) -> float:
        """S / T [m/s]."""
        return self.step_length / self.step_period

    @property
    def label(self) -> str:
        """Short name, e.g. ``S100mm_T800ms``."""
        return f"S{self.step_length * 1000:.0f}mm_T{self.step_period * 1000:.0f}ms"


@dataclass(frozen=True)
class ExperimentConfig:
    """What to run (see the module docstring for the file format).

    Attributes:
        output_dir: Where bags, report, figures and logs go.
        pipeline: ``ros`` (four nodes + recorder) or ``offline`` (library + simulator).
        models: Pendulum models.
        walks: The (S, T) pairs.
        steps: Foot placements per walk, including setting off and closing.
        sizes: Fixed h / r per model [m]; models not listed use the fairness rule.
        knee_margin_deg: The fairness rule's knee margin [deg].
        feet: Gaits to run: ``flat`` (the paper's flat feet) and / or ``heeltoe``.
        heel_toe: The heel-toe gait's foot rotation, the same for every model.
        sweep: Make the fairness sweep figure (library + offline simulations).
        sweep_points: Simulated h and r values per walk in the sweep (plus the rule's).
        fig4: Make Fig. 4.
        domain_id: ROS domain of the ros pipeline; None for one derived from the pid.
        timeout: Wall-clock limit of one ros run [s].
        workers: Local Dask worker processes for the sweeps' walks; 0 serial in this
            process; None one per core (:func:`cipm_tools.distributed.default_workers`).
        scheduler: Address of a Dask scheduler for the sweeps' walks instead (``workers``
            must then be None).
        engine: Physics engine of every simulated walk, the cases' and the sweeps'
            (:data:`cipm_sim_bridge.backend.ENGINES`).
        solver_iterations: Contact solver iterations per physics step of every simulated
            walk; None for the simulator's default (``SimulationConfig``, the bridge YAML).
    """

    output_dir: str = "results/experiment"
    pipeline: str = "offline"
    models: tuple[str, ...] = DEFAULT_MODELS
    walks: tuple[Walk, ...] = (Walk(0.10, 0.8), Walk(0.12, 0.6))
    steps: int = 20
    sizes: Mapping[str, float] = field(default_factory=dict)
    knee_margin_deg: float = KNEE_MARGIN_DEG  # [deg]
    feet: tuple[str, ...] = ("flat",)
    heel_toe: FootRotationParameters = HEEL_TOE
    sweep: bool = True
    sweep_points: int = 4
    fig4: bool = True
    domain_id: int | None = None
    timeout: float = 600.0  # [s]
    workers: int | None = None
    scheduler: str | None = None
    engine: str = ENGINES[0]
    solver_iterations: int | None = None

    def __post_init__(self) -> None:
        if self.pipeline not in PIPELINES:
            raise ParameterError(f"pipeline {self.pipeline!r} unknown; allowed: {PIPELINES}")
        unknown = [m for m in self.models if m not in MODELS]
        if unknown or not self.models:
            raise ParameterError(
                f"models {list(self.models)} must be a non-empty subset of {list(MODEL_NAMES)}"
            )
        if not self.walks:
            raise ParameterError("walks is empty; give walks or step_lengths x step_periods")
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 2:
            raise ParameterError(f"steps {self.steps!r} must be an integer >= 2")
        for model, size in self.sizes.items():
            if model not in MODELS or not (math.isfinite(size) and size > 0.0):
                raise ParameterError(f"sizes[{model!r}] = {size} must name a model and be > 0")
        if not (0.0 < self.knee_margin_deg < 90.0):
            raise ParameterError(f"knee_margin_deg {self.knee_margin_deg} must lie in (0, 90)")
        not_gaits = [f for f in self.feet if f not in names.FEET]
        if not self.feet or not_gaits or len(set(self.feet)) < len(self.feet):
            raise ParameterError(
                f"feet {list(self.feet)} must be a non-empty list of distinct gaits from "
                f"{list(names.FEET)}"
            )
        if not isinstance(self.heel_toe, FootRotationParameters) or self.heel_toe.flat:
            raise ParameterError(
                f"heel_toe {self.heel_toe!r} must be FootRotationParameters with a toe-off or "
                "heel-strike angle > 0 (the flat gait is feet: [flat])"
            )
        if self.sweep_points < 2:
            raise ParameterError(f"sweep_points {self.sweep_points} must be >= 2")
        if not (self.timeout > 0.0 and math.isfinite(self.timeout)):
            raise ParameterError(f"timeout {self.timeout} s must be finite and > 0")
        WalkExecutor(self.workers, self.scheduler)  # checks both (starts nothing)
        self.simulation(flat_feet=True)  # checks engine and solver_iterations

    def simulation(self, flat_feet: bool) -> SimulationConfig | None:
        """The simulator settings of a walk with flat or pitched feet; None: the defaults.

        None keeps the offline walks on the defaults they choose themselves (for pitched feet
        those of :func:`~cipm_sim_bridge.backend.heel_toe_simulation`).

        Raises:
            ParameterError: An unknown engine, or a solver iteration count that is not an
                integer in the simulator's range.
        """
        if self.engine == ENGINES[0] and self.solver_iterations is None:
            return None
        iterations = self.solver_iterations
        if iterations is not None and (
            isinstance(iterations, bool) or not isinstance(iterations, int)
        ):
            raise ParameterError(f"solver_iterations {iterations!r} must be an integer")
        base = SimulationConfig(engine=self.engine)  # (it checks the engine and the range)
        if iterations is not None:
            base = replace(base, solver_iterations=iterations)
        return base if flat_feet else heel_toe_simulation(base)

    def bridge_parameters(self) -> dict[str, Any]:
        """The sim_bridge_node parameters that set this config's engine and solver."""
        parameters: dict[str, Any] = {}
        if self.engine != ENGINES[0]:
            parameters["engine"] = self.engine
        if self.solver_iterations is not None:
            parameters["solver_iterations"] = self.solver_iterations
        return parameters

    def executor(self) -> WalkExecutor:
        """The executor of the sweeps' walks (nothing started until it maps)."""
        return WalkExecutor(self.workers, self.scheduler)

    @property
    def rule(self) -> FairnessRule:
        """The fairness rule with this config's margin (flat feet)."""
        return FairnessRule(knee_margin=math.radians(self.knee_margin_deg))

    def foot_rotation(self, feet: str) -> FootRotationParameters:
        """The foot rotation of gait ``feet`` (zero angles for ``flat``)."""
        return FootRotationParameters() if feet == "flat" else self.heel_toe

    def rule_for(self, feet: str) -> FairnessRule:
        """The fairness rule for gait ``feet``: the same margin, that gait's feet."""
        return replace(self.rule, foot_rotation=self.foot_rotation(feet))


#: The paper's experiment (``make demo``): three models, two walks, 20 steps, both gaits.
PAPER_CONFIG = ExperimentConfig(output_dir="results/demo", pipeline="ros", feet=names.FEET)


def _case_label(walk: Walk, feet: str) -> str:
    """``slow`` / ``fast`` style label of a walk, with ``_heeltoe`` for that gait."""
    return walk.label if feet == "flat" else f"{walk.label}_{feet}"


def heel_toe_from_mapping(data: Mapping[str, Any]) -> FootRotationParameters:
    """The ``heel_toe`` config section: angles in degrees, windows in seconds.

    Raises:
        ParameterError: Unknown keys or values out of range (the parameter, value, range).
    """
    allowed = {
        "toe_off_angle_deg", "heel_strike_angle_deg", "toe_off_before", "toe_off_after",
        "heel_strike_before", "heel_strike_after", "min_support_margin",
    }
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ParameterError(f"unknown heel_toe keys {unknown}; allowed: {sorted(allowed)}")
    values: dict[str, float] = {}
    for key, value in data.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"heel_toe.{key} {value!r} must be a number")
        if key.endswith("_deg"):
            values[key[: -len("_deg")]] = math.radians(float(value))
        else:
            values[key] = float(value)
    return replace(HEEL_TOE, **values)


def config_from_mapping(data: Mapping[str, Any]) -> ExperimentConfig:
    """Build a config from parsed JSON / YAML (keys of the module docstring).

    Raises:
        ParameterError: Unknown keys or invalid values.
    """
    data = dict(data)
    allowed = {f for f in ExperimentConfig.__dataclass_fields__} | {"step_lengths", "step_periods"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ParameterError(f"unknown config keys {unknown}; allowed: {sorted(allowed)}")
    walks: list[Walk] = []
    for item in data.pop("walks", None) or []:
        if not isinstance(item, Mapping):
            raise ParameterError(
                f"walk {item!r} must be a mapping with step_length/speed and step_period"
            )
        period = float(item["step_period"])
        if "step_length" in item:
            walks.append(Walk(float(item["step_length"]), period))
        elif "speed" in item:
            walks.append(Walk(float(item["speed"]) * period, period))
        else:
            raise ParameterError(f"walk {dict(item)} needs step_length or speed")
    lengths = data.pop("step_lengths", None)
    periods = data.pop("step_periods", None)
    if (lengths is None) != (periods is None):
        raise ParameterError("step_lengths and step_periods go together (a grid S x T)")
    if lengths is not None and periods is not None:
        walks += [Walk(float(s), float(t)) for t in periods for s in lengths]
    kwargs: dict[str, Any] = dict(data)
    if walks:
        kwargs["walks"] = tuple(walks)
    if "feet" in kwargs:
        feet = kwargs["feet"]
        kwargs["feet"] = (feet,) if isinstance(feet, str) else tuple(feet or ())
    if "heel_toe" in kwargs:
        section = kwargs["heel_toe"]
        if not isinstance(section, Mapping):
            raise ParameterError(f"heel_toe {section!r} must be a mapping of its keys")
        kwargs["heel_toe"] = heel_toe_from_mapping(section)
    if "models" in kwargs:
        kwargs["models"] = tuple(kwargs["models"])
    if "sizes" in kwargs:
        kwargs["sizes"] = {str(k): float(v) for k, v in (kwargs["sizes"] or {}).items()}
    return ExperimentConfig(**kwargs)


def load_config(path: str | Path) -> ExperimentConfig:
    """Read a config file (``.json``, or ``.yaml`` / ``.yml``).

    Raises:
        ParameterError: Unreadable file or invalid content.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ParameterError(f"config {path} cannot be read: {err}") from err
    data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    if not isinstance(data, Mapping):
        raise ParameterError(f"config {path} must hold a mapping of keys, got {type(data)}")
    return config_from_mapping(data)


# --------------------------------------------------------------------------- offline bags
_TS = jazzy_typestore()
_T = _TS.types


def _time_msg(seconds: float) -> Any:
    sec, nanosec = seconds_to_sec_nanosec(seconds)
    return _T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def _duration_msg(seconds: float) -> Any:
    sec, nanosec = seconds_to_sec_nanosec(seconds)
    return _T["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nanosec)


def _header(seconds: float, frame: str) -> Any:
    return _T["std_msgs/msg/Header"](stamp=_time_msg(seconds), frame_id=frame)


def _vector(values: Sequence[float]) -> Any:
    return _T["geometry_msgs/msg/Vector3"](
        x=float(values[0]), y=float(values[1]), z=float(values[2])
    )


def _point(values: Sequence[float]) -> Any:
    return _T["geometry_msgs/msg/Point"](
        x=float(values[0]), y=float(values[1]), z=float(values[2])
    )


def write_walk_bag(result: Any, path: str | Path, meta: Mapping[str, str]) -> Path:
    """Write a simulated walk (:class:`cipm_tools.offline_walk.WalkResult`) as a bag.

    The bag holds the contract's topics and types, as the ROS pipeline records them:
    ``/robot_description``, ``/joint_states`` (every physics step, effort = torque),
    ``/odom``, ``/com/measured``, ``/zmp/measured`` (steps with contact), ``/gait/reference``
    (one chunk per step, the bytes of :func:`cipm_msgs_py.fastcdr.reference_chunk_to_cdr`,
    as the planner node publishes them), ``/gait/support_phase`` (on change),
    ``/joint_commands`` (the inverse-kinematics targets, one chunk per step) and a final
    ``/energy/totals`` (the energy library on the whole record). Bag timestamps are sim time.

    Args:
        result: The walk.
        path: Bag directory to create.
        meta: ``custom_data`` of the bag (model, step length, period, label).

    Returns:
        The bag path.
    """
    topics = (
        names.ROBOT_DESCRIPTION_TOPIC,
        names.JOINT_STATES_TOPIC,
        names.ODOM_TOPIC,
        names.COM_MEASURED_TOPIC,
        names.ZMP_MEASURED_TOPIC,
        names.GAIT_REFERENCE_TOPIC,
        names.SUPPORT_PHASE_TOPIC,
        names.JOINT_COMMANDS_TOPIC,
        names.ENERGY_TOTALS_TOPIC,
    )
    time_s = np.asarray(result.time, dtype=float)
    with BagWriter(path, custom_data=meta) as bag:
        for topic in topics:
            bag.add_topic(topic, names.TOPIC_TYPES[topic])

        def put(topic: str, msg: Any, seconds: float) -> None:
            bag.write(
                topic,
                _TS.serialize_cdr(msg, names.TOPIC_TYPES[topic]),
                max(round(seconds * 1e9), 0),
            )

        put(
            names.ROBOT_DESCRIPTION_TOPIC,
            _T["std_msgs/msg/String"](data=default_urdf_path().read_text()),
            0.0,
        )
        plan = result.plan
        steps = np.asarray(plan.step_index)
        starts = np.concatenate([[0], np.flatnonzero(np.diff(steps)) + 1])
        stops = np.append(starts[1:], len(plan))
        for a, b in zip(starts, stops, strict=True):
            # The planner's own encoder: the bag holds the bytes the planner node publishes.
            bag.write(
                names.GAIT_REFERENCE_TOPIC,
                reference_chunk_to_cdr(ReferenceChunk.from_walk_trajectory(plan, int(a), int(b))),
                max(round(float(plan.time[a]) * 1e9), 0),
            )
        _write_commands(put, result, starts, stops)
        joint_names = list(result.joint_names)
        phase = np.asarray(result.support_phase)
        identity = (0.0, 0.0, 0.0, 1.0)
        zmp = np.asarray(result.zmp_measured)
        for k, t in enumerate(time_s):
            if k == 0 or phase[k] != phase[k - 1]:
                put(names.SUPPORT_PHASE_TOPIC, _T["std_msgs/msg/UInt8"](data=int(phase[k])), t)
            put(
                names.JOINT_STATES_TOPIC,
                _T["sensor_msgs/msg/JointState"](
                    header=_header(t, ""),
                    name=joint_names,
                    position=np.asarray(result.joint_positions[k], dtype=float),
                    velocity=np.asarray(result.joint_velocities[k], dtype=float),
                    effort=np.asarray(result.joint_torques[k], dtype=float),
                ),
                t,
            )
            q = result.base_orientation[k] if result.base_orientation.shape[1] == 4 else identity
            pose = _T["geometry_msgs/msg/Pose"](
                position=_point(result.base_position[k]),
                orientation=_T["geometry_msgs/msg/Quaternion"](
                    x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])
                ),
            )
            zero = _vector((0.0, 0.0, 0.0))
            put(
                names.ODOM_TOPIC,
                _T["nav_msgs/msg/Odometry"](
                    header=_header(t, names.ODOM_FRAME),
                    child_frame_id=names.BASE_FRAME,
                    pose=_T["geometry_msgs/msg/PoseWithCovariance"](
                        pose=pose, covariance=np.zeros(36)
                    ),
                    twist=_T["geometry_msgs/msg/TwistWithCovariance"](
                        twist=_T["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
                        covariance=np.zeros(36),
                    ),
                ),
                t,
            )
            put(
                names.COM_MEASURED_TOPIC,
                _T["geometry_msgs/msg/PointStamped"](
                    header=_header(t, names.ODOM_FRAME), point=_point(result.com_position[k])
                ),
                t,
            )
            if np.all(np.isfinite(zmp[k])):
                put(
                    names.ZMP_MEASURED_TOPIC,
                    _T["geometry_msgs/msg/PointStamped"](
                        header=_header(t, names.ODOM_FRAME), point=_point(zmp[k])
                    ),
                    t,
                )
        _write_energy(put, result, time_s)
    return Path(path)


def _write_commands(
    put: Callable[[str, Any, float], None], result: Any, starts: np.ndarray, stops: np.ndarray
) -> None:
    plan = result.joint_plan
    joint_names = list(plan.joint_names)
    for a, b in zip(starts, stops, strict=True):
        start = float(plan.time[a])
        points = [
            _T["trajectory_msgs/msg/JointTrajectoryPoint"](
                positions=np.asarray(plan.positions[k], dtype=float),
                velocities=np.asarray(plan.velocities[k], dtype=float),
                accelerations=np.zeros(0),
                effort=np.zeros(0),
                time_from_start=_duration_msg(float(plan.time[k]) - start),
            )
            for k in range(int(a), int(b))
        ]
        put(
            names.JOINT_COMMANDS_TOPIC,
            _T["trajectory_msgs/msg/JointTrajectory"](
                header=_header(start, ""), joint_names=joint_names, points=points
            ),
            start,
        )


def _write_energy(put: Callable[[str, Any, float], None], result: Any, time_s: np.ndarray) -> None:
    totals = integrate_offline(
        time_s,
        result.joint_velocities,
        result.joint_torques,
        EnergyConfig(joint_count=len(result.joint_names), expected_dt=float(result.dt)),
        np.asarray(result.support_phase, dtype=np.int64),
    )
    kv = _T["diagnostic_msgs/msg/KeyValue"]
    values = [
        kv(key=f"{m} [{MEASURE_UNITS[m]}]", value=f"{totals.total(m):.9g}") for m in MEASURES
    ]
    values.append(kv(key="samples", value=str(totals.samples)))
    status = _T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0,
        name="energy/total",
        message="offline walk",
        hardware_id="cipm_offline",
        values=values,
    )
    put(
        names.ENERGY_TOTALS_TOPIC,
        _T["diagnostic_msgs/msg/DiagnosticArray"](
            header=_header(float(time_s[-1]), ""), status=[status]
        ),
        float(time_s[-1]),
    )


# ------------------------------------------------------------------------------ running
@dataclass(frozen=True)
class CaseResult:
    """One simulated and recorded case.

    Attributes:
        name: Case name (the bag directory name).
        model: Pendulum model.
        walk: The walk.
        size: h or r used [m].
        bag: The bag, None if the run failed before recording.
        ok: The run completed (it may still have fallen; the report says).
        message: What happened.
        wall_time: Wall-clock time of the run [s].
        feet: The gait: ``flat`` or ``heeltoe``.
    """

    name: str
    model: str
    walk: Walk
    size: float
    bag: Path | None
    ok: bool
    message: str
    wall_time: float
    feet: str = "flat"


def _meta(
    model: str, walk: Walk, size: float, name: str, pipeline: str, feet: str = "flat"
) -> dict[str, str]:
    return {
        "cipm.feet": feet,
        "cipm.model": model,
        "cipm.step_length": repr(walk.step_length),
        "cipm.step_period": repr(walk.step_period),
        "cipm.label": name,
        "cipm.size": repr(size),
        "cipm.pipeline": pipeline,
    }


def run_offline_case(
    model: str,
    walk: Walk,
    size: float,
    steps: int,
    bag: Path,
    meta: Mapping[str, str],
    foot_rotation: FootRotationParameters | None = None,
    simulation: SimulationConfig | None = None,
) -> tuple[bool, str]:
    """Plan, simulate (no ROS) and write the bag of one case.

    ``simulation``: the simulator settings (None: the defaults of the walk's feet).

    Returns:
        (completed, message).
    """
    gait = GaitParameters(
        step_length=walk.step_length, step_period=walk.step_period, num_steps=steps
    )
    result = run_planned_walk(
        plan_walk(gait, model_parameters(model, size), foot_rotation=foot_rotation,
                  feasibility=POINT_MASS_ONLY),
        simulation,
    )
    write_walk_bag(result, bag, meta)
    s = result.summary
    return True, (
        f"fell: {'yes' if s.fell else 'no'}, walked {s.distance_walked:.3f} m of "
        f"{s.planned_distance:.3f} m" + (f" ({s.failure})" if s.failure else "")
    )


def run_ros_case(
    model: str,
    walk: Walk,
    size: float,
    steps: int,
    bag: Path,
    meta: Mapping[str, str],
    log_dir: Path,
    domain_id: int,
    timeout: float,
    progress: Callable[[str], None] | None = None,
    foot_rotation: FootRotationParameters | None = None,
    bridge_parameters: Mapping[str, Any] | None = None,
) -> tuple[bool, str]:
    """Run one case through the four-node pipeline with the recorder.

    ``bridge_parameters``: more sim_bridge_node parameters (the engine, the solver).

    ``progress`` receives a progress bar line at every 10 % of the planned sim time.

    The recorder is started first and the nodes only once it has subscribed (its ready
    file), so the bag holds the walk from its first message; it is stopped (SIGINT: the bag
    is closed) after the nodes.

    Returns:
        (completed, message).
    """
    env = runner.ros_environment(domain_id)
    ready = log_dir / "recorder.ready"
    log_dir.mkdir(parents=True, exist_ok=True)
    if ready.exists():
        ready.unlink()
    command = [
        sys.executable,
        "-m",
        "cipm_tools.recorder",
        "-o",
        str(bag),
        "--ready-file",
        str(ready),
    ]
    for key, value in meta.items():
        command += ["--meta", f"{key}={value}"]
    recorder = runner.NodeProcess(
        runner.NodeSpec(
            name="cipm_recorder", command=tuple(command), parameters={"use_sim_time": True}
        ),
        env,
        log_dir,
    )
    try:
        deadline = time.monotonic() + 60.0
        while not ready.exists():
            if recorder.poll() is not None or time.monotonic() > deadline:
                raise SimulationError(f"recorder did not start: {recorder.log_text()[-2000:]}")
            time.sleep(0.05)
        planner: dict[str, Any] = {
            "gait.step_length": walk.step_length,
            "gait.step_period": walk.step_period,
            f"{model}.{MODELS[model].size_field}": size,
        }
        if foot_rotation is not None and not foot_rotation.flat:
            planner.update(
                {f"foot_rotation.{f.name}": getattr(foot_rotation, f.name)
                 for f in fields(foot_rotation)}
            )
        specs = runner.walk_specs(
            model,
            "slow",
            runner.find_config_dir(),
            steps,
            extra_parameters={
                names.PLANNER_NODE: planner,
                # Time for the recorder to match the simulator's publishers before the first
                # joint state (volatile topics give a late subscriber nothing); the clock
                # also waits for both /joint_states subscribers, the monitor and the recorder.
                names.SIM_BRIDGE_NODE: {
                    "startup_wait": _STARTUP_WAIT,
                    "min_state_subscribers": 2,
                    **(bridge_parameters or {}),
                },
            },
        )
        gait = GaitParameters(
            step_length=walk.step_length, step_period=walk.step_period, num_steps=steps
        )
        expected = plan_walk(
            gait, model_parameters(model, size), foot_rotation=foot_rotation,
            feasibility=POINT_MASS_ONLY
        ).duration
        with ClockProgress(env, expected, progress or (lambda line: None)):
            result = runner.run_walk(specs, env, log_dir, timeout=timeout)
    finally:
        code = recorder.stop(30.0)
    ok = result.ok and code == 0
    message = f"{result.reason}; sim {result.sim_time:.2f} s in {result.wall_time:.1f} s wall" + (
        "" if code == 0 else f"; recorder exit {code}"
    )
    if not result.ok:
        message += f"; node exit codes {result.exit_codes}, logs in {log_dir}"
    recorded = bag_message_counts(bag).get(names.JOINT_STATES_TOPIC, 0)
    if result.energy_samples and recorded < result.energy_samples:
        ok = False
        message += (
            f"; the bag holds {recorded} joint states, the energy monitor integrated "
            f"{result.energy_samples}: the recorder missed the start of the walk"
        )
    return ok, message


class ClockProgress:
    """Reports the sim time of a running ROS walk as a progress bar (a context manager).

    A :class:`cipm_tools.clock.ClockFollower` (best effort, depth 1, like the runner's)
    follows ``/clock`` in a background thread and ``say`` receives a line at every 10 % of
    ``expected`` sim seconds (the first at the first /clock message).

    Args:
        env: Environment with the walk's ROS_DOMAIN_ID.
        expected: Planned duration of the walk [s].
        say: Receives the progress lines.
    """

    def __init__(
        self, env: Mapping[str, str], expected: float, say: Callable[[str], None]
    ) -> None:
        self._env = env
        self._expected = max(expected, 1e-3)
        self._say = say
        self._shown = -1
        self._follower: ClockFollower | None = None

    def _on_advance(self, now: float) -> None:
        tenth = min(int(10 * now / self._expected), 10)
        if tenth > self._shown:
            self._shown = tenth
            self._say(
                f"    {_progress_bar(tenth, 10, 20)[:22]} sim {now:5.1f} s of "
                f"{self._expected:.1f} s"
            )

    def __enter__(self) -> ClockProgress:
        self._follower = ClockFollower(
            self._env, "cipm_experiment_progress", on_advance=self._on_advance
        ).start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._follower is not None:
            self._follower.close()
            self._follower = None


def bag_message_counts(bag: Path) -> dict[str, int]:
    """Topic -> message count from a bag's ``metadata.yaml`` (empty if there is none)."""
    meta = bag / "metadata.yaml"
    if not meta.is_file():
        return {}
    info = yaml.safe_load(meta.read_text()).get("rosbag2_bagfile_information", {})
    return {
        str(t["topic_metadata"]["name"]): int(t["message_count"])
        for t in info.get("topics_with_message_count") or []
    }


def _progress_bar(done: int, total: int, width: int = 24) -> str:
    filled = int(round(width * done / max(total, 1)))
    return "[" + "#" * filled + "-" * (width - filled) + f"] {done}/{total}"


@dataclass(frozen=True)
class ExperimentResult:
    """What :func:`run_experiment` did.

    Attributes:
        config: The config run.
        heights: Fairness-rule values per walk (label -> FairHeights).
        cases: Every case run.
        files: Name -> path of every file written.
        sweeps: The sweeps of the fairness figure.
        table: The report table.
        incomplete: ``"<case>: <why>"`` for every recorded walk the report finds incomplete
            (froze, fell, lost samples).
        rotation_sweeps: The foot-rotation sweep, one per walk (heel-toe runs only).
    """

    config: ExperimentConfig
    heights: Mapping[str, FairHeights]
    cases: tuple[CaseResult, ...]
    files: Mapping[str, Path]
    sweeps: tuple[SizeSweep, ...]
    table: str
    incomplete: tuple[str, ...] = ()
    rotation_sweeps: tuple[RotationSweep, ...] = ()


def _sizes_for(
    config: ExperimentConfig,
    walk: Walk,
    kinematics: RobotKinematics,
    cache: dict[tuple[float, float, tuple[str, ...], str], FairHeights],
    models: tuple[str, ...],
    feet: str = "flat",
) -> FairHeights:
    key = (walk.step_length, walk.step_period, models, feet)
    if key not in cache:
        gait = GaitParameters(
            step_length=walk.step_length, step_period=walk.step_period, num_steps=config.steps
        )
        cache[key] = fair_heights(gait, kinematics, config.rule_for(feet), models)
    return cache[key]


@dataclass(frozen=True)
class SizeSweepWalk:
    """One simulated walk of :func:`simulated_sweep` (a task of its executor).

    Attributes:
        gait: The walk.
        model: ``lipm`` or ``cipm``.
        size: h or r [m].
    """

    gait: GaitParameters
    model: str
    size: float  # [m]
    simulation: SimulationConfig | None = None


def size_sweep_walk(task: SizeSweepWalk) -> tuple[float, str]:
    """Walk one point of the size sweep offline (a top-level task for a WalkExecutor).

    Returns:
        (time integral of |torque| [N·m·s], NaN if the walk fell or could not be planned;
        the error message of a walk that could not be planned, else "").
    """
    try:
        result = run_planned_walk(
            plan_walk(task.gait, model_parameters(task.model, task.size),
                      feasibility=POINT_MASS_ONLY),
            task.simulation,
        )
    except CipmError as err:
        return math.nan, str(err)
    s = result.summary
    return (math.nan if s.fell else float(s.abs_torque_integral)), ""


def simulated_sweep(
    walk: Walk,
    fair: FairHeights,
    points: int,
    steps: int,
    kinematics: RobotKinematics,
    progress: Callable[[str], None],
    executor: WalkExecutor | None = None,
    simulation: SimulationConfig | None = None,
) -> SizeSweep:
    """Time integral of |torque| of offline walks over h (LIPM) and r (CIPM).

    The grids run from 2 cm below the rule's value to the highest value that keeps a 3-degree
    knee bend (the straighter-knee region beyond the rule), ``points`` values plus the
    rule's. A walk that falls counts as missing (NaN): its integral is not comparable.
    The walks run through ``executor`` (None: serially in this process); the values do not
    depend on how.
    """
    gait = GaitParameters(
        step_length=walk.step_length, step_period=walk.step_period, num_steps=steps
    )
    loose = FairnessRule(knee_margin=math.radians(3.0))
    grids = {}
    for model, value in (("lipm", fair.lipm_height), ("cipm", fair.cipm_radius)):
        top = highest_feasible(gait, model, kinematics, loose).value
        grids[model] = sweep_grid(value, value - 0.02, max(top, value), points)
    tasks = [
        SizeSweepWalk(gait, model, float(size), simulation)
        for model, grid in grids.items() for size in grid
    ]
    done = 0

    def report(index: int, outcome: tuple[float, str]) -> None:
        nonlocal done
        task = tasks[index]
        if outcome[1]:
            progress(f"    sweep {task.model} {task.size:.4f} m: {outcome[1]}")
        done += 1
        progress(
            f"    sweep {walk.label} {_progress_bar(done, len(tasks))} {task.model} "
            f"{MODELS[task.model].size_field} = {task.size:.4f} m"
        )

    outcomes = (executor or WalkExecutor(0)).map(size_sweep_walk, tasks, report)
    values: dict[str, list[float]] = {"lipm": [], "cipm": []}
    for task, (value, _) in zip(tasks, outcomes, strict=True):
        values[task.model].append(value)
    return SizeSweep(
        step_length=walk.step_length,
        step_period=walk.step_period,
        quantity="time integral of |torque| [N·m·s]",
        source="simulation",
        heights=grids["lipm"],
        lipm=np.array(values["lipm"]),
        radii=grids["cipm"],
        cipm=np.array(values["cipm"]),
        fair_height=fair.lipm_height,
        fair_radius=fair.cipm_radius,
    )


#: Scales of the heel-toe angles in the foot-rotation sweep (0 = flat feet, 1 = the preset).
ROTATION_SCALES = (0.0, 0.5, 1.0)
ROTATION_SWEEP_STEPS = 10  # [-] steps of each simulated walk of the sweep


def rotation_sweep_record(sweep: RotationSweep) -> dict[str, Any]:
    """A foot-rotation sweep as JSON-ready values (NaN as null)."""
    def values(array: np.ndarray) -> list[float | None]:
        return [_finite(float(v)) for v in array]

    return {
        "step_length_m": sweep.step_length,
        "step_period_s": sweep.step_period,
        "toe_off_deg": values(sweep.toe_off_deg),
        "heel_strike_deg": values(sweep.heel_strike_deg),
        "lipm_height_m": values(sweep.lipm_height),
        "cipm_radius_m": values(sweep.cipm_radius),
        "lipm_stance_knee_min_deg": values(sweep.lipm_stance_knee),
        "cipm_stance_knee_min_deg": values(sweep.cipm_stance_knee),
        "knee_ssp_abs_torque_ratio": values(sweep.knee_ssp_ratio),
        "total_abs_torque_ratio": values(sweep.total_ratio),
    }


def rotation_sweep_summary(sweep: RotationSweep) -> str:
    """One line per sweep point, for printing."""
    lines = [
        f"foot-rotation sweep, v = {sweep.step_length / sweep.step_period:.3f} m/s "
        "(toe-off/heel-strike: LIPM h, CIPM r, CIPM/LIPM knee SSP and whole-walk |tau| integral)"
    ]
    for k in range(sweep.toe_off_deg.size):
        lines.append(
            f"  {sweep.toe_off_deg[k]:4.1f}/{sweep.heel_strike_deg[k]:4.1f} deg: "
            f"h = {sweep.lipm_height[k]:.4f} m, r = {sweep.cipm_radius[k]:.4f} m, "
            f"knee SSP {sweep.knee_ssp_ratio[k]:.3f}, total {sweep.total_ratio[k]:.3f}"
        )
    return "\n".join(lines)


def _walk_torques(result: Any) -> tuple[float, float]:
    """(knee SSP, all-joint whole-walk) time integrals of |torque| of an offline walk."""
    plan = result.plan
    n = len(result.time)
    phases = np.full(n, int(SupportPhase.DOUBLE), dtype=np.int64)
    planned = support_phase_of_contacts(plan.left_contact, plan.right_contact)
    phases[: min(n, planned.size)] = planned[:n]
    totals = integrate_offline(
        result.time, result.joint_velocities, result.joint_torques,
        EnergyConfig(joint_count=len(result.joint_names), expected_dt=float(result.dt)),
        phases,
    )
    measure = MEASURES.index("abs_torque_integral")
    single = totals.by_phase[PHASE_BUCKETS.index("single"), measure]  # per joint
    knees = [result.joint_names.index(j) for j in ("l_knee", "r_knee")]
    return float(single[knees].sum()), float(totals.total("abs_torque_integral"))


@dataclass(frozen=True)
class RotationSweepWalk:
    """One point and model of :func:`rotation_sweep` (a task of its executor).

    Attributes:
        gait: The walk.
        model: ``lipm`` or ``cipm``.
        rotation: The foot rotation of the point.
        rule: The fairness rule, with that foot rotation.
        urdf_text: The robot (its URDF; kinematics objects do not pickle).
    """

    gait: GaitParameters
    model: str
    rotation: FootRotationParameters
    rule: FairnessRule
    urdf_text: str = field(repr=False)
    simulation: SimulationConfig | None = None


@dataclass(frozen=True)
class RotationSweepOutcome:
    """What one :class:`RotationSweepWalk` gave.

    Attributes:
        size: The rule's h or r [m]; NaN if the rule found none.
        stance_knee_deg: The rule's minimum stance knee bend [deg]; NaN likewise.
        torques: (knee SSP, whole-walk) time integrals of |torque| [N·m·s]; None if the walk
            fell or failed.
        error: The error message of a failed rule or walk, else "".
    """

    size: float  # [m]
    stance_knee_deg: float  # [deg]
    torques: tuple[float, float] | None  # [N·m·s]
    error: str = ""


@lru_cache(maxsize=4)
def _kinematics_of(urdf_text: str) -> RobotKinematics:
    """The kinematics of a URDF, built once per process (worker)."""
    return RobotKinematics(parse_urdf(urdf_text))


def rotation_sweep_walk(task: RotationSweepWalk) -> RotationSweepOutcome:
    """The rule's size and the simulated torques of one rotation-sweep walk (a top-level task).

    Returns:
        The outcome; a rule or walk failure (:class:`CipmError`) is in its ``error``.
    """
    size = knee = math.nan
    try:
        choice = highest_feasible(
            task.gait, task.model, _kinematics_of(task.urdf_text), task.rule
        )
        size, knee = choice.value, math.degrees(choice.knees.stance_knee_min)
        plan = plan_walk(task.gait, choice.parameters(), foot_rotation=task.rotation,
                         feasibility=POINT_MASS_ONLY)
        result = run_planned_walk(plan, task.simulation)
    except CipmError as err:
        return RotationSweepOutcome(size, knee, None, str(err))
    torques = None if result.summary.fell else _walk_torques(result)
    return RotationSweepOutcome(size, knee, torques)


def rotation_sweep(
    walk: Walk,
    config: ExperimentConfig,
    kinematics: RobotKinematics,
    steps: int,
    progress: Callable[[str], None],
    scales: Sequence[float] = ROTATION_SCALES,
    executor: WalkExecutor | None = None,
) -> RotationSweep:
    """The fairness rule and simulated torques of LIPM and CIPM over foot-rotation angles.

    Each point scales ``config.heel_toe``'s angles by one of ``scales`` (windows kept; 0 is
    flat feet). LIPM and CIPM get the rule's height for that rotation (the same feet for
    both), then walk ``steps`` steps offline. A point the rule cannot place, or a walk that
    falls, is NaN. The rule and the walk of each point and model run through ``executor``
    (None: serially in this process); the values do not depend on how.
    """
    gait = GaitParameters(
        step_length=walk.step_length, step_period=walk.step_period, num_steps=steps
    )
    columns: dict[str, list[float]] = {
        k: [] for k in ("toe", "heel", "h", "r", "knee_h", "knee_r", "knee", "total")
    }
    rotations = [
        replace(
            config.heel_toe,
            toe_off_angle=scale * config.heel_toe.toe_off_angle,
            heel_strike_angle=scale * config.heel_toe.heel_strike_angle,
        )
        for scale in scales
    ]
    urdf = kinematics.description.urdf_text
    models = ("lipm", "cipm")
    tasks = [
        RotationSweepWalk(
            gait, model, rotation, replace(config.rule, foot_rotation=rotation), urdf,
            config.simulation(rotation.flat),
        )
        for rotation in rotations
        for model in models
    ]

    def report(index: int, outcome: RotationSweepOutcome) -> None:
        scale, task = scales[index // len(models)], tasks[index]
        if outcome.error:
            progress(f"    rotation sweep {walk.label} x{scale:g} {task.model}: {outcome.error}")
        progress(
            f"    rotation sweep {walk.label} toe-off "
            f"{math.degrees(task.rotation.toe_off_angle):.0f} deg {task.model}"
        )

    outcomes = (executor or WalkExecutor(0)).map(rotation_sweep_walk, tasks, report)
    for point, rotation in enumerate(rotations):
        columns["toe"].append(math.degrees(rotation.toe_off_angle))
        columns["heel"].append(math.degrees(rotation.heel_strike_angle))
        torques: dict[str, tuple[float, float]] = {}
        for offset, (model, size_key, knee_key) in enumerate(
            (("lipm", "h", "knee_h"), ("cipm", "r", "knee_r"))
        ):
            outcome = outcomes[point * len(models) + offset]
            columns[size_key].append(outcome.size)
            columns[knee_key].append(outcome.stance_knee_deg)
            if outcome.torques is not None:
                torques[model] = outcome.torques
        both = "lipm" in torques and "cipm" in torques
        columns["knee"].append(torques["cipm"][0] / torques["lipm"][0] if both else math.nan)
        columns["total"].append(torques["cipm"][1] / torques["lipm"][1] if both else math.nan)
    arrays = {k: np.array(v, dtype=float) for k, v in columns.items()}
    return RotationSweep(
        step_length=walk.step_length,
        step_period=walk.step_period,
        toe_off_deg=arrays["toe"],
        heel_strike_deg=arrays["heel"],
        lipm_height=arrays["h"],
        cipm_radius=arrays["r"],
        lipm_stance_knee=arrays["knee_h"],
        cipm_stance_knee=arrays["knee_r"],
        knee_ssp_ratio=arrays["knee"],
        total_ratio=arrays["total"],
    )


def _run_sweeps(
    config: ExperimentConfig,
    heights: Mapping[str, FairHeights],
    kinematics: RobotKinematics,
    executor: WalkExecutor,
    say: Callable[[str], None],
    sweeps: list[SizeSweep],
    rotation_sweeps: list[RotationSweep],
) -> None:
    """The fairness sweeps (flat feet) and the foot-rotation sweeps (heel-toe), appended."""
    say("figures: fairness sweep (library W on a 15 x 15 grid, simulated |torque| integral)")
    for walk in config.walks if "flat" in config.feet else ():
        fair = heights[walk.label]
        gait = GaitParameters(step_length=walk.step_length, step_period=walk.step_period)
        sweeps.append(
            library_sweep(
                gait,
                sweep_grid(
                    fair.lipm_height, fair.lipm_height - 0.03, gait.max_leg_length - 0.02, 15
                ),
                sweep_grid(
                    fair.cipm_radius, fair.cipm_radius - 0.03, gait.max_leg_length - 0.02, 15
                ),
                fair.lipm_height,
                fair.cipm_radius,
            )
        )
        sweeps.append(
            simulated_sweep(
                walk, fair, config.sweep_points, config.steps, kinematics, say, executor,
                config.simulation(flat_feet=True),
            )
        )
    if "heeltoe" in config.feet:
        steps = min(config.steps, ROTATION_SWEEP_STEPS)
        say(
            f"figures: foot-rotation sweep (toe-off/heel-strike x {list(ROTATION_SCALES)}, "
            f"the rule's h and r, simulated {steps}-step walks)"
        )
        for walk in config.walks:
            rotation_sweeps.append(
                rotation_sweep(walk, config, kinematics, steps, say, executor=executor)
            )


def run_experiment(
    config: ExperimentConfig, progress: Callable[[str], None] | None = None
) -> ExperimentResult:
    """Run every case, then the report and the figures (see the module docstring).

    Args:
        config: What to run.
        progress: Receives one line per event (default: print to stdout, flushed).

    Returns:
        The cases, the files written and the report table.
    """
    say = progress or (lambda line: print(line, flush=True))
    out = Path(config.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    kinematics = RobotKinematics(load_robot_description())
    cache: dict[tuple[float, float, tuple[str, ...], str], FairHeights] = {}
    # LIPM and CIPM always (the ratio and the sweep need them), IPM when it is run.
    rule_models = ("lipm", "cipm") + (("ipm",) if "ipm" in config.models else ())
    say(
        f"experiment: {len(config.models)} models x {len(config.walks)} walks x "
        f"{len(config.feet)} gaits ({', '.join(config.feet)}), {config.steps} steps, pipeline "
        f"{config.pipeline}, output {out}"
    )
    heights: dict[str, FairHeights] = {}
    for feet in config.feet:
        for walk in config.walks:
            fair = _sizes_for(config, walk, kinematics, cache, rule_models, feet)
            heights[_case_label(walk, feet)] = fair
            say(fair.describe())
    cases = [(m, w, f) for f in config.feet for w in config.walks for m in config.models]
    domain_lock = None
    if config.domain_id is not None or config.pipeline == "offline":
        domain = config.domain_id if config.domain_id is not None else 0
    else:  # held until the process ends, so a concurrent test run cannot share it
        domain, domain_lock = runner.claim_domain_id()
    results: list[CaseResult] = []
    for index, (model, walk, feet) in enumerate(cases):
        fair = heights[_case_label(walk, feet)]
        size = config.sizes.get(model, fair.choices[model].value)
        rotation = config.foot_rotation(feet)
        name = f"{model}_{_case_label(walk, feet)}"
        bag = out / "bags" / name
        say(
            f"{_progress_bar(index, len(cases))} {name}:"
            f" {MODELS[model].size_field} = {size:.4f} m, "
            f"v = {walk.speed:.3f} m/s ..."
        )
        started = time.monotonic()
        if bag.exists():
            shutil.rmtree(bag)
        bag.parent.mkdir(parents=True, exist_ok=True)
        meta = _meta(model, walk, size, name, config.pipeline, feet)
        try:
            if config.pipeline == "offline":
                ok, message = run_offline_case(
                    model, walk, size, config.steps, bag, meta, rotation,
                    config.simulation(feet == "flat"),
                )
            else:
                for attempt in range(1, _ROS_ATTEMPTS + 1):
                    if bag.exists():
                        shutil.rmtree(bag)
                    ok, message = run_ros_case(
                        model,
                        walk,
                        size,
                        config.steps,
                        bag,
                        meta,
                        out / "logs" / name,
                        domain,
                        config.timeout,
                        say,
                        rotation,
                        config.bridge_parameters(),
                    )
                    if ok or attempt == _ROS_ATTEMPTS:
                        break
                    say(f"    attempt {attempt} failed ({message}); running it again")
        except CipmError as err:
            ok, message = False, f"{type(err).__name__}: {err}"
        wall = time.monotonic() - started
        recorded = bag if (bag / "metadata.yaml").is_file() else None
        results.append(
            CaseResult(name, model, walk, size, recorded, ok, message, wall, feet)
        )
        say(
            f"{_progress_bar(index + 1, len(cases))} {name}: {'done' if ok else 'FAILED'} in "
            f"{wall:.1f} s: {message}"
        )
    files: dict[str, Path] = {}
    bags = [c.bag for c in results if c.bag is not None]
    table = ""
    incomplete: tuple[str, ...] = ()
    if bags:
        say(f"report: reading {len(bags)} bags")
        report = run_report(bags, out / "report")
        files.update(report.files)
        table = report.table
        incomplete = tuple(f"{r.name}: {r.incomplete}" for r in report.summaries if r.incomplete)
    figures_dir = out / "figures"
    if config.fig4:
        say("figures: Fig. 4 (library, three step lengths x two periods, fairness rule)")

        def rule_sizes(gait: GaitParameters) -> tuple[float, float]:
            walk = Walk(gait.step_length, gait.step_period)
            fh = _sizes_for(config, walk, kinematics, cache, ("lipm", "cipm"))
            return fh.lipm_height, fh.cipm_radius

        files["fig4"] = save_figure(
            fig4_figure(fig4_curves(rule_sizes)), figures_dir / "fig4_leg_length_force.png"
        )
    sweeps: list[SizeSweep] = []
    rotation_sweeps: list[RotationSweep] = []
    if config.sweep:
        executor = config.executor()
        say(f"figures: the sweeps' simulated walks run {executor.describe()}")
        with executor:
            _run_sweeps(config, heights, kinematics, executor, say, sweeps, rotation_sweeps)
        files["sweep"] = save_figure(
            sweep_figure(sweeps, config.knee_margin_deg), figures_dir / "fairness_sweep.png"
        )
        if "heeltoe" in config.feet:
            files["rotation_sweep"] = save_figure(
                rotation_sweep_figure(rotation_sweeps), figures_dir / "heel_toe_sweep.png"
            )
    files["experiment"] = out / "experiment.json"
    record = _experiment_record(config, heights, results, sweeps, files)
    record["rotation_sweeps"] = [rotation_sweep_record(r) for r in rotation_sweeps]
    files["experiment"].write_text(json.dumps(record, indent=2) + "\n")
    if domain_lock is not None:
        domain_lock.close()  # release the ROS domain
    return ExperimentResult(
        config, heights, tuple(results), files, tuple(sweeps), table, incomplete,
        tuple(rotation_sweeps),
    )


def sweep_summary(sweep: SizeSweep) -> str:
    """One line: the ratio at the rule, with the straightest LIPM, with the best LIPM."""
    top_h, top_ratio = sweep.straightest_lipm()
    best_h, best_ratio = sweep.most_favourable_lipm()
    return (
        f"sweep ({sweep.source}, {sweep.quantity}, S = {sweep.step_length:.2f} m, "
        f"T = {sweep.step_period:.2f} s): CIPM/LIPM {sweep.fair_ratio:.3f} at the rule's "
        f"h = {sweep.fair_height:.4f} m, r = {sweep.fair_radius:.4f} m; {top_ratio:.3f} "
        f"against the straightest LIPM of the sweep (h = {top_h:.4f} m); at most "
        f"{best_ratio:.3f} over h (h = {best_h:.4f} m)"
    )


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _experiment_record(
    config: ExperimentConfig,
    heights: Mapping[str, FairHeights],
    cases: Sequence[CaseResult],
    sweeps: Sequence[SizeSweep],
    files: Mapping[str, Path],
) -> dict[str, Any]:
    sweep_rows = []
    for s in sweeps:
        top_h, top_ratio = s.straightest_lipm()
        best_h, best_ratio = s.most_favourable_lipm()
        sweep_rows.append(
            {
                "source": s.source,
                "quantity": s.quantity,
                "step_length_m": s.step_length,
                "step_period_s": s.step_period,
                "fair_height_m": s.fair_height,
                "fair_radius_m": s.fair_radius,
                "ratio_at_rule": _finite(s.fair_ratio),
                "straightest_lipm_height_m": _finite(top_h),
                "ratio_with_straightest_lipm": _finite(top_ratio),
                "most_favourable_lipm_height_m": _finite(best_h),
                "ratio_with_most_favourable_lipm": _finite(best_ratio),
                "heights_m": s.heights.tolist(),
                "lipm": [_finite(v) for v in s.lipm.tolist()],
                "radii_m": s.radii.tolist(),
                "cipm": [_finite(v) for v in s.cipm.tolist()],
            }
        )
    return {
        "config": {
            "pipeline": config.pipeline,
            "engine": config.engine,
            "solver_iterations": config.solver_iterations,
            "models": list(config.models),
            "steps": config.steps,
            "walks": [
                {"step_length_m": w.step_length, "step_period_s": w.step_period}
                for w in config.walks
            ],
            "sizes": dict(config.sizes),
            "knee_margin_deg": config.knee_margin_deg,
            "feet": list(config.feet),
            "heel_toe": {
                f.name + ("_deg" if f.name.endswith("angle") else ""): (
                    math.degrees(getattr(config.heel_toe, f.name))
                    if f.name.endswith("angle") else getattr(config.heel_toe, f.name)
                )
                for f in fields(config.heel_toe)
            },
        },
        "fairness_rule": {
            label: {
                "rule": fh.describe().splitlines()[0],
                "values": {
                    m: {
                        "size_m": c.value,
                        "min_knee_deg": math.degrees(c.knees.min_knee),
                        "stance_knee_deg": [
                            math.degrees(c.knees.stance_knee_min),
                            math.degrees(c.knees.stance_knee_max),
                        ],
                        "binding": c.knees.binding,
                    }
                    for m, c in fh.choices.items()
                },
            }
            for label, fh in heights.items()
        },
        "cases": [
            {
                "name": c.name,
                "model": c.model,
                "feet": c.feet,
                "step_length_m": c.walk.step_length,
                "step_period_s": c.walk.step_period,
                "size_m": c.size,
                "ok": c.ok,
                "message": c.message,
                "wall_time_s": c.wall_time,
                "bag": None if c.bag is None else str(c.bag),
            }
            for c in cases
        ],
        "sweeps": sweep_rows,
        "files": {k: str(v) for k, v in files.items()},
    }


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface of the experiment command."""
    parser = argparse.ArgumentParser(
        prog="python -m cipm_tools.experiment",
        description="Run models x walks, record bags, write the report and the figures.",
    )
    parser.add_argument("config", nargs="?", help="YAML or JSON config (default: the paper's)")
    parser.add_argument("--out", help="output directory (overrides the config)")
    parser.add_argument("--pipeline", choices=PIPELINES, help="overrides the config")
    parser.add_argument("--steps", type=int, help="steps per walk (overrides the config)")
    parser.add_argument("--models", nargs="+", choices=MODEL_NAMES, help="overrides the config")
    parser.add_argument(
        "--feet", nargs="+", choices=names.FEET, help="gaits to run (overrides the config)"
    )
    parser.add_argument(
        "--engine", choices=ENGINES, help="physics engine of every walk (overrides the config)"
    )
    parser.add_argument(
        "--solver-iterations", type=int, metavar="N",
        help="contact solver iterations of every walk (overrides the config)",
    )
    parser.add_argument("--no-sweep", action="store_true", help="skip the fairness sweep")
    parser.add_argument("--no-fig4", action="store_true", help="skip Fig. 4")
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local Dask worker processes for the sweeps' walks, 0 serial (default: the"
        " config's, else one per core, at most 8)",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the sweeps' walks on this Dask scheduler, e.g. tcp://host:8786",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the experiment command; exit 0 if every case completed, 1 if one failed."""
    args = build_parser().parse_args(argv)
    started = time.monotonic()
    try:
        config = load_config(args.config) if args.config else PAPER_CONFIG
        overrides: dict[str, Any] = {}
        if args.out:
            overrides["output_dir"] = args.out
        if args.pipeline:
            overrides["pipeline"] = args.pipeline
        if args.steps is not None:
            overrides["steps"] = args.steps
        if args.models:
            overrides["models"] = tuple(args.models)
        if args.feet:
            overrides["feet"] = tuple(args.feet)
        if args.engine:
            overrides["engine"] = args.engine
        if args.solver_iterations is not None:
            overrides["solver_iterations"] = args.solver_iterations
        if args.no_sweep:
            overrides["sweep"] = False
        if args.no_fig4:
            overrides["fig4"] = False
        if args.workers is not None:
            overrides.update(workers=args.workers, scheduler=None)
        if args.scheduler is not None:
            overrides.update(workers=None, scheduler=args.scheduler)
        config = replace(config, **overrides)
        result = run_experiment(config)
    except CipmError as err:
        print(f"experiment: {err}", file=sys.stderr)
        return 2
    if result.table:
        print()
        print(result.table)
    for walk_label, fair in result.heights.items():
        del walk_label
        print(fair.describe())
    for sweep in result.sweeps:
        print(sweep_summary(sweep))
    for rotation in result.rotation_sweeps:
        print(rotation_sweep_summary(rotation))
    print(f"\nwrote (in {time.monotonic() - started:.0f} s):")
    for key, path in result.files.items():
        print(f"  {key}: {path}")
    print(f"  bags: {Path(config.output_dir) / 'bags'}")
    failed = [c.name for c in result.cases if not c.ok]
    if failed:
        print(f"experiment: failed cases: {failed}", file=sys.stderr)
    for line in result.incomplete:
        print(f"experiment: walk incomplete: {line}", file=sys.stderr)
    return 1 if failed or result.incomplete else 0


if __name__ == "__main__":
    # Run the importable module's main, not this __main__ copy's: the sweeps' task functions
    # must pickle by reference (cipm_tools.experiment.*), which workers started elsewhere
    # (dask worker) can import; __main__ names exist only in this process.
    from cipm_tools.experiment import main as _main

    raise SystemExit(_main())
