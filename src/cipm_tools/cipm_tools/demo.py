"""Library-only comparison (``python -m cipm_tools.demo``): the paper's walks, every model.

``make demo`` runs the whole experiment (:mod:`cipm_tools.experiment`); this module is
the quick point-mass view of it, with no simulator and no ROS.

For each paper case (S = 0.10 m, T = 0.8 s and S = 0.12 m, T = 0.6 s) and each model (LIPM,
exact CIPM, linearised CIPM, IPM) a 20-step walk is planned; the table lists the steady
forward speed, the single-support leg work W (eq. 10, 19, mean over the steady steps), the
peak leg force in single support, the COM height range over the walk, and the knee flexion a
two-link leg (thigh and shank from the URDF) needs to span the pivot-to-COM distance in single
support (0 deg = straight).
"""

from __future__ import annotations

import functools
import math
import time

import numpy as np

from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    IpmParameters,
    LipmParameters,
    ModelParameters,
    analyze_single_supports,
    plan_walk,
    point_mass_zmp,
    support_margin,
)
from cipm_core.robot import RobotKinematics, load_robot_description
from cipm_core.robot.kinematics import LegGeometry

CASES = ((0.10, 0.8), (0.12, 0.6))
MODELS: tuple[tuple[str, ModelParameters], ...] = (
    (f"LIPM h={LipmParameters().com_height:.4g}", LipmParameters()),
    (f"CIPM r={CipmParameters().radius:.4g}", CipmParameters()),
    ("CIPM lin.", CipmParameters(linearized=True)),
    (f"IPM r={IpmParameters().radius:.4g}", IpmParameters()),
)


def knee_flexion_deg(leg_length: float) -> float:
    """Knee flexion of the robot's two-link leg spanning ``leg_length`` [deg], 0 = straight.

    Thigh and shank lengths come from the URDF (the one source of the robot's dimensions).

    Args:
        leg_length: Hip-to-ankle distance [m].

    Returns:
        Flexion angle [deg].
    """
    leg = _left_leg()
    thigh, shank = leg.thigh_length, leg.shank_length
    cos_inner = (thigh**2 + shank**2 - leg_length**2) / (2.0 * thigh * shank)
    return 180.0 - math.degrees(math.acos(max(-1.0, min(cos_inner, 1.0))))


@functools.cache
def _left_leg() -> LegGeometry:
    return RobotKinematics(load_robot_description()).legs["l"]


def comparison_rows() -> list[tuple[str, ...]]:
    """Plan every case with every model and format one table row each.

    Returns:
        Rows of strings, the first one the header.
    """
    rows: list[tuple[str, ...]] = [
        ("case", "model", "speed", "W_ssp", "F_peak", "COM z range", "knee flex SSP",
         "ZMP margin", "plan")
    ]
    units = ("", "", "[m/s]", "[J]", "[N]", "[m]", "[deg]", "[mm]", "[ms]")
    rows.append(units)
    for step_length, step_period in CASES:
        gait = GaitParameters(step_length=step_length, step_period=step_period)
        for label, model in MODELS:
            t0 = time.perf_counter()
            walk = plan_walk(gait, model, feasibility=POINT_MASS_ONLY)
            elapsed = 1e3 * (time.perf_counter() - t0)
            stats = analyze_single_supports(walk, gait.mass, gait.gravity)
            steady = (stats.step_index >= 1) & (stats.step_index <= gait.num_steps - 2)
            first = np.flatnonzero(walk.step_index == 2)[0]
            last = np.flatnonzero(walk.step_index == gait.num_steps - 2)[0]
            speed = (walk.com_position[last, 0] - walk.com_position[first, 0]) / (
                walk.time[last] - walk.time[first])
            z = walk.com_position[:, 2]
            zmp = point_mass_zmp(walk.com_position, walk.com_acceleration, gait.gravity)
            margin = support_margin(walk, zmp, gait.foot_length, gait.foot_width).min()
            flex_hi = knee_flexion_deg(float(stats.min_leg_length[steady].min()))
            flex_lo = knee_flexion_deg(float(stats.max_leg_length[steady].max()))
            rows.append((
                f"S={step_length:.2f} T={step_period:.1f}",
                label,
                f"{speed:.4f}",
                f"{stats.work[steady].mean():.4f}",
                f"{stats.peak_force[steady].max():.2f}",
                f"{z.min():.4f}-{z.max():.4f}",
                f"{flex_lo:.1f}-{flex_hi:.1f}",
                f"{1e3 * margin:.1f}",
                f"{elapsed:.0f}",
            ))
    return rows


def main() -> int:
    """Print the comparison table.

    Returns:
        Exit status 0.
    """
    rows = comparison_rows()
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    print("cipm demo: paper walks, 20 steps each, point mass 3.4 kg, 2 ms samples")
    for k, row in enumerate(rows):
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)))
        if k == 1:
            print("  ".join("-" * w for w in widths))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
