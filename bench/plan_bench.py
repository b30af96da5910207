"""Planning cost of one steady step (double + single support, 2 ms samples) per model.

Each measurement is one ``GaitPlanner.plan_next_chunk()`` on a steady step of the slow paper
case (S = 0.10 m, T = 0.8 s): the model's steady-step solve, the double-support quintic, the
sampling of 400 points and the output arrays (the planner keeps a walk's steady step from
chunk to chunk; the cache is cleared before each measured chunk so that the solve counts).
``cipm_heeltoe`` is the same CIPM step with
heel-strike and toe-off (``HEEL_TOE``: the pitched feet and the edge-aware double support);
``cipm_robot_check`` adds the planner node's robot-true check of the step (the whole-body IK
of its 400 samples within the joint limits and the knee margin). Prints the median per
case, the ratios measured in this same run, and ends with one JSON line.

``replan``: the closed loop's replanning from a measured state in the middle of a single
support (step 6 of the slow walk, the lateral COM velocity 0.15 m/s off the reference), per
model: ``replan_decide_ms`` is the step adjuster's choice of the new landing (the model's
prediction to touchdown and its capture rule, :class:`~cipm_core.gait.step_adjustment.
StepAdjuster`) plus bending the rest of the current step to it (``move_landing``);
``replan_ms`` adds planning the next step from the moved foot
(:meth:`~cipm_core.gait.online.OnlineWalk.adjust_landing`, a dry run): the whole replan of
"the rest of the current step and the next one".

Run: .venv/bin/python bench/plan_bench.py [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    GaitPlanner,
    IpmParameters,
    LipmParameters,
    ModelParameters,
)
from cipm_core.gait.foot_motion import HEEL_TOE, FootRotationParameters
from cipm_core.gait.online import OnlineWalk
from cipm_core.gait.pattern import _STEADY_CACHE
from cipm_core.gait.step_adjustment import MeasuredState, StepAdjuster, move_landing
from cipm_core.gait.trajectory import SupportPhase
from cipm_core.robot import RobotKinematics, load_robot_description
from cipm_core.wholebody.feasibility import RobotFeasibility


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
        _STEADY_CACHE.clear()  # the model's steady-step solve is part of what is measured
        t0 = time.perf_counter()
        planner.plan_next_chunk()
        samples.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(samples)


def median_replan_ms(model: ModelParameters, repeats: int) -> tuple[float, float]:
    """(decide + bend the current step, + plan the next step) [ms], medians."""
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=40)
    walk = OnlineWalk(gait, model, 0.0, steps_ahead=2, feasibility=POINT_MASS_ONLY)
    walk.advance(6.0)
    step, k = 6, 200
    chunk = walk.chunk_of(step)
    pivot = walk.stance_pivot(step)
    assert chunk is not None and pivot is not None
    nominal = walk.nominal_landings[step]
    now = float(chunk.time[k])
    measured = MeasuredState(
        now, SupportPhase(int(chunk.support_phase[k])), chunk.com_position[k] - pivot,
        chunk.com_velocity[k] + np.array([0.0, 0.15, 0.0]), pivot, 0.0,
    )
    adjuster = StepAdjuster()
    decide, total = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        adjustment = adjuster.adjust(
            walk.planner.model, walk.gait_after(step), measured, chunk, k, pivot, nominal,
            nominal, np.zeros(2), capture=True,
        )
        assert adjustment is not None
        move_landing(chunk, adjustment.landing, now)
        t1 = time.perf_counter()
        walk.adjust_landing(step, now, adjustment.landing, dry_run=True)
        t2 = time.perf_counter()
        decide.append(t1 - t0)
        total.append(t2 - t0)
    return 1e3 * statistics.median(decide), 1e3 * statistics.median(total)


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
    replan = {name: median_replan_ms(parameters, n) for name, parameters, n in (
        ("lipm", LipmParameters(), args.repeats // 3), ("cipm", CipmParameters(),
                                                          args.repeats // 3),
        ("ipm", IpmParameters(), max(5, ipm_repeats // 2)),
    )}
    for name, (decide, total) in replan.items():
        print(f"replan {name:8s} {decide:8.3f} ms decide + bend, {total:8.3f} ms with the next "
              "step")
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
        **{f"{name}_replan_decide_ms": round(v[0], 4) for name, v in replan.items()},
        **{f"{name}_replan_ms": round(v[1], 4) for name, v in replan.items()},
    }))


if __name__ == "__main__":
    main()
