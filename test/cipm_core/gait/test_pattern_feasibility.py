"""The planner with the robot-true check: it accepts a walk iff the robot can walk it."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
import robot_model

from cipm_core.errors import InfeasibleStepError
from cipm_core.gait import CipmParameters, GaitParameters, GaitPlanner, LipmParameters, plan_walk
from cipm_core.gait.foot_motion import HEEL_TOE
from cipm_core.robot.feasibility import RobotFeasibility, check_walk_feasibility

SLOW = GaitParameters(step_length=0.10, step_period=0.8, num_steps=6)


@functools.cache
def feasibility() -> RobotFeasibility:
    return RobotFeasibility(robot_model.kinematics())


@pytest.mark.parametrize("rotation", [None, HEEL_TOE], ids=["flat", "heeltoe"])
@pytest.mark.parametrize("radius", [0.2095, 0.2105, 0.2115, 0.2160, 0.2170])
def test_planner_accepts_a_walk_iff_the_robot_realises_it(radius: float, rotation) -> None:
    """Around the limit: the planner accepts the 6-step walk iff the whole walk is feasible."""
    model = CipmParameters(radius=radius)
    walk = plan_walk(SLOW, model, foot_rotation=rotation)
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
