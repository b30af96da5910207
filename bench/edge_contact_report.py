"""What PyBullet's box foot does on its toe and heel edges, and what the heel-toe gait needs.

Walks the planner's heel-toe preset (``HEEL_TOE``: 10 degrees, 0.05 s on the ground, 0.1 s
in the air; default heights, 20 steps) through the walk IK and PyBullet, one physics step per
sample, under several simulator and stabiliser variants, and prints per variant:

* the walk: distance error, largest pelvis tilt, final heading, sum of |torque| dt;
* per planned contact state of a foot (FLAT, TOE, HEEL): the mean number of PyBullet contact
  points of that foot, the share of samples in which the foot carries no load at all, the
  mean number of loaded points, the mean load, and the mean |measured - planned| sole pitch.

Variants (docs/design.md section 12):

* ``flat``: the flat-foot gait, the reference;
* ``old rule``: heel-toe with the flat-foot stabiliser (ankle feedback on every stance foot,
  the swing foot held flat);
* ``edge rule``: the contact-aware stabiliser (feedback on FLAT stance feet only, a pitched
  swing foot keeps its orientation), box feet as they are;
* ``edge rule + spin``: the same with ``foot_spinning_friction`` 0.01 m (the heel-toe
  setting, :func:`cipm_sim_bridge.backend.heel_toe_simulation`);
* ``spheres + spin`` / ``cylinders + spin`` (``--shapes``): URDF copies whose foot box is
  lifted 0.5 mm and carried by four corner spheres (r = 3 mm, lowest points on the sole's
  corners) or by two rounded edges (cylinders r = 5 mm along y, their lowest lines on the
  toe and heel edges), so the sole rectangle is the same.

``--push-sweep`` instead walks the flat and the heel-toe gait (heel-toe contact setting) with
a 10 N, 0.1 s forward push on the trunk starting at mid-walk plus -0.3 .. +0.3 s and prints
the largest pelvis tilt of each run, or F for a fall (tilt beyond 15 degrees).

Run from the repository root (about 3 s per walk)::

    python bench/edge_contact_report.py                 # CIPM, both speeds
    python bench/edge_contact_report.py --models lipm,cipm,ipm --shapes
    python bench/edge_contact_report.py --models lipm,cipm,ipm --push-sweep
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace

import numpy as np

from cipm_core.gait import POINT_MASS_ONLY, GaitParameters, model_parameters, plan_walk
from cipm_core.gait.foot_motion import HEEL_TOE
from cipm_core.gait.trajectory import ContactState, WalkTrajectory
from cipm_core.robot import RobotKinematics, load_robot_description
from cipm_core.robot.description import default_urdf_path
from cipm_core.rotations import quaternion_to_matrix, roll_pitch_yaw, yaw_of_quaternion
from cipm_core.wholebody.walk_ik import solve_walk_trajectory_ik
from cipm_sim_bridge.backend import (
    HEEL_TOE_FOOT_SPINNING_FRICTION,
    JointCommand,
    SimulationConfig,
)
from cipm_sim_bridge.pybullet_backend import PyBulletBackend
from cipm_sim_bridge.stabilizer import AnkleStabilizer

SPEEDS = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}
STATES = (ContactState.FLAT, ContactState.TOE, ContactState.HEEL)
SETTLE = 250  # [samples] 0.5 s standing after the walk


@dataclass(frozen=True)
class Variant:
    """A simulator and stabiliser combination to walk."""

    name: str
    heel_toe: bool
    contact_aware: bool
    config: SimulationConfig


def foot_variant(kind: str, directory: str) -> str:
    """A URDF copy with corner spheres or rounded toe/heel edges under each foot."""
    source = str(default_urdf_path())
    tree = ET.parse(source)
    base = os.path.dirname(source)
    for element in tree.getroot().iter():
        name = element.get("filename")
        if name and "://" not in name and not os.path.isabs(name):
            element.set("filename", os.path.join(base, name))
    lift = 0.0005  # [m] the box's underside above the sole plane
    for link in tree.getroot().findall("link"):
        if link.get("name") not in ("l_foot", "r_foot"):
            continue
        collision = link.find("collision")
        assert collision is not None
        box = collision.find("geometry/box")
        origin = collision.find("origin")
        assert box is not None and origin is not None
        sx, sy, sz = (float(v) for v in box.get("size", "").split())
        ox, oy, oz = (float(v) for v in origin.get("xyz", "").split())
        sole = oz - sz / 2
        box.set("size", f"{sx} {sy} {sz - lift}")
        origin.set("xyz", f"{ox} {oy} {oz + lift / 2}")

        def add(
            geometry: ET.Element, xyz: str, rpy: str = "0 0 0", link: ET.Element = link
        ) -> None:
            shape = ET.SubElement(link, "collision")
            ET.SubElement(shape, "origin", {"xyz": xyz, "rpy": rpy})
            ET.SubElement(shape, "geometry").append(geometry)

        if kind == "spheres":
            r = 0.003
            for x in (sx / 2, -sx / 2):
                for y in (sy / 2, -sy / 2):
                    add(ET.Element("sphere", {"radius": str(r)}), f"{ox + x} {oy + y} {sole + r}")
        else:
            r = 0.005
            for x in (sx / 2, -sx / 2):
                add(
                    ET.Element("cylinder", {"radius": str(r), "length": str(sy)}),
                    f"{ox + x} {oy} {sole + r}",
                    f"{math.pi / 2} 0 0",
                )
    path = os.path.join(directory, f"cipm_biped_{kind}.urdf")
    tree.write(path, encoding="unicode", xml_declaration=True)
    return path


def run(
    walk: WalkTrajectory, variant: Variant, kinematics: RobotKinematics
) -> tuple[dict[str, float], dict[ContactState, dict[str, float]]]:
    """Walk ``walk`` under ``variant``; the walk's numbers and the contact numbers per state."""
    plan = solve_walk_trajectory_ik(kinematics, walk)
    n = len(walk)
    contacts = np.stack([walk.left_contact, walk.right_contact], axis=1)
    pitch = np.stack([walk.left_foot_pitch, walk.right_foot_pitch], axis=1)
    rows: dict[ContactState, list[tuple[int, int, float, float]]] = {s: [] for s in STATES}
    torque = 0.0
    tilt = 0.0
    failure = ""
    with PyBulletBackend(variant.config) as backend:
        ankle = AnkleStabilizer(None, backend.joint_names, kinematics)
        observation = backend.reset(plan.positions[0], tuple(plan.pelvis_position[0, :2]))
        for k in range(1, n + SETTLE):
            j = min(k, n - 1)
            velocities = plan.velocities[j] if k < n else np.zeros(12)
            if variant.contact_aware:
                targets = ankle.correct(
                    observation, plan.positions[j], int(walk.support_phase[j]),
                    (int(contacts[j, 0]), int(contacts[j, 1])),
                    (float(pitch[j, 0]), float(pitch[j, 1])),
                )
            else:
                targets = ankle.correct(observation, plan.positions[j], int(walk.support_phase[j]))
            observation = backend.step(JointCommand(targets, velocities))
            torque += float(np.sum(np.abs(observation.joint_torques))) * backend.dt
            orientation = observation.base_orientation_in_world
            roll, body_pitch, _ = roll_pitch_yaw(orientation)
            tilt = max(tilt, abs(roll), abs(body_pitch))
            if tilt > math.radians(15.0):
                failure = f"fell at t = {observation.time:.2f} s"
                break
            if k >= n:
                continue
            points = backend.foot_contact_points()
            for side, orientation in enumerate(
                (observation.left_sole_orientation_in_world,
                 observation.right_sole_orientation_in_world)
            ):
                state = ContactState(int(contacts[k, side]))
                if state not in rows:
                    continue
                forces = points[2 * side + 1]
                r = quaternion_to_matrix(orientation)
                error = abs(math.atan2(r[0, 2], r[2, 2]) - float(pitch[k, side]))
                rows[state].append(
                    (len(forces), int(np.count_nonzero(forces > 0.0)), float(forces.sum()), error)
                )
        yaw = yaw_of_quaternion(observation.base_orientation_in_world)
        planned = float(plan.pelvis_position[-1, 0] - plan.pelvis_position[0, 0])
        walked = float(observation.base_position_in_world[0] - plan.pelvis_position[0, 0])
    summary = {
        "distance_error": (walked - planned) / planned,
        "max_tilt_deg": math.degrees(tilt),
        "final_yaw_deg": math.degrees(yaw),
        "abs_torque_integral": torque,
    }
    stats = {}
    for state, values in rows.items():
        if values:
            a = np.array(values)
            stats[state] = {
                "samples": float(len(a)),
                "points": float(a[:, 0].mean()),
                "unloaded": float(np.mean(a[:, 2] <= 0.0)),
                "loaded_points": float(a[:, 1].mean()),
                "load": float(a[:, 2].mean()),
                "pitch_error_deg": math.degrees(float(a[:, 3].mean())),
            }
    if failure:
        summary["failure"] = failure  # type: ignore[assignment]
    return summary, stats


def push_sweep(models: list[str], speeds: list[str], kinematics: RobotKinematics) -> None:
    """Largest tilt (or F) per push start, flat and heel-toe, every model and speed."""
    from cipm_sim_bridge.backend import ExternalPush, heel_toe_simulation
    from cipm_tools.offline_walk import run_planned_walk

    offsets = (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3)
    print("push start - mid-walk [s]: " + " ".join(f"{o:+.1f}" for o in offsets))
    for speed in speeds:
        step_length, step_period = SPEEDS[speed]
        gait = GaitParameters(step_length=step_length, step_period=step_period, num_steps=20)
        for model in models:
            for feet, rotation in (("flat", None), ("heel-toe", HEEL_TOE)):
                walk = plan_walk(gait, model_parameters(model), foot_rotation=rotation,
                                 feasibility=POINT_MASS_ONLY)
                plan = solve_walk_trajectory_ik(kinematics, walk)
                middle = walk.time[0] + walk.duration / 2
                cells = []
                for offset in offsets:
                    push = ExternalPush(middle + offset, 0.1, force_in_world=(10.0, 0.0, 0.0))
                    config = SimulationConfig(pushes=(push,))
                    if rotation is not None:
                        config = heel_toe_simulation(config)
                    summary = run_planned_walk(
                        walk, config, kinematics=kinematics, joint_plan=plan
                    ).summary
                    tilt = math.degrees(max(summary.max_abs_roll, summary.max_abs_pitch))
                    cells.append("   F" if summary.fell else f"{tilt:4.0f}")
                print(f"{model} {speed} {feet:8s} " + " ".join(cells), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--models", default="cipm", help="comma-separated: lipm,cipm,ipm")
    parser.add_argument("--speeds", default="slow,fast", help="comma-separated: slow,fast")
    parser.add_argument("--shapes", action="store_true", help="also the rounded-foot URDFs")
    parser.add_argument("--push-sweep", action="store_true", help="push timing sweep only")
    args = parser.parse_args()
    kinematics = RobotKinematics(load_robot_description())
    if args.push_sweep:
        push_sweep(args.models.split(","), args.speeds.split(","), kinematics)
        return
    spin = replace(SimulationConfig(), foot_spinning_friction=HEEL_TOE_FOOT_SPINNING_FRICTION)
    with tempfile.TemporaryDirectory(prefix="cipm_feet_") as directory:
        variants = [
            Variant("flat", False, True, SimulationConfig()),
            Variant("old rule", True, False, SimulationConfig()),
            Variant("edge rule", True, True, SimulationConfig()),
            Variant("edge rule + spin", True, True, spin),
        ]
        if args.shapes:
            for kind in ("spheres", "cylinders"):
                urdf = foot_variant(kind, directory)
                shaped = replace(spin, urdf_path=urdf)
                variants.append(Variant(f"{kind} + spin", True, True, shaped))
        for speed in args.speeds.split(","):
            step_length, step_period = SPEEDS[speed]
            gait = GaitParameters(step_length=step_length, step_period=step_period, num_steps=20)
            for model in args.models.split(","):
                parameters = model_parameters(model)
                walks = {
                    False: plan_walk(gait, parameters, feasibility=POINT_MASS_ONLY),
                    True: plan_walk(gait, parameters, foot_rotation=HEEL_TOE,
                                    feasibility=POINT_MASS_ONLY),
                }
                for variant in variants:
                    summary, stats = run(walks[variant.heel_toe], variant, kinematics)
                    print(
                        f"{model} {speed} {variant.name:18s} distance"
                        f" {summary['distance_error']:+.2%} tilt {summary['max_tilt_deg']:.2f} deg"
                        f" yaw {summary['final_yaw_deg']:+.1f} deg |tau|dt"
                        f" {summary['abs_torque_integral']:.1f} N m s"
                        f" {summary.get('failure', '')}"
                    )
                    for state, row in stats.items():
                        print(
                            f"    {state.name:5s} {int(row['samples']):5d} samples: points"
                            f" {row['points']:.2f}, unloaded {row['unloaded']:.0%}, loaded points"
                            f" {row['loaded_points']:.2f}, load {row['load']:.1f} N, |pitch"
                            f" error| {row['pitch_error_deg']:.2f} deg"
                        )


if __name__ == "__main__":
    main()
