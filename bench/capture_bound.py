"""The point-mass bound on a sideways push towards the stance foot, per model.

For the push grid's slow walk (S = 0.10 m, T = 0.8 s, fairness heights) and a 0.1 s push
starting 20 ms into single support ("early", :func:`cipm_tools.push_recovery.push_start`),
prints the planned COM relative to the stance sole at the push's end, and the capture point
``y + v / w`` (w = sqrt(g / z)) after an impulse of ``F x 0.1 s`` towards the stance side,
against the sole's outer edge. A capture point beyond the edge needs a foothold on the outer
side of the stance foot, which only a crossing step could give (the walk forbids it); inside
it, the stance ankle alone must hold the ZMP there. docs/design.md section 13.

Usage: .venv/bin/python bench/capture_bound.py [--forces 2.5,5,10]
"""

from __future__ import annotations

import argparse
import math
import sys

from cipm_core.fairness import fair_heights
from cipm_core.gait import POINT_MASS_ONLY
from cipm_core.gait.parameters import GaitParameters
from cipm_core.gait.pattern import plan_walk
from cipm_tools.push_recovery import PUSH_DURATION, push_start


def main(argv: list[str] | None = None) -> int:
    """Print the bound per model and force."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--forces", default="2.5,5,10", help="push forces [N]")
    args = parser.parse_args(argv)
    forces = [float(f) for f in args.forces.split(",") if f]
    gait = GaitParameters(num_steps=6)
    heights = fair_heights(gait, models=("lipm", "cipm", "ipm"))
    edge = 0.5 * gait.foot_width
    for name in ("lipm", "cipm", "ipm"):
        walk = plan_walk(gait, heights.parameters(name), feasibility=POINT_MASS_ONLY)
        k = int(round((push_start(gait, "early") + PUSH_DURATION) / gait.dt))
        y = float(walk.com_position[k, 1] - walk.left_foot_position[k, 1])
        vy = float(walk.com_velocity[k, 1])
        w = math.sqrt(gait.gravity / float(walk.com_position[k, 2]))
        cells = []
        for force in forces:
            xi = y + (vy + force * PUSH_DURATION / gait.mass) / w
            cells.append(f"{force:g} N: {1e3 * xi:5.1f} mm ({100 * xi / edge:3.0f} %)")
        print(f"{name}: COM {1e3 * y:+.1f} mm, {vy:+.3f} m/s; capture point from the sole "
              f"centre (outer edge {1e3 * edge:.0f} mm): " + ", ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
