"""A killed and restarted energy monitor lets the walk finish, and the restart is reported."""

from __future__ import annotations

import json
import signal
import time
from dataclasses import replace
from pathlib import Path

import pytest
from ros_harness import CONFIG_DIR

from cipm_msgs_py import names
from cipm_tools.clock import ClockFollower
from cipm_tools.runner import ProcessGroup, WalkWatch, walk_specs

pytestmark = pytest.mark.slow


def test_walk_survives_a_sigkilled_and_restarted_monitor(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """SIGKILL the monitor mid-walk, start a new one: the walk reaches its planned end."""
    summary = tmp_path / "energy.json"
    # 30 steps (18.7 s of sim time): at 5x real time the walk goes on for seconds after the
    # kill, time the new monitor needs to start (the bridge does not wait for a missing one).
    specs = {s.name: s for s in walk_specs("lipm", "fast", CONFIG_DIR, steps=30,
                                           summary_path=summary)}
    group = ProcessGroup(ros_env, tmp_path / "logs")
    clock = ClockFollower(ros_env, "restart_test")
    walk = WalkWatch(clock.node)
    try:
        for spec in specs.values():
            group.start(spec)
        deadline = time.monotonic() + 120.0
        while not clock.latest_time >= 2.0:  # NaN before the first /clock; the walk ends ~18.7 s
            assert time.monotonic() < deadline, "the walk never reached 2 s"
            clock.spin(0.05)
        group.processes[names.ENERGY_MONITOR_NODE].popen.send_signal(signal.SIGKILL)
        group.processes[names.ENERGY_MONITOR_NODE].popen.wait(10.0)
        killed_at = clock.latest_time
        restarted = replace(specs[names.ENERGY_MONITOR_NODE], name="energy_monitor_again")
        group.start(restarted)
        while not walk.reached_end(clock.latest_time):
            assert time.monotonic() < deadline, (
                f"the walk froze at {clock.latest_time:.3f} s after the monitor restart"
                f" (killed at {killed_at:.3f} s)"
            )
            clock.spin(0.05)
        time.sleep(1.0)  # the new monitor integrates the last samples
        codes = group.stop(["energy_monitor_again"])
    finally:
        group.stop()
        clock.close()
    assert codes["energy_monitor_again"] == 0
    bridge_log = (tmp_path / "logs" / f"{names.SIM_BRIDGE_NODE}.log").read_text()
    assert "the energy monitor restarted" in bridge_log
    data = json.loads(summary.read_text())  # written by the new monitor at its shutdown
    assert data["last_time_s"] == pytest.approx(walk.plan_end, abs=1e-6)
    # It never saw the start of the walk, and says how much it missed (log and summary).
    assert data["missed_before_first_sample_s"] > 1.0
    assert data["first_time_s"] > killed_at - 2.5  # at most monitor_max_lag before the kill
    log = (tmp_path / "logs" / "energy_monitor_again.log").read_text()
    assert "these totals miss" in log
