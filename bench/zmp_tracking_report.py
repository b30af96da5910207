"""Multibody ZMP tracking on the paper's two walks, per pendulum model: the numbers of design 11.

Usage::

    python bench/zmp_tracking_report.py [--steps N] [--no-sim]

For each paper case (slow: S = 0.10 m, T = 0.8 s; fast: S = 0.12 m, T = 0.6 s; 20 steps,
2 ms) and model (lipm, cipm, ipm) at the heights of the fairness rule (what ``make demo``
uses, :func:`cipm_core.fairness.fair_heights`), the walk is planned, and solved by the
whole-body walk IK without and with multibody ZMP tracking (default
:class:`~cipm_core.robot.ZmpTrackingParameters`, chunk by chunk as the IK node does; the
whole-walk variant in one column). Printed, per row:

* ``mbZMP off / on / whole``: largest |multibody ZMP - planned ZMP| in single support [mm]
  (eq. 20/21 over all links, of the IK motion of the whole walk), without tracking, with it
  chunk by chunk, and with it over the whole walk in one problem;
* ``passes``: correction passes, largest over the stepping chunks / of the closing double
  support (which cannot reach the tolerance with both ends fixed and runs every pass);
* ``|d|``: largest horizontal correction of the COM [mm];
* ``surf``: largest departure of the corrected COM from the model's surface in single
  support [mm]: LIPM the plane z = h (0, z is not changed); CIPM the change of the sagittal
  distance sqrt((x - x_p)^2 + z^2) to the cylinder axis through the pivot; IPM the change of
  |COM - p|, the distance to the pivot;
* ``margin off / on / whole``: smallest distance of the multibody ZMP to the support polygon
  over the whole walk [mm];
* through the offline PyBullet pipeline (:mod:`cipm_tools.offline_walk`, stabiliser on),
  without / with tracking: ``ok`` (walked by the project's criteria), largest |pelvis roll|
  and |pitch| [deg], and the stabiliser effort: the stance-ankle corrections that the ankle
  stabiliser adds to the IK targets (pitch and roll of each stance ankle, single and double
  support), largest and RMS [deg]; the RMS of the simulated centre of pressure minus the
  planned ZMP in single support [mm]; and the sum of the time integrals of |torque|
  [N m s].
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from cipm_core.fairness import fair_heights
from cipm_core.gait import POINT_MASS_ONLY, GaitParameters, SupportPhase, WalkTrajectory, plan_walk
from cipm_core.robot import (
    RobotKinematics,
    load_robot_description,
    multibody_zmp,
    support_polygon_margin,
)
from cipm_core.wholebody import ZmpTrackingParameters, solve_walk_trajectory_ik, track_walk_zmp
from cipm_core.wholebody.walk_ik import WalkJointPlan
from cipm_tools.offline_walk import WalkResult, run_planned_walk

CASES = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}  # (S [m], T [s])
MODELS = ("lipm", "cipm", "ipm")


def zmp_numbers(
    kinematics: RobotKinematics, plan: WalkTrajectory, joints: WalkJointPlan
) -> tuple[float, float]:
    """Largest single-support |mb ZMP - planned ZMP| and smallest support margin [m]."""
    zmp = multibody_zmp(kinematics, joints.pelvis_position, joints.positions, plan.dt)
    error = np.linalg.norm((zmp - plan.zmp_reference)[:, :2], axis=1)
    margin = support_polygon_margin(
        zmp, plan.left_foot_position, plan.right_foot_position, plan.support_phase,
        kinematics.foot_size,
    )
    return float(error[plan.single_support_mask()].max()), float(margin.min())


def surface_departure(model: str, plan: WalkTrajectory, corrected: WalkTrajectory) -> float:
    """Largest change of the COM's distance to the model's surface in single support [m]."""
    single = plan.single_support_mask()
    if model == "lipm":
        lift = corrected.com_position[single, 2] - plan.com_position[single, 2]
        return float(np.abs(lift).max())
    pivot = plan.zmp_reference[single]
    axes = [0, 2] if model == "cipm" else [0, 1, 2]
    before = np.linalg.norm((plan.com_position[single] - pivot)[:, axes], axis=1)
    after = np.linalg.norm((corrected.com_position[single] - pivot)[:, axes], axis=1)
    return float(np.abs(after - before).max())


def stabiliser_effort(result: WalkResult) -> tuple[float, float]:
    """Largest and RMS stance-ankle correction of the stabiliser [rad]."""
    names = result.joint_names
    n = min(len(result), len(result.joint_plan))
    rows = np.arange(1, n)
    delta = result.joint_targets[rows] - result.joint_plan.positions[rows]
    phase = result.support_phase[rows]
    values = []
    for side, stance in (("l", SupportPhase.LEFT), ("r", SupportPhase.RIGHT)):
        on_ground = (phase == stance) | (phase == SupportPhase.DOUBLE)
        for joint in ("ankle_pitch", "ankle_roll"):
            values.append(delta[on_ground, names.index(f"{side}_{joint}")])
    every = np.concatenate(values)
    return float(np.abs(every).max()), float(np.sqrt(np.mean(every**2)))


def cop_error(result: WalkResult) -> float:
    """RMS of the simulated centre of pressure minus the planned ZMP in single support [m]."""
    single = result.support_phase != SupportPhase.DOUBLE
    error = np.linalg.norm((result.zmp_measured - result.zmp_reference)[single, :2], axis=1)
    return float(np.sqrt(np.nanmean(error**2)))


def sim_columns(result: WalkResult) -> str:
    summary = result.summary
    largest, rms = stabiliser_effort(result)
    return (
        f"{'yes' if summary.succeeded else 'NO'} {math.degrees(summary.max_abs_roll):4.2f}/"
        f"{math.degrees(summary.max_abs_pitch):4.2f} {math.degrees(largest):5.2f}/"
        f"{math.degrees(rms):4.2f} {cop_error(result) * 1e3:5.1f} "
        f"{summary.abs_torque_integral:6.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20, help="steps per walk (default 20)")
    parser.add_argument("--no-sim", action="store_true", help="skip the PyBullet walks")
    args = parser.parse_args()
    kinematics = RobotKinematics(load_robot_description())
    params = ZmpTrackingParameters()
    print(f"tracking settings: {params}")
    header = (
        "case model  size    mbZMP off/on/whole [mm] passes |d|[mm] surf[mm] "
        "margin off/on/whole [mm]"
    )
    if not args.no_sim:
        header += (
            " | sim off: ok roll/pitch[deg] ankle max/rms[deg] CoP[mm] |tau|[Nms]"
            " | sim on: (same)"
        )
    lines = []
    for case, (step_length, step_period) in CASES.items():
        gait = GaitParameters(
            step_length=step_length, step_period=step_period, num_steps=args.steps
        )
        started = time.perf_counter()
        fair = fair_heights(gait, kinematics, models=MODELS)
        print(f"{case}: fairness rule in {time.perf_counter() - started:.1f} s")
        print(fair.describe())
        for model in MODELS:
            plan = plan_walk(gait, fair.parameters(model), feasibility=POINT_MASS_ONLY)
            plain = solve_walk_trajectory_ik(kinematics, plan)
            started = time.perf_counter()
            tracking = track_walk_zmp(kinematics, plan, params)
            elapsed = time.perf_counter() - started
            tracked = solve_walk_trajectory_ik(kinematics, tracking.walk)
            whole = track_walk_zmp(kinematics, plan, params, by_chunk=False)
            off, margin_off = zmp_numbers(kinematics, plan, plain)
            on, margin_on = zmp_numbers(kinematics, plan, tracked)
            one, margin_one = zmp_numbers(
                kinematics, plan, solve_walk_trajectory_ik(kinematics, whole.walk)
            )
            passes = max(c.iterations for c in tracking.chunks[:-1])
            last = tracking.chunks[-1].iterations
            line = (
                f"{case:4} {model:5} {fair.choices[model].value:.4f} "
                f"{off * 1e3:6.2f} /{on * 1e3:5.2f} /{one * 1e3:5.2f}   {passes:2d}/{last:2d} "
                f"{np.abs(tracking.correction).max() * 1e3:6.2f} "
                f"{surface_departure(model, plan, tracking.walk) * 1e3:7.2f} "
                f"{margin_off * 1e3:7.1f} /{margin_on * 1e3:5.1f} /{margin_one * 1e3:5.1f}"
            )
            if not args.no_sim:
                sim_off = run_planned_walk(plan, kinematics=kinematics, joint_plan=plain)
                sim_on = run_planned_walk(plan, kinematics=kinematics, joint_plan=tracked)
                line += f" | {sim_columns(sim_off)} | {sim_columns(sim_on)}"
            print(f"  {model}: tracking {elapsed:.2f} s for {len(plan)} samples", flush=True)
            lines.append(line)
    print()
    print(header)
    for line in lines:
        print(line)


if __name__ == "__main__":
    main()
