"""The one rule of a complete walk, shared by ``cipm_report`` (bags) and ``cipm_walk`` (live).

A walk is complete when the plan reached its stop (the last reference sample has both feet
supporting and the COM at rest: the planner's closing double support), the simulation
reached the end of that plan, the robot did not fall, and no ``/joint_states`` sample was
lost. Pure functions on plain numbers, no rclpy.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cipm_core.gait.trajectory import plan_ends_at_rest

__all__ = [
    "END_TOLERANCE",
    "FALL_HEIGHT_FRACTION",
    "FALL_TILT",
    "fell",
    "plan_ends_at_rest",
    "tilt_from_quaternion",
    "walk_end_reason",
]

FALL_HEIGHT_FRACTION = 0.6  # [1] pelvis below this share of its initial height: a fall
FALL_TILT = math.radians(45.0)  # [rad] pelvis tilted more than this from upright: a fall
END_TOLERANCE = 1e-6  # [s] the simulation reaching the plan's end within this reached it


def walk_end_reason(plan_end: float, plan_at_rest: bool, stopped_at: float) -> str:
    """Why a walk did not reach its planned end; empty when it did.

    Args:
        plan_end: Time of the last reference sample [s] (NaN without a reference).
        plan_at_rest: :func:`plan_ends_at_rest` of that sample.
        stopped_at: Last simulated time [s].
    """
    if math.isnan(plan_end):
        return "no /gait/reference: the planned end is unknown"
    if not plan_at_rest:
        return (
            f"the reference stops at {plan_end:.3f} s in mid-walk (the planner or the recording"
            " stopped before the walk's end)"
        )
    if stopped_at < plan_end - END_TOLERANCE:
        return f"the simulation stopped at {stopped_at:.3f} s of the planned {plan_end:.3f} s"
    return ""


def fell(
    initial_height: ArrayLike,
    height: ArrayLike,
    tilt: ArrayLike,
    *,
    height_fraction: float = FALL_HEIGHT_FRACTION,
    max_tilt: float = FALL_TILT,
) -> Any:
    """The fall rule: pelvis below a share of its first height, or tilted too far.

    Element-wise on arrays (the report), a single bool on floats (the runner).

    Args:
        initial_height: Pelvis height at the start [m].
        height: Pelvis height now [m].
        tilt: Pelvis tilt from upright now [rad].
        height_fraction: Share of the initial height below which the robot fell [1].
        max_tilt: Tilt above which the robot fell [rad].
    """
    return (np.asarray(height) < height_fraction * np.asarray(initial_height)) | (
        np.asarray(tilt) > max_tilt
    )


def tilt_from_quaternion(x: ArrayLike, y: ArrayLike) -> Any:
    """Angle between the body z axis and the world z axis [rad], from the quaternion's x, y.

    (The z component of the body z axis in the world is 1 - 2 (x^2 + y^2).)
    """
    x, y = np.asarray(x), np.asarray(y)
    return np.arccos(np.clip(1.0 - 2.0 * (x**2 + y**2), -1.0, 1.0))
