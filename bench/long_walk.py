"""A long walk through the four nodes with a scripted /cmd_vel, and each node's memory.

Runs the fast preset (T = 0.6 s) for ``--steps`` steps per model through the four-node
pipeline (lockstep, the closed loop on unless ``--open-loop``), publishing a /cmd_vel script
on sim time (seconds after the walk starts): forward 0.125 m/s, 0.2 m/s, side steps to the
left and to the right at 0.125 m/s (0.0045 m/s: 2.7 mm per step, within the 2.9 mm the
fast walk's double support allows), 0.125 m/s, a backward
request (refused: backward walking is not implemented), 0.15 m/s to the end. Reports per model
whether the walk reached its planned end without falling, the commands the planner accepted
and refused (its log, kept in ``--log-dir``), the pelvis's lateral travel while side-stepping,
and the resident memory (VmRSS) of every node 2 s, 30 s and 60 s into the walk and at its end.
Ends with one JSON line.

Usage: .venv/bin/python bench/long_walk.py [--steps 200] [--models lipm,cipm,ipm]
    [--open-loop] [--domain-id N]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from cipm_msgs_py import names
from cipm_msgs_py.qos import qos_for
from cipm_tools.clock import ClockFollower
from cipm_tools.runner import (
    ProcessGroup,
    WalkWatch,
    claim_domain_id,
    find_config_dir,
    ros_environment,
    walk_specs,
)

# (seconds after the walk starts, linear.x [m/s], linear.y [m/s])
SCRIPT = (
    (2.0, 0.125, 0.0),
    (20.0, 0.2, 0.0),
    (40.0, 0.125, 0.0045),  # side steps at 0.125 m/s: at 0.2 m/s the robot check refuses them
    (55.0, 0.125, -0.0045),  # (the swing knee would straighten beyond the 15 deg margin)
    (70.0, 0.125, 0.0),
    (80.0, -0.1, 0.0),
    (85.0, 0.15, 0.0),
)


def rss_mb(pid: int) -> float:
    """Resident memory of a process [MB] (VmRSS), NaN if it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


def run_model(model: str, steps: int, feedback: bool, env: dict[str, str],
              out: Path) -> dict[str, Any]:
    """One long walk; its record."""
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry

    extra: dict[str, dict[str, Any]] = {names.PLANNER_NODE: {"feedback.enabled": feedback}}
    specs = walk_specs(model, "fast", find_config_dir(None), steps=steps,
                       extra_parameters=extra)
    group = ProcessGroup(env, out / "logs")
    clock = ClockFollower(env, "long_walk")
    walk = WalkWatch(clock.node)
    cmd = clock.node.create_publisher(Twist, names.CMD_VEL_TOPIC, qos_for(names.CMD_VEL_TOPIC))
    lateral: list[tuple[float, float]] = []
    clock.node.create_subscription(
        Odometry, names.ODOM_TOPIC,
        lambda m: lateral.append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                                  m.pose.pose.position.y)),
        qos_for(names.ODOM_TOPIC))
    rss: dict[str, dict[str, float]] = {}
    wall = time.monotonic()
    deadline = wall + 60.0 + steps * 3.0
    sent = 0
    try:
        for spec in specs:
            group.start(spec)
        while not clock.latest_time > 0.0:
            assert time.monotonic() < deadline, "no /clock"
            clock.spin(0.05)
        t0 = clock.latest_time + 0.5  # the planner's start_delay
        while not walk.reached_end(clock.latest_time):
            if time.monotonic() > deadline or group.exited() or not math.isnan(walk.fall_time):
                break
            now = clock.latest_time - t0
            for mark in (2.0, 30.0, 60.0):
                if f"{mark:g}s" not in rss and now >= mark:
                    rss[f"{mark:g}s"] = {n: rss_mb(p.pid) for n, p in group.processes.items()}
            while sent < len(SCRIPT) and now >= SCRIPT[sent][0]:
                msg = Twist()
                msg.linear.x, msg.linear.y = SCRIPT[sent][1], SCRIPT[sent][2]
                cmd.publish(msg)
                sent += 1
            clock.spin(0.05)
        rss["end"] = {n: rss_mb(p.pid) for n, p in group.processes.items()}
        sim_end = clock.latest_time
    finally:
        codes = group.stop()
        clock.close()
    log = (out / "logs" / f"{names.PLANNER_NODE}.log").read_text()

    def y_at(t: float) -> float:
        return min(lateral, key=lambda s: abs(s[0] - (t0 + t)))[1] if lateral else math.nan

    return {
        "model": model,
        "feedback": feedback,
        "steps": steps,
        "reached_end": walk.reached_end(sim_end),
        "fell_at_s": None if math.isnan(walk.fall_time) else round(walk.fall_time, 3),
        "sim_time_s": round(sim_end, 2),
        "wall_s": round(time.monotonic() - wall, 1),
        "exit_codes": codes,
        "commands_sent": sent,
        "commands_accepted": log.count("] [planner_node]: cmd_vel: from step"),
        "commands_refused": log.count("cmd_vel refused"),
        "side_step_left_m": round(y_at(55.0) - y_at(40.0), 4),
        "side_step_right_m": round(y_at(70.0) - y_at(55.0), 4),
        "landings_moved": log.count("landing moved by"),
        "rss_mb": {mark: {k: round(v, 1) for k, v in nodes.items()}
                   for mark, nodes in rss.items()},
    }


def main(argv: list[str] | None = None) -> int:
    """Walk every model; print a table and one JSON line; exit 1 if a walk did not finish."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--models", default="lipm,cipm,ipm")
    parser.add_argument("--open-loop", action="store_true")
    parser.add_argument("--domain-id", type=int, default=None)
    parser.add_argument("--log-dir", type=Path, default=None, help="keep the node logs here")
    args = parser.parse_args(argv)
    domain = args.domain_id
    lock = None
    if domain is None:
        domain, lock = claim_domain_id()
    env = ros_environment(domain)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base = args.log_dir if args.log_dir is not None else Path(tmp)
        for model in (m for m in args.models.split(",") if m):
            row = run_model(model, args.steps, not args.open_loop, env, base / model)
            rows.append(row)
            print(f"{model}: end {row['reached_end']} (fell {row['fell_at_s']}), sim "
                  f"{row['sim_time_s']} s in {row['wall_s']} s, commands "
                  f"{row['commands_accepted']} accepted / {row['commands_refused']} refused, "
                  f"side steps {row['side_step_left_m']:+.3f} / {row['side_step_right_m']:+.3f}"
                  f" m, RSS MB {row['rss_mb']}",
                  flush=True)
    del lock
    print(json.dumps({"long_walk": rows}))
    return 0 if all(r["reached_end"] and r["fell_at_s"] is None for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
