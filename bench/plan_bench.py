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

``limit``: the bare closed-form limit of the same step, :func:`closed_form_lipm_step`: the
steady LIPM step of the same 400 samples in a few vectorised numpy expressions (the
double-support quintic and the single-support cosh/sinh closed form: COM position, velocity,
acceleration and ZMP, the planner chunk's shapes), without validation, checks, feet or
chunk. It is timed between the planner's chunks throughout the run (``limit_ms``, the median
of all its samples), and every step's cost is also given as a ratio to it (``lipm_ratio``,
``cipm_ratio``, ...): the ratios hold under load where the milliseconds do not.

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
import math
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
from cipm_core.types import FloatArray
from cipm_core.wholebody.feasibility import RobotFeasibility

_EPS = 1e-9  # [-] tolerance, in samples, for phase ends on the dt grid (the planner's)
_RATE = np.arange(1.0, 6.0)  # d t^k / dt = k t^(k-1), k = 1..5
_ACCELERATION = _RATE[1:] * _RATE[:-1]  # k (k - 1), k = 2..5


def closed_form_lipm_step(
    gait: GaitParameters, height: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The steady LIPM step of ``gait`` in closed form: double support, then single support.

    The left stance foot at the origin, the previous (right) one at (-S, -W, 0): the double
    support is the quintic from the previous single support's end to this one's start (both
    at ``v = (S - 2a) / T_dsp`` and the LIPM accelerations), its ZMP ``x - h x'' / g``; the
    single support ``x = (x0 sinh(w (T - t)) + x1 sinh(w t)) / sinh(w T)`` from (-a, -d) to
    (a, -d), its ZMP the pivot. Samples at ``k dt`` from the step's start, as the planner's
    steady chunk.

    Args:
        gait: Walk parameters (S, W, T_ssp, T_dsp, dt, g).
        height: COM height h [m].

    Returns:
        Time from the step's start (N,) [s]; COM position [m], velocity [m/s],
        acceleration [m/s^2] and ZMP [m] relative to the stance foot, each (N, 3).
    """
    g, dt, big_s, big_w = gait.gravity, gait.dt, gait.step_length, gait.foot_separation
    t_ssp, t_dsp = gait.single_support_duration, gait.double_support_duration
    w = math.sqrt(g / height)
    tanh_half = math.tanh(0.5 * w * t_ssp)
    a = big_s / (2.0 + w * t_dsp / tanh_half)
    d = big_w / (2.0 + w * t_dsp * tanh_half)
    n_dsp = math.ceil(t_dsp / dt - _EPS)
    n = math.ceil((t_dsp + t_ssp) / dt - _EPS)
    time = np.arange(n) * dt
    # Double support, per axis x, y: from (a - S, d - W) to (-a, -d) at the same velocity v,
    # the acceleration w^2 (a, d) to -w^2 (a, d). Quintic coefficients (6, 2) of t^0..t^5.
    h = t_dsp
    coefficients = np.empty((6, 2))
    for axis, (p0, p1, v, a0) in enumerate((
        (a - big_s, -a, w * a / tanh_half, w * w * a),
        (d - big_w, -d, w * d * tanh_half, w * w * d),
    )):
        dp = p1 - p0 - v * h - 0.5 * a0 * h * h
        dv, da = -a0 * h, -2.0 * a0
        coefficients[:, axis] = (
            p0, v, 0.5 * a0,
            (10.0 * dp - 4.0 * dv * h + 0.5 * da * h * h) / h**3,
            (-15.0 * dp + 7.0 * dv * h - da * h * h) / h**4,
            (6.0 * dp - 3.0 * dv * h + 0.5 * da * h * h) / h**5,
        )
    powers = time[:n_dsp, None] ** np.arange(6)
    pos, vel, acc, zmp = (np.zeros((n, 3)) for _ in range(4))
    pos[:, 2] = height
    pos[:n_dsp, :2] = powers @ coefficients
    vel[:n_dsp, :2] = powers[:, :5] @ (coefficients[1:] * _RATE[:, None])
    acc[:n_dsp, :2] = powers[:, :4] @ (coefficients[2:] * _ACCELERATION[:, None])
    zmp[:n_dsp, :2] = pos[:n_dsp, :2] - (height / g) * acc[:n_dsp, :2]
    # Single support: x from -a to a, y = -d at both ends.
    s = w * (time[n_dsp:] - t_dsp)
    scale = 1.0 / math.sinh(w * t_ssp)
    sinh_a, sinh_b = np.sinh(w * t_ssp - s), np.sinh(s)
    cosh_a, cosh_b = np.cosh(w * t_ssp - s), np.cosh(s)
    pos[n_dsp:, 0] = (a * scale) * (sinh_b - sinh_a)
    pos[n_dsp:, 1] = (-d * scale) * (sinh_a + sinh_b)
    vel[n_dsp:, 0] = (w * a * scale) * (cosh_a + cosh_b)
    vel[n_dsp:, 1] = (w * d * scale) * (cosh_a - cosh_b)
    acc[n_dsp:, :2] = (w * w) * pos[n_dsp:, :2]
    return time, pos, vel, acc, zmp


def median_step_ms(
    model: ModelParameters,
    repeats: int,
    rotation: FootRotationParameters | None = None,
    feasibility: RobotFeasibility | None = None,
    limit_samples: list[float] | None = None,
) -> float:
    """Median of ``repeats`` steady chunks [ms]; the limit's times go to ``limit_samples``."""
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=repeats + 10)
    planner = GaitPlanner(gait, model, foot_rotation=rotation, feasibility=feasibility)
    planner.plan_next_chunk()  # setting-off chunk, not steady
    planner.plan_next_chunk()  # warm-up
    height = LipmParameters().com_height
    samples = []
    for _ in range(repeats):
        _STEADY_CACHE.clear()  # the model's steady-step solve is part of what is measured
        t0 = time.perf_counter()
        planner.plan_next_chunk()
        t1 = time.perf_counter()
        closed_form_lipm_step(gait, height)
        t2 = time.perf_counter()
        samples.append(t1 - t0)
        if limit_samples is not None:
            limit_samples.append(t2 - t1)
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
    limits: list[float] = []
    lipm = median_step_ms(LipmParameters(), args.repeats, limit_samples=limits)
    cipm = median_step_ms(CipmParameters(), args.repeats, limit_samples=limits)
    cipm_lin = median_step_ms(CipmParameters(linearized=True), args.repeats,
                              limit_samples=limits)
    ipm = median_step_ms(IpmParameters(), ipm_repeats, limit_samples=limits)
    heeltoe = median_step_ms(CipmParameters(), args.repeats, HEEL_TOE, limit_samples=limits)
    check = RobotFeasibility(RobotKinematics(load_robot_description()))
    checked = median_step_ms(CipmParameters(), ipm_repeats, feasibility=check,
                             limit_samples=limits)
    limit = 1e3 * statistics.median(limits)
    steps = {
        "lipm": lipm, "cipm": cipm, "cipm_linearized": cipm_lin, "ipm": ipm,
        "cipm_heeltoe": heeltoe, "cipm_robot_check": checked,
    }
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
    print(f"closed-form limit {limit:8.4f} ms/step  (median of {len(limits)}, numpy LIPM step)")
    print("step / limit:  " + "   ".join(
        f"{name} {value / limit:.1f}" for name, value in steps.items()
    ))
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
        "cipm_linearized_ms": round(cipm_lin, 4),
        "limit_ms": round(limit, 4),
        **{f"{name}_ratio": round(value / limit, 2) for name, value in steps.items()},
    }))


if __name__ == "__main__":
    main()
