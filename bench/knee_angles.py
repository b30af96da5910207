"""Knee angles, reach and multibody ZMP of the paper's two walks, per pendulum model.

For each model (lipm, cipm, ipm) and paper case (S = 0.10 m, T = 0.8 s; S = 0.12 m,
T = 0.6 s) the walk is planned with the gait library and solved with the whole-body walk IK
of the robot in the project's URDF. Printed:

1. Reach at the gait library's default heights: the smallest spare reach of any leg over the
   walk (negative = the IK must reject the walk).
2. The heights used below, by this rule: for each model, the largest COM height h (LIPM) or
   radius r (CIPM, IPM) on a 2.5 mm grid for which every leg keeps at least 2 mm of spare
   reach over both paper walks.
3. Stance knee angle at the start, middle (mid-stance) and end of single support, mean over
   the steady steps (first and last single support excluded), in degrees (0 = straight).
4. Multibody ZMP (paper eq. 20/21 over all links, with and without the links' angular
   momentum): smallest margin to the support polygon, and the phase where it occurs.
5. Both gaits, flat feet and heel-strike + toe-off (``HEEL_TOE``), at the fairness rule's
   heights for that gait (every knee bent >= 15 degrees, the same feet for every model): the
   height, the stance knee at the start, middle and end of single support (steady steps) and
   the binding instant (leg, role, time) the rule found.

Run: .venv/bin/python bench/knee_angles.py
"""

from __future__ import annotations

import numpy as np

from cipm_core.fairness import FairnessRule, fair_heights
from cipm_core.gait import (
    MODELS,
    POINT_MASS_ONLY,
    GaitParameters,
    model_parameters,
    plan_walk,
)
from cipm_core.gait.foot_motion import HEEL_TOE
from cipm_core.robot import (
    RobotKinematics,
    load_robot_description,
    multibody_zmp,
    support_polygon_margin,
)
from cipm_core.wholebody import (
    leg_reach_margin,
    single_support_knee_angles,
    solve_walk_trajectory_ik,
)

CASES = ((0.10, 0.8), (0.12, 0.6))  # (step length [m], step period [s])
GRID = 0.0025  # [m]
SPARE = 0.002  # [m] reach every leg keeps
PHASE_NAMES = {0: "double", 1: "left", 2: "right"}


def walk(model: str, value: float, case: tuple[float, float]):
    step_length, step_period = case
    gait = GaitParameters(step_length=step_length, step_period=step_period)
    return plan_walk(gait, model_parameters(model, value), feasibility=POINT_MASS_ONLY)


def min_reach(robot: RobotKinematics, model: str, value: float, case) -> float:
    plan = walk(model, value, case)
    margin = leg_reach_margin(
        robot, plan.com_position, plan.left_foot_position, plan.right_foot_position
    )
    return float(margin.min())


def feasible_height(robot: RobotKinematics, model: str) -> float:
    value = 0.19
    while all(min_reach(robot, model, value + GRID, case) >= SPARE for case in CASES):
        value += GRID
    return round(value, 4)


def main() -> None:
    robot = RobotKinematics(load_robot_description())
    print("1. reach at the gait library's default heights (smallest spare reach of any leg)")
    for model, value in ((m, spec.default_size()) for m, spec in MODELS.items()):
        cells = [f"{min_reach(robot, model, value, case) * 1e3:+6.1f} mm" for case in CASES]
        print(f"   {model:4s} {value:.4f} m   slow {cells[0]}   fast {cells[1]}")
    heights = {model: feasible_height(robot, model) for model in MODELS}
    print("2. heights used (largest on a 2.5 mm grid with >= 2 mm spare reach, both walks)")
    for model, value in heights.items():
        print(f"   {model:4s} {'h' if model == 'lipm' else 'r'} = {value:.4f} m")
    print("3./4. stance knee [deg] (steady steps) and multibody ZMP margin [mm]")
    header = (
        "   model case   height  knee start   mid-stance  end    reach spare"
        "  ZMP margin (eq.20/21 | +ang.mom.)  at phase   ref-ZMP margin"
    )
    print(header)
    for case in CASES:
        label = "slow" if case[1] == 0.8 else "fast"
        for model, value in heights.items():
            plan = walk(model, value, case)
            joints = solve_walk_trajectory_ik(robot, plan)
            knees = np.degrees(single_support_knee_angles(joints, plan.support_phase)[1:-1])
            start, middle, end = knees.mean(axis=0)
            spare = leg_reach_margin(
                robot, plan.com_position, plan.left_foot_position, plan.right_foot_position
            ).min()
            margins = []
            for angular in (False, True):
                zmp = multibody_zmp(
                    robot,
                    joints.pelvis_position,
                    joints.positions,
                    plan.dt,
                    include_angular_momentum=angular,
                )
                margins.append(
                    support_polygon_margin(
                        zmp,
                        plan.left_foot_position,
                        plan.right_foot_position,
                        plan.support_phase,
                        robot.foot_size,
                    )
                )
            worst = int(np.argmin(margins[0]))
            reference = support_polygon_margin(
                plan.zmp_reference,
                plan.left_foot_position,
                plan.right_foot_position,
                plan.support_phase,
                robot.foot_size,
            ).min()
            phase = PHASE_NAMES[int(plan.support_phase[worst])]
            print(
                f"   {model:5s} {label:5s} {value:.4f}  {start:8.1f}  {middle:10.1f}  {end:6.1f}"
                f"   {spare * 1e3:8.1f}     {margins[0].min() * 1e3:8.1f} |"
                f" {margins[1].min() * 1e3:6.1f}          {phase:7s}  {reference * 1e3:8.1f}"
            )


    print("5. both gaits at the fairness rule's heights (every knee bent >= 15 deg)")
    print("   gait     case  model  height   knee start  mid-stance  end   binding instant")
    for feet, rotation in (("flat", None), ("heel-toe", HEEL_TOE)):
        rule = FairnessRule() if rotation is None else FairnessRule(foot_rotation=rotation)
        for case in CASES:
            label = "slow" if case[1] == 0.8 else "fast"
            gait = GaitParameters(step_length=case[0], step_period=case[1])
            fair = fair_heights(gait, robot, rule, tuple(MODELS))
            for model, choice in fair.choices.items():
                plan = plan_walk(gait, choice.parameters(), foot_rotation=rotation,
                                 feasibility=POINT_MASS_ONLY)
                joints = solve_walk_trajectory_ik(robot, plan)
                knees = np.degrees(single_support_knee_angles(joints, plan.support_phase)[1:-1])
                start, middle, end = knees.mean(axis=0)
                print(
                    f"   {feet:8s} {label:5s} {model:5s} {choice.value:.4f}  {start:8.1f}"
                    f"  {middle:10.1f}  {end:5.1f}   {choice.knees.binding}"
                )


if __name__ == "__main__":
    main()
