"""Drift along a straight walk, open loop and closed loop (path following), per model.

Each model walks the paper's fast walk (S = 0.12 m, T = 0.6 s: 0.2 m/s) at the fairness
rule's height for ``--steps`` steps through the closed-loop offline pipeline
(:func:`cipm_tools.closed_loop.run_closed_loop_walk`, the nodes' library calls), once with
the plan as it is (``open``) and once with the feedback loop on (``closed``: path following
and step adjustment from the estimated state). The commanded path is the straight line
``y = 0`` along x from the start, the commanded distance the plan's COM travel.

Measured (ground truth, the simulator's COM): ``lateral_end_m``, the COM's distance from the
line at rest after the stop; ``lateral_max_m``, the largest distance from the line of the
COM averaged over each step period (the sway, +-2 cm by design, averages out);
``distance_error``, (walked - commanded) / commanded. Ends with one JSON line; exits 1 if a
walk fell.

Usage: .venv/bin/python bench/drift_bench.py [--steps 20] [--models lipm,cipm,ipm]
    [--source estimator|ground_truth] [--workers N]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass

import numpy as np

from cipm_core.fairness import fair_heights
from cipm_core.gait import POINT_MASS_ONLY
from cipm_core.gait.feedback import STATE_SOURCES
from cipm_core.gait.parameters import GaitParameters, ModelParameters
from cipm_core.gait.pattern import plan_walk
from cipm_core.robot.description import JOINT_NAMES
from cipm_tools.closed_loop import ClosedLoopSettings, run_closed_loop_walk
from cipm_tools.distributed import WalkExecutor

KNEES = [JOINT_NAMES.index("l_knee"), JOINT_NAMES.index("r_knee")]


@dataclass(frozen=True)
class DriftCase:
    """One walk of the benchmark (a picklable task)."""

    name: str
    model: ModelParameters
    feedback: bool
    steps: int
    source: str


def run_case(case: DriftCase) -> dict[str, object]:
    """Walk one case and measure its drift."""
    gait = GaitParameters(step_length=0.12, step_period=0.6, num_steps=case.steps)
    result = run_closed_loop_walk(
        gait, case.model,
        settings=ClosedLoopSettings(feedback=case.feedback, state_source=case.source),  # type: ignore[arg-type]
    )
    com = result.com_position
    # The command: the walk as planned.
    nominal = plan_walk(gait, case.model, feasibility=POINT_MASS_ONLY).com_position
    commanded = float(nominal[-1, 0] - nominal[0, 0])
    walked = float(com[-1, 0] - com[0, 0])
    period = int(round(gait.step_period / result.dt))
    means = [float(np.mean(com[k:k + period, 1])) for k in range(0, len(com) - period, period)]
    return {
        "model": case.name,
        "mode": "closed" if case.feedback else "open",
        "survived": result.survived,
        "failure": result.failure,
        "lateral_end_m": round(abs(float(com[-1, 1])), 5),
        "lateral_max_m": round(max(abs(m) for m in means), 5) if means else None,
        "distance_commanded_m": round(commanded, 4),
        "distance_walked_m": round(walked, 4),
        "distance_error": round((walked - commanded) / commanded, 5),
        "final_yaw_deg": round(float(np.degrees(result.base_roll_pitch_yaw[-1, 2])), 3),
        "adjustments": len(result.adjustments),
        # backward rectangle over the walk, as the energy monitor: row 0 (the reset) weight 0
        "knee_abs_torque_ns": round(float(np.sum(np.abs(result.joint_torques[1:, KNEES]))
                                          * result.dt), 4),
        "total_abs_torque_ns": round(float(np.sum(np.abs(result.joint_torques[1:])))
                                     * result.dt, 4),
    }


def main(argv: list[str] | None = None) -> int:
    """Run every model open and closed loop; print a table and one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--models", default="lipm,cipm,ipm")
    parser.add_argument("--source", default="estimator", choices=STATE_SOURCES)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args(argv)
    models = tuple(m for m in args.models.split(",") if m)
    heights = fair_heights(GaitParameters(step_length=0.12, step_period=0.6), models=models)
    cases = [DriftCase(m, heights.parameters(m), fb, args.steps, args.source)
             for m in models for fb in (False, True)]
    with WalkExecutor(args.workers) as executor:
        rows = executor.map(run_case, cases)
    for row in rows:
        print(f"{row['model']:5s} {row['mode']:6s} survived {row['survived']!s:5s} lateral end "
              f"{1e3 * row['lateral_end_m']:5.1f} mm, max step mean "  # type: ignore[operator]
              f"{1e3 * row['lateral_max_m']:5.1f} mm, distance "  # type: ignore[operator]
              f"{100 * row['distance_error']:+.2f} %, yaw {row['final_yaw_deg']} deg, "  # type: ignore[operator]
              f"{row['adjustments']} adjustments")
    ratios = {}
    by = {(r["model"], r["mode"]): r for r in rows}
    for mode in ("open", "closed"):
        if ("lipm", mode) in by and ("cipm", mode) in by:
            lipm, cipm = by[("lipm", mode)], by[("cipm", mode)]
            ratios[mode] = {
                "knee": round(cipm["knee_abs_torque_ns"] / lipm["knee_abs_torque_ns"], 4),  # type: ignore[operator]
                "total": round(cipm["total_abs_torque_ns"] / lipm["total_abs_torque_ns"], 4),  # type: ignore[operator]
            }
            print(f"CIPM / LIPM {mode:6s}: knee |tau| integral {ratios[mode]['knee']:.3f}, "
                  f"all joints {ratios[mode]['total']:.3f}")
    print(json.dumps({"drift_bench": rows, "cipm_over_lipm": ratios, "steps": args.steps,
                      "source": args.source}))
    return 0 if all(r["survived"] for r in rows) else 1  # a fallen walk is not a drift


if __name__ == "__main__":
    sys.exit(main())
