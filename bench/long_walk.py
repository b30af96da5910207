"""A long velocity-mode walk through the four nodes with a scripted /cmd_vel, and memory.

Runs the fast preset (T = 0.6 s) in the planner's velocity mode (``walk_mode: velocity``,
config/planner_velocity.yaml: stand until /cmd_vel asks to walk, stop with the feet side by
side when it is zero, set off again) through the four-node pipeline (lockstep; the closed
loop on with ``--feedback``), publishing a /cmd_vel script on sim time (seconds after the
planner's start): stand 3 s, forward 0.125 m/s, 0.2 m/s, side steps to the left and to the
right at 0.125 m/s (0.0045 m/s: 2.7 mm per step, within the 2.9 mm the fast walk's double
support allows), 0.125 m/s, backward 0.1 m/s (the walk closes and sets off backward), stop,
forward 0.15 m/s (it sets off again), and a stop once ``--steps`` landings are made. Reports
per model whether the robot fell, the landings made, how the planner took each command (its
log, kept in ``--log-dir``), whether it stood still before the first command and after the
last stop, the pelvis's travel (x while backward, y while side-stepping; the yaw at the end:
this robot has no hip yaw, and side steps turn it, docs/design.md section 14), and the
resident memory (VmRSS) of every node 2, 30, 60, 120, 240 and 480 s into the walk (as far as
it goes) and at its end. Ends
with one JSON line; exits 1 if any walk fell, stalled or did not stand at the end.

Usage: .venv/bin/python bench/long_walk.py [--steps 200] [--models lipm,cipm,ipm]
    [--feedback] [--solver-iterations N] [--domain-id N] [--log-dir DIR]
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

from cipm_core.rotations import yaw_of_quaternion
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

# (seconds after the planner's start, linear.x [m/s], linear.y [m/s]); the final stop is
# sent once the landings reach --steps.
SCRIPT = (
    (3.0, 0.125, 0.0),  # sets off from standing
    (20.0, 0.2, 0.0),  # ramped, 0.02 m/s per step
    (38.0, 0.125, 0.0045),  # side steps at 0.125 m/s: at 0.2 m/s the robot check refuses them
    (46.0, 0.125, -0.0045),  # (the swing knee would straighten beyond the 15 deg margin)
    (54.0, 0.125, 0.0),
    (62.0, -0.1, 0.0),  # reversal: the walk closes, then sets off backward
    (76.0, 0.0, 0.0),  # stop: feet side by side, standing
    (80.0, 0.15, 0.0),  # sets off again
)
RSS_MARKS = (2.0, 30.0, 60.0, 120.0, 240.0, 480.0)  # [s] after the start; and at the end
STAND_CHECK = 0.8  # [s] the pelvis must not move more than STILL over this long of standing
STILL = 0.005  # [m]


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
              out: Path, solver_iterations: int | None = None) -> dict[str, Any]:
    """One long velocity-mode walk; its record."""
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from visualization_msgs.msg import MarkerArray

    extra: dict[str, dict[str, Any]] = {names.PLANNER_NODE: {"feedback.enabled": feedback}}
    if solver_iterations is not None:
        extra[names.SIM_BRIDGE_NODE] = {"solver_iterations": solver_iterations}
    specs = walk_specs(model, "fast", find_config_dir(None), extra_parameters=extra,
                       walk_mode="velocity")
    group = ProcessGroup(env, out / "logs")
    clock = ClockFollower(env, "long_walk")
    walk = WalkWatch(clock.node)
    cmd = clock.node.create_publisher(Twist, names.CMD_VEL_TOPIC, qos_for(names.CMD_VEL_TOPIC))
    pose: list[tuple[float, float, float, float]] = []  # (t, x, y, yaw) of the pelvis
    landings: dict[int, float] = {}  # step index -> landing time (/gait/footsteps markers)

    def on_odom(m: Any) -> None:
        q = m.pose.pose.orientation
        yaw = yaw_of_quaternion((q.x, q.y, q.z, q.w))
        pose.append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                     m.pose.pose.position.x, m.pose.pose.position.y, yaw))

    def on_markers(m: Any) -> None:
        # marker id = step index + 2 (the feet standing at the start are ids 0 and 1); a
        # replanned step's landing replaces the old one
        for marker in m.markers:
            if marker.id >= 2:
                stamp = marker.header.stamp
                landings[marker.id - 2] = stamp.sec + 1e-9 * stamp.nanosec

    clock.node.create_subscription(Odometry, names.ODOM_TOPIC, on_odom,
                                   qos_for(names.ODOM_TOPIC))
    clock.node.create_subscription(MarkerArray, names.FOOTSTEPS_TOPIC, on_markers,
                                   qos_for(names.FOOTSTEPS_TOPIC))
    rss: dict[str, dict[str, float]] = {}
    wall = time.monotonic()
    deadline = wall + 120.0 + steps * 3.0
    script = list(SCRIPT)
    sent = 0
    stop_sent_at = math.nan
    stalled = False
    t0 = math.nan
    try:
        for spec in specs:
            group.start(spec)
        while not clock.latest_time > 0.0:
            assert time.monotonic() < deadline, "no /clock"
            clock.spin(0.05)
        t0 = clock.latest_time + 0.5  # the planner's start_delay
        while True:
            if time.monotonic() > deadline or group.exited():
                stalled = True
                break
            if not math.isnan(walk.fall_time):
                break
            now = clock.latest_time - t0
            made = sum(1 for t in landings.values() if t <= clock.latest_time)
            if math.isnan(stop_sent_at) and made >= steps:
                script = [*script[:sent], (now, 0.0, 0.0)]  # the rest of the script is cut
                stop_sent_at = now
            if not math.isnan(stop_sent_at) and now > stop_sent_at + 4.0:
                break
            for mark in RSS_MARKS:
                if f"{mark:g}s" not in rss and now >= mark:
                    rss[f"{mark:g}s"] = {n: rss_mb(p.pid) for n, p in group.processes.items()}
            while sent < len(script) and now >= script[sent][0]:
                msg = Twist()
                msg.linear.x, msg.linear.y = script[sent][1], script[sent][2]
                cmd.publish(msg)
                sent += 1
            clock.spin(0.05)
        rss["end"] = {n: rss_mb(p.pid) for n, p in group.processes.items()}
        sim_end = clock.latest_time
    finally:
        codes = group.stop()
        clock.close()
    log = (out / "logs" / f"{names.PLANNER_NODE}.log").read_text()

    def at(t: float) -> tuple[float, float, float, float]:
        if not pose:
            return (math.nan,) * 4  # type: ignore[return-value]
        return min(pose, key=lambda s: abs(s[0] - (t0 + t)))

    def still(start: float, end: float) -> bool:
        xs = [(x, y) for t, x, y, _ in pose if t0 + start <= t <= t0 + end]
        return bool(xs) and max(math.dist(xs[0], p) for p in xs) < STILL

    outcomes = [line.rsplit("(", 1)[-1].rstrip(")") for line in log.splitlines()
                if "] [planner_node]: cmd_vel: from step" in line]
    fell = None if math.isnan(walk.fall_time) else round(walk.fall_time, 3)
    return {
        "model": model,
        "feedback": feedback,
        "solver_iterations": solver_iterations,
        "steps_asked": steps,
        "landings": sum(1 for t in landings.values() if t <= sim_end),
        "fell_at_s": fell,
        "stalled": stalled,
        "stood_before_first_command": still(0.5, 3.0),
        "stood_after_last_stop": (not math.isnan(stop_sent_at)
                                  and still(stop_sent_at + 4.0 - STAND_CHECK, stop_sent_at + 4.0)),
        "stood_after_mid_stop": still(79.9 - STAND_CHECK, 79.9),
        "sim_time_s": round(sim_end, 2),
        "wall_s": round(time.monotonic() - wall, 1),
        "exit_codes": codes,
        "commands_sent": sent,
        "command_outcomes": outcomes,
        "commands_refused": log.count("cmd_vel refused"),
        "backward_x_m": round(at(76.0)[1] - at(62.0)[1], 3),
        "side_step_left_m": round(at(46.0)[2] - at(38.0)[2], 4),
        "side_step_right_m": round(at(54.0)[2] - at(46.0)[2], 4),
        "yaw_end_deg": round(math.degrees(at(sim_end - t0)[3]), 1),
        "landings_moved": log.count("landing moved by"),
        "rss_mb": {mark: {k: round(v, 1) for k, v in nodes.items()}
                   for mark, nodes in rss.items()},
    }


def main(argv: list[str] | None = None) -> int:
    """Walk every model; print a table and one JSON line; exit 1 if a walk did not finish."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--models", default="lipm,cipm,ipm")
    parser.add_argument("--feedback", action="store_true", help="the planner's closed loop")
    parser.add_argument("--solver-iterations", type=int, default=None,
                        help="the bridge's PyBullet solver iterations (its YAML's 50 if unset)")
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
            row = run_model(model, args.steps, args.feedback, env, base / model,
                            args.solver_iterations)
            rows.append(row)
            print(f"{model}: {row['landings']} landings, fell {row['fell_at_s']}, stalled "
                  f"{row['stalled']}, stood before / mid / after "
                  f"{row['stood_before_first_command']} / {row['stood_after_mid_stop']} / "
                  f"{row['stood_after_last_stop']}, sim {row['sim_time_s']} s in "
                  f"{row['wall_s']} s, commands {row['command_outcomes']} "
                  f"({row['commands_refused']} refused), backward {row['backward_x_m']:+.3f} m, "
                  f"side steps {row['side_step_left_m']:+.3f} / {row['side_step_right_m']:+.3f}"
                  f" m, yaw {row['yaw_end_deg']} deg, RSS MB {row['rss_mb']}",
                  flush=True)
    del lock
    print(json.dumps({"long_walk": rows}))
    ok = all(r["fell_at_s"] is None and not r["stalled"] and r["stood_after_last_stop"]
             and r["landings"] >= r["steps_asked"] for r in rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
