"""Survival boundary of the offline tests' mid-walk push: the largest survived force per walk.

The offline walk tests (test/cipm_tools/test_offline_walk.py, flat feet, and
test_offline_heel_toe.py, heel-toe) push the trunk forward for 0.1 s at the middle of the
20-step walk of each model at both paper speeds and require the walk to survive. A simulated
walk close to its boundary survives or falls on the last bits of the floating-point results,
which differ between x86-64 CPUs; the tests therefore push with a force well below the
smallest boundary measured here (the margin is stated in their docstrings).

For each walk (feet, model, speed) the largest survived force is found by bisection on
``[0, --max-force]`` to ``--resolution`` (survival assumed monotonic in the force; every walk
run is listed with its outcome and the largest pelvis pitch). ``--offsets`` repeats the
search with the push moved by that many seconds (e.g. ``-0.01,0,0.01``), because the boundary
also depends on the phase the push lands in. ``--forces 5,7.5`` checks those forces instead
(one walk each per walk and offset). ``--open-loop`` runs the walks with the stabiliser off
(the test that a push topples the open loop needs a force well above that boundary).

Measured (AMD EPYC, 2 cores): the heel-toe IPM fast walk survives 9.5 N and falls at 10 N
(11 N / 11.5 N with the push 10 ms early); the flat IPM fast walk pushed 10 ms early survives
7 N and falls at 7.5 N, and at 10 N every flat fast walk falls with the push 4 ms late; at
7.5 N every heel-toe walk and every slow flat walk survives with the push 10 ms early or
4 ms late, at 5 N every walk does (on time, and the fast flat walks 10 ms early or 4 ms
late). Without the stabiliser the flat slow CIPM walk survives 9.5 N and falls at 10 N; 15 N
and 20 N topple it with the push 10 ms early, on time and 4 ms late.

Run: .venv/bin/python bench/offline_push_boundary.py [--feet flat,heeltoe]
    [--models lipm,cipm,ipm] [--speeds slow,fast] [--max-force 40] [--resolution 0.5]
    [--offsets 0] [--forces F1,F2] [--open-loop] [--min-force 0] [--workers 2]
(one walk is 10-20 s of CPU; the full grid is about 80 walks). Ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from functools import cache

from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    IpmParameters,
    LipmParameters,
    WalkTrajectory,
    plan_walk,
)
from cipm_core.gait.foot_motion import HEEL_TOE
from cipm_core.robot import load_robot_description
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.wholebody.walk_ik import WalkJointPlan, solve_walk_trajectory_ik
from cipm_sim_bridge.backend import ExternalPush, SimulationConfig, heel_toe_simulation
from cipm_sim_bridge.stabilizer import StabilizerConfig
from cipm_tools.offline_walk import run_planned_walk

MODELS = {"lipm": LipmParameters, "cipm": CipmParameters, "ipm": IpmParameters}
SPEEDS = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}  # the paper's (S [m], T [s])
STEPS = 20
PUSH_DURATION = 0.1  # [s]
OPEN_LOOP = StabilizerConfig(enabled=False)
STABILISED = StabilizerConfig()


@cache
def kinematics() -> RobotKinematics:
    return RobotKinematics(load_robot_description())


@cache
def planned(feet: str, model: str, speed: str) -> tuple[WalkTrajectory, WalkJointPlan]:
    """The tests' walk: 20 steps at the paper speed, default heights, and its IK."""
    step_length, step_period = SPEEDS[speed]
    gait = GaitParameters(step_length=step_length, step_period=step_period, num_steps=STEPS)
    rotation = HEEL_TOE if feet == "heeltoe" else None
    plan = plan_walk(gait, MODELS[model](), foot_rotation=rotation, feasibility=POINT_MASS_ONLY)
    return plan, solve_walk_trajectory_ik(kinematics(), plan)


def survives(feet: str, model: str, speed: str, force: float, offset: float,
             open_loop: bool = False) -> tuple[bool, str, float]:
    """Walk once with a forward push of ``force`` N at mid-walk + ``offset`` s.

    Returns:
        Whether it survived, why not, and the largest pelvis pitch [deg].
    """
    plan, joint_plan = planned(feet, model, speed)
    start = plan.time[0] + plan.duration / 2 + offset
    push = ExternalPush(start_time=start, duration=PUSH_DURATION,
                        force_in_world=(force, 0.0, 0.0))
    config = SimulationConfig(pushes=(push,))
    if feet == "heeltoe":
        config = heel_toe_simulation(config)
    summary = run_planned_walk(plan, config, kinematics=kinematics(), joint_plan=joint_plan,
                               stabilizer=OPEN_LOOP if open_loop else STABILISED).summary
    return summary.succeeded, summary.failure, math.degrees(summary.max_abs_pitch)


def boundary(task: tuple[str, str, str, float, float, float, float, bool]) -> dict:
    """Bisection of the largest survived force of one walk and push offset."""
    feet, model, speed, offset, min_force, max_force, resolution, open_loop = task
    tried: list[tuple[float, bool, str, float]] = []

    def trial(force: float) -> bool:
        ok, why, pitch = survives(feet, model, speed, force, offset, open_loop)
        tried.append((force, ok, why, round(pitch, 2)))
        return ok

    low, high = min_force, max_force
    if trial(high):
        low = high
    else:
        while high - low > resolution + 1e-9:
            middle = resolution * round(0.5 * (low + high) / resolution)
            if middle <= low or middle >= high:
                break
            if trial(middle):
                low = middle
            else:
                high = middle
    return {"feet": feet, "model": model, "speed": speed, "offset_s": offset,
            "stabiliser": not open_loop,
            "max_survived_n": low, "first_fall_n": high if high > low else None,
            "tried": tried}


def check(task: tuple[str, str, str, float, float, bool]) -> dict:
    """One walk with one force and push offset: survived, why not, largest pitch."""
    feet, model, speed, offset, force, open_loop = task
    ok, why, pitch = survives(feet, model, speed, force, offset, open_loop)
    return {"feet": feet, "model": model, "speed": speed, "offset_s": offset,
            "stabiliser": not open_loop, "force_n": force,
            "survived": ok, "failure": why, "max_pitch_deg": round(pitch, 2)}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--feet", default="flat,heeltoe")
    parser.add_argument("--models", default="lipm,cipm,ipm")
    parser.add_argument("--speeds", default="slow,fast")
    parser.add_argument("--min-force", type=float, default=0.0,
                        help="lower end of the search, assumed survived [N]")
    parser.add_argument("--max-force", type=float, default=40.0)
    parser.add_argument("--open-loop", action="store_true", help="the stabiliser off")
    parser.add_argument("--resolution", type=float, default=0.5)
    parser.add_argument("--offsets", default="0")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--forces", default="",
                        help="check these forces [N] (comma-separated) instead of searching")
    args = parser.parse_args(argv)
    if args.forces:
        checks = [(feet, model, speed, float(offset), float(force), args.open_loop)
                  for feet in args.feet.split(",") for speed in args.speeds.split(",")
                  for model in args.models.split(",") for offset in args.offsets.split(",")
                  for force in args.forces.split(",")]
        with ProcessPoolExecutor(max(args.workers, 1)) as pool:
            outcomes = list(pool.map(check, checks))
        for r in outcomes:
            print(f"{r['feet']:8s} {r['model']:5s} {r['speed']:5s} offset {r['offset_s']:+.3f} s"
                  f" {r['force_n']:5.1f} N: {'survives' if r['survived'] else 'falls'},"
                  f" max pitch {r['max_pitch_deg']:.2f} deg {r['failure']}", file=sys.stderr)
        print(json.dumps(outcomes))
        return 0
    tasks = [(feet, model, speed, float(offset), args.min_force, args.max_force,
              args.resolution, args.open_loop)
             for feet in args.feet.split(",") for speed in args.speeds.split(",")
             for model in args.models.split(",") for offset in args.offsets.split(",")]
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(boundary, tasks))
    else:
        results = [boundary(task) for task in tasks]
    for r in results:
        print(f"{r['feet']:8s} {r['model']:5s} {r['speed']:5s} offset {r['offset_s']:+.3f} s:"
              f" survives {r['max_survived_n']:5.1f} N, falls at {r['first_fall_n']} N",
              file=sys.stderr)
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
