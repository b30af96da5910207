"""cipm_walk tells the truth about how a walk ended.

A stopped simulator is a frozen walk, a killed node is named with its exit code, and
run.json's counts are the energy summary's.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import CONFIG_DIR
from sensor_msgs.msg import JointState

from cipm_msgs_py import names
from cipm_tools.clock import ClockFollower
from cipm_tools.runner import run_walk, walk_specs

pytestmark = pytest.mark.slow


def _child(name: str, timeout: float = 60.0) -> int:
    """The pid of this process's child running executable ``name``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                command = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if int(stat[1]) == os.getpid() and any(Path(c.decode()).name == name
                                                   for c in command[:2]):
                return int(entry.name)
        time.sleep(0.2)
    raise AssertionError(f"no child process {name}")


# The bridge waits for the trigger's /joint_states subscription (and the energy monitor's)
# before its clock jumps, so the trigger has matched the bridge before the walk starts however
# loaded the machine is.
GATED = {names.SIM_BRIDGE_NODE: {"min_state_subscribers": 2}}


@contextmanager
def at_sim_time(env: dict[str, str], when: float, action: Callable[[], None]
                ) -> Iterator[list[float]]:
    """Run ``action()`` in a thread once /clock passes ``when``, during the ``with`` only.

    Yields the list the sim time of the action is appended to. Leaving the block cancels a
    trigger that has not fired and waits for the thread: a late one never acts on a later
    test's walk.
    """
    cancel = threading.Event()
    fired: list[float] = []

    def run() -> None:
        with ClockFollower(env, "truth_probe") as clock:
            clock.node.create_subscription(
                JointState, names.JOINT_STATES_TOPIC, lambda _msg: None,
                QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
            )
            while not clock.latest_time >= when:
                if cancel.is_set():
                    return
                clock.spin(0.05)
            fired.append(clock.latest_time)
        action()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield fired
    finally:
        cancel.set()
        thread.join()


@pytest.mark.parametrize("node", [names.SIM_BRIDGE_NODE, names.IK_NODE])
def test_a_stopped_node_is_a_frozen_walk(
    node: str, ros_env: dict[str, str], tmp_path: Path
) -> None:
    """SIGSTOP of the bridge, or of the IK node, mid-walk: no progress, the walk is frozen.

    A stopped IK node sends no commands: the bridge waits, its reports go on, but neither its
    clock nor its inputs advance (the planner plans ahead of sim time only). The walk is long
    enough (10 steps, chunks needed up to about 5.8 s) that a stop seen late under load still
    finds chunks the IK node has not solved.
    """
    specs = walk_specs("cipm", "fast", CONFIG_DIR, steps=4 if node == names.SIM_BRIDGE_NODE
                       else 10, extra_parameters=GATED)
    stopped: list[int] = []

    def stop() -> None:
        pid = _child(node)
        os.kill(pid, signal.SIGSTOP)
        stopped.append(pid)
        time.sleep(8.0)  # the runner's idle (3 s) has passed by then
        os.kill(pid, signal.SIGCONT)

    with at_sim_time(ros_env, 1.0, stop) as fired:
        result = run_walk(specs, ros_env, tmp_path / "logs", idle=3.0, timeout=180.0)
    assert fired and stopped
    assert not result.ok
    assert "no progress for 3.0 s" in result.reason, result.reason
    assert result.incomplete.startswith("froze at sim time"), result.incomplete
    assert "the planner or the recording" not in result.incomplete


@pytest.mark.parametrize("node", [names.IK_NODE, names.SIM_BRIDGE_NODE])
def test_a_killed_node_is_named_with_its_exit_code(
    node: str, ros_env: dict[str, str], tmp_path: Path
) -> None:
    """SIGKILL of a node mid-walk: the failure names it and -9, not a guess about the planner.

    A killed simulator ends the walk as a failure too (its clock stops with it).
    """
    specs = walk_specs("cipm", "fast", CONFIG_DIR, steps=4, extra_parameters=GATED)
    kill = lambda: os.kill(_child(node), signal.SIGKILL)  # noqa: E731
    with at_sim_time(ros_env, 1.5, kill) as fired:
        result = run_walk(specs, ros_env, tmp_path / "logs", idle=3.0, timeout=180.0)
    assert fired
    assert not result.ok
    assert result.early_exits == {node: -9}
    failure = result.failure()
    assert failure.startswith(f"{node} ended by itself: killed by SIGKILL (exit code -9)")
    assert "the planner or the recording" not in failure


def test_run_json_counts_are_the_summarys(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """A real-time walk: run.json's samples equal the summary's, which stop at the walk's end."""
    from cipm_tools.runner import main

    out = tmp_path / "walk"
    code = main([
        "--model", "cipm", "--speed", "fast", "--steps", "4", "--output-dir", str(out),
        "--domain-id", ros_env["ROS_DOMAIN_ID"], "-p", "sim_bridge_node:lockstep:=false",
    ])
    assert code == 0
    run = json.loads((out / "run.json").read_text())
    summary = json.loads((out / "energy_summary.json").read_text())
    assert run["energy_samples"] == summary["samples"]
    assert summary["last_time_s"] == pytest.approx(summary["walk_end_s"], abs=1e-9)
