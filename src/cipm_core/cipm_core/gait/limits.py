"""The largest value a check accepts: what a refusal names so that the user can act on it.

A refused request ("0.15 m/s", "step_length 0.14 m") is answered with the largest value of
the same kind that the same check accepts now. The checks are the walk's own (the planner's
reach and robot checks on a copy of the planner), tried on a grid of the quantity's
resolution between a value known or hoped to be accepted and the refused one.

Pure library code (no rclpy).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from cipm_core.errors import ParameterError

__all__ = ["SPEED_RESOLUTION", "STEP_RESOLUTION", "largest_accepted"]

#: Grid of the fastest accepted speed a refusal names [m/s].
SPEED_RESOLUTION = 0.001

#: Grid of the longest accepted step a refusal names [m].
STEP_RESOLUTION = 0.001


def largest_accepted(
    accepts: Callable[[float], bool],
    low: float,
    refused: float,
    resolution: float,
    minimum: float = 0.0,
) -> float | None:
    """The largest multiple of ``resolution`` below ``refused`` that ``accepts`` takes.

    Bisection on the grid ``k * resolution`` (the check is taken as monotone: accepted up to
    a limit, refused beyond): the answer is accepted by ``accepts`` and the next grid value
    above it is refused, or is ``refused`` itself. ``low`` is where the search starts (the
    value in effect, say); if ``accepts`` refuses it too, the search goes on below it down
    to ``minimum`` (values below it are refused for another reason: not tried).

    Args:
        accepts: The check: True if it accepts a value (it must not change anything).
        low: A value expected to be accepted, >= 0 (0: none known).
        refused: The refused value, > ``low``.
        resolution: The grid step, > 0 (the answer is a multiple of it).
        minimum: The smallest value to try, >= 0 (the grid value at or above it).

    Returns:
        The largest accepted grid value, or None if none from ``minimum`` up is accepted.

    Raises:
        ParameterError: ``resolution`` <= 0, ``low`` < 0 or ``refused`` <= ``low``.
    """
    if not resolution > 0.0:
        raise ParameterError(f"resolution {resolution} must be > 0")
    if not (0.0 <= low < refused):
        raise ParameterError(f"need 0 <= low < refused, got low {low}, refused {refused}")
    top = math.ceil(refused / resolution - 1e-9)  # the first grid value known refused
    first = max(1, math.ceil(minimum / resolution - 1e-9))  # the smallest grid value tried
    if top <= first:
        return None
    good = max(first, min(top - 1, math.floor(low / resolution + 1e-9)))
    bad = top
    if not accepts(good * resolution):
        bad, good = good, first - 1
    while bad - good > 1:
        middle = (good + bad) // 2
        if accepts(middle * resolution):
            good = middle
        else:
            bad = middle
    return good * resolution if good >= first else None
