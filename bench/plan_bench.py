"""Planning cost of one steady step (double + single support, 2 ms samples) per model.

Each measurement is one ``GaitPlanner.plan_next_chunk()`` on a steady step of the slow paper
case (S = 0.10 m, T = 0.8 s): the model's steady-step solve, the double-support quintic, the
sampling of 400 points and the output arrays. ``cipm_heeltoe`` is the same CIPM step with
heel-strike and toe-off (``HEEL_TOE``: the pitched feet and the edge-aware double support);
``cipm_robot_check`` adds the planner node's robot-true check of the step (the whole-body IK
of its 400 samples within the joint limits and the knee margin). Prints the median per
case, the ratios measured in this same run, and ends with one JSON line.

Run: .venv/bin/python bench/plan_bench.py [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from cipm_core.gait import (
    CipmParameters,
    GaitParameters,
    GaitPlanner,
    IpmParameters,
    LipmParameters,
    ModelParameters,
)
from cipm_core.gait.foot_motion import HEEL_TOE, FootRotationParameters
from cipm_core.robot import RobotKinematics, load_robot_description
from cipm_core.robot.feasibility import RobotFeasibility


def median_step_ms(
    model: ModelParameters,
    repeats: int,
    rotation: FootRotationParameters | None = None,
    feasibility: RobotFeasibility | None = None,
) -> float:
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=repeats + 10)
    planner = GaitPlanner(gait, model, foot_rotation=rotation, feasibility=feasibility)
    planner.plan_next_chunk()  # setting-off chunk, not steady
    planner.plan_next_chunk()  # warm-up
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        planner.plan_next_chunk()
        samples.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=300, help="steps per fast model")
    args = parser.parse_args()
    ipm_repeats = max(5, args.repeats // 15)
    lipm = median_step_ms(LipmParameters(), args.repeats)
    cipm = median_step_ms(CipmParameters(), args.repeats)
    cipm_lin = median_step_ms(CipmParameters(linearized=True), args.repeats)
    ipm = median_step_ms(IpmParameters(), ipm_repeats)
    heeltoe = median_step_ms(CipmParameters(), args.repeats, HEEL_TOE)
    check = RobotFeasibility(RobotKinematics(load_robot_description()))
    checked = median_step_ms(CipmParameters(), ipm_repeats, feasibility=check)
    print(f"lipm            {lipm:8.3f} ms/step  (median of {args.repeats})")
    print(f"cipm            {cipm:8.3f} ms/step  (median of {args.repeats})")
    print(f"cipm linearised {cipm_lin:8.3f} ms/step  (median of {args.repeats})")
    print(f"ipm             {ipm:8.3f} ms/step  (median of {ipm_repeats})")
    print(f"cipm heel-toe   {heeltoe:8.3f} ms/step  (median of {args.repeats})")
    print(f"cipm + robot    {checked:8.3f} ms/step  (median of {ipm_repeats}, robot-true check)")
    print(
        f"cipm / lipm = {cipm / lipm:.2f}   ipm / cipm = {ipm / cipm:.1f}   "
        f"heel-toe / flat = {heeltoe / cipm:.2f}   robot check / plan = {checked / cipm:.1f}"
    )
    print(json.dumps({
        "lipm_ms": round(lipm, 4),
        "cipm_ms": round(cipm, 4),
        "ipm_ms": round(ipm, 4),
        "cipm_heeltoe_ms": round(heeltoe, 4),
        "cipm_robot_check_ms": round(checked, 4),
        "cipm_over_lipm": round(cipm / lipm, 3),
        "ipm_over_cipm": round(ipm / cipm, 2),
        "heeltoe_over_flat": round(heeltoe / cipm, 3),
    }))


if __name__ == "__main__":
    main()
