"""The highest LIPM h and CIPM / IPM r the robot's IK accepts, and what a chunk check costs.

For each model (lipm, cipm, ipm), paper case (slow S = 0.10 m, T = 0.8 s; fast S = 0.12 m,
T = 0.6 s) and gait (flat feet; heel-toe: 15 degrees toe-off and heel-strike in 0.12 s
windows), a bisection on h (LIPM) or r (CIPM, IPM) finds the highest value that
:func:`cipm_core.wholebody.feasibility.check_gait_feasibility` accepts under the 15 degree knee
margin: the template walk (4 steps) planned and checked chunk by chunk with the whole-body
IK, every knee of every leg at every sample bent >= 15 degrees, every joint within its URDF
angle and velocity limits. Printed with it: the highest value the point-mass reach check
of the gait library accepts (``validate_reach``: ``|COM - pivot| <= max_leg_length`` on the
steady step), what refuses the walk 0.02 mm above the limit, and where the smallest knee
bend is at the limit.

Then the time of :meth:`RobotFeasibility.check_walk` on each chunk of the default CIPM walk
(median of 20 runs), flat and heel-toe.

Run: ``.venv/bin/python bench/feasibility_limits.py`` (about a minute).
"""

from __future__ import annotations

import math
import statistics
import time

from cipm_core.errors import CipmError
from cipm_core.gait import MODELS, POINT_MASS_ONLY, GaitParameters, model_parameters, plan_walk
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.pattern import validate_reach
from cipm_core.gait.registry import make_model
from cipm_core.robot import RobotKinematics, load_robot_description
from cipm_core.wholebody.feasibility import RobotFeasibility, chunks_of, with_foot_rotation

CASES = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}  # (S [m], T [s])
WINDOW = 0.12  # [s]
HEEL_TOE = FootRotationParameters(
    toe_off_angle=math.radians(15.0),
    heel_strike_angle=math.radians(15.0),
    toe_off_before=WINDOW,
    toe_off_after=WINDOW,
    heel_strike_before=WINDOW,
    heel_strike_after=WINDOW,
)
GAITS = {"flat": None, "heel-toe": HEEL_TOE}
LOW, HIGH = 0.19, 0.235  # [m] bracket of the bisection
TOLERANCE = 1e-5  # [m]


def accepted(check: RobotFeasibility, gait: GaitParameters, model: str, value: float,
             rotation: FootRotationParameters | None) -> bool:
    try:
        return check.check_gait(gait, model_parameters(model, value), rotation).feasible
    except CipmError:  # the template cannot be planned (pendulum or point-mass reach)
        return False


def highest(check: RobotFeasibility, gait: GaitParameters, model: str,
            rotation: FootRotationParameters | None) -> float:
    low, high = LOW, HIGH
    assert accepted(check, gait, model, low, rotation), f"{model} refused at {low} m"
    assert not accepted(check, gait, model, high, rotation), f"{model} accepted at {high} m"
    while high - low > TOLERANCE:
        mid = 0.5 * (low + high)
        if accepted(check, gait, model, mid, rotation):
            low = mid
        else:
            high = mid
    return low


def point_mass_limit(gait: GaitParameters, model: str) -> float:
    low, high = LOW, gait.max_leg_length
    while high - low > TOLERANCE:
        mid = 0.5 * (low + high)
        try:
            validate_reach(make_model(model_parameters(model, mid), gait.gravity), gait)
            low = mid
        except CipmError:
            high = mid
    return low


def main() -> None:
    check = RobotFeasibility(RobotKinematics(load_robot_description()))
    print(
        f"highest h (lipm) / r (cipm, ipm) [m] the robot's IK accepts, knee margin "
        f"{math.degrees(check.knee_margin):.0f} deg (bisection to {TOLERANCE * 1e3:.2f} mm); "
        "point mass: validate_reach's limit"
    )
    print(f"  {'case':5s} {'model':5s} {'gait':9s} {'limit':>7s}  {'point mass':>10s}  "
          f"{'refused just above by':22s}  smallest knee bend at the limit")
    for case, (step_length, step_period) in CASES.items():
        gait = GaitParameters(step_length=step_length, step_period=step_period)
        for model in MODELS:
            point_mass = point_mass_limit(gait, model)
            for name, rotation in GAITS.items():
                value = highest(check, gait, model, rotation)
                result = check.check_gait(gait, model_parameters(model, value), rotation)
                above = check.check_gait(
                    gait, model_parameters(model, value + 2 * TOLERANCE), rotation
                ).violation
                binds = "?" if above is None else f"{above.kind} {above.joint}".strip()
                print(
                    f"  {case:5s} {model:5s} {name:9s} {value:.5f}  {point_mass:10.4f}  "
                    f"{binds:22s}  {math.degrees(result.min_knee):.2f} deg, {result.min_knee_at}"
                )
    print("time of one chunk check (default CIPM walk, median of 20) [ms]")
    walk = plan_walk(GaitParameters(num_steps=4), model_parameters("cipm", 0.2075),
                     feasibility=POINT_MASS_ONLY)
    for name, rotation in GAITS.items():
        chunks = chunks_of(walk if rotation is None else with_foot_rotation(walk, rotation))
        cells = []
        for chunk in chunks:
            times = []
            for _ in range(20):
                start = time.perf_counter()
                check.check_walk(chunk)
                times.append(time.perf_counter() - start)
            cells.append(f"{len(chunk)} samples {statistics.median(times) * 1e3:.1f}")
        print(f"  {name:9s} " + ", ".join(cells))


if __name__ == "__main__":
    main()
