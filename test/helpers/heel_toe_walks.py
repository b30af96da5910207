"""Helpers of the robot tests: the paper's walks at the robot's heights, flat and heel-toe.

Until the planner plans foot rotation itself, a heel-toe walk is a planned flat-foot walk
with the pitched feet of :func:`cipm_core.gait.foot_motion.plan_foot_motion` put in.
"""

from __future__ import annotations

import math
from functools import cache

from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    IpmParameters,
    LipmParameters,
    WalkTrajectory,
    plan_walk,
)
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.wholebody.feasibility import with_foot_rotation as with_rotation

CASES = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}  # (S [m], T [s])
# The heights every leg reaches with 2 mm to spare with flat feet (test_paper_walks.py too).
ROBOT_HEIGHTS = {
    "lipm": LipmParameters(com_height=0.205),
    "cipm": CipmParameters(radius=0.2075),
    "ipm": IpmParameters(radius=0.2075),
}
KEYS = [(model, case) for case in CASES for model in ROBOT_HEIGHTS]
IDS = [f"{m}-{c}" for m, c in KEYS]
STEPS = 6  # setting off, the first transition, steady steps on both feet, the last, stopping
# 15 degrees in 0.12 s windows: within the 10 rad/s joint speed limit at both paper speeds
# (15 degrees in 0.1 s is not).
HEEL_TOE = FootRotationParameters(
    toe_off_angle=math.radians(15.0),
    heel_strike_angle=math.radians(15.0),
    toe_off_before=0.12,
    toe_off_after=0.12,
    heel_strike_before=0.12,
    heel_strike_after=0.12,
)


@cache
def paper_walk(model: str, case: str, heel_toe: bool) -> WalkTrajectory:
    """The paper walk ``case`` of ``model`` at the robot's height, flat or heel-toe (cached)."""
    step_length, step_period = CASES[case]
    gait = GaitParameters(step_length=step_length, step_period=step_period, num_steps=STEPS)
    walk = plan_walk(gait, ROBOT_HEIGHTS[model], feasibility=POINT_MASS_ONLY)
    return with_rotation(walk, HEEL_TOE) if heel_toe else walk
