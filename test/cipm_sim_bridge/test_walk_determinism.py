"""Lockstep is deterministic: two runs of one configuration give the same energy totals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from ros_harness import CONFIG_DIR

from cipm_core.energy import MEASURES
from cipm_tools.runner import run_walk, walk_specs

pytestmark = pytest.mark.slow


def _run(ros_env: dict[str, str], out: Path) -> dict:
    summary = out / "energy.json"
    specs = walk_specs("cipm", "fast", CONFIG_DIR, steps=4, summary_path=summary)
    result = run_walk(specs, ros_env, out / "logs", idle=2.0, timeout=300.0)
    assert result.ok, (result.reason, result.exit_codes)
    return json.loads(summary.read_text())


def test_two_lockstep_runs_give_the_same_energy_to_1e_9(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """Same samples, zero gaps; totals per joint and per phase equal to 1e-9 relative."""
    first = _run(ros_env, tmp_path / "a")
    second = _run(ros_env, tmp_path / "b")
    for data in (first, second):
        assert (data["gaps"], data["duplicates"], data["out_of_order"]) == (0, 0, 0)
    assert first["samples"] == second["samples"] > 1000
    assert (first["first_time_s"], first["last_time_s"]) == (
        second["first_time_s"], second["last_time_s"]
    )
    for measure in MEASURES:
        assert second["total"][measure] == pytest.approx(first["total"][measure], rel=1e-9)
        a = np.array(list(first["per_joint"][measure].values()))
        b = np.array(list(second["per_joint"][measure].values()))
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12)
        for phase in ("double", "single"):
            assert second["total_by_phase"][phase][measure] == pytest.approx(
                first["total_by_phase"][phase][measure], rel=1e-9
            )
    assert first["phase_duration_s"] == second["phase_duration_s"]
    assert first["phase_duration_s"]["unknown"] == 0.0
    assert second["distance_m"] == pytest.approx(first["distance_m"], rel=1e-9)
