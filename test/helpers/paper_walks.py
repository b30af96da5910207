"""The paper's 20-step flat-foot walks in the offline pipeline, run once and shared.

Every model (LIPM, CIPM, IPM at their default heights) at both paper speeds (S, T) = (0.10 m,
0.8 s) and (0.12 m, 0.6 s): :func:`planned` plans and solves the IK once per test process,
:func:`nominal_walk` simulates the undisturbed walk once (PyBullet, default settings) and
returns it read-only (every array of the result is write-protected: a test that changes the
shared walk fails instead of changing it for the next test).

The ``paper_walks`` fixture (session, loaded by the repository's conftest.py) is how tests
read them: the conftest groups the tests that use it into one pytest-xdist group, so each
walk is simulated once per run. The walks are the same computation as
``cipm_tools.offline_walk.run_walk(model, GaitParameters(step_length=S, step_period=T,
num_steps=20))``.
"""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest
import robot_model

from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    IpmParameters,
    LipmParameters,
    WalkTrajectory,
    plan_walk,
)
from cipm_core.wholebody.walk_ik import WalkJointPlan, solve_walk_trajectory_ik
from cipm_tools.offline_walk import WalkResult, run_planned_walk

MODELS = {"lipm": LipmParameters, "cipm": CipmParameters, "ipm": IpmParameters}
SPEEDS = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}  # the paper's (S [m], T [s])
CASES = [(model, speed) for speed in SPEEDS for model in MODELS]
STEPS = 20


def gait(speed: str) -> GaitParameters:
    """The 20-step walk at a paper speed."""
    step_length, step_period = SPEEDS[speed]
    return GaitParameters(step_length=step_length, step_period=step_period, num_steps=STEPS)


@cache
def planned(model: str, speed: str) -> tuple[WalkTrajectory, WalkJointPlan]:
    """The 20-step walk of the model at the speed (default heights), and its IK."""
    plan = plan_walk(gait(speed), MODELS[model](), feasibility=POINT_MASS_ONLY)
    return plan, solve_walk_trajectory_ik(robot_model.kinematics(), plan)


def _read_only(result: WalkResult) -> WalkResult:
    for item in dataclasses.fields(result):
        value = getattr(result, item.name)
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    return result


@cache
def nominal_walk(model: str, speed: str) -> WalkResult:
    """The undisturbed simulated walk (default simulator and stabiliser), read-only."""
    plan, joint_plan = planned(model, speed)
    return _read_only(
        run_planned_walk(plan, kinematics=robot_model.kinematics(), joint_plan=joint_plan)
    )


class PaperWalks:
    """What the ``paper_walks`` fixture hands a test: the shared plans and walks."""

    planned = staticmethod(planned)
    nominal = staticmethod(nominal_walk)


@pytest.fixture(scope="session")
def paper_walks() -> PaperWalks:
    """The paper's walks, each planned and simulated once per test process."""
    return PaperWalks()
