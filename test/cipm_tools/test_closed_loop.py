"""The offline closed loop (PyBullet) and the push-recovery grid's cells and summary.

Each walk is 4 steps of the default gait with the CIPM (about 3 s of wall time each); the
open-loop and ground-truth walks are run once per module and shared.
"""

from __future__ import annotations

import numpy as np
import pytest

from cipm_core.errors import ParameterError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    LipmParameters,
    SupportPhase,
    plan_walk,
)
from cipm_tools.closed_loop import ClosedLoopResult, ClosedLoopSettings, run_closed_loop_walk
from cipm_tools.push_recovery import (
    MODES,
    PHASES,
    PUSH_DURATION,
    PUSH_STEP,
    CellResult,
    PushCell,
    push_start,
    run_cell,
    summarize,
    survives,
)

GAIT = GaitParameters(num_steps=4)
_WALKS: dict[str, ClosedLoopResult] = {}


def _walk(name: str) -> ClosedLoopResult:
    """The open-loop ("open") or ground-truth feedback ("ground_truth") walk, run once."""
    if name not in _WALKS:
        settings = (ClosedLoopSettings(feedback=False) if name == "open"
                    else ClosedLoopSettings(state_source="ground_truth"))
        _WALKS[name] = run_closed_loop_walk(GAIT, CipmParameters(), settings=settings)
    return _WALKS[name]


@pytest.mark.slow
def test_open_loop_walk_is_deterministic() -> None:
    """Two identical open-loop runs give the same COM trajectory (1e-9 m) and both survive."""
    first = _walk("open")
    second = run_closed_loop_walk(GAIT, CipmParameters(),
                                  settings=ClosedLoopSettings(feedback=False))
    assert first.survived and second.survived
    assert not first.feedback and first.adjustments == ()
    np.testing.assert_array_equal(second.time, first.time)
    np.testing.assert_allclose(second.com_position, first.com_position, atol=1e-9, rtol=0.0)


@pytest.mark.slow
def test_ground_truth_feedback_survives_a_nominal_walk() -> None:
    """Feedback on, ground-truth state: the 4-step walk ends standing, all steps planned."""
    result = _walk("ground_truth")
    assert result.survived, result.failure
    assert result.feedback and result.steps == 5  # 4 steps and the stop
    assert not np.any(np.isnan(result.com_position))


@pytest.mark.slow
def test_estimator_feedback_survives_a_nominal_walk() -> None:
    """Feedback on, estimated state: survives, and the estimate tracks the COM within 3 cm."""
    result = run_closed_loop_walk(GAIT, CipmParameters(),
                                  settings=ClosedLoopSettings(state_source="estimator"))
    assert result.survived, result.failure
    error = np.linalg.norm(result.com_estimate - result.com_position, axis=1)
    assert np.nanmax(error) < 0.03


@pytest.mark.slow
def test_feedback_on_walk_stays_close_to_open_loop() -> None:
    """Nominal walk: the ground-truth closed loop's COM stays within 2 cm of the open loop's."""
    open_loop, closed = _walk("open"), _walk("ground_truth")
    n = min(len(open_loop.time), len(closed.time))
    gap = np.linalg.norm(closed.com_position[:n] - open_loop.com_position[:n], axis=1)
    assert np.max(gap) < 0.02


def test_closed_loop_settings_refuse_an_unknown_state_source() -> None:
    """A state_source other than 'estimator' / 'ground_truth' raises ParameterError."""
    with pytest.raises(ParameterError):
        ClosedLoopSettings(state_source="mocap")  # type: ignore[arg-type]


# --- push_recovery -------------------------------------------------------------------------


@pytest.mark.parametrize("phase", PHASES)
def test_push_start_lies_in_its_support_phase(phase: str) -> None:
    """The whole 0.1 s push of a phase lies in the support phase it is named for.

    Step 2's double support for dsp, its left single support for early, mid and late, on
    the planned walk's samples.
    """
    cell = PushCell(LipmParameters(), "fixed", 0.0, phase)
    walk = plan_walk(cell.gait, LipmParameters(), feasibility=POINT_MASS_ONLY)
    start = push_start(cell.gait, phase)
    inside = (walk.time >= start) & (walk.time <= start + PUSH_DURATION)
    assert inside.sum() >= 50
    assert np.all(walk.step_index[inside] == PUSH_STEP)
    expected = SupportPhase.DOUBLE if phase == "dsp" else SupportPhase.LEFT
    assert np.all(walk.support_phase[inside] == expected)


def test_push_phases_are_in_time_order() -> None:
    """The phases start in the order dsp, early, mid, late; mid centred on mid-stance (2.32 s)."""
    gait = GaitParameters(num_steps=6)
    starts = [push_start(gait, phase) for phase in PHASES]
    assert starts == sorted(starts)
    assert push_start(gait, "mid") + 0.5 * PUSH_DURATION == pytest.approx(2.32, abs=1e-12)


def test_push_start_refuses_unknown_phases_and_step_0() -> None:
    """An unknown phase or step 0 raises ParameterError."""
    with pytest.raises(ParameterError):
        push_start(GAIT, "swing")
    with pytest.raises(ParameterError):
        push_start(GAIT, "mid", step=0)


def _result(model: object, mode: str, direction: float, phase: str, force: float,
            max_force: float = 40.0) -> CellResult:
    cell = PushCell(model, mode, direction, phase, max_force=max_force)  # type: ignore[arg-type]
    return CellResult(cell, force, ((force, True),))


def test_summarize_gives_worst_case_and_share() -> None:
    """Per model and mode: worst impulse, mean share of [0, max_force] survived, the grid."""
    results = [
        _result(LipmParameters(), "adjusted", 0.0, "mid", 20.0),
        _result(LipmParameters(), "adjusted", 90.0, "mid", 40.0),
        _result(LipmParameters(), "adjusted", 90.0, "early", 10.0),
        _result(LipmParameters(), "fixed", 0.0, "mid", 5.0),
        _result(CipmParameters(), "adjusted", 0.0, "mid", 30.0, max_force=60.0),
    ]
    summary = summarize(results)
    adjusted = summary["lipm"]["adjusted"]
    assert adjusted["worst_ns"] == pytest.approx(1.0)  # 10 N for 0.1 s
    assert adjusted["share_survived"] == pytest.approx((0.5 + 1.0 + 0.25) / 3, abs=1e-4)
    assert adjusted["cells"] == 3
    assert adjusted["impulse_ns"] == {"0": {"mid": 2.0}, "90": {"mid": 4.0, "early": 1.0}}
    assert summary["lipm"]["fixed"]["worst_ns"] == pytest.approx(0.5)
    assert summary["lipm"]["fixed"]["share_survived"] == pytest.approx(0.125)
    assert summary["cipm"]["adjusted"]["share_survived"] == pytest.approx(0.5)


def test_summarize_keeps_the_linearized_cipm_apart() -> None:
    """Exact and linearised CIPM cells are two entries, not one merged grid."""
    results = [
        _result(CipmParameters(), "adjusted", 0.0, "mid", 40.0),
        _result(CipmParameters(linearized=True), "adjusted", 0.0, "mid", 10.0),
    ]
    summary = summarize(results)
    assert summary["cipm"]["adjusted"]["worst_ns"] == pytest.approx(4.0)
    assert summary["cipm_linearized"]["adjusted"]["worst_ns"] == pytest.approx(1.0)


@pytest.mark.slow
def test_run_cell_with_a_small_force_range() -> None:
    """A cell searched on [0, 2 N] to 1 N returns at most 2 N, with every walk in ``tried``.

    A 4-step fixed-footstep LIPM walk, pushed forward at mid-stance; the result is on the
    1 N grid and the largest force survived.
    """
    cell = PushCell(LipmParameters(), "fixed", 0.0, "mid", num_steps=4, max_force=2.0,
                    resolution=1.0)
    result = run_cell(cell)
    assert result.cell is cell
    assert 0.0 <= result.max_survived_force <= 2.0
    assert result.max_survived_force in (0.0, 1.0, 2.0)
    assert result.tried and result.tried[0][0] == 2.0
    assert len(result.failures) == sum(not ok for _, ok in result.tried)
    survived = [force for force, ok in result.tried if ok]
    assert result.max_survived_force == max(survived, default=0.0)


def test_summarize_compares_every_mode_with_fixed() -> None:
    """Cells better / worse than ``fixed`` and the ratio of the worst cases, per mode."""
    results = [
        _result(LipmParameters(), "fixed", 0.0, "mid", 5.0),
        _result(LipmParameters(), "fixed", 90.0, "early", 2.5),
        _result(LipmParameters(), "fixed", 180.0, "mid", 10.0),
        _result(LipmParameters(), "adjusted+hip", 0.0, "mid", 7.5),
        _result(LipmParameters(), "adjusted+hip", 90.0, "early", 5.0),
        _result(LipmParameters(), "adjusted+hip", 180.0, "mid", 7.5),
    ]
    summary = summarize(results)["lipm"]
    assert summary["adjusted+hip"]["cells_better"] == 2
    assert summary["adjusted+hip"]["cells_worse"] == 1
    assert summary["adjusted+hip"]["worst_vs_fixed"] == pytest.approx(2.0)
    assert "worst_vs_fixed" not in summary["fixed"]


def test_push_cell_refuses_an_unknown_mode() -> None:
    """The modes are fixed, adjusted and each of them with the hip strategy."""
    assert MODES == ("fixed", "adjusted", "fixed+hip", "adjusted+hip")
    with pytest.raises(ParameterError, match="mode"):
        PushCell(LipmParameters(), "hip", 0.0, "mid")


@pytest.mark.slow
def test_counterweight_survives_the_push_towards_the_stance_foot() -> None:
    """5 N x 0.1 s towards the stance side early in single support: falls, survives with it.

    The push grid's worst cell (the slow walk, fixed footsteps, CIPM at its fair height): the
    stabiliser alone tips over the stance foot's outer edge; with the swing-leg
    counterweight the same walk reaches its end.
    """
    from cipm_core.fairness import fair_heights

    gait = GaitParameters(step_length=0.10, step_period=0.8)
    model = fair_heights(gait, models=("cipm",)).parameters("cipm")
    without = survives(PushCell(model, "fixed", 90.0, "early"), 5.0)
    with_hip = survives(PushCell(model, "fixed+hip", 90.0, "early"), 5.0)
    assert not without[0] and "roll" in without[1]
    assert with_hip == (True, "")


@pytest.mark.slow
def test_counterweight_leaves_a_nominal_walk_bit_for_bit() -> None:
    """Without a push the predicted roll stays inside the deadband: the same walk exactly."""
    from cipm_sim_bridge.stabilizer import SWING_ABDUCTION_GAIN, StabilizerConfig

    with_hip = run_closed_loop_walk(
        GAIT, CipmParameters(), settings=ClosedLoopSettings(feedback=False),
        stabilizer=StabilizerConfig(swing_abduction_gain=SWING_ABDUCTION_GAIN),
    )
    assert with_hip.survived
    np.testing.assert_array_equal(with_hip.com_position, _walk("open").com_position)
