"""FeedbackLoop: state samples in, moved landings out, bad input into fallback.

The walk is an OnlineWalk of the default gait (LIPM, 6 steps, dt = 2 ms). The "measured"
state is the plan's own: the COM minus the stance sole of the chunk at each sample (in
double support: the sole of the coming single support), optionally with an injected error.
Step 3 stands on the RIGHT foot (pivot (0.3, -0.03)), single support 2.80 s to 3.44 s.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from cipm_core.errors import ParameterError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    GaitParameters,
    LipmParameters,
    SupportPhase,
    WalkTrajectory,
)
from cipm_core.gait.feedback import FeedbackLoop, FeedbackSettings
from cipm_core.gait.online import OnlineWalk
from cipm_core.gait.step_adjustment import StepAdjustmentSettings

DT = 0.002
SSP3 = (2.80, 3.44)  # s, step 3's single support (right stance)
Error = Callable[[float], np.ndarray]  # time -> COM position error (3,) [m]


def _stance_of(chunk: WalkTrajectory) -> SupportPhase:
    single = chunk.support_phase[chunk.support_phase != SupportPhase.DOUBLE]
    return SupportPhase(int(single[0])) if single.size else SupportPhase.LEFT


def _sole(chunk: WalkTrajectory, k: int, stance: SupportPhase) -> np.ndarray:
    feet = chunk.left_foot_position if stance == SupportPhase.LEFT else chunk.right_foot_position
    return np.asarray(feet[k])


class Run:
    """An OnlineWalk and a FeedbackLoop, stepped sample by sample (control every 10 ms)."""

    def __init__(self, settings: FeedbackSettings | None = None) -> None:
        self.walk = OnlineWalk(GaitParameters(num_steps=6), LipmParameters(), start_time=0.0,
                               feasibility=POINT_MASS_ONLY)
        self.loop = FeedbackLoop(settings)
        self.walk.advance(0.0)
        self.k = 0
        self.replanned: list[list[WalkTrajectory]] = []

    @property
    def now(self) -> float:
        return self.k * DT

    def observe(self, error: Error | None = None) -> None:
        """Observe the plan's state at the current sample, plus ``error``."""
        t = self.now
        chunk = self.walk.chunk_at(t)
        assert chunk is not None
        j = min(int(round((t - float(chunk.time[0])) / DT)), len(chunk) - 1)
        stance = _stance_of(chunk)
        sole = _sole(chunk, j, stance)
        com = chunk.com_position[j] - sole + (error(t) if error is not None else 0.0)
        self.loop.observe(t, stance, com, sole, 0.0)

    def tick(self) -> list[WalkTrajectory]:
        """Control (every 5th sample), advance the walk, go to the next sample."""
        out: list[WalkTrajectory] = []
        if self.k % 5 == 0:
            out = self.loop.control(self.walk, self.now)
            if out:
                self.replanned.append(out)
        self.walk.advance(self.now)
        self.k += 1
        return out

    def run_until(self, t_end: float, error: Error | None = None, *, observe: bool = True,
                  stop_on_replan: bool = False) -> None:
        while self.now < t_end - 1e-9 and not self.walk.finished:
            if observe:
                self.observe(error)
            if self.tick() and stop_on_replan:
                return


def _lateral_push(start: float, speed: float) -> Error:
    """A COM velocity error of ``speed`` m/s in +y from ``start`` on (the position drifts)."""
    return lambda t: np.array([0.0, speed * max(t - start, 0.0), 0.0])


def test_the_plans_own_state_never_moves_a_landing() -> None:
    """Samples equal to the reference over the whole walk: no adjustment, no fallback."""
    run = Run()
    run.run_until(100.0)
    assert run.walk.finished
    assert run.loop.adjustments == [] and run.walk.adjustments == 0
    assert run.replanned == []
    assert not [e for e in run.loop.events if "refused" in e]


def test_a_path_error_moves_the_landing_by_at_most_the_side_step() -> None:
    """The stance sole 2 cm left of the path: the landing moves right by the side step.

    The loop bounds the sideways path correction by the double support that follows the
    landing (side_step_limit 0.1 m/s^2, T_dsp 0.16 s: 2.56 mm, below max_path_correction);
    nothing else moves (the COM state is the plan's).
    """
    settings = FeedbackSettings(adjustment=StepAdjustmentSettings(side_step_limit=0.1))
    run = Run(settings)
    t_dsp = run.walk.planner.gait.double_support_duration
    offset = np.array([0.0, 0.02, 0.0])

    def observe_off_path() -> None:
        t = run.now
        chunk = run.walk.chunk_at(t)
        assert chunk is not None
        j = min(int(round((t - float(chunk.time[0])) / DT)), len(chunk) - 1)
        stance = _stance_of(chunk)
        sole = _sole(chunk, j, stance)
        run.loop.observe(t, stance, chunk.com_position[j] - sole, sole + offset, 0.0)

    while run.now < SSP3[1] and not run.loop.adjustments:
        observe_off_path()
        run.tick()
    assert run.loop.adjustments
    record = run.loop.adjustments[0]
    np.testing.assert_allclose(record.path, [0.0, -0.1 * t_dsp**2], atol=1e-12)
    np.testing.assert_allclose(record.change, record.path, atol=1e-12)


def test_the_loop_is_not_in_fallback_with_sane_samples() -> None:
    """In single support with the reference fed in, fallback is empty at a control tick."""
    run = Run()
    run.run_until(3.0)
    assert run.loop.fallback == ""


NO_TIMING = FeedbackSettings(adjustment=StepAdjustmentSettings(step_timing=False))
TIMING = FeedbackSettings(adjustment=StepAdjustmentSettings(step_timing=True))


def test_a_lateral_push_moves_the_landing_in_its_direction() -> None:
    """A +0.15 m/s lateral push in single support moves the landing in the push direction.

    From 2.9 s (step 3, right stance, the left foot swings): the left foot's landing moves
    left by >= 5 mm, and the new chunks (step 3 from now, step 4) come back from control().
    Without step timing (the step may be clamped, the touchdown stays).
    """
    run = Run(NO_TIMING)
    run.run_until(2.9)
    nominal = run.walk.nominal_landings[3].copy()
    run.run_until(SSP3[1], _lateral_push(2.9, 0.15), stop_on_replan=True)
    assert len(run.replanned) == 1
    assert [int(c.step_index[0]) for c in run.replanned[0]] == [3, 4]
    [record] = run.loop.adjustments
    assert record.step_index == 3 and SSP3[0] < record.time < SSP3[1] - 0.06
    assert record.landing[1] - nominal[1] > 0.005
    assert abs(record.landing[0] - nominal[0]) < 0.002
    [landing] = [f for f in run.walk.footsteps if f.index == 3]
    np.testing.assert_array_equal(landing.position_in_world, record.landing)
    np.testing.assert_array_equal(run.walk.nominal_landings[3], nominal)
    assert record.touchdown is None


def test_a_push_beyond_the_step_box_lands_the_foot_earlier() -> None:
    """The same push with step timing: the foot lands sooner and shorter.

    The capture step does not fit the box at the planned touchdown, so the foot lands sooner
    (at least min_time_to_touchdown after the decision) and shorter; the chunk of step 3
    ends one sample before the new touchdown, and step 4 starts right after it.
    """
    run = Run(TIMING)
    run.run_until(2.9)
    nominal = run.walk.nominal_landings[3].copy()
    planned_touchdown = float(run.walk.chunk_of(3).time[-1]) + DT  # type: ignore[union-attr]
    run.run_until(SSP3[1], _lateral_push(2.9, 0.15), stop_on_replan=True)
    record = run.loop.adjustments[0]
    assert record.touchdown is not None
    assert record.time + 0.1 - 1e-9 <= record.touchdown < planned_touchdown - 1e-9
    assert record.landing[0] < nominal[0]
    step3, step4 = run.replanned[0]
    assert abs(float(step3.time[-1]) + DT - record.touchdown) < 1e-9
    assert abs(float(step4.time[0]) - record.touchdown) < 1e-9


def test_a_push_within_the_ankle_share_moves_nothing() -> None:
    """+0.05 m/s lateral for 40 ms (2 mm): the ankle holds it, no landing moves."""
    run = Run()
    run.run_until(2.9)

    def brief(t: float) -> np.ndarray:
        return np.array([0.0, 0.05 * min(max(t - 2.9, 0.0), 0.04), 0.0])

    run.run_until(SSP3[1], brief)
    assert run.loop.adjustments == []


def _pushed_with_bad_samples(bad: Callable[[Run], None]) -> Run:
    """Step 3 at 2.9 s, then 60 ms of samples from ``bad`` (each would move the landing)."""
    run = Run()
    run.run_until(2.9)
    while run.now < 2.96:
        bad(run)
        run.tick()
    return run


def _nan(run: Run) -> None:
    run.loop.observe(run.now, SupportPhase.RIGHT, np.array([math.nan, 0.0, 0.2]),
                     np.array([0.3, -0.03, 0.0]), 0.0)


def _too_fast(run: Run) -> None:
    # alternate samples 2 cm apart: 10 m/s, beyond max_com_speed (1.5 m/s)
    run.observe(lambda t: np.array([0.0, 0.02 * (run.k % 2), 0.0]))


def _too_far(run: Run) -> None:
    run.loop.observe(run.now, SupportPhase.RIGHT, np.array([0.0, 0.5, 0.2]),
                     np.array([0.3, -0.03, 0.0]), 0.0)


def _none(run: Run) -> None:
    """No sample at all: the last one grows stale."""


@pytest.mark.parametrize(
    ("bad", "word"),
    [(_nan, "not finite"), (_too_fast, "speed"), (_too_far, "beyond"), (_none, "stale")],
    ids=["nan", "too-fast", "too-far", "stale"],
)
def test_bad_samples_put_the_loop_in_fallback(bad: Callable[[Run], None], word: str) -> None:
    """NaN, too fast, too far or stale samples put the loop in fallback.

    fallback says why, an event is logged, and nothing is adjusted.
    """
    run = _pushed_with_bad_samples(bad)
    assert word in run.loop.fallback
    assert any(word in e and "nominal plan goes on" in e for e in run.loop.events)
    assert run.walk.adjustments == 0


@pytest.mark.parametrize("bad", [_nan, _too_fast, _too_far, _none],
                         ids=["nan", "too-fast", "too-far", "stale"])
def test_the_loop_recovers_after_sane_samples(bad: Callable[[Run], None]) -> None:
    """After the bad samples, 30 ms of the reference take the loop out of fallback.

    One event was logged for the whole bad stretch (not one per sample).
    """
    run = _pushed_with_bad_samples(bad)
    refused = len(run.loop.events)
    assert refused == 1
    run.run_until(2.99)
    assert run.loop.fallback == ""
    assert run.loop.adjustments == []
    assert len(run.loop.events) == refused


def test_a_sample_of_the_other_foot_is_not_used() -> None:
    """A sample referred to the swing foot in single support gives no state (None)."""
    run = Run()
    run.run_until(2.9)
    loop = run.loop
    assert loop.state(run.now, SupportPhase.RIGHT) is not None
    assert loop.state(run.now, SupportPhase.LEFT) is None


@pytest.mark.parametrize(
    "change",
    [{"control_period": 0.0}, {"velocity_window": -0.02}, {"max_state_age": math.nan},
     {"max_com_speed": math.inf}, {"max_com_distance": 0.0}],
    ids=["zero-period", "negative-window", "nan-age", "inf-speed", "zero-distance"],
)
def test_feedback_settings_refuse_bad_values(change: dict) -> None:
    """Non-positive or non-finite settings raise ParameterError."""
    with pytest.raises(ParameterError):
        FeedbackSettings(**change)


def test_feedback_loop_refuses_other_settings() -> None:
    """FeedbackLoop(settings=<not FeedbackSettings>) raises ParameterError."""
    with pytest.raises(ParameterError):
        FeedbackLoop({"control_period": 0.01})  # type: ignore[arg-type]
