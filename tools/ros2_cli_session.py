#!/usr/bin/env python3
"""Regenerate docs/ros2-cli.md: a user's session with the real ros2 CLI, as it printed.

Needs a ROS 2 Jazzy ``ros2`` (ros2cli, launch, launch_ros) on PATH and this workspace built and
sourced (``colcon build && . install/setup.bash``); the project itself never needs it. Runs, in
the current ROS_DOMAIN_ID (choose one of your own), a four-step walk with ``ros2 launch``,
looks at the world 10 s after "walk over", echoes the latched totals, describes and sets
parameters, stops the launch with Ctrl-C (SIGINT), sends a velocity-mode walk a /cmd_vel and a
parameter it refuses, then runs a walk with ``exit_after_walk:=true``. It prints the Markdown
(abridged to the lines that do not change from run to run: no wall-clock stamps, no pids, no
refusal instants); ``--write`` writes docs/ros2-cli.md.

    python3 tools/ros2_cli_session.py --write
"""

from __future__ import annotations

import argparse
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "ros2-cli.md"
WALK = ["model:=cipm", "speed:=fast", "steps:=4"]
VELOCITY = ["model:=cipm", "walk_mode:=velocity"]


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # a script's background job ignores it


LAUNCHED: list[subprocess.Popen[str]] = []  # stopped by main() if the session fails


def launch(*arguments: str) -> subprocess.Popen[str]:
    """Start ``ros2 launch cipm_bringup walk.launch.py`` with the arguments."""
    process = subprocess.Popen(
        ["ros2", "launch", "cipm_bringup", "walk.launch.py", *arguments],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        preexec_fn=_default_sigint,
    )
    LAUNCHED.append(process)
    return process


def wait_for(process: subprocess.Popen[str], text: str, timeout: float = 300.0) -> list[str]:
    """Read the process's output until a line holds ``text``; the lines read."""
    assert process.stdout is not None
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    for line in process.stdout:
        lines.append(line.rstrip("\n"))
        if text in line or time.monotonic() > deadline:
            break
    return lines


def run(command: list[str], timeout: float = 60.0) -> tuple[int, str]:
    """Run a command; its exit code and output."""
    done = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    return done.returncode, (done.stdout + done.stderr).rstrip()


def clean(line: str) -> str:
    """A log line without its wall-clock stamp, pid and the sim time of a refusal."""
    line = re.sub(r"\[\d{10}\.\d+\] ", "", line)
    line = re.sub(r"refused at t = \d+\.\d+ s", "refused at t = T s", line)
    return re.sub(r"(pid |\[pid )\d+", r"\1N", line)


def stamp_seconds(topic: str, field: str) -> float:
    """The first stamp [s] of one message of ``topic`` (``field``: the stamp's path)."""
    _, text = run(["ros2", "topic", "echo", topic, "--once", "--field", field])
    sec = re.search(r"\bsec[:=] ?(\d+)", text)  # YAML, or the repr of a list of messages
    nanosec = re.search(r"\bnanosec[:=] ?(\d+)", text)
    if sec is None or nanosec is None:
        raise RuntimeError(f"no stamp in {topic}: {text[:500]}")
    return int(sec.group(1)) + 1e-9 * int(nanosec.group(1))


def advancing(topic: str, field: str) -> str:
    """Whether ``topic``'s stamps go on at about real time over 5 s of wall time."""
    first, first_wall = stamp_seconds(topic, field), time.monotonic()
    time.sleep(5.0)
    second, second_wall = stamp_seconds(topic, field), time.monotonic()
    ratio = (second - first) / (second_wall - first_wall)
    if 0.6 <= ratio <= 1.4:
        return f"{topic}: the stamps went on at about real time"
    return f"{topic}: the stamps did not go on at real time ({first:.3f} -> {second:.3f} s)"


def session() -> str:
    """The session as Markdown."""
    out = ["# A session with the real ros2 CLI", "",
           "Made by `tools/ros2_cli_session.py` (`--write` regenerates this file; its test",
           "compares the two where a ROS 2 CLI is installed). A four-step walk, abridged to the",
           "lines that are the same in every run.", ""]
    walk = launch(*WALK)
    lines = wait_for(walk, "the simulation goes on in real time")
    said = [clean(x) for x in lines if "walk over at" in x or "walk starts at" in x]
    out += ["```console", f"$ ros2 launch cipm_bringup walk.launch.py {' '.join(WALK)}",
            *said, "```", ""]
    time.sleep(10.0)
    out += ["10 s after \"walk over\" the world goes on (each topic echoed twice, 5 s apart):",
            "", "```console",
            "$ ros2 topic echo /clock --once --field clock",
            advancing("/clock", "clock"),
            "$ ros2 topic echo /joint_states --once --field header.stamp",
            advancing("/joint_states", "header.stamp"),
            "$ ros2 topic echo /tf --once --field transforms",
            advancing("/tf", "transforms"),
            "```", ""]
    code, text = run(["ros2", "topic", "echo", "/energy/totals", "--once"])
    keep = [t for t in text.splitlines() if "name: energy/total" in t]
    values = text.splitlines()
    samples = next((values[i + 1].strip() for i, t in enumerate(values)
                    if t.strip() == "- key: samples"), "?")
    out += ["The latched totals, after the walk (no QoS option needed):", "", "```console",
            "$ ros2 topic echo /energy/totals --once", *keep[:1],
            f"  (samples {samples.removeprefix('value: ')}; exit code {code})", "```", ""]
    code, text = run(["ros2", "param", "describe", "/planner_node", "model",
                      "gait.step_period", "feedback.state_source"])
    out += ["```console",
            "$ ros2 param describe /planner_node model gait.step_period feedback.state_source",
            text, "$ ros2 param set /planner_node gait.step_period 0.0",
            run(["ros2", "param", "set", "/planner_node", "gait.step_period", "0.0"])[1],
            "$ ros2 param set /planner_node model zmp",
            run(["ros2", "param", "set", "/planner_node", "model", "zmp"])[1], "```", ""]
    walk.send_signal(signal.SIGINT)
    rest, _ = walk.communicate(timeout=60)
    finished = sorted(clean(x) for x in rest.splitlines() if "finished cleanly" in x)
    out += ["Ctrl-C:", "", "```console", "^C", *finished, f"(exit code {walk.returncode})",
            "```", ""]
    velocity = launch(*VELOCITY)
    lines = wait_for(velocity, "standing (velocity mode) at")
    said = [clean(x) for x in lines if "standing (velocity mode) at" in x]
    time.sleep(2.0)
    command = ["ros2", "topic", "pub", "--once", "/cmd_vel", "geometry_msgs/msg/Twist",
               "{linear: {x: 0.15}}"]
    run(command)
    refused = [clean(x) for x in wait_for(velocity, "cmd_vel refused at") if "refused" in x]
    step = run(["ros2", "param", "set", "/planner_node", "gait.step_length", "0.11"])[1]
    velocity.send_signal(signal.SIGINT)
    velocity.communicate(timeout=60)
    out += ["A refusal names what would be accepted, and when it happened (T: the sim time):",
            "", "```console",
            f"$ ros2 launch cipm_bringup walk.launch.py {' '.join(VELOCITY)}", *said,
            "$ " + " ".join(command[:-1]) + f" '{command[-1]}'", *refused,
            "$ ros2 param set /planner_node gait.step_length 0.11", clean(step), "```", ""]
    ending = launch(*WALK, "exit_after_walk:=true")
    text, _ = ending.communicate(timeout=300)
    ends = [clean(x) for x in text.splitlines()
            if "sim_bridge_node ends" in x or "the launch ends" in x]
    finished = sorted(clean(x) for x in text.splitlines() if "finished cleanly" in x)
    out += ["```console",
            f"$ ros2 launch cipm_bringup walk.launch.py {' '.join(WALK)} exit_after_walk:=true",
            *ends, *finished, f"$ echo $?\n{ending.returncode}", "```", ""]
    return "\n".join(out)


def main() -> int:
    """Print (and with --write write) the session."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="write docs/ros2-cli.md")
    args = parser.parse_args()
    try:
        text = session()
    finally:
        for process in LAUNCHED:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
                try:
                    process.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    process.kill()
    if args.write:
        DOC.write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
