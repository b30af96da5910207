"""How the heel-toe preset was chosen: the fairness rule's heights for candidate rotations.

For each candidate (toe-off / heel-strike angle, the two windows on the ground, the two in the
air) the fairness rule (every knee bent >= 15 degrees, every joint within its angle and speed
limits, the same feet for both models) places LIPM and CIPM on the paper's two walks. The
preset (``cipm_core.gait.foot_motion.HEEL_TOE``) is the candidate with the highest height
averaged over the two models and both walks: a criterion that looks at no torque or energy.
Candidates whose ground windows overlap in the fast walk's 0.12 s double support are left out
(the planner refuses them: with both feet on their edges the ZMP has no margin).

Run: .venv/bin/python bench/heel_toe_presets.py   (about 6 minutes on 2 cores)
"""

from __future__ import annotations

import math

from cipm_core.errors import CipmError
from cipm_core.fairness import FairnessRule, highest_feasible
from cipm_core.gait import GaitParameters
from cipm_core.gait.foot_motion import HEEL_TOE, FootRotationParameters
from cipm_core.robot import RobotKinematics, load_robot_description

CASES = ((0.10, 0.8), (0.12, 0.6))  # (S [m], T [s])
# (toe-off deg, heel-strike deg, toe-off before lift-off s, heel-strike after touchdown s,
#  each window in the air s)
CANDIDATES = (
    (10, 10, 0.05, 0.05, 0.1),
    (10, 10, 0.05, 0.05, 0.2),
    (10, 10, 0.05, 0.05, 0.24),
    (15, 15, 0.05, 0.05, 0.1),
    (5, 15, 0.04, 0.07, 0.2),
    (5, 20, 0.04, 0.07, 0.2),
    (8, 12, 0.05, 0.06, 0.2),
    (10, 15, 0.05, 0.065, 0.2),
)


def main() -> None:
    robot = RobotKinematics(load_robot_description())
    print("toe/heel [deg]  ground [s]   air [s] | slow h, r [m]     | fast h, r [m]     | mean")
    best = None
    for toe, heel, before, after, air in CANDIDATES:
        rotation = FootRotationParameters(
            math.radians(toe), math.radians(heel), before, air, air, after
        )
        rule = FairnessRule(foot_rotation=rotation)
        cells, values = [], []
        for step_length, step_period in CASES:
            gait = GaitParameters(step_length=step_length, step_period=step_period)
            pair = []
            for model in ("lipm", "cipm"):
                try:
                    pair.append(highest_feasible(gait, model, robot, rule).value)
                except CipmError as error:
                    pair.append(math.nan)
                    reason = str(error)
            values += pair
            cells.append(
                " ".join(f"{v:.4f}" for v in pair) if all(map(math.isfinite, pair))
                else f"refused ({reason[-60:]})"
            )
        mean = sum(values) / len(values)
        print(
            f"{toe:5.0f}/{heel:<5.0f}    {before:.3f}/{after:.3f}  {air:5.2f}   | "
            + " | ".join(cells) + (f" | {mean:.5f}" if math.isfinite(mean) else " | -")
        )
        if math.isfinite(mean) and (best is None or mean > best[0]):
            best = (mean, toe, heel, before, after, air)
    assert best is not None
    print(f"highest mean: {best[1]}/{best[2]} deg, {best[3]}/{best[4]} s on the ground, "
          f"{best[5]} s in the air (mean {best[0]:.5f} m)")
    print(f"the preset HEEL_TOE: {math.degrees(HEEL_TOE.toe_off_angle):.0f}/"
          f"{math.degrees(HEEL_TOE.heel_strike_angle):.0f} deg, {HEEL_TOE.toe_off_before}/"
          f"{HEEL_TOE.heel_strike_after} s, {HEEL_TOE.toe_off_after} s in the air")


if __name__ == "__main__":
    main()
