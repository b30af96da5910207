"""The robot check a planner takes: what :class:`~cipm_core.gait.pattern.GaitPlanner` calls.

The gait package plans point-mass walks and knows the robot only through this protocol: a
check that refuses a gait before it is walked (:meth:`GaitFeasibility.require_gait`) and
judges a planned chunk (:meth:`GaitFeasibility.check_walk`). The robot's own check,
:class:`cipm_core.wholebody.feasibility.RobotFeasibility` (the whole-body IK over every
sample, within the joint limits and the knee margin), lives in the whole-body layer above
this package, which imports the planner, not the other way round.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.parameters import GaitParameters, ModelParameters
from cipm_core.gait.pendulum import PendulumModel
from cipm_core.gait.trajectory import WalkTrajectory

__all__ = ["FeasibilityVerdict", "GaitFeasibility"]


class FeasibilityVerdict(Protocol):
    """What a check says of a walk or chunk: feasible or not, and why not in words."""

    @property
    def feasible(self) -> bool:
        """Whether the robot can do it."""

    @property
    def message(self) -> str:
        """The first breach in words ("" if feasible)."""


@runtime_checkable
class GaitFeasibility(Protocol):
    """A robot-true check of gaits and chunks, as the planner calls it."""

    def require_gait(
        self,
        gait: GaitParameters,
        model: PendulumModel | ModelParameters,
        rotation: FootRotationParameters | None = None,
    ) -> FeasibilityVerdict:
        """Refuse, before it is walked, a gait whose walk the robot cannot do.

        Raises:
            InfeasibleStepError: The robot cannot do a chunk of the gait's walk.
        """

    def check_walk(self, walk: WalkTrajectory) -> FeasibilityVerdict:
        """The verdict on one planned chunk (or a whole walk)."""
