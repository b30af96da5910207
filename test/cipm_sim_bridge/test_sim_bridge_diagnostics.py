"""The clock master reports on /diagnostics: a stall (what it waits for, since when), the end."""

from __future__ import annotations

import signal
import time
from pathlib import Path
from typing import Any

import pytest
from ros_harness import CONFIG_DIR

from cipm_msgs_py import names
from cipm_msgs_py.qos import qos_for
from cipm_tools.clock import ClockFollower
from cipm_tools.runner import ProcessGroup, walk_specs

pytestmark = pytest.mark.slow


def _watch(clock: ClockFollower) -> list[Any]:
    from diagnostic_msgs.msg import DiagnosticArray

    seen: list[Any] = []
    clock.node.create_subscription(
        DiagnosticArray, names.DIAGNOSTICS_TOPIC,
        lambda msg: seen.extend(msg.status), qos_for(names.DIAGNOSTICS_TOPIC),
    )
    return seen


def _wait(clock: ClockFollower, condition: Any, what: str, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        clock.spin(0.05)


def test_walk_end_and_a_stall_are_reported(ros_env: dict[str, str], tmp_path: Path) -> None:
    """A complete walk ends with 'walk over'; killing the IK node gives a WARN that says why."""
    from diagnostic_msgs.msg import DiagnosticStatus

    # 12 steps (the plan ends at 8.5 s): killed at 1.5 s, the IK cannot have converted the
    # whole walk already (the planner is two steps ahead), however fast the pipeline runs.
    specs = {s.name: s for s in walk_specs("lipm", "fast", CONFIG_DIR, steps=12)}
    group = ProcessGroup(ros_env, tmp_path / "logs")
    clock = ClockFollower(ros_env, "diagnostics_test")
    seen = _watch(clock)
    try:
        for spec in specs.values():
            group.start(spec)
        _wait(clock, lambda: clock.latest_time >= 1.5, "the walk to pass 1.5 s")
        group.processes[names.IK_NODE].popen.send_signal(signal.SIGKILL)
        _wait(clock, lambda: any(s.level == DiagnosticStatus.WARN for s in seen), "a stall")
    finally:
        group.stop()
        clock.close()
    [stall] = [s for s in seen if s.level == DiagnosticStatus.WARN][:1]
    assert stall.name == f"{names.SIM_BRIDGE_NODE}: walk"
    assert "stalled at sim time" in stall.message
    assert "the commands do not cover the step" in stall.message  # what it waits for
    assert "commands end at" in stall.message
    log = (tmp_path / "logs" / f"{names.SIM_BRIDGE_NODE}.log").read_text()
    assert "stalled at sim time" in log


def test_a_complete_walk_says_it_is_over(ros_env: dict[str, str], tmp_path: Path) -> None:
    """The bridge reports (OK) the end of the walk; the final totals stay readable (latched)."""
    from diagnostic_msgs.msg import DiagnosticArray

    specs = walk_specs("lipm", "fast", CONFIG_DIR, steps=3)
    group = ProcessGroup(ros_env, tmp_path / "logs")
    clock = ClockFollower(ros_env, "diagnostics_end_test")
    seen = _watch(clock)
    try:
        for spec in specs:
            group.start(spec)
        _wait(clock, lambda: any(s.message.startswith("walk over") for s in seen), "walk over")
        time.sleep(1.5)  # the monitor publishes its last totals when the samples stop
        late: list[Any] = []  # a subscriber that joins after the walk, like ros2 topic echo
        clock.node.create_subscription(
            DiagnosticArray, names.ENERGY_TOTALS_TOPIC, late.append,
            qos_for(names.ENERGY_TOTALS_TOPIC),
        )
        _wait(clock, lambda: bool(late), "the latched /energy/totals", timeout=10.0)
    finally:
        group.stop()
        clock.close()
    assert not [s for s in seen if s.message.startswith("stalled")]
    values = {kv.key: kv.value for st in late[-1].status for kv in st.values}
    assert int(values["samples"]) > 1000
