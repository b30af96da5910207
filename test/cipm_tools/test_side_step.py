"""Side-stepping walks in the simulator: 5 mm per step moves every model sideways, upright."""

from __future__ import annotations

import pytest

from cipm_core.gait.parameters import (
    CipmParameters,
    GaitParameters,
    IpmParameters,
    LipmParameters,
    ModelParameters,
)
from cipm_tools.closed_loop import ClosedLoopSettings, run_closed_loop_walk

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("model", [LipmParameters(), CipmParameters(), IpmParameters()],
                         ids=["lipm", "cipm", "ipm"])
@pytest.mark.parametrize("side", [0.005, -0.005], ids=["left", "right"])
def test_a_side_stepping_walk_moves_sideways_and_stays_up(
    model: ModelParameters, side: float
) -> None:
    """lateral_step +-5 mm, 10 steps, open loop: no fall, the COM ends >= 3 cm to that side.

    (Nine steps after the first move the feet's midpoint by 4.5 cm; the walk starts with the
    trailing foot, whose step does not move it.)
    """
    gait = GaitParameters(num_steps=10, lateral_step=side)
    result = run_closed_loop_walk(gait, model, settings=ClosedLoopSettings(feedback=False))
    assert result.survived, result.failure
    assert result.com_position[-1, 1] * (1 if side > 0 else -1) > 0.03
