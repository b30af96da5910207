"""Lockstep is deterministic: two runs of one configuration give the same energy totals."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from ros_harness import run_lockstep_walk

from cipm_core.energy import MEASURES

pytestmark = pytest.mark.slow


def test_two_lockstep_runs_give_the_same_energy_to_1e_9(
    ros_env: dict[str, str], tmp_path: Path, lockstep_walk: dict[str, Any]
) -> None:
    """Same samples, zero gaps; totals per joint and per phase equal to 1e-9 relative.

    The first run is the suite's shared lockstep walk (CIPM, fast preset, 6 steps:
    ``lockstep_walk``, test/helpers/ros_harness.py); the second runs here.
    """
    first = lockstep_walk
    second = run_lockstep_walk(ros_env, tmp_path / "b")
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
