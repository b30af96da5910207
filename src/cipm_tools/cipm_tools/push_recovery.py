"""The push-recovery grid: largest survived trunk push per direction and phase, per model.

One *cell* is (model, mode, direction, phase): a 0.1 s push on the trunk of the closed-loop
offline walk (:func:`cipm_tools.closed_loop.run_closed_loop_walk`, the same library calls as
the four nodes) during step :data:`PUSH_STEP` (left stance: a push at 90 deg goes towards
the stance side), with the step adjustment on (``adjusted``) or off (``fixed``: the
footsteps as planned), each also with the stabiliser's swing-leg counterweight
(``fixed+hip``, ``adjusted+hip``: :data:`cipm_sim_bridge.stabilizer.SWING_ABDUCTION_GAIN`, a
lateral hip strategy; the stabiliser's other gains are the defaults in every mode). The
cell's result is the largest force survived, found by bisection on ``[0, max_force]`` to
``resolution`` (survival assumed monotonic in the force: a cell survives every force below
its largest); the walk survives when it reaches its end and the settle time without breaking
a fall criterion. Cells are independent, so they run through
:class:`cipm_tools.distributed.WalkExecutor` (one task per cell, results in grid order).

Phases (:data:`PHASES`), from the start of the step's chunk: ``dsp`` starts 0.02 s into
the double support; ``early`` 0.02 s into the single support; ``mid`` is centred on
mid-stance; ``late`` ends 0.02 s before touchdown.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from cipm_core.errors import ParameterError
from cipm_core.gait.feedback import FeedbackSettings
from cipm_core.gait.parameters import GaitParameters, ModelParameters
from cipm_core.gait.step_adjustment import StepAdjustmentSettings
from cipm_sim_bridge.backend import ExternalPush, SimulationConfig
from cipm_sim_bridge.stabilizer import SWING_ABDUCTION_GAIN, StabilizerConfig
from cipm_tools.closed_loop import ClosedLoopSettings, run_closed_loop_walk

PUSH_STEP = 2  # the pushed step (left stance) [-]
PUSH_DURATION = 0.1  # [s]
PHASES = ("dsp", "early", "mid", "late")
MODES = ("fixed", "adjusted", "fixed+hip", "adjusted+hip")
DIRECTIONS_DEG = tuple(range(0, 360, 45))  # 0 forward, 90 left (towards the stance foot)


def push_start(gait: GaitParameters, phase: str, step: int = PUSH_STEP) -> float:
    """Time a push of the phase starts in step ``step`` of ``gait`` [s].

    Args:
        gait: The walk.
        phase: One of :data:`PHASES`.
        step: The pushed step (>= 1).

    Returns:
        Start time [s].

    Raises:
        ParameterError: Unknown phase or step < 1.
    """
    if step < 1:
        raise ParameterError(f"push step {step} must be >= 1 (step 0 starts from rest)")
    chunk = gait.start_duration + gait.single_support_duration + (step - 1) * gait.step_period
    ssp = chunk + gait.double_support_duration
    starts = {
        "dsp": chunk + 0.02,
        "early": ssp + 0.02,
        "mid": ssp + 0.5 * gait.single_support_duration - 0.5 * PUSH_DURATION,
        "late": ssp + gait.single_support_duration - PUSH_DURATION - 0.02,
    }
    if phase not in starts:
        raise ParameterError(f"phase {phase!r} must be one of {PHASES}")
    return starts[phase]


@dataclass(frozen=True)
class PushCell:
    """One cell of the grid (a picklable task).

    Attributes:
        model: Model parameters.
        mode: One of :data:`MODES`.
        direction_deg: Push direction in the ground plane, 0 forward, 90 left [deg].
        phase: One of :data:`PHASES`.
        step_length: S [m].
        step_period: T [s].
        num_steps: Steps of the walk.
        max_force: Upper end of the search [N].
        resolution: Bisection stops at this bracket width [N].
    """

    model: ModelParameters
    mode: str
    direction_deg: float
    phase: str
    step_length: float = 0.10  # [m]
    step_period: float = 0.8  # [s]
    num_steps: int = 6
    max_force: float = 40.0  # [N]
    resolution: float = 2.5  # [N]

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ParameterError(f"mode {self.mode!r} must be one of {MODES}")
        if self.phase not in PHASES:
            raise ParameterError(f"phase {self.phase!r} must be one of {PHASES}")
        if not (self.max_force > 0.0 and self.resolution > 0.0):
            raise ParameterError("max_force and resolution must be > 0 N")
        if self.num_steps < PUSH_STEP + 2:
            raise ParameterError(f"num_steps {self.num_steps} must be >= {PUSH_STEP + 2}")

    @property
    def gait(self) -> GaitParameters:
        """The walk."""
        return GaitParameters(
            step_length=self.step_length, step_period=self.step_period,
            num_steps=self.num_steps,
        )


@dataclass(frozen=True)
class CellResult:
    """The outcome of one cell.

    Attributes:
        cell: The cell.
        max_survived_force: Largest force survived [N] (0 if even the smallest tried fell).
        tried: (force [N], survived) for every walk run, in order.
        failures: The failure message of each fallen walk.
    """

    cell: PushCell
    max_survived_force: float
    tried: tuple[tuple[float, bool], ...]
    failures: tuple[str, ...] = field(default_factory=tuple)

    @property
    def impulse(self) -> float:
        """Largest survived impulse [N·s]."""
        return self.max_survived_force * PUSH_DURATION


def survives(cell: PushCell, force: float) -> tuple[bool, str]:
    """Walk once with a push of ``force`` newtons; whether it survived, and why not.

    Args:
        cell: The cell.
        force: Push magnitude [N] (0: no push).

    Returns:
        (survived, failure message).
    """
    gait = cell.gait
    pushes: tuple[ExternalPush, ...] = ()
    if force > 0.0:
        angle = math.radians(cell.direction_deg)
        pushes = (ExternalPush(push_start(gait, cell.phase), PUSH_DURATION,
                               (force * math.cos(angle), force * math.sin(angle), 0.0)),)
    settings = ClosedLoopSettings(feedback=True, loop=FeedbackSettings(
        adjustment=StepAdjustmentSettings(path_following=False)))
    if cell.mode.startswith("fixed"):
        settings = ClosedLoopSettings(feedback=False)
    stabilizer = StabilizerConfig(
        swing_abduction_gain=SWING_ABDUCTION_GAIN if cell.mode.endswith("+hip") else 0.0)
    result = run_closed_loop_walk(gait, cell.model, SimulationConfig(pushes=pushes),
                                  settings=settings, stabilizer=stabilizer)
    return result.survived, result.failure


def run_cell(cell: PushCell) -> CellResult:
    """Bisection of the largest survived force of a cell (the executor's task).

    Args:
        cell: The cell.

    Returns:
        Its result.
    """
    tried: list[tuple[float, bool]] = []
    failures: list[str] = []

    def trial(force: float) -> bool:
        ok, why = survives(cell, force)
        tried.append((force, ok))
        if not ok:
            failures.append(f"{force:g} N: {why}")
        return ok

    low, high = 0.0, cell.max_force
    if trial(high):
        return CellResult(cell, high, tuple(tried), tuple(failures))
    while high - low > cell.resolution + 1e-9:
        middle = cell.resolution * round(0.5 * (low + high) / cell.resolution)
        if middle <= low or middle >= high:
            break
        if trial(middle):
            low = middle
        else:
            high = middle
    return CellResult(cell, low, tuple(tried), tuple(failures))


def grid(
    models: Sequence[ModelParameters],
    modes: Sequence[str] = MODES,
    directions: Sequence[float] = DIRECTIONS_DEG,
    phases: Sequence[str] = PHASES,
    **options: Any,
) -> list[PushCell]:
    """All cells, in the order of the summary.

    Args:
        models: Model parameters.
        modes: Modes.
        directions: Directions [deg].
        phases: Phases.
        **options: Other :class:`PushCell` fields (walk, search).

    Returns:
        The cells.
    """
    return [
        PushCell(model, mode, float(direction), phase, **options)
        for model in models for mode in modes for direction in directions for phase in phases
    ]


def summarize(results: Sequence[CellResult]) -> dict[str, Any]:
    """Per model and mode: the grid of largest survived impulses, the worst case, the share.

    Each mode other than ``fixed`` is also compared with ``fixed`` (when the results hold
    it): ``cells_better`` / ``cells_worse`` count the cells with a larger / smaller survived
    impulse, ``worst_vs_fixed`` is the ratio of the worst cases.

    Models are keyed ``lipm``, ``cipm``, ``cipm_linearized``, ``ipm``.

    The share of the grid survived counts each cell as the share of the search range
    ``[0, max_force]`` it survived (monotonic survival).

    Args:
        results: Cell results.

    Returns:
        JSON-ready summary.
    """
    out: dict[str, Any] = {}
    for result in results:
        cell = result.cell
        name = type(cell.model).__name__.removesuffix("Parameters").lower()
        if getattr(cell.model, "linearized", False):
            name += "_linearized"  # not merged with the exact CIPM's cells
        entry = out.setdefault(name, {}).setdefault(cell.mode, {
            "impulse_ns": {}, "worst_ns": math.inf, "share_survived": 0.0, "cells": 0,
        })
        entry["impulse_ns"].setdefault(f"{cell.direction_deg:g}", {})[cell.phase] = round(
            result.impulse, 4)
        entry["worst_ns"] = min(entry["worst_ns"], round(result.impulse, 4))
        entry["share_survived"] += result.max_survived_force / cell.max_force
        entry["cells"] += 1
    for modes in out.values():
        for entry in modes.values():
            entry["share_survived"] = round(entry["share_survived"] / max(entry["cells"], 1), 4)
        fixed = modes.get("fixed")
        if fixed is None:
            continue
        for mode, entry in modes.items():
            if mode == "fixed":
                continue
            pairs = [(value, fixed["impulse_ns"].get(direction, {}).get(phase))
                     for direction, phases in entry["impulse_ns"].items()
                     for phase, value in phases.items()]
            entry["cells_better"] = sum(1 for v, f in pairs if f is not None and v > f)
            entry["cells_worse"] = sum(1 for v, f in pairs if f is not None and v < f)
            if fixed["worst_ns"] > 0.0:
                entry["worst_vs_fixed"] = round(entry["worst_ns"] / fixed["worst_ns"], 3)
    return out


def cell_record(result: CellResult) -> dict[str, Any]:
    """A cell result as JSON-ready values."""
    record = asdict(result.cell)
    record["model"] = type(result.cell.model).__name__
    return {**record, "max_survived_force_n": result.max_survived_force,
            "tried": [list(t) for t in result.tried], "failures": list(result.failures)}
