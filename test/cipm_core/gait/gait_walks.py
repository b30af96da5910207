"""Helpers of the gait tests: the paper's two walks, planned once per session."""

from __future__ import annotations

from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    GaitPlanner,
    IpmParameters,
    LipmParameters,
    WalkTrajectory,
)
from cipm_core.gait.foot_motion import HEEL_TOE

PAPER_CASES = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}
MODELS = {
    "lipm": LipmParameters(),
    "cipm": CipmParameters(),
    "cipm_linearized": CipmParameters(linearized=True),
    "ipm": IpmParameters(),
}

FEET = {"flat": None, "heeltoe": HEEL_TOE}

_CACHE: dict[tuple[str, str, str], tuple[GaitParameters, GaitPlanner, WalkTrajectory]] = {}


def planned_walk(
    case: str, model: str, feet: str = "flat"
) -> tuple[GaitParameters, GaitPlanner, WalkTrajectory]:
    """Plan (once) the paper walk ``case`` with ``model`` and ``feet`` (flat or heeltoe).

    Returns:
        Gait, planner and walk.
    """
    key = (case, model, feet)
    if key not in _CACHE:
        step_length, step_period = PAPER_CASES[case]
        gait = GaitParameters(step_length=step_length, step_period=step_period)
        planner = GaitPlanner(gait, MODELS[model], foot_rotation=FEET[feet],
                              feasibility=POINT_MASS_ONLY)
        chunks = []
        while not planner.finished:
            chunks.append(planner.plan_next_chunk())
        _CACHE[key] = (gait, planner, WalkTrajectory.concatenate(chunks))
    return _CACHE[key]
