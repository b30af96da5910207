"""A real-time walk (lockstep off) ends by itself at the end of its plan, and only then."""

from __future__ import annotations

from pathlib import Path

import pytest
from ros_harness import CONFIG_DIR

from cipm_msgs_py import names
from cipm_tools.runner import run_walk, walk_specs

pytestmark = pytest.mark.slow


def test_real_time_walk_ends_at_its_planned_end(ros_env: dict[str, str], tmp_path: Path) -> None:
    """Real time x4: the runner stops at the plan's end, not on an idle clock or a timeout."""
    extra = {names.SIM_BRIDGE_NODE: {"lockstep": False, "real_time_factor": 4.0}}
    specs = walk_specs("lipm", "fast", CONFIG_DIR, steps=3, extra_parameters=extra)
    # The idle limit is longer than the walk: only the end-of-plan rule can end it in time.
    result = run_walk(specs, ros_env, tmp_path / "logs", idle=60.0, timeout=120.0)
    assert result.ok, (result.reason, result.incomplete, result.exit_codes)
    assert "planned end" in result.reason
    assert result.wall_time < 60.0
