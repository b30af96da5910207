"""Throttled log lines that cost nothing when they are not written.

rclpy's ``logger.warning(..., throttle_duration_sec=P)`` finds its call site by inspecting the
caller's stack frames on every call, also for the lines it then suppresses: about 3 ms a call
here, against about 0.1 ms to reject a malformed message. A node flooded with bad input at
1 kHz spent its time deciding not to log, fell behind, and held up the good messages queued
behind the flood (a lockstep walk stood still for seconds). :class:`LogThrottle` decides first,
from a dictionary lookup and a clock reading, and the message is built and logged only when it
is written.

Usage::

    if self._throttle.ready("rejected /joint_commands", 1.0):
        self.get_logger().warning(f"rejected /joint_commands message #{n}: {error}")

No rclpy import: the clock is passed in (steady wall time by default, as rclpy's throttle).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from cipm_core.errors import ParameterError

__all__ = ["LogThrottle"]


class LogThrottle:
    """At most one line per key per period, decided before the line is built.

    Args:
        clock: Current time [s], monotonic (``time.monotonic`` by default).
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._last: dict[str, float] = {}

    def ready(self, key: str, period: float) -> bool:
        """Whether the line ``key`` may be written now; if so, its period starts now.

        Args:
            key: Which line (one per call site or kind of line).
            period: Least time between two lines of this key [s], >= 0 (0: every time).

        Returns:
            True for the first call of a key and once ``period`` has passed since the last
            line written for it.

        Raises:
            ParameterError: ``period`` is negative or not finite.
        """
        if not (math.isfinite(period) and period >= 0.0):
            raise ParameterError(f"log throttle period {period} s must be finite and >= 0")
        now = self._clock()
        last = self._last.get(key)
        if last is not None and now - last < period:
            return False
        self._last[key] = now
        return True
