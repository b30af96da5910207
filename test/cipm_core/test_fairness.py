"""The fairness rule: heights the leg can reach, at the knee margin, each model by one rule."""

from __future__ import annotations

import math

import pytest

from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.fairness import FairnessRule, fair_heights, highest_feasible, knee_statistics
from cipm_core.gait import CipmParameters, GaitParameters, LipmParameters
from cipm_core.robot import RobotKinematics

GAIT = GaitParameters(step_length=0.10, step_period=0.8, num_steps=20)
RULE = FairnessRule(steps=3, tolerance=1e-3)


@pytest.fixture(scope="module")
def heights(kinematics: RobotKinematics):  # type: ignore[no-untyped-def]
    return fair_heights(GAIT, kinematics, RULE)


def test_chosen_heights_are_reachable_with_margin(heights, kinematics) -> None:  # type: ignore[no-untyped-def]
    """At the chosen h and r the whole walk solves and every knee keeps the margin."""
    short = GaitParameters(step_length=0.10, step_period=0.8, num_steps=RULE.steps)
    for params in (LipmParameters(heights.lipm_height), CipmParameters(heights.cipm_radius)):
        stats = knee_statistics(short, params, kinematics)
        assert stats.feasible, stats.reason
        assert stats.min_knee >= RULE.knee_margin


def test_chosen_heights_are_the_highest(heights, kinematics) -> None:  # type: ignore[no-untyped-def]
    """A COM higher by more than the bisection tolerance breaks the margin or the reach."""
    short = GaitParameters(step_length=0.10, step_period=0.8, num_steps=RULE.steps)
    step = 2 * RULE.tolerance
    for params in (
        LipmParameters(heights.lipm_height + step),
        CipmParameters(heights.cipm_radius + step),
    ):
        stats = knee_statistics(short, params, kinematics)
        assert not stats.feasible or stats.min_knee < RULE.knee_margin


def test_heights_below_leg_reach(heights) -> None:  # type: ignore[no-untyped-def]
    """Both values lie below thigh + shank and above the search's lower end."""
    for value in (heights.lipm_height, heights.cipm_radius):
        assert RULE.lower < value < GAIT.max_leg_length


def test_smaller_margin_allows_higher_lipm(kinematics: RobotKinematics, heights) -> None:  # type: ignore[no-untyped-def]
    """A straighter-knee LIPM (smaller margin) gets a higher h."""
    relaxed = FairnessRule(knee_margin=math.radians(5.0), steps=3, tolerance=1e-3)
    assert highest_feasible(GAIT, "lipm", kinematics, relaxed).value > heights.lipm_height


def test_impossible_margin_raises(kinematics: RobotKinematics) -> None:
    """A margin no height can keep raises InfeasibleStepError naming the model."""
    rule = FairnessRule(knee_margin=math.radians(60.0), steps=3, lower=0.2)
    with pytest.raises(InfeasibleStepError, match="lipm"):
        highest_feasible(GAIT, "lipm", kinematics, rule)


def test_bad_rule_rejected() -> None:
    """Non-positive margins, too few steps and unknown models raise ParameterError."""
    with pytest.raises(ParameterError, match="knee_margin"):
        FairnessRule(knee_margin=0.0)
    with pytest.raises(ParameterError, match="steps"):
        FairnessRule(steps=2)
    with pytest.raises(ParameterError, match="model"):
        highest_feasible(GAIT, "zmp", None, RULE)
