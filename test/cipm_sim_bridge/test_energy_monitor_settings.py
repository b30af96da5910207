"""MonitorSettings of energy_monitor_node: validation of the batch timer period (no DDS)."""

from __future__ import annotations

import math

import pytest

from cipm_core.errors import ParameterError
from cipm_sim_bridge.energy_monitor_node import MonitorSettings


def test_batch_wait_zero_disables_and_is_valid() -> None:
    """batch_wait = 0 is allowed (every message is integrated as it arrives)."""
    assert MonitorSettings(batch_wait=0.0).batch_wait == 0.0


@pytest.mark.parametrize("value", [-0.001, math.nan, math.inf])
def test_batch_wait_rejects_negative_and_non_finite(value: float) -> None:
    """A negative, NaN or infinite batch_wait is rejected with the allowed range."""
    with pytest.raises(ParameterError, match="batch_wait .* finite and >= 0"):
        MonitorSettings(batch_wait=value)
