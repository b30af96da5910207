"""Time the leg IK for one whole walking step (both legs) and the whole-body walk IK.

Prints the median over repeated runs of:
- ``ik_step_ms``: analytic IK of both 5-DOF legs for one step of 320 samples, given the
  pelvis trajectory (the per-step IK cost; goal under 2 ms);
- ``walk_ik_step_ms``: the same step through ``solve_walk_ik``: whole-body COM placement of
  the pelvis (chord-Newton iterations, each a leg IK + FK + COM) plus IK, differentiation
  and limit checks;
- ``fk_step_ms``: FK of all 15 link frames for the step, the baseline both are measured
  against in the same run.
Ends with one JSON line.
"""

from __future__ import annotations

import json
import statistics
import time

import numpy as np

from cipm_core.robot import RobotKinematics, load_robot_description
from cipm_core.wholebody import solve_walk_ik

SAMPLES = 320  # one step of T = 0.64 s at dt = 2 ms
DT = 0.002  # [s]
REPEATS = 200


def one_step() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A right-foot swing over a left stance: COM sways left, moves forward, rises."""
    s = np.linspace(0.0, 1.0, SAMPLES)
    com = np.c_[0.1 * s - 0.05, 0.02 * np.sin(np.pi * s), 0.20 + 0.01 * np.sin(np.pi * s)]
    left = np.c_[np.zeros(SAMPLES), np.full(SAMPLES, 0.03), np.zeros(SAMPLES)]
    right = np.c_[-0.1 + 0.2 * s, np.full(SAMPLES, -0.03), 0.025 * np.sin(np.pi * s) ** 2]
    return com, left, right


def median_ms(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def main() -> None:
    model = RobotKinematics(load_robot_description())
    com, left, right = one_step()
    trajectory = solve_walk_ik(model, com, left, right, DT)
    pelvis, q = trajectory.pelvis_position, trajectory.positions
    fk_ms = median_ms(lambda: model.forward_kinematics(pelvis, q), REPEATS)
    ik_ms = median_ms(lambda: model.solve_ik(pelvis, left, right), REPEATS)
    walk_ms = median_ms(lambda: solve_walk_ik(model, com, left, right, DT), REPEATS // 4)
    print(f"one step: {SAMPLES} samples, both legs, median of {REPEATS} runs")
    print(f"  leg IK (pelvis given)          {ik_ms:8.3f} ms   ({ik_ms / fk_ms:5.2f} x FK)")
    print(f"  walk IK (whole-body COM)       {walk_ms:8.3f} ms   ({walk_ms / fk_ms:5.2f} x FK)")
    print(f"  FK of all link frames          {fk_ms:8.3f} ms")
    print(f"  COM placement iterations       {trajectory.iterations}")
    print(
        json.dumps(
            {
                "ik_step_ms": round(ik_ms, 4),
                "walk_ik_step_ms": round(walk_ms, 4),
                "fk_step_ms": round(fk_ms, 4),
                "samples": SAMPLES,
            }
        )
    )


if __name__ == "__main__":
    main()
