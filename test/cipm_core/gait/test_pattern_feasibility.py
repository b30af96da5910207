"""The planner with the robot-true check: it accepts a walk iff the robot can walk it.

The check is on by default (``feasibility=ROBOT``: the project's robot); the tests whose
subject is the point mass pass ``feasibility=POINT_MASS_ONLY``.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
import robot_model

from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    GaitPlanner,
    LipmParameters,
    plan_walk,
    robot_check,
)
from cipm_core.gait.foot_motion import HEEL_TOE
from cipm_core.gait.online import OnlineWalk
from cipm_core.gait.registry import model_parameters
from cipm_core.robot import load_robot_description
from cipm_core.wholebody.feasibility import (
    RobotFeasibility,
    check_walk_feasibility,
    default_robot_feasibility,
)

SLOW = GaitParameters(step_length=0.10, step_period=0.8, num_steps=6)


@functools.cache
def feasibility() -> RobotFeasibility:
    return RobotFeasibility(robot_model.kinematics())


@pytest.mark.parametrize("rotation", [None, HEEL_TOE], ids=["flat", "heeltoe"])
@pytest.mark.parametrize("radius", [0.2095, 0.2105, 0.2115, 0.2160, 0.2170])
def test_planner_accepts_a_walk_iff_the_robot_realises_it(radius: float, rotation) -> None:
    """Around the limit: the planner accepts the 6-step walk iff the whole walk is feasible."""
    model = CipmParameters(radius=radius)
    walk = plan_walk(SLOW, model, foot_rotation=rotation, feasibility=POINT_MASS_ONLY)
    robot_can = check_walk_feasibility(feasibility().kinematics, walk).feasible
    try:
        checked = plan_walk(SLOW, model, foot_rotation=rotation, feasibility=feasibility())
        accepted = True
    except InfeasibleStepError:
        accepted = False
    assert accepted == robot_can
    if accepted:
        assert np.array_equal(checked.com_position, walk.com_position)


def test_refusal_names_leg_role_instant_and_amount() -> None:
    """An unreachable radius is refused at construction with where and by how much."""
    with pytest.raises(InfeasibleStepError) as raised:
        GaitPlanner(SLOW, CipmParameters(radius=0.2115), feasibility=feasibility())
    message = str(raised.value)
    assert "right leg (swing leg, single support)" in message
    assert "t = 0.9620 s" in message and "deg below the knee margin 15.00 deg" in message


def test_infeasible_change_is_refused_and_the_planner_keeps_its_gait() -> None:
    """set_gait to a step the robot cannot make raises; the next chunk uses the old gait."""
    planner = GaitPlanner(SLOW, LipmParameters(), feasibility=feasibility())
    planner.plan_next_chunk()
    with pytest.raises(InfeasibleStepError, match="gait refused"):
        planner.set_gait(dataclasses.replace(SLOW, step_length=0.14))
    assert planner.gait == SLOW
    chunk = planner.plan_next_chunk()
    assert chunk.footsteps[-1].position_in_world[0] == pytest.approx(0.2)


def test_chunks_after_a_change_are_checked_on_the_robot() -> None:
    """The two chunks after a change are checked; steady chunks rely on the template."""
    calls: list[int] = []

    class Counting(RobotFeasibility):
        def check_walk(self, walk):  # type: ignore[no-untyped-def]
            calls.append(int(walk.step_index[0]))
            return super().check_walk(walk)

    check = Counting(feasibility().kinematics)
    planner = GaitPlanner(dataclasses.replace(SLOW, num_steps=8), LipmParameters(),
                          feasibility=check)
    template_calls = len(calls)
    for _ in range(3):
        planner.plan_next_chunk()
    assert len(calls) == template_calls  # steady: the template covered them
    planner.set_gait(dataclasses.replace(SLOW, num_steps=8, step_length=0.09))
    after_template = len(calls)
    for _ in range(3):
        planner.plan_next_chunk()
    assert calls[after_template:] == [3, 4]


def test_a_joint_change_is_checked_as_one_combination() -> None:
    """change() checks the new gait with the new model: no refusal of a mixed intermediate.

    A higher radius with a shorter step is walkable, while the higher radius alone with the
    old step is not; applied as one change it is accepted with a single template check.
    """
    calls: list[int] = []

    class Counting(RobotFeasibility):
        def check_gait(self, gait, model, rotation=None):  # type: ignore[no-untyped-def]
            calls.append(1)
            return super().check_gait(gait, model, rotation)

    check = Counting(feasibility().kinematics)
    planner = GaitPlanner(SLOW, CipmParameters(radius=0.2095), feasibility=check)
    with pytest.raises(InfeasibleStepError):
        planner.set_model(CipmParameters(radius=0.2120))
    calls.clear()
    planner.change(gait=dataclasses.replace(SLOW, step_length=0.07),
                   model=CipmParameters(radius=0.2120))
    assert len(calls) == 1
    assert planner.model.size == pytest.approx(0.2120) and planner.gait.step_length == 0.07


# Near the limit (h / r 0.200-0.2325 m, both speeds): walks the point-mass reach check accepts
# and the robot's IK cannot realise, one per model and kind of breach.
NEAR_LIMIT = [
    ("lipm", 0.10, 0.8, 0.2100, "knee"),
    ("cipm", 0.12, 0.6, 0.2100, "reach"),
    ("ipm", 0.10, 0.8, 0.2125, "knee"),
]


@pytest.mark.parametrize(("model", "step_length", "step_period", "size", "kind"), NEAR_LIMIT)
def test_default_plan_walk_refuses_a_near_limit_walk_the_robot_cannot_do(
    model: str, step_length: float, step_period: float, size: float, kind: str
) -> None:
    """plan_walk(gait, model) checks the robot: a walk only the point mass can do is refused."""
    gait = GaitParameters(step_length=step_length, step_period=step_period)
    parameters = model_parameters(model, size)
    plan_walk(gait, parameters, feasibility=POINT_MASS_ONLY)  # the point mass can
    assert default_robot_feasibility().check_gait(gait, parameters).violations[0].kind == kind
    with pytest.raises(InfeasibleStepError, match="gait refused"):
        plan_walk(gait, parameters)
    with pytest.raises(InfeasibleStepError, match="gait refused"):
        OnlineWalk(gait, parameters, 0.0)


def test_the_default_check_is_the_projects_robot() -> None:
    """ROBOT is the default RobotFeasibility of the URDF, one per process; None is no check."""
    planner = GaitPlanner(SLOW, LipmParameters())
    assert planner.feasibility is default_robot_feasibility()
    default = planner.feasibility
    assert isinstance(default, RobotFeasibility)
    assert default.kinematics.description.urdf_text == load_robot_description().urdf_text
    assert dataclasses.replace(default, kinematics=feasibility().kinematics) == feasibility()
    assert GaitPlanner(SLOW, LipmParameters(), feasibility=robot_check.ROBOT).feasibility is (
        planner.feasibility)
    assert GaitPlanner(SLOW, LipmParameters(), feasibility=POINT_MASS_ONLY).feasibility is None
    checked = plan_walk(SLOW, LipmParameters())
    assert np.array_equal(checked.com_position,
                          plan_walk(SLOW, LipmParameters(), feasibility=None).com_position)


def test_without_a_registered_robot_check_the_default_says_how_to_fix_it(monkeypatch) -> None:
    """No provider: ROBOT raises, naming the import and the way to turn the check off."""
    monkeypatch.setattr(robot_check, "_default_provider", None)
    with pytest.raises(ParameterError, match="import cipm_core.wholebody") as raised:
        plan_walk(SLOW, LipmParameters())
    assert "feasibility=POINT_MASS_ONLY" in str(raised.value)
    assert GaitPlanner(SLOW, LipmParameters(), feasibility=POINT_MASS_ONLY).feasibility is None


def test_a_feasibility_that_is_no_check_is_refused() -> None:
    """Anything but ROBOT, a GaitFeasibility or POINT_MASS_ONLY is a ParameterError."""
    with pytest.raises(ParameterError, match="must be ROBOT, a GaitFeasibility"):
        GaitPlanner(SLOW, LipmParameters(), feasibility="robot")  # type: ignore[arg-type]
