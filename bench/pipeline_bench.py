"""Real-time factor of the four-node pipeline against bare stepping, on PyBullet and MuJoCo.

Runs, in one process and one after the other (never concurrently, so they do not share the
two cores):

1. the four-node walk (``sim_bridge_node``, ``planner_node``, ``ik_node``,
   ``energy_monitor_node``) as separate processes through the runner's Python API
   (:func:`cipm_tools.runner.walk_specs` + :func:`cipm_tools.runner.run_walk`), in
   lockstep, in its own ROS_DOMAIN_ID (flock-claimed like the ROS tests) with
   ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; an in-process :class:`cipm_tools.clock.ClockFollower`
   (reliable, depth 1000) records the wall time of every /clock advance;
2. bare PyBullet stepping of the same robot: the same URDF, dt and solver iterations (read
   from config/sim_bridge.yaml), the 12 joints under POSITION_CONTROL towards a standing
   posture, the robot standing on the ground plane, as many steps as the pipeline took; per
   step only ``setJointMotorControlArray`` and ``stepSimulation``.

Real-time factor = simulated seconds per wall second. The pipeline's figure (``pipeline_rtf``)
is measured over its stepping phase: sim time advanced divided by the wall time between the
/clock message that marks the robot's creation (the first reading above the bridge's
``startup_time``) and the last /clock advance. ``pipeline_whole_run_rtf`` divides the same sim time
by the wall time of the whole run_walk call (process start-up, DDS discovery, the bridge's
start-up wait, the idle wait that ends the walk, shutdown).

The same two measurements are made on MuJoCo (``--engines``, both by default): the walk with
the bridge's ``engine:=mujoco``, and bare ``mujoco.mj_step`` of the bridge's MuJoCo model with
the servo law in numpy (:func:`bare_mujoco`).

Ends with ONE JSON line with the keys ``pipeline_rtf``, ``bare_rtf``, ``ratio``
(pipeline / bare) of PyBullet, ``mujoco_pipeline_rtf``, ``mujoco_bare_rtf``, ``mujoco_ratio``
of MuJoCo, and extras. Goal: ``pipeline_rtf`` >= 4 on 2 cores and ``ratio`` >= 0.35
(0.5 the aim), median of three runs.

Usage: ``.venv/bin/python bench/pipeline_bench.py [--model cipm] [--speed slow] [--steps 20]
[--engines pybullet mujoco]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pybullet
import yaml

from cipm_core.gait.registry import MODEL_NAMES
from cipm_core.robot.description import JOINT_NAMES, default_urdf_path
from cipm_msgs_py import names
from cipm_sim_bridge.backend import SimulationConfig
from cipm_sim_bridge.mujoco_backend import MujocoBackend
from cipm_sim_bridge.sim_bridge_node import BridgeSettings
from cipm_tools.clock import ClockFollower
from cipm_tools.runner import claim_domain_id, ros_environment, run_walk, walk_specs

REPO = Path(__file__).resolve().parents[1]
CONFIG_DIR = REPO / "config"


def stepping_phase(
    samples: list[tuple[float, float]], startup_time: float
) -> tuple[float, float, float]:
    """The stepping phase of a /clock record: (sim start [s], sim end [s], wall duration [s]).

    Before the robot exists the bridge's clock reads 0, then ``startup_time``; the first
    reading above that is the robot's creation (published when it is created, at the time
    of the first command), and the stepping phase runs from there to the last advance. Stalls
    in between (the bridge waiting for commands or for the energy monitor) are included.
    """
    later = [(t, wall) for t, wall in samples if t > startup_time + 1e-9]
    if len(later) < 2:
        raise RuntimeError(f"only {len(later)} /clock advances after the start-up recorded")
    (t0, wall0), (t1, wall1) = later[0], later[-1]
    return t0, t1, wall1 - wall0


class ChildCpu:
    """Samples the CPU seconds (user + system) of this process's child processes by name."""

    def __init__(self) -> None:
        self.cpu: dict[str, float] = {}
        self._tick = os.sysconf("SC_CLK_TCK")
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _sample(self) -> None:
        me = os.getpid()
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
                cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2 :].split()
            if int(fields[1]) != me or not cmdline[0]:
                continue  # not a child, or a zombie (its figures were sampled before)
            name = next(
                (Path(a.decode()).name for a in cmdline if a.decode().endswith("_node")),
                " ".join(a.decode() for a in cmdline)[:80],
            )
            self.cpu[name] = (int(fields[11]) + int(fields[12])) / self._tick

    def _run(self) -> None:
        while not self._stop.wait(0.2):
            self._sample()

    def close(self) -> None:
        """Stop sampling."""
        self._stop.set()
        self._thread.join()


NODE_MODULES = {
    names.SIM_BRIDGE_NODE: "cipm_sim_bridge.sim_bridge_node",
    names.ENERGY_MONITOR_NODE: "cipm_sim_bridge.energy_monitor_node",
    names.PLANNER_NODE: "cipm_planner.planner_node",
    names.IK_NODE: "cipm_planner.ik_node",
}


def print_profile(path: Path, name: str, lines: int = 30) -> None:
    """The functions of one node's cProfile dump with the most own time."""
    import pstats

    print(f"----- cProfile of {name} (sorted by own time)")
    stats = pstats.Stats(str(path))
    stats.sort_stats("tottime").print_stats(lines)


def run_pipeline(
    model: str,
    speed: str,
    steps: int,
    profile: tuple[str, ...] = (),
    extra: dict[str, dict[str, str]] | None = None,
) -> dict[str, Any]:
    """One lockstep walk through the four node processes.

    Args:
        model: Pendulum model.
        speed: Gait preset.
        steps: Steps of the walk.
        profile: Nodes run under cProfile.
        extra: More ``-p`` parameters per node (on top of the YAML files).
    """
    domain, lock = claim_domain_id()
    env = ros_environment(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION"):
        os.environ[key] = env[key]
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    try:
        with tempfile.TemporaryDirectory(prefix="cipm_pipeline_bench_") as tmp:
            out = Path(tmp)
            specs = walk_specs(
                model, speed, CONFIG_DIR, steps=steps, summary_path=out / "energy_summary.json",
                extra_parameters=extra,
            )
            profiles = {name: out / f"{name}.prof" for name in profile}
            specs = [
                replace(
                    spec,
                    command=(
                        sys.executable, "-m", "cProfile", "-o", str(profiles[spec.name]),
                        "-m", NODE_MODULES[spec.name],
                    ),
                )
                if spec.name in profiles
                else spec
                for spec in specs
            ]
            # Reliable and deep: a missed /clock message would look like an irregular advance.
            recorder = ClockFollower(
                env, "pipeline_bench_clock", reliable=True, depth=1000, record=True
            ).start()
            cpu = ChildCpu()
            try:
                result = run_walk(specs, env, log_dir=out / "logs", idle=2.0, timeout=900.0)
            finally:
                cpu.close()
                recorder.close()
            summary_file = out / "energy_summary.json"
            summary = json.loads(summary_file.read_text()) if summary_file.exists() else {}
            if not result.ok:
                for log in sorted((out / "logs").glob("*.log")):
                    print(f"----- {log.name}\n{log.read_text()[-3000:]}")
                raise RuntimeError(f"pipeline walk failed: {result.reason}")
            samples = list(recorder.advances)
            for name, path in profiles.items():
                print_profile(path, name)
    finally:
        lock.close()
    return {
        "result": result, "samples": samples, "summary": summary, "domain": domain,
        "cpu": cpu.cpu,
    }


def bare_pybullet(steps: int, dt: float, solver_iterations: int, gravity: float) -> float:
    """Wall seconds of ``steps`` bare PyBullet steps of the robot standing under servo control.

    Same URDF (inertia from the file), dt and solver iterations as the bridge; the 12 joints
    under POSITION_CONTROL with the URDF effort limits, the bridge's default gains, towards a
    slightly crouched standing posture; per step only the motor command and stepSimulation.
    """
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        pybullet.setGravity(0.0, 0.0, -gravity, physicsClientId=cid)
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=dt,
            numSolverIterations=solver_iterations,
            numSubSteps=0,
            deterministicOverlappingPairs=1,
            physicsClientId=cid,
        )
        plane = pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=cid)
        pybullet.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=plane, physicsClientId=cid)
        robot = pybullet.loadURDF(
            str(default_urdf_path()),
            basePosition=[0.0, 0.0, 1.0],
            flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=cid,
        )
        index_of: dict[str, int] = {}
        efforts: dict[str, float] = {}
        sole_links = []
        for j in range(pybullet.getNumJoints(robot, physicsClientId=cid)):
            info = pybullet.getJointInfo(robot, j, physicsClientId=cid)
            index_of[info[1].decode()] = j
            efforts[info[1].decode()] = float(info[10])
            if info[12].decode() in ("l_sole", "r_sole"):
                sole_links.append(j)
        joints = [index_of[name] for name in JOINT_NAMES]
        # Knees bent by 0.4 rad, hip and ankle pitch sharing it: soles flat under the pelvis.
        posture = {"knee": 0.4, "hip_pitch": -0.2, "ankle_pitch": -0.2}
        targets = [
            next((v for k, v in posture.items() if name.endswith(k)), 0.0) for name in JOINT_NAMES
        ]
        for j, q in zip(joints, targets, strict=True):
            pybullet.resetJointState(robot, j, q, 0.0, physicsClientId=cid)
        soles = pybullet.getLinkStates(
            robot, sole_links, computeForwardKinematics=1, physicsClientId=cid
        )
        lowest = min(state[4][2] for state in soles)
        position, orientation = pybullet.getBasePositionAndOrientation(robot, physicsClientId=cid)
        pybullet.resetBasePositionAndOrientation(
            robot, [position[0], position[1], position[2] - lowest], orientation,
            physicsClientId=cid,
        )
        forces = [efforts[name] for name in JOINT_NAMES]
        zeros = [0.0] * len(joints)
        gains = [0.1] * len(joints)
        velocity_gains = [1.0] * len(joints)
        start = time.perf_counter()
        for _ in range(steps):
            pybullet.setJointMotorControlArray(
                robot,
                joints,
                pybullet.POSITION_CONTROL,
                targetPositions=targets,
                targetVelocities=zeros,
                forces=forces,
                positionGains=gains,
                velocityGains=velocity_gains,
                physicsClientId=cid,
            )
            pybullet.stepSimulation(physicsClientId=cid)
        return time.perf_counter() - start
    finally:
        pybullet.disconnect(physicsClientId=cid)


def bare_mujoco(steps: int, dt: float, solver_iterations: int, gravity: float) -> float:
    """Wall seconds of ``steps`` bare MuJoCo steps of the robot standing under servo control.

    The bridge's MuJoCo model (:class:`~cipm_sim_bridge.mujoco_backend.MujocoBackend`: the same
    URDF, free joint, floor, contact and solver settings, dt, solver iterations), stood up by
    its ``reset`` in a crouch; per step only the servo law in numpy (the backend's velocity
    gain and effort limits, PyBullet's position gain 0.1) written to ``qfrc_applied`` and
    ``mujoco.mj_step``: no observation, no re-step at a torque limit.
    """
    config = SimulationConfig(dt=dt, solver_iterations=solver_iterations, gravity=gravity,
                              engine="mujoco")
    backend = MujocoBackend(config)
    try:
        posture = {"knee": 0.4, "hip_pitch": -0.2, "ankle_pitch": -0.2}
        targets = np.array([
            next((v for k, v in posture.items() if name.endswith(k)), 0.0) for name in JOINT_NAMES
        ])
        backend.reset(targets)
        model, data = backend.model, backend.data
        qpos = np.array([model.joint(name).qposadr[0] for name in JOINT_NAMES])
        dof = np.array([model.joint(name).dofadr[0] for name in JOINT_NAMES])
        gain, limits = backend.servo_velocity_gain, np.asarray(backend.effort_limits)
        start = time.perf_counter()
        for _ in range(steps):
            velocity_target = 0.1 * (targets - data.qpos[qpos]) / dt
            data.qfrc_applied[dof] = np.clip(gain * (velocity_target - data.qvel[dof]),
                                             -limits, limits)
            mujoco.mj_step(model, data)
        return time.perf_counter() - start
    finally:
        backend.close()


def measure(
    engine: str,
    args: argparse.Namespace,
    extra: dict[str, dict[str, str]],
    dt: float,
    solver_iterations: int,
    gravity: float,
    startup_time: float,
) -> dict[str, Any]:
    """The pipeline walk and the bare stepping on one engine: their figures."""
    print(
        f"pipeline on {engine}: {args.steps}-step {args.model} walk, preset {args.speed},"
        f" lockstep, dt {dt} s, {solver_iterations} solver iterations, 4 node processes ..."
    )
    parameters = {node: dict(values) for node, values in extra.items()}
    parameters.setdefault(names.SIM_BRIDGE_NODE, {})["engine"] = engine
    run = run_pipeline(args.model, args.speed, args.steps, tuple(args.profile), parameters)
    result = run["result"]
    sim_start, sim_end, stepping_wall = stepping_phase(run["samples"], startup_time)
    sim_seconds = sim_end - sim_start
    physics_steps = int(round(sim_seconds / dt))
    pipeline_rtf = sim_seconds / stepping_wall
    whole_rtf = sim_seconds / result.wall_time
    summary = run["summary"]
    energy_samples = int(summary.get("samples", result.energy_samples))
    abs_torque = summary.get("total", {}).get("abs_torque_integral")
    print(
        f"  stepping phase (first /clock reading after start-up, sim {sim_start:.3f} s -> last"
        f" advance {sim_end:.3f} s): {sim_seconds:.3f} sim s ({physics_steps} physics steps) in"
        f" {stepping_wall:.3f} wall s = {pipeline_rtf:.3f} x real time"
    )
    print(
        f"  whole run incl. start-up, idle wait and shutdown: {result.wall_time:.3f} wall s ="
        f" {whole_rtf:.3f} x real time"
    )
    print(
        f"  energy monitor: {energy_samples} joint-state samples, gaps {summary.get('gaps')},"
        f" duplicates {summary.get('duplicates')}, out of order {summary.get('out_of_order')},"
        f" time integral of |torque| {abs_torque} N·m·s"
    )

    cpu = {name: round(seconds, 2) for name, seconds in sorted(run["cpu"].items())}
    print(f"  CPU seconds per node process over the whole run (last 0.2 s sample): {cpu}")
    print(f"bare {engine}: {physics_steps} steps of the same robot, servo control ...")
    bare = bare_pybullet if engine == "pybullet" else bare_mujoco
    bare_wall = bare(physics_steps, dt, solver_iterations, gravity)
    bare_rtf = physics_steps * dt / bare_wall
    print(
        f"  {bare_wall:.3f} wall s = {bare_rtf:.3f} x real time"
        f" ({physics_steps / bare_wall:.0f} steps/s)"
    )
    ratio = pipeline_rtf / bare_rtf
    print(f"pipeline / bare = {ratio:.3f} (goal: pipeline >= 4x real time, ratio >= 0.35)")
    return {
        "pipeline_rtf": round(pipeline_rtf, 4),
        "bare_rtf": round(bare_rtf, 4),
        "ratio": round(ratio, 4),
        "pipeline_rtf_measured_over": "stepping: first /clock after start-up to last advance",
        "pipeline_whole_run_rtf": round(whole_rtf, 4),
        "pipeline_steps_per_s": round(physics_steps / stepping_wall, 1),
        "bare_steps_per_s": round(physics_steps / bare_wall, 1),
        "sim_seconds": round(sim_seconds, 6),
        "physics_steps": physics_steps,
        "energy_samples": energy_samples,
        "energy_gaps": summary.get("gaps"),
        "abs_torque_integral": abs_torque,
        "stepping_wall_s": round(stepping_wall, 3),
        "whole_run_wall_s": round(result.wall_time, 3),
        "node_cpu_s": cpu,
    }


def main() -> None:
    """Run both, print the figures and the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="cipm", choices=MODEL_NAMES)
    parser.add_argument("--speed", default="slow", choices=("slow", "fast"))
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument(
        "--profile", action="append", default=[], choices=sorted(NODE_MODULES),
        help="run this node under cProfile and print its hottest functions (slows it down:"
        " the figures of such a run are not the benchmark)",
    )
    parser.add_argument(
        "-p", "--param", action="append", default=[], metavar="NODE:NAME:=VALUE",
        help="extra node parameter on top of config/*.yaml, e.g."
        " sim_bridge_node:state_publish_every:=10 (the figures then measure that variant)",
    )
    parser.add_argument(
        "--engines", nargs="+", default=["pybullet", "mujoco"], choices=("pybullet", "mujoco"),
        help="physics engines to measure (the keys of the other engines are prefixed with its"
        " name: mujoco_pipeline_rtf, mujoco_bare_rtf, mujoco_ratio)",
    )
    args = parser.parse_args()
    extra: dict[str, dict[str, str]] = {}
    for item in args.param:
        node, _, rest = item.partition(":")
        key, sep, value = rest.partition(":=")
        if node not in NODE_MODULES or not key or not sep:
            parser.error(f"-p {item!r}: expected NODE:NAME:=VALUE, NODE in {sorted(NODE_MODULES)}")
        extra.setdefault(node, {})[key] = value

    sim_yaml = yaml.safe_load((CONFIG_DIR / "sim_bridge.yaml").read_text())
    sim = sim_yaml["sim_bridge_node"]["ros__parameters"]
    dt = float(sim.get("dt", 0.002))
    solver_iterations = int(sim.get("solver_iterations", 50))
    gravity = float(sim.get("gravity", 9.81))
    startup_time = float(sim.get("startup_time", BridgeSettings().startup_time))

    record: dict[str, Any] = {}
    for engine in args.engines:
        figures = measure(engine, args, extra, dt, solver_iterations, gravity, startup_time)
        if not math.isfinite(figures["pipeline_rtf"]):
            raise RuntimeError(f"no stepping phase measured ({engine})")
        prefix = "" if engine == "pybullet" else f"{engine}_"
        record.update({f"{prefix}{key}": value for key, value in figures.items()})
    record.update({
        "model": args.model, "speed": args.speed, "steps": args.steps,
        "extra_parameters": extra, "engines": args.engines,
        "load_average_1min": round(os.getloadavg()[0], 2),
    })
    print(json.dumps(record))


if __name__ == "__main__":
    main()
