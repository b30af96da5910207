"""A real-time walk (lockstep off) ends by itself at the end of its plan, and only then."""

from __future__ import annotations

from pathlib import Path

import pytest
from ros_harness import CONFIG_DIR

from cipm_msgs_py import names
from cipm_tools.runner import run_walk, walk_specs

pytestmark = pytest.mark.slow


def test_real_time_walk_ends_at_its_planned_end(ros_env: dict[str, str], tmp_path: Path) -> None:
    """Real time x4: the runner stops at the plan's end, not on an idle clock or a timeout.

    The idle limit (60 s) is longer than the walk, so a run that ends finished and for the
    reason "planned end" was ended by the end-of-plan rule (the runner names the idle clock
    or the timeout otherwise); how long it took in wall time depends on the machine's load.
    """
    extra = {names.SIM_BRIDGE_NODE: {"lockstep": False, "real_time_factor": 4.0}}
    specs = walk_specs("lipm", "fast", CONFIG_DIR, steps=3, extra_parameters=extra)
    result = run_walk(specs, ros_env, tmp_path / "logs", idle=60.0, timeout=120.0)
    assert result.ok, (result.reason, result.incomplete, result.exit_codes)
    assert "planned end" in result.reason
