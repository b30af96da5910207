"""Step adjustment: settings, move_landing, StepAdjuster (ankle share, capture, limits, path).

The walk is the default gait (S = 0.10 m, w = 0.06 m, T = 0.8 s, dt = 2 ms) with the LIPM,
planned chunk by chunk. Step 2 stands on the LEFT foot (pivot (0.2, 0.03)) and swings the
right foot to (0.3, -0.03); its single support runs 1.84 + 0.16 s to 2.64 s.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from cipm_core.errors import ParameterError
from cipm_core.gait import POINT_MASS_ONLY, GaitParameters, Lipm, SupportPhase, WalkTrajectory
from cipm_core.gait.pattern import GaitPlanner
from cipm_core.gait.step_adjustment import (
    MeasuredState,
    StepAdjuster,
    StepAdjustmentSettings,
    move_landing,
)
from cipm_core.robot.support import SoleGeometry

GAIT = GaitParameters(num_steps=6)
SOLE = SoleGeometry(toe=0.045, heel=-0.045, left=0.025, right=-0.025)
PIVOT = np.array([0.2, 0.03, 0.0])  # step 2's stance (left) sole
LANDING = np.array([0.3, -0.03, 0.0])  # step 2's nominal landing (right foot)


def _chunks() -> list[WalkTrajectory]:
    planner = GaitPlanner(GAIT, Lipm(), feasibility=POINT_MASS_ONLY)
    return [planner.plan_next_chunk() for _ in range(4)]


CHUNKS = _chunks()
STEP2 = CHUNKS[2]


def _sample(chunk: WalkTrajectory, t: float) -> int:
    return int(round((t - float(chunk.time[0])) / chunk.dt))


def _measured(chunk: WalkTrajectory, k: int, *, dc: tuple[float, float] = (0.0, 0.0),
              dv: tuple[float, float] = (0.0, 0.0), sole: np.ndarray = PIVOT) -> MeasuredState:
    """The reference at sample k as a measurement, plus a position and velocity error."""
    com = chunk.com_position[k] - PIVOT + [*dc, 0.0]
    vel = chunk.com_velocity[k] + [*dv, 0.0]
    return MeasuredState(float(chunk.time[k]), SupportPhase.LEFT, com, vel, sole, 0.0)


def _adjust(adjuster: StepAdjuster, measured: MeasuredState, k: int,
            path: np.ndarray | None = None):  # noqa: ANN202
    return adjuster.adjust(
        Lipm(), GAIT, measured, STEP2, k, PIVOT, LANDING, LANDING,
        np.zeros(2) if path is None else path, capture=True,
    )


def test_the_chunk_is_the_documented_step() -> None:
    """Step 2: left stance at (0.2, 0.03), its footstep the right foot at (0.3, -0.03)."""
    assert int(STEP2.step_index[0]) == 2
    k = _sample(STEP2, 2.2)
    assert SupportPhase(int(STEP2.support_phase[k])) == SupportPhase.LEFT
    np.testing.assert_allclose(STEP2.left_foot_position[k], PIVOT, atol=1e-12)
    [own] = [f for f in STEP2.footsteps if f.index == 2]
    np.testing.assert_allclose(own.position_in_world, LANDING, atol=1e-12)


# --- settings --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "change",
    [
        {"position_threshold": -0.001},
        {"velocity_threshold": math.nan},
        {"max_path_correction": math.inf},
        {"side_step_limit": -0.1},
        {"path_gain": 1.5},
        {"ankle_share": 1.01},
        {"min_foot_separation": 0.13},  # not below max_foot_separation (0.13 m)
        {"min_foot_separation": 0.14, "max_foot_separation": 0.10},
    ],
    ids=["negative", "nan", "inf", "negative-side-step", "gain-above-1", "share-above-1",
         "min-equals-max", "min-above-max"],
)
def test_settings_refuse_bad_values(change: dict) -> None:
    """Negative or non-finite values, shares above 1, min >= max separation: ParameterError."""
    with pytest.raises(ParameterError):
        StepAdjustmentSettings(**change)


def test_settings_accept_the_edges() -> None:
    """Zero thresholds and shares of exactly 0 and 1 are allowed."""
    settings = StepAdjustmentSettings(position_threshold=0.0, path_gain=1.0, ankle_share=0.0)
    assert settings.path_gain == 1.0 and settings.ankle_share == 0.0


def test_adjuster_refuses_other_settings() -> None:
    """StepAdjuster(settings=<not StepAdjustmentSettings>) raises ParameterError."""
    with pytest.raises(ParameterError):
        StepAdjuster(settings={"enabled": True})  # type: ignore[arg-type]


# --- move_landing ----------------------------------------------------------------------

NEW_LANDING = LANDING + [0.02, -0.015, 0.0]
FROM = 2.2  # s, in step 2's single support


def test_move_landing_keeps_the_past_bit_for_bit() -> None:
    """Every array of every sample before from_time is the old chunk's, exactly."""
    moved = move_landing(STEP2, NEW_LANDING, FROM)
    before = STEP2.time < FROM
    assert before.sum() == _sample(STEP2, FROM)
    for f in dataclasses.fields(WalkTrajectory):
        old, new = getattr(STEP2, f.name), getattr(moved, f.name)
        if isinstance(old, np.ndarray):
            np.testing.assert_array_equal(new[before], old[before], err_msg=f.name)


def test_move_landing_arrives_at_the_new_landing_at_rest() -> None:
    """The swing (right) foot ends within 1e-6 m of the new landing, the added motion at rest.

    The chunk's last sample is dt before touchdown, where the minimum-jerk blend is 1 to
    within 10 (dt / span)^3 and its rate 0 to within 30 (dt / span)^2 / span; the old foot
    is there as close to its own landing (within 1e-7 m, at 1e-4 m/s).
    """
    moved = move_landing(STEP2, NEW_LANDING, FROM)
    np.testing.assert_allclose(moved.right_foot_position[-1], NEW_LANDING, atol=1e-6)
    added = moved.right_foot_velocity[-1] - STEP2.right_foot_velocity[-1]
    assert np.linalg.norm(added) < 5e-5  # m/s, vs a mean speed of 57 mm/s for the change
    assert np.linalg.norm(STEP2.right_foot_velocity[-1]) < 2e-4


def test_move_landing_moves_the_swing_foot_smoothly() -> None:
    """The swing foot's velocity is the derivative of its position (central differences)."""
    moved = move_landing(STEP2, NEW_LANDING, FROM)
    pos, vel = moved.right_foot_position, moved.right_foot_velocity
    central = (pos[2:] - pos[:-2]) / (2 * moved.dt)
    np.testing.assert_allclose(central, vel[1:-1], atol=2e-3)


def test_move_landing_replaces_the_footstep_only() -> None:
    """The step's footstep is at the new landing (same side, time); the others stay."""
    moved = move_landing(STEP2, NEW_LANDING, FROM)
    assert len(moved.footsteps) == len(STEP2.footsteps)
    for old, new in zip(STEP2.footsteps, moved.footsteps, strict=True):
        assert (new.index, new.side, new.time) == (old.index, old.side, old.time)
        expected = NEW_LANDING if old.index == 2 else old.position_in_world
        np.testing.assert_array_equal(new.position_in_world, expected)


def test_move_landing_leaves_com_and_stance_foot() -> None:
    """COM, ZMP and the stance (left) foot are unchanged over the whole chunk."""
    moved = move_landing(STEP2, NEW_LANDING, FROM)
    for name in ("com_position", "com_velocity", "com_acceleration", "zmp_reference",
                 "left_foot_position", "left_foot_velocity"):
        np.testing.assert_array_equal(getattr(moved, name), getattr(STEP2, name), err_msg=name)


def test_move_landing_keeps_the_landing_height_of_the_foot_path() -> None:
    """Only x and y of the landing move the foot; z follows the old swing (the height)."""
    moved = move_landing(STEP2, NEW_LANDING + [0.0, 0.0, 0.05], FROM)
    np.testing.assert_array_equal(moved.right_foot_position[:, 2], STEP2.right_foot_position[:, 2])


def test_move_landing_needs_a_single_support() -> None:
    """The closing chunk (double support only, no footstep of its own) raises ParameterError."""
    planner = GaitPlanner(GaitParameters(num_steps=2), Lipm(), feasibility=POINT_MASS_ONLY)
    chunks = []
    while not planner.finished:
        chunks.append(planner.plan_next_chunk())
    last = chunks[-1]
    assert np.all(last.support_phase == SupportPhase.DOUBLE)
    with pytest.raises(ParameterError):
        move_landing(last, NEW_LANDING, float(last.time[0]))


# --- StepAdjuster.beyond_ankle ---------------------------------------------------------


def test_beyond_ankle_is_zero_inside_the_ankle_share() -> None:
    """Divergent deviation inside half the sole (22.5 mm fore/aft, 12.5 mm sideways): 0."""
    adjuster = StepAdjuster(sole=SOLE)
    for dc, dv in (((0.02, 0.012), (0.0, 0.0)), ((-0.02, -0.012), (0.0, 0.0)),
                   ((0.0, 0.0), (0.1, -0.05))):
        scale = adjuster.beyond_ankle(Lipm(), np.array(dc), np.array(dv), SupportPhase.LEFT)
        np.testing.assert_array_equal(scale, [0.0, 0.0])


def test_beyond_ankle_is_the_excess_share() -> None:
    """A 45 mm forward / -25 mm lateral divergent deviation: half of it is beyond the ankle."""
    adjuster = StepAdjuster(sole=SOLE)
    scale = adjuster.beyond_ankle(Lipm(), np.array([0.045, -0.025]), np.zeros(2),
                                  SupportPhase.LEFT)
    np.testing.assert_allclose(scale, [0.5, 0.5], atol=1e-12)


def test_beyond_ankle_counts_velocity_by_the_small_angle_rate() -> None:
    """A velocity error counts as dv / sqrt(g / h): 0.3 m/s at h = 0.205 m is 43.4 mm."""
    model = Lipm()
    adjuster = StepAdjuster(sole=SOLE)
    rate = math.sqrt(model.gravity / model.size)
    divergent = 0.3 / rate
    scale = adjuster.beyond_ankle(model, np.zeros(2), np.array([0.3, 0.0]), SupportPhase.LEFT)
    assert scale[0] == pytest.approx((divergent - 0.0225) / divergent, abs=1e-12)
    assert scale[0] > 0.0 and scale[1] == 0.0


# --- StepAdjuster.adjust ---------------------------------------------------------------


def test_adjust_keeps_the_landing_at_the_nominal_state() -> None:
    """Measured = reference (anywhere in single support): no adjustment (None)."""
    adjuster = StepAdjuster(sole=SOLE)
    for t in (2.05, 2.2, 2.4, 2.55):
        k = _sample(STEP2, t)
        assert _adjust(adjuster, _measured(STEP2, k), k) is None


def test_adjust_moves_the_landing_with_a_lateral_push() -> None:
    """A -0.1 m/s lateral error at 2.2 s moves the landing right by the capture change.

    Towards the swing side; LIPM: 64 mm after 0.44 s of divergence, unclamped; x stays.
    """
    adjuster = StepAdjuster(sole=SOLE)
    k = _sample(STEP2, 2.2)
    adjustment = _adjust(adjuster, _measured(STEP2, k, dv=(0.0, -0.1)), k)
    assert adjustment is not None
    assert adjustment.step_index == 2 and not adjustment.clamped
    shift = adjustment.landing - LANDING
    assert -0.07 < shift[1] < -0.05 and abs(shift[0]) < 1e-12 and shift[2] == 0.0
    np.testing.assert_allclose(shift[:2], adjustment.capture, atol=1e-12)


def test_adjust_does_not_cross_the_legs() -> None:
    """+0.4 m/s towards the stance side: the landing stops 55 mm right of the stance sole."""
    adjuster = StepAdjuster(sole=SOLE)
    k = _sample(STEP2, 2.2)
    adjustment = _adjust(adjuster, _measured(STEP2, k, dv=(0.0, 0.4)), k)
    assert adjustment is not None and adjustment.clamped
    assert adjustment.landing[1] == pytest.approx(PIVOT[1] - 0.055, abs=1e-12)
    assert adjustment.capture[1] > 0.005  # the capture wanted more than the 5 mm allowed


def test_adjust_clamps_to_the_step_box() -> None:
    """+1.0 m/s forward: the landing stops 0.14 m ahead of the stance sole (clamped)."""
    adjuster = StepAdjuster(sole=SOLE)
    k = _sample(STEP2, 2.2)
    adjustment = _adjust(adjuster, _measured(STEP2, k, dv=(1.0, 0.0)), k)
    assert adjustment is not None and adjustment.clamped
    assert adjustment.landing[0] == pytest.approx(PIVOT[0] + 0.14, abs=1e-12)
    backward = _adjust(adjuster, _measured(STEP2, k, dv=(-1.5, 0.0)), k)
    assert backward is not None and backward.clamped
    assert backward.landing[0] == pytest.approx(PIVOT[0] - 0.08, abs=1e-12)


def test_adjust_refuses_late_in_the_swing() -> None:
    """Less than min_swing_time (60 ms) before touchdown: None, whatever the error."""
    adjuster = StepAdjuster(sole=SOLE)
    k = len(STEP2) - 20  # 40 ms before touchdown
    assert _adjust(adjuster, _measured(STEP2, k, dv=(0.0, -0.5)), k) is None


def test_adjust_disabled_follows_the_path_only() -> None:
    """enabled=False: a velocity error moves nothing; a path change alone still does."""
    adjuster = StepAdjuster(StepAdjustmentSettings(enabled=False), sole=SOLE)
    k = _sample(STEP2, 2.2)
    assert _adjust(adjuster, _measured(STEP2, k, dv=(0.0, -0.5)), k) is None
    adjustment = _adjust(adjuster, _measured(STEP2, k), k, path=np.array([0.004, 0.0]))
    assert adjustment is not None
    np.testing.assert_allclose(adjustment.landing, LANDING + [0.004, 0.0, 0.0], atol=1e-12)


# --- StepAdjuster.path_correction ------------------------------------------------------

NOMINAL_STEP = (LANDING - PIVOT)[:2]


def test_path_correction_is_zero_on_the_path() -> None:
    """The stance sole where the path puts it (yaw 0): no correction."""
    adjuster = StepAdjuster(sole=SOLE)
    k = _sample(STEP2, 2.2)
    correction = adjuster.path_correction(_measured(STEP2, k), 2, PIVOT, NOMINAL_STEP)
    np.testing.assert_array_equal(correction, [0.0, 0.0])


def test_path_correction_is_a_share_of_a_small_error() -> None:
    """The sole 4 mm left of the path: path_gain 0.5 -> the landing moves 2 mm right."""
    adjuster = StepAdjuster(sole=SOLE)
    k = _sample(STEP2, 2.2)
    measured = _measured(STEP2, k, sole=PIVOT + [0.0, 0.004, 0.0])
    correction = adjuster.path_correction(measured, 2, PIVOT, NOMINAL_STEP)
    np.testing.assert_allclose(correction, [0.0, -0.002], atol=1e-15)


def test_path_correction_is_bounded() -> None:
    """The sole 30 mm ahead and 20 mm left: at most max_path_correction (4 mm) per axis."""
    adjuster = StepAdjuster(sole=SOLE)
    k = _sample(STEP2, 2.2)
    measured = _measured(STEP2, k, sole=PIVOT + [0.03, 0.02, 0.0])
    correction = adjuster.path_correction(measured, 2, PIVOT, NOMINAL_STEP)
    np.testing.assert_allclose(correction, [-0.004, -0.004], atol=1e-15)


def test_path_correction_has_no_sideways_part_while_side_stepping() -> None:
    """Side-stepping: no sideways correction, the forward one as without it.

    The side step takes the double support's whole sideways budget.
    """
    k = _sample(STEP2, 2.2)
    measured = _measured(STEP2, k, sole=PIVOT + [0.03, 0.02, 0.0])
    side = StepAdjuster(sole=SOLE).path_correction(measured, 2, PIVOT, NOMINAL_STEP, 0.12,
                                                   side_stepping=True)
    np.testing.assert_allclose(side, [-0.004, 0.0], atol=1e-15)


def test_path_correction_turns_into_the_stance_foot_frame() -> None:
    """A sole on the path but turned 90 deg left: the wanted step is in its own frame.

    The odom step turned by -90 deg, so the correction is the clipped share of its
    difference from the nominal step: (-4, -4) mm.
    """
    adjuster = StepAdjuster(sole=SOLE)
    k = _sample(STEP2, 2.2)
    measured = dataclasses.replace(_measured(STEP2, k), stance_sole_yaw=0.5 * math.pi)
    correction = adjuster.path_correction(measured, 2, PIVOT, NOMINAL_STEP)
    # target - sole = nominal_step, turned by -90 deg: (-0.06, -0.1); minus the nominal step
    np.testing.assert_allclose(
        correction, np.clip(0.5 * (np.array([-0.06, -0.1]) - NOMINAL_STEP), -0.004, 0.004),
        atol=1e-12,
    )


def test_path_correction_is_computed_once_per_step() -> None:
    """A second call for the same step returns the first answer; a new step recomputes."""
    adjuster = StepAdjuster(sole=SOLE)
    k = _sample(STEP2, 2.2)
    first = adjuster.path_correction(
        _measured(STEP2, k, sole=PIVOT + [0.0, 0.004, 0.0]), 2, PIVOT, NOMINAL_STEP)
    again = adjuster.path_correction(
        _measured(STEP2, k, sole=PIVOT + [0.0, -0.02, 0.0]), 2, PIVOT, NOMINAL_STEP)
    np.testing.assert_array_equal(again, first)
    other = adjuster.path_correction(
        _measured(STEP2, k, sole=PIVOT + [0.0, -0.02, 0.0]), 3, PIVOT, NOMINAL_STEP)
    np.testing.assert_allclose(other, [0.0, 0.004], atol=1e-15)


def test_path_correction_off_is_zero() -> None:
    """path_following=False: zero whatever the sole's error."""
    adjuster = StepAdjuster(StepAdjustmentSettings(path_following=False), sole=SOLE)
    k = _sample(STEP2, 2.2)
    measured = _measured(STEP2, k, sole=PIVOT + [0.03, 0.02, 0.0])
    np.testing.assert_array_equal(
        adjuster.path_correction(measured, 2, PIVOT, NOMINAL_STEP), [0.0, 0.0])


FAST_DSP = 0.12  # s, the fast walk's double support (T = 0.6 s, 20 %)
SIDE_STEP = 0.2 * FAST_DSP**2  # the side-step limit 0.2 m/s^2 there: 2.88 mm
BOUNDED = StepAdjustmentSettings(side_step_limit=0.2)


def test_lateral_limit_is_the_smaller_bound() -> None:
    """The sideways bound is min(max_path_correction, side_step_limit * T_dsp^2)."""
    adjuster = StepAdjuster(BOUNDED, sole=SOLE)
    assert adjuster.lateral_limit(FAST_DSP) == pytest.approx(SIDE_STEP)
    assert adjuster.lateral_limit(0.16) == pytest.approx(0.004)  # 5.12 mm > 4 mm
    assert adjuster.lateral_limit(None) == pytest.approx(0.004)
    with pytest.raises(ParameterError):
        adjuster.lateral_limit(math.nan)


def test_path_correction_sideways_is_held_to_the_side_step_limit() -> None:
    """The sole 20 mm left and 30 mm ahead, T_dsp 0.12 s: 2.88 mm right, 4 mm back.

    The sideways part is a side step of the following double support, bounded by
    0.2 T_dsp^2; the forward part keeps max_path_correction.
    """
    adjuster = StepAdjuster(BOUNDED, sole=SOLE)
    k = _sample(STEP2, 2.2)
    measured = _measured(STEP2, k, sole=PIVOT + [0.03, 0.02, 0.0])
    correction = adjuster.path_correction(measured, 2, PIVOT, NOMINAL_STEP, FAST_DSP)
    np.testing.assert_allclose(correction, [-0.004, -SIDE_STEP], atol=1e-15)


@pytest.mark.parametrize("yaw_deg", [0.5, 2.0, 8.0, 30.0, -2.0, -30.0])
def test_a_heading_error_never_asks_more_than_the_side_step(yaw_deg: float) -> None:
    """A sole on the path but turned by yaw: the crab step is towards the path, bounded.

    Turned left (yaw > 0) the path lies to the robot's right: the landing moves right
    (and left for yaw < 0), by at most the side-step limit, however large the yaw: the
    heading error, which grows as the yaw drifts, cannot ask for side steps the double
    support does not carry (with 4 mm they turned the robot further: the runaway).
    """
    adjuster = StepAdjuster(BOUNDED, sole=SOLE)
    k = _sample(STEP2, 2.2)
    measured = dataclasses.replace(_measured(STEP2, k), stance_sole_yaw=math.radians(yaw_deg))
    correction = adjuster.path_correction(measured, 2, PIVOT, NOMINAL_STEP, FAST_DSP)
    assert abs(correction[1]) <= SIDE_STEP + 1e-15
    assert math.copysign(1.0, correction[1]) == -math.copysign(1.0, yaw_deg)
    assert abs(correction[0]) <= adjuster.settings.max_path_correction + 1e-15


def test_the_side_step_bound_is_off_by_default() -> None:
    """Default settings: the sideways path correction is bounded by max_path_correction only.

    (Held to 0.2 T_dsp^2 the closed loop no longer met 1 cm after 20 steps: off by default.)
    """
    adjuster = StepAdjuster(sole=SOLE)
    assert adjuster.lateral_limit(FAST_DSP) == pytest.approx(0.004)
    k = _sample(STEP2, 2.2)
    measured = _measured(STEP2, k, sole=PIVOT + [0.0, 0.02, 0.0])
    correction = adjuster.path_correction(measured, 2, PIVOT, NOMINAL_STEP, FAST_DSP)
    np.testing.assert_allclose(correction, [0.0, -0.004], atol=1e-15)
