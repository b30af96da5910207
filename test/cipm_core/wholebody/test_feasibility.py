"""Robot-true feasibility (cipm_core.wholebody.feasibility).

The property: over a grid of h / r values around each model's limit, for flat
and heel-toe feet and both paper speeds, the check accepts a walk if and only if the
robot's whole-body IK realises it within the knee margin and every joint limit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from heel_toe_walks import HEEL_TOE, ROBOT_HEIGHTS, with_rotation

from cipm_core.errors import InfeasibleStepError, JointLimitError, ParameterError, UnreachableError
from cipm_core.fairness import FairnessRule
from cipm_core.gait import (
    POINT_MASS_ONLY,
    GaitParameters,
    GaitPlanner,
    model_parameters,
    plan_walk,
)
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.pattern import validate_reach
from cipm_core.gait.registry import make_model
from cipm_core.wholebody.feasibility import (
    KINDS,
    KNEE_MARGIN,
    TEMPLATE_STEPS,
    RobotFeasibility,
    check_gait_feasibility,
    check_walk_feasibility,
    chunks_of,
    merge_results,
    require_feasible,
    template_gait,
)
from cipm_core.wholebody.walk_ik import solve_walk_trajectory_ik

CASES = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}  # (S [m], T [s])
GAITS = {"flat": None, "heel-toe": HEEL_TOE}
# Highest accepted h (LIPM) / r (CIPM, IPM) [m], 15 degree margin, to 0.01 mm
# (bench/feasibility_limits.py); heel-toe at the fast speed is bound by the swing knee's
# 10 rad/s, everything else by the knee margin.
LIMITS = {
    ("slow", "lipm"): {"flat": 0.20958, "heel-toe": 0.21082},
    ("slow", "cipm"): {"flat": 0.21054, "heel-toe": 0.21150},
    ("slow", "ipm"): {"flat": 0.21091, "heel-toe": 0.21177},
    ("fast", "lipm"): {"flat": 0.20577, "heel-toe": 0.20895},
    ("fast", "cipm"): {"flat": 0.20781, "heel-toe": 0.21053},
    ("fast", "ipm"): {"flat": 0.20840, "heel-toe": 0.21106},
}
OFFSETS = (-2.0, -0.5, -0.1, 0.1, 0.5, 2.0)  # [mm] from the limit
GRID = [(case, model, gait) for case, model in LIMITS for gait in GAITS]


@pytest.fixture(scope="module")
def check(model) -> RobotFeasibility:
    return RobotFeasibility(model)


def gait_of(case: str, num_steps: int = 20) -> GaitParameters:
    step_length, step_period = CASES[case]
    return GaitParameters(step_length=step_length, step_period=step_period, num_steps=num_steps)


def walk_of(case: str, model: str, value: float, gait: str, num_steps: int):
    walk = plan_walk(gait_of(case, num_steps), model_parameters(model, value),
                     feasibility=POINT_MASS_ONLY)
    return walk if GAITS[gait] is None else with_rotation(walk, GAITS[gait])


def ik_realises(kinematics, walk, margin: float = KNEE_MARGIN) -> bool:
    """The ground truth: the robot's IK realises the walk within the margin and the limits.

    The walk IK solves the whole walk within every joint limit (angles and velocities), and
    no knee of any leg at any sample is bent less than the margin.
    """
    try:
        plan = solve_walk_trajectory_ik(kinematics, walk)
    except (UnreachableError, JointLimitError):
        return False
    return min(plan.column("l_knee").min(), plan.column("r_knee").min()) >= margin


@pytest.mark.parametrize(("case", "model_name", "gait"), GRID,
                         ids=[f"{c}-{m}-{g}" for c, m, g in GRID])
def test_the_check_accepts_a_walk_iff_the_robots_ik_realises_it(model, check, case,
                                                                model_name, gait):
    """The check accepts a walk if and only if the robot's IK realises it.

    Around each model's limit (-2 .. +2 mm), flat and heel-toe, slow and fast: the
    chunk-by-chunk verdict on the template walk is the whole-walk IK's, and the grid
    brackets the limit (accepted 0.1 mm below it, refused 0.1 mm above).
    """
    limit = LIMITS[case, model_name][gait]
    verdicts = []
    for offset in OFFSETS:
        value = limit + offset * 1e-3
        walk = walk_of(case, model_name, value, gait, TEMPLATE_STEPS)
        accepted = merge_results([check.check_walk(c) for c in chunks_of(walk)]).feasible
        assert accepted == ik_realises(model, walk), f"{model_name} at {value:.5f} m"
        verdicts.append(accepted)
    assert verdicts == [offset < 0.0 for offset in OFFSETS]


@pytest.mark.parametrize(("case", "model_name", "gait"),
                         [("slow", "cipm", "flat"), ("slow", "cipm", "heel-toe"),
                          ("fast", "lipm", "heel-toe"), ("fast", "ipm", "flat")])
def test_the_template_walk_judges_a_long_walk(model, check, case, model_name, gait):
    """The 4-step template walk's verdict is that of a longer walk of the same gait.

    check_gait (template, chunk by chunk) gives the verdict of the IK on an 8-step walk,
    just below and just above the limit.
    """
    limit = LIMITS[case, model_name][gait]
    for offset in (-0.1, 0.1):
        value = limit + offset * 1e-3
        verdict = check.check_gait(gait_of(case), model_parameters(model_name, value),
                                   GAITS[gait])
        assert verdict.feasible == ik_realises(model, walk_of(case, model_name, value, gait, 8))
        assert verdict.feasible == (offset < 0.0)


def test_check_gait_is_the_chunk_checks_of_the_template(model, check):
    """check_gait_feasibility plans the template and merges its chunks' verdicts."""
    gait, parameters = gait_of("fast"), model_parameters("cipm", 0.2075)
    walk = with_rotation(plan_walk(template_gait(gait), parameters,
                                   feasibility=POINT_MASS_ONLY), HEEL_TOE)
    merged = merge_results([check_walk_feasibility(model, c) for c in chunks_of(walk)])
    assert check_gait_feasibility(model, gait, parameters, HEEL_TOE) == merged
    assert check.check_gait(gait, parameters, HEEL_TOE) == merged
    assert merged.samples == len(walk)


def test_chunks_of_a_walk_are_the_planners_chunks():
    """chunks_of cuts a planned walk exactly into the GaitPlanner's chunks."""
    gait = gait_of("slow", 5)
    planner = GaitPlanner(gait, ROBOT_HEIGHTS["lipm"], feasibility=POINT_MASS_ONLY)
    planned = []
    while not planner.finished:
        planned.append(planner.plan_next_chunk())
    cut = chunks_of(plan_walk(gait, ROBOT_HEIGHTS["lipm"], feasibility=POINT_MASS_ONLY))
    assert len(cut) == len(planned)
    for mine, theirs in zip(cut, planned, strict=True):
        assert np.array_equal(mine.time, theirs.time)
        assert np.array_equal(mine.com_position, theirs.com_position)
        assert np.array_equal(mine.right_foot_position, theirs.right_foot_position)
        assert [f.index for f in mine.footsteps] == [f.index for f in theirs.footsteps]


def test_the_template_has_four_steps_or_fewer():
    """A long gait is cut to 4 steps; a walk of 2 or 3 steps is its own template."""
    assert template_gait(gait_of("slow", 20)).num_steps == TEMPLATE_STEPS == 4
    assert template_gait(gait_of("slow", 3)).num_steps == 3


def test_a_knee_too_straight_is_refused_naming_leg_instant_and_degrees(model, check):
    """A knee too straight is refused with the leg, the instant and the degrees.

    0.5 mm above the slow CIPM limit the swing knee before touchdown breaks the margin; the
    message names the leg, its role, the time, the step and the degrees.
    """
    walk = walk_of("slow", "cipm", LIMITS["slow", "cipm"]["flat"] + 0.5e-3, "flat", 4)
    result = check.check_walk(chunks_of(walk)[0])
    assert not result.feasible
    violation = result.violation
    assert violation is not None and violation.kind == "knee"
    assert (violation.leg, violation.role, violation.joint) == ("right", "swing", "r_knee")
    assert violation.time == walk.time[violation.sample]
    assert violation.amount == pytest.approx(KNEE_MARGIN - violation.value, abs=1e-15)
    assert 0.0 < violation.amount < math.radians(5.0)
    pattern = (r"right leg \(swing leg, single support\) at t = 0\.9\d{3} s \(step 0, sample "
               r"\d+\): the knee is bent 1\d\.\d\d deg, \d\.\d\d deg below the knee margin "
               r"15\.00 deg")
    with pytest.raises(InfeasibleStepError, match=pattern):
        result.require()
    with pytest.raises(InfeasibleStepError, match=pattern):
        require_feasible(model, chunks_of(walk)[0])


def test_a_foot_out_of_reach_is_refused_naming_how_far(check):
    """A foot out of reach is refused with how far, for which leg and when.

    At r = 0.215 m the swing leg cannot reach its landing; that is the first breach.
    """
    walk = walk_of("slow", "cipm", 0.215, "flat", 4)
    result = check.check_walk(chunks_of(walk)[0])
    assert [v.kind for v in result.violations][:2] == ["reach", "knee"]
    reach = result.violations[0]
    assert reach.leg == "right" and reach.role == "swing"
    assert reach.amount == pytest.approx(reach.value - reach.limit, abs=1e-15)
    assert 0.001 < reach.amount < 0.005
    assert result.min_spare_reach == pytest.approx(-reach.amount, abs=1e-15)
    assert (f"right leg (swing leg, single support) at t = {reach.time:.4f} s (step 0, "
            f"sample {reach.sample}): the ankle is {reach.amount * 1e3:.3f} mm beyond full "
            "reach") in result.message


def test_a_rotation_too_fast_for_the_joints_is_refused_naming_the_joint(check):
    """A rotation too fast for the joints is refused naming the joint and its speed.

    30 degrees in 0.05 s windows: a velocity breach naming the joint, its velocity and the
    10 rad/s limit; without the velocity check the gait is accepted.
    """
    fast = FootRotationParameters(
        toe_off_angle=math.radians(30.0), heel_strike_angle=math.radians(30.0),
        toe_off_before=0.05, toe_off_after=0.05, heel_strike_before=0.05,
        heel_strike_after=0.05,
    )
    parameters = model_parameters("cipm", 0.2)
    result = check.check_gait(gait_of("slow"), parameters, fast)
    assert [v.kind for v in result.violations] == ["velocity_limit"]
    violation = result.violations[0]
    assert abs(violation.value) > violation.limit == 10.0
    assert f"{violation.joint} velocity {violation.value:.3f} rad/s" in violation.message
    assert "beyond its limit 10.000 rad/s" in violation.message
    lenient = RobotFeasibility(check.kinematics, check_velocity_limits=False)
    assert lenient.check_gait(gait_of("slow"), parameters, fast).feasible


def test_a_feasible_walk_reports_its_margins(check):
    """A feasible gait passes with its margins.

    At the robot heights both paper walks pass: no breach, every knee bent >= 15 degrees,
    spare reach left, and require_gait returns the verdict.
    """
    for case in CASES:
        result = check.require_gait(gait_of(case), ROBOT_HEIGHTS["cipm"], HEEL_TOE)
        assert result.feasible and result.violation is None and result.message == ""
        assert result.min_knee >= KNEE_MARGIN
        assert result.min_spare_reach > 0.0
        assert "knee" in result.min_knee_at and "step" in result.min_knee_at


def test_the_knee_margin_is_the_configured_one(check):
    """A smaller margin accepts the walk that 15 degrees refuses (1 mm above the limit)."""
    parameters = model_parameters("cipm", LIMITS["slow", "cipm"]["flat"] + 1e-3)
    assert not check.check_gait(gait_of("slow"), parameters).feasible
    looser = RobotFeasibility(check.kinematics, knee_margin=math.radians(5.0))
    result = looser.check_gait(gait_of("slow"), parameters)
    assert result.feasible and math.radians(5.0) <= result.min_knee < KNEE_MARGIN


def test_the_point_mass_reach_check_accepts_what_the_robot_refuses(check):
    """validate_reach (|COM - pivot| <= 0.24 m) accepts r = 0.215 m; the robot's IK does not."""
    gait = gait_of("slow")
    validate_reach(make_model(model_parameters("cipm", 0.215), gait.gravity), gait)
    assert not check.check_gait(gait, model_parameters("cipm", 0.215)).feasible


def test_the_margin_is_the_fairness_rules():
    """One knee margin: the fairness rule's default is the feasibility check's."""
    assert FairnessRule().knee_margin == KNEE_MARGIN == math.radians(15.0)
    assert RobotFeasibility.__dataclass_fields__["knee_margin"].default == KNEE_MARGIN


def test_every_kind_is_listed_in_order():
    """Verdicts list reach first: a placement that does not converge follows from it."""
    assert KINDS == ("reach", "placement", "knee", "position_limit", "velocity_limit")


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"knee_margin": 0.0}, "knee_margin"),
    ({"knee_margin": math.pi / 2}, "knee_margin"),
    ({"knee_margin": math.nan}, "knee_margin"),
    ({"knee_margin": "15"}, "knee_margin"),
    ({"check_velocity_limits": 1}, "check_velocity_limits"),
    ({"com_tolerance": 0.0}, "com_tolerance"),
    ({"max_iterations": 0}, "max_iterations"),
])
def test_bad_settings_are_refused_naming_them(model, kwargs, name):
    """A margin outside (0, pi/2), a non-bool flag, a bad tolerance or count: ParameterError."""
    walk = walk_of("slow", "lipm", 0.2, "flat", 2)
    with pytest.raises(ParameterError, match=name):
        check_walk_feasibility(model, walk, **kwargs)
    with pytest.raises(ParameterError, match=name):
        RobotFeasibility(model, **kwargs)


def test_bad_arguments_are_refused_naming_them(model):
    """Not a RobotKinematics, not a WalkTrajectory, a walk of 2 samples: ParameterError."""
    walk = walk_of("slow", "lipm", 0.2, "flat", 2)
    with pytest.raises(ParameterError, match="kinematics"):
        check_walk_feasibility(object(), walk)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="walk"):
        check_walk_feasibility(model, walk.com_position)  # type: ignore[arg-type]
    arrays = {f.name: getattr(walk, f.name) for f in dataclasses.fields(walk)
              if isinstance(getattr(walk, f.name), np.ndarray)}
    short = dataclasses.replace(walk, **{name: a[:2] for name, a in arrays.items()})
    with pytest.raises(ParameterError, match="2 samples; the check needs >= 3"):
        check_walk_feasibility(model, short)
    with pytest.raises(ParameterError, match="merge_results"):
        merge_results([])


def test_the_trunk_attitude_of_the_ik_is_checked_too(model):
    """The IK's trunk attitude is part of the check.

    A trunk pitch beyond the waist's limit is a position breach of waist_pitch ("trunk");
    one within it is solved with the waist joint set, as the IK node sets it.
    """
    walk = walk_of("slow", "lipm", 0.2, "flat", 2)
    chunk = chunks_of(walk)[0]
    bent = RobotFeasibility(model, trunk_pitch=0.6).check_walk(chunk)
    assert "position_limit" in [v.kind for v in bent.violations]
    violation = next(v for v in bent.violations if v.kind == "position_limit")
    assert (violation.leg, violation.joint, violation.value) == ("trunk", "waist_pitch", 0.6)
    assert violation.limit == model.upper_limits[model.description.joint_names.index(
        "waist_pitch")]
    assert "trunk at t = " in violation.message and "above its upper limit" in violation.message
    upright = RobotFeasibility(model).check_walk(chunk)
    leaning = RobotFeasibility(model, trunk_pitch=0.2).check_walk(chunk)
    assert upright.feasible and leaning.feasible
    assert leaning.min_knee != upright.min_knee  # the COM placement saw the leaning trunk


def test_check_gait_keeps_its_verdict_per_gait(check):
    """The same (gait, model, rotation) is judged once; another gait is judged anew."""
    gait, parameters = gait_of("fast"), model_parameters("cipm", 0.2075)
    first = check.check_gait(gait, parameters)
    assert check.check_gait(gait, parameters) is first
    backward = dataclasses.replace(gait, step_length=-0.06)
    assert check.check_gait(backward, parameters) is not first
    assert check.check_gait(backward, parameters).feasible
