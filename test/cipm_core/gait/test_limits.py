"""The largest accepted value a refusal names (cipm_core.gait.limits)."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cipm_core.errors import ParameterError
from cipm_core.gait.limits import largest_accepted


@given(
    limit=st.integers(0, 400),
    low=st.integers(0, 399),
    extra=st.integers(1, 200),
    minimum=st.integers(0, 50),
)
def test_the_answer_is_accepted_and_the_next_grid_value_refused(
    limit: int, low: int, extra: int, minimum: int
) -> None:
    """For a threshold check, the answer is the threshold's grid value, whatever the start."""
    resolution = 0.001
    refused = low + extra  # in grid units
    tried: list[float] = []

    def accepts(value: float) -> bool:
        tried.append(value)
        return round(value / resolution) <= limit

    answer = largest_accepted(accepts, low * resolution, refused * resolution, resolution,
                              minimum=minimum * resolution)
    expected = min(limit, refused - 1)
    if expected < max(1, minimum):
        assert answer is None
    else:
        assert answer is not None
        assert round(answer / resolution) == expected
    assert all(max(1, minimum) * resolution - 1e-12 <= v < refused * resolution for v in tried)
    assert len(tried) <= 2 + (refused).bit_length()


def test_bad_bounds_are_refused() -> None:
    """A refused value not above the start, or no grid, is an error naming the values."""
    with pytest.raises(ParameterError, match="low 0.2, refused 0.1"):
        largest_accepted(lambda v: True, 0.2, 0.1, 0.001)
    with pytest.raises(ParameterError, match="resolution 0"):
        largest_accepted(lambda v: True, 0.0, 0.1, 0.0)
