"""Heading and path over long walks, open and closed loop, per model; and the steering gain.

Each model walks the paper's fast walk (S = 0.12 m, T = 0.6 s: 0.2 m/s) at the fairness
rule's height for ``--steps`` steps through the closed-loop offline pipeline
(:func:`cipm_tools.closed_loop.run_closed_loop_walk`, the nodes' library calls, ground-truth
measurement of the result), open loop (``open``) and with the feedback loop on (``closed``:
path following and step adjustment from the estimated state). The commanded path is the line
``y = 0`` along x, the commanded distance the plan's COM travel.

Measured: ``yaw_end_deg``, the pelvis yaw at rest; ``lateral_end_m``, the COM's signed
distance from the line at rest (+ left); ``distance_error``, (walked - commanded) /
commanded; ``yaw_deg_every_3s`` and ``lateral_mm_every_3s``, the history.

``--lateral-step D`` walks open loop with ``GaitParameters(lateral_step=D)`` (a side step of
D per step, + left): the yaw rate it makes, divided by D, is the steering gain of a lateral
landing offset (``yaw_rate_deg_s``, measured over the steady part, from the third second to
the stop; ``yaw_per_lateral_offset_rad_m``, the yaw change per step per metre of offset).
``--landing-offset D`` (with ``--modes closed``) measures the same with the closed loop's own
actuator: every step's landing moved D sideways (+ left) by the feedback loop
(:meth:`~cipm_core.gait.online.OnlineWalk.adjust_landing`, no capture), as path following
moves it; ``--offset-axis x --alternate``: the right foot's landings D ahead, the left's D
behind (alternately longer and shorter steps). ``--side-step-limit`` sets
``StepAdjustmentSettings.side_step_limit`` of the closed loop. ``--solver-iterations N``
runs PyBullet with N constraint-solver iterations per step instead of its default 50: the
yaw drift is mostly the solver not settling (docs/design.md section 14).

Measured (20 steps, open-loop yaw rate 0.22 / 0.26 / 0.28 deg/s for lipm / cipm / ipm; the
yaw rate with the offset, deg/s): ``--landing-offset`` +2 mm 0.26 / 0.27 / 0.30, -2 mm
0.16 / 0.19 / 0.27; LIPM -4, -3, +3, +4 mm: 0.40, 0.19, 0.26, 0.03; CIPM -4 mm 0.11;
``--lateral-step`` 1 mm 0.25 / 0.27 / 0.30, 2.9 mm -6.6 / -7.6 / -7.3; LIPM
``--offset-axis x --alternate`` +1, +2, +4, -4 mm: 0.20, 0.22, -0.46, 0.25. Within the
side step a double support carries (about 0.2 T_dsp^2, 2.9 mm) no landing offset steers
the heading by more than about 0.05 deg/s, with no sign common to the models; beyond it
the effect is large and of either sign (a threshold: the feet slip).

Runs the walks one after the other in this process (one simulation at a time). Ends with
one JSON line.

Usage: .venv/bin/python bench/heading_bench.py [--steps 60] [--models lipm,cipm,ipm]
    [--modes open,closed] [--lateral-step 0.0] [--source estimator|ground_truth]
    [--solver-iterations 50]
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from cipm_core.fairness import fair_heights
from cipm_core.gait import POINT_MASS_ONLY
from cipm_core.gait import feedback as feedback_module
from cipm_core.gait.feedback import STATE_SOURCES, FeedbackSettings
from cipm_core.gait.parameters import GaitParameters, ModelParameters
from cipm_core.gait.pattern import plan_walk
from cipm_core.gait.step_adjustment import MeasuredState, StepAdjuster, StepAdjustmentSettings
from cipm_core.phases import SupportPhase
from cipm_sim_bridge.backend import SimulationConfig
from cipm_tools.closed_loop import ClosedLoopSettings, run_closed_loop_walk


class _ConstantOffset(StepAdjuster):
    """A step adjuster whose path correction is the same change every step.

    ``alternate``: + on the right foot's landings, - on the left's (with the landings kept
    from step to step, the steps are alternately longer and shorter, or the feet wider).
    """

    offset = 0.0
    axis = 1
    alternate = False

    def path_correction(self, measured: MeasuredState, *args: object,
                        **kwargs: object) -> np.ndarray:
        change = np.zeros(2)
        sign = -1.0 if self.alternate and measured.stance == SupportPhase.RIGHT else 1.0
        change[self.axis] = sign * self.offset
        return change


def run_case(name: str, model: ModelParameters, feedback: bool, steps: int,
             lateral_step: float, source: str, landing_offset: float = 0.0,
             offset_axis: int = 1, alternate: bool = False, side_step_limit: float = 0.0,
             solver_iterations: int = 50) -> dict[str, object]:
    """Walk one case; its heading, path and distance."""
    gait = GaitParameters(step_length=0.12, step_period=0.6, num_steps=steps,
                          lateral_step=lateral_step)
    loop = FeedbackSettings(adjustment=StepAdjustmentSettings(side_step_limit=side_step_limit))
    if landing_offset:
        # the loop's own actuator: every step's landing moved sideways by the offset (no
        # capture, no threshold), as path following moves it
        loop = FeedbackSettings(adjustment=StepAdjustmentSettings(
            enabled=False, min_landing_change=0.0))
        _ConstantOffset.offset = landing_offset
        _ConstantOffset.axis = offset_axis
        _ConstantOffset.alternate = alternate
        feedback_module.StepAdjuster = _ConstantOffset  # type: ignore[misc]
    try:
        result = run_closed_loop_walk(
            gait, model, SimulationConfig(solver_iterations=solver_iterations),
            settings=ClosedLoopSettings(
                feedback=feedback, loop=loop, state_source=source),  # type: ignore[arg-type]
        )
    finally:
        feedback_module.StepAdjuster = StepAdjuster  # type: ignore[misc]
    com = result.com_position
    yaw = np.degrees(result.base_roll_pitch_yaw[:, 2])
    t = result.time
    nominal = plan_walk(gait, model, feasibility=POINT_MASS_ONLY).com_position
    commanded = float(nominal[-1, 0] - nominal[0, 0])
    walked = float(com[-1, 0] - com[0, 0])
    idx = [int(np.searchsorted(t, x)) for x in np.arange(0.0, t[-1], 3.0)]
    walk_end = steps * gait.step_period
    steady = (t >= 3.0) & (t <= walk_end)
    rate = float(np.polyfit(t[steady], yaw[steady], 1)[0]) if steady.sum() > 10 else None
    row: dict[str, object] = {
        "model": name,
        "mode": "closed" if feedback else "open",
        "lateral_step_m": lateral_step,
        "survived": result.survived,
        "failure": result.failure,
        "yaw_end_deg": round(float(yaw[-1]), 2),
        "lateral_end_m": round(float(com[-1, 1]), 5),
        "distance_commanded_m": round(commanded, 4),
        "distance_walked_m": round(walked, 4),
        "distance_error": round((walked - commanded) / commanded, 5),
        "adjustments": len(result.adjustments),
        "yaw_rate_deg_s": None if rate is None else round(rate, 3),
        "yaw_deg_every_3s": [round(float(yaw[i]), 1) for i in idx],
        "lateral_mm_every_3s": [round(1e3 * float(com[i, 1]), 1) for i in idx],
    }
    side = lateral_step or landing_offset
    row["landing_offset_m"] = landing_offset
    if side and rate is not None:
        row["yaw_per_lateral_offset_rad_m"] = round(
            float(np.radians(rate) * gait.step_period / side), 2)
    return row


def main(argv: list[str] | None = None) -> int:
    """Run the cases; print a line each and one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--models", default="lipm,cipm,ipm")
    parser.add_argument("--modes", default="open,closed")
    parser.add_argument("--lateral-step", type=float, default=0.0)
    parser.add_argument("--landing-offset", type=float, default=0.0)
    parser.add_argument("--offset-axis", default="y", choices=("x", "y"))
    parser.add_argument("--alternate", action="store_true")
    parser.add_argument("--side-step-limit", type=float, default=0.0)
    parser.add_argument("--solver-iterations", type=int, default=50,
                        help="PyBullet solver iterations per step (the simulator's default 50)")
    parser.add_argument("--source", default="estimator", choices=STATE_SOURCES)
    args = parser.parse_args(argv)
    models = tuple(m for m in args.models.split(",") if m)
    modes = [m for m in args.modes.split(",") if m]
    heights = fair_heights(GaitParameters(step_length=0.12, step_period=0.6), models=models)
    rows = []
    for name in models:
        for mode in modes:
            row = run_case(name, heights.parameters(name), mode == "closed", args.steps,
                           args.lateral_step, args.source, args.landing_offset,
                           0 if args.offset_axis == "x" else 1, args.alternate,
                           args.side_step_limit, args.solver_iterations)
            rows.append(row)
            print(f"{name:5s} {mode:6s} survived {row['survived']!s:5s} yaw "
                  f"{row['yaw_end_deg']:+7.2f} deg, lateral "
                  f"{1e3 * row['lateral_end_m']:+7.1f} mm, distance "  # type: ignore[operator]
                  f"{100 * row['distance_error']:+.2f} %, yaw rate "  # type: ignore[operator]
                  f"{row['yaw_rate_deg_s']} deg/s, {row['adjustments']} adjustments",
                  flush=True)
            print(f"      yaw every 3 s {row['yaw_deg_every_3s']}", flush=True)
            print(f"      y [mm] every 3 s {row['lateral_mm_every_3s']}", flush=True)
    print(json.dumps({"heading_bench": rows, "steps": args.steps, "source": args.source,
                      "solver_iterations": args.solver_iterations}))
    return 0 if all(r["survived"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
