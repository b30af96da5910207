"""The closed-form limit of bench/plan_bench.py is the planner's steady LIPM step."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np

from cipm_core.gait import GaitParameters, GaitPlanner, LipmParameters
from cipm_core.phases import SupportPhase

_BENCH = Path(__file__).resolve().parents[3] / "bench" / "plan_bench.py"
SLOW = GaitParameters(step_length=0.10, step_period=0.8)


def _plan_bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("plan_bench", _BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_limit_is_a_lipm_solution() -> None:
    height = LipmParameters().com_height
    time, pos, vel, acc, zmp = _plan_bench().closed_form_lipm_step(SLOW, height)
    n = round(SLOW.step_period / SLOW.dt)
    assert time.shape == (n,)
    for values in (pos, vel, acc, zmp):
        assert values.shape == (n, 3)
    # x'' = g / h (x - p) in both phases, at constant height, the ZMP on the ground.
    residual = acc[:, :2] - SLOW.gravity / height * (pos[:, :2] - zmp[:, :2])
    assert np.max(np.abs(residual)) < 1e-9
    assert np.all(pos[:, 2] == height) and not np.any(vel[:, 2]) and not np.any(zmp[:, 2])
    # In single support the ZMP is the stance foot.
    single = time >= SLOW.double_support_duration - 1e-9
    assert not np.any(zmp[single])
    # Within each phase velocity and acceleration are the derivatives of the position
    # (central differences, O(dt^2); the jerk jumps where the phases join).
    first = int(np.argmax(single))
    for part in (slice(0, first), slice(first, n)):
        for value, rate, bound in ((pos, vel, 2e-4), (vel, acc, 5e-3)):
            numeric = np.gradient(value[part], SLOW.dt, axis=0)[1:-1]
            assert np.max(np.abs(numeric - rate[part][1:-1])) < bound


def test_limit_is_the_planners_steady_step() -> None:
    planner = GaitPlanner(SLOW, LipmParameters())
    for _ in range(5):  # chunk 4: a steady step on the left foot
        chunk = planner.plan_next_chunk()
    assert set(chunk.support_phase.tolist()) == {SupportPhase.DOUBLE, SupportPhase.LEFT}
    pivot = chunk.left_foot_position[-1]
    time, pos, vel, acc, zmp = _plan_bench().closed_form_lipm_step(
        SLOW, LipmParameters().com_height
    )
    np.testing.assert_allclose(chunk.time - chunk.time[0], time, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(chunk.com_position - pivot, pos, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(chunk.com_velocity, vel, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(chunk.com_acceleration, acc, rtol=0.0, atol=1e-11)
    np.testing.assert_allclose(
        chunk.zmp_reference - pivot * [1.0, 1.0, 0.0], zmp, rtol=0.0, atol=1e-12
    )
