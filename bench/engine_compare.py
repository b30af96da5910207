"""PyBullet against MuJoCo: the time per physics step and the paper's walks on both engines.

Measures what docs/engines.md reports. (1) The time per physics step of the standing robot,
observation included, best of ``--repeats`` x 1000 steps per engine, the engines alternating,
and MuJoCo's bare ``mj_step`` for comparison. (2) The paper's 20-step walks through the
offline pipeline (``run_walk(..., engine=...)``, default settings, stabiliser on) for every
model, speed and foot gait on both engines: success, distance error, largest trunk tilt and
the integral of |torque|. (3) With ``--variants``, the 6-step slow CIPM walk under changed
settings (1 ms step, 10 solver iterations, friction 0.5, a third of the effort limits, the
trunk COM 4 cm forward, a forward 5 N and a lateral 7.5 N push) on both engines.

Measured (2-core VM, other jobs running): 0.30 ms (PyBullet) and 0.22 ms (MuJoCo) per step,
``mj_step`` 0.02 ms; all 12 walks succeed on both engines within 0.5 % of their distance, the
integral of |torque| differing by 0.2-2.5 %; the variants succeed on both engines except the
7.5 N lateral push, which topples both (roll past 15 degrees at 2.280 s and 2.284 s).

Run: .venv/bin/python bench/engine_compare.py [--repeats 6] [--no-walks] [--variants]
(the 24 walks take about 2 minutes of one core). Ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import mujoco
import numpy as np

from cipm_core.gait import CipmParameters, GaitParameters, IpmParameters, LipmParameters
from cipm_core.gait.foot_motion import HEEL_TOE
from cipm_core.robot import JOINT_NAMES
from cipm_sim_bridge.backend import ENGINES, ExternalPush, JointCommand, SimulationConfig
from cipm_sim_bridge.engines import make_backend
from cipm_sim_bridge.mujoco_backend import MujocoBackend
from cipm_tools.offline_walk import run_walk

MODELS = {"lipm": LipmParameters, "cipm": CipmParameters, "ipm": IpmParameters}
SPEEDS = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}  # the paper's (S [m], T [s])


def crouch(knee: float = 0.8) -> np.ndarray:
    """Joint angles of a symmetric crouch with flat feet under an upright pelvis [rad]."""
    q = np.zeros(len(JOINT_NAMES))
    for side in ("l", "r"):
        q[JOINT_NAMES.index(f"{side}_hip_pitch")] = -knee / 2
        q[JOINT_NAMES.index(f"{side}_knee")] = knee
        q[JOINT_NAMES.index(f"{side}_ankle_pitch")] = -knee / 2
    return q


def step_times(repeats: int) -> dict[str, float]:
    """Best time per physics step of the standing robot per engine [s]."""
    q = crouch()
    command = JointCommand(q)
    sims = {engine: make_backend(SimulationConfig(), engine) for engine in ENGINES}
    best = {engine: math.inf for engine in ENGINES}
    try:
        for sim in sims.values():
            sim.reset(q)
        for _ in range(repeats):
            for engine, sim in sims.items():
                start = time.perf_counter()
                for _ in range(1000):
                    sim.step(command)
                best[engine] = min(best[engine], (time.perf_counter() - start) / 1000)
        mujoco_sim = sims["mujoco"]
        assert isinstance(mujoco_sim, MujocoBackend)
        start = time.perf_counter()
        for _ in range(5000):
            mujoco.mj_step(mujoco_sim.model, mujoco_sim.data)
        best["mj_step"] = (time.perf_counter() - start) / 5000
    finally:
        for sim in sims.values():
            sim.close()
    return best


def walk_row(model: str, gait: GaitParameters, config: SimulationConfig | None,
             feet: str, engine: str) -> dict[str, object]:
    """One offline walk's outcome."""
    start = time.perf_counter()
    result = run_walk(
        MODELS[model](), gait, config, engine=engine,
        foot_rotation=HEEL_TOE if feet == "heeltoe" else None,
    )
    summary = result.summary
    return {
        "succeeded": summary.succeeded,
        "failure": summary.failure,
        "distance_error": summary.distance_error_ratio,
        "max_tilt_deg": math.degrees(max(summary.max_abs_roll, summary.max_abs_pitch)),
        "abs_torque_integral": summary.abs_torque_integral,
        "wall_s": time.perf_counter() - start,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=6, help="1000-step runs per engine")
    parser.add_argument("--no-walks", action="store_true", help="only the step times")
    parser.add_argument("--variants", action="store_true", help="also the 6-step variants")
    args = parser.parse_args()
    record: dict[str, object] = {"step_time_s": step_times(args.repeats)}
    print(record["step_time_s"], flush=True)
    walks = []
    if not args.no_walks:
        for model in MODELS:
            for speed, (length, period) in SPEEDS.items():
                for feet in ("flat", "heeltoe"):
                    gait = GaitParameters(step_length=length, step_period=period, num_steps=20)
                    row = {"model": model, "speed": speed, "feet": feet}
                    for engine in ENGINES:
                        row[engine] = walk_row(model, gait, None, feet, engine)
                    print(json.dumps(row), flush=True)
                    walks.append(row)
    record["walks"] = walks
    variants = []
    if args.variants:
        slow = GaitParameters(step_length=0.10, step_period=0.8, num_steps=6)
        cases = {
            "dt 1 ms": (SimulationConfig(dt=0.001), GaitParameters(
                step_length=0.10, step_period=0.8, num_steps=6, dt=0.001)),
            "10 solver iterations": (SimulationConfig(solver_iterations=10), slow),
            "friction 0.5": (SimulationConfig(lateral_friction=0.5), slow),
            "a third of the effort limits": (SimulationConfig(effort_scale=1 / 3), slow),
            "trunk COM 4 cm forward": (SimulationConfig(trunk_com_offset=(0.04, 0.0, 0.0)), slow),
            "5 N forward push at 2 s": (SimulationConfig(pushes=(ExternalPush(
                start_time=2.0, duration=0.1, force_in_world=(5.0, 0.0, 0.0)),)), slow),
            "7.5 N lateral push at 2 s": (SimulationConfig(pushes=(ExternalPush(
                start_time=2.0, duration=0.1, force_in_world=(0.0, 7.5, 0.0)),)), slow),
        }
        for name, (config, gait) in cases.items():
            row = {"variant": name}
            for engine in ENGINES:
                row[engine] = walk_row("cipm", gait, config, "flat", engine)
            print(json.dumps(row), flush=True)
            variants.append(row)
    record["variants"] = variants
    print(json.dumps(record))


if __name__ == "__main__":
    main()
