"""LogThrottle: at most one line per key per period, decided before the line is built."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cipm_core.errors import ParameterError
from cipm_msgs_py.log_throttle import LogThrottle


@given(
    gaps=st.lists(st.floats(0.0, 3.0, allow_nan=False), min_size=1, max_size=60),
    period=st.floats(0.0, 2.0, allow_nan=False),
)
def test_lines_are_a_period_apart_and_none_is_held_back_longer(
    gaps: list[float], period: float
) -> None:
    """Written lines are >= period apart; a call >= period after the last line is written."""
    now = [0.0]
    throttle = LogThrottle(clock=lambda: now[0])
    written: list[float] = []
    for gap in gaps:
        now[0] += gap
        expected = not written or now[0] - written[-1] >= period
        assert throttle.ready("line", period) == expected
        if expected:
            written.append(now[0])
    assert written[0] == gaps[0]  # the first call is always written
    assert all(b - a >= period for a, b in zip(written, written[1:], strict=False))


def test_keys_are_throttled_apart() -> None:
    """A stream of one line does not hold back the first of another."""
    throttle = LogThrottle(clock=lambda: 5.0)
    assert throttle.ready("joint_states", 1.0)
    assert not throttle.ready("joint_states", 1.0)
    assert throttle.ready("odom", 1.0)


def test_a_negative_period_is_refused() -> None:
    """The period must be finite and >= 0; the error says so."""
    with pytest.raises(ParameterError, match="must be finite and >= 0"):
        LogThrottle().ready("line", -1.0)
