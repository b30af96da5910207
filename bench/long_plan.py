"""A very long walk planned chunk by chunk, without keeping its samples: does it end at rest?

Every boundary the planner decides is a sample index, so a walk of any length ends at rest on
its planned last sample with every step. This plans ``--steps`` steps (default 100 000, the
slow paper case S = 0.10 m, T = 0.8 s, dt 2 ms: 22 hours of walking, 4e7 samples) one chunk
at a time, keeping only counts, and prints one JSON line: the samples planned and expected,
the landings, the last sample's time, the COM speed and acceleration there, and the planning
time per step.

Run: .venv/bin/python bench/long_plan.py [--steps N] [--model lipm|cipm|ipm]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from cipm_core.gait import GaitParameters, GaitPlanner
from cipm_core.gait.pattern import walk_samples
from cipm_core.gait.registry import model_parameters


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--model", choices=("lipm", "cipm", "ipm"), default="cipm")
    args = parser.parse_args()
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=args.steps)
    planner = GaitPlanner(gait, model_parameters(args.model), phase_history=0,
                          feasibility=None)
    samples = landings = 0
    last = None
    started = time.perf_counter()
    while not planner.finished:
        last = planner.plan_next_chunk()
        samples += len(last)
        landings += sum(1 for f in last.footsteps if f.index >= 0)
    elapsed = time.perf_counter() - started
    assert last is not None
    print(json.dumps({
        "model": args.model,
        "steps": args.steps,
        "samples": samples,
        "samples_expected": walk_samples(gait),
        "landings": landings,
        "end_time_s": float(last.time[-1]),
        "end_time_expected_s": (walk_samples(gait) - 1) * gait.dt,
        "end_com_speed_mps": float(np.linalg.norm(last.com_velocity[-1])),
        "end_com_acceleration_mps2": float(np.linalg.norm(last.com_acceleration[-1])),
        "ms_per_step": round(1e3 * elapsed / (args.steps + 1), 4),
    }))


if __name__ == "__main__":
    main()
