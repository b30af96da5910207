"""The robot check a planner takes: what :class:`~cipm_core.gait.pattern.GaitPlanner` calls.

The gait package plans point-mass walks and knows the robot only through this protocol: a
check that refuses a gait before it is walked (:meth:`GaitFeasibility.require_gait`) and
judges a planned chunk (:meth:`GaitFeasibility.check_walk`). The robot's own check,
:class:`cipm_core.wholebody.feasibility.RobotFeasibility` (the whole-body IK over every
sample, within the joint limits and the knee margin), lives in the whole-body layer above
this package, which imports the planner, not the other way round.

The ``feasibility`` argument of :func:`~cipm_core.gait.pattern.plan_walk`,
:class:`~cipm_core.gait.pattern.GaitPlanner` and :class:`~cipm_core.gait.online.OnlineWalk`
is one of:

* :data:`ROBOT`, the default: the project's own robot, the default ``RobotFeasibility`` of the
  suite's URDF, which :mod:`cipm_core.wholebody` registers here when it is imported (so the
  default works wherever the whole-body layer is loaded; without it the planner raises and
  says how to fix it, it never skips the check);
* a :class:`GaitFeasibility` of the caller's (another robot, margin or setting);
* :data:`POINT_MASS_ONLY` (``None``): no robot check, the point-mass reach check only.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from typing import Final, Protocol, runtime_checkable

from cipm_core.errors import ParameterError
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.parameters import GaitParameters, ModelParameters
from cipm_core.gait.pendulum import PendulumModel
from cipm_core.gait.trajectory import WalkTrajectory

__all__ = [
    "POINT_MASS_ONLY",
    "ROBOT",
    "DefaultCheck",
    "FeasibilityVerdict",
    "GaitFeasibility",
    "register_default_feasibility",
    "resolve_feasibility",
]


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


class DefaultCheck(enum.Enum):
    """The check the registered default provider gives (:func:`register_default_feasibility`)."""

    ROBOT = "robot"


ROBOT: Final = DefaultCheck.ROBOT
"""Check on the project's robot (the default): what :mod:`cipm_core.wholebody` registers, the
default ``RobotFeasibility`` of the suite's URDF (the whole-body IK of every sample, every joint
within its URDF angle and velocity limits, every knee bent by the 15 deg margin)."""

POINT_MASS_ONLY: Final = None
"""No robot check: only the point-mass reach check (``|COM - pivot| <= max_leg_length``).

It does not check the robot's IK (the whole-body COM placement, each leg's reach with its hip
offsets and ankle height), the joint angle and velocity limits, or the knee margin: a walk it
accepts near the limit may be one the robot cannot do (it overstates the reach by 15-20 mm).
For walks whose subject is the point mass (analysis, planning tests, searches of the limit)."""

#: What a planner's ``feasibility`` argument may be.
FeasibilityChoice = GaitFeasibility | DefaultCheck | None

_default_provider: Callable[[], GaitFeasibility] | None = None


def register_default_feasibility(provider: Callable[[], GaitFeasibility]) -> None:
    """Make ``provider()`` the check that :data:`ROBOT` stands for (the whole-body layer's).

    Args:
        provider: Returns the check (called once per planner built with :data:`ROBOT`).
    """
    global _default_provider
    _default_provider = provider


def resolve_feasibility(feasibility: object) -> GaitFeasibility | None:
    """The check a planner holds for its ``feasibility`` argument (None: point mass only).

    Raises:
        ParameterError: ``feasibility`` is none of :data:`ROBOT`, a :class:`GaitFeasibility`
            and :data:`POINT_MASS_ONLY`; or it is :data:`ROBOT` and no default check is
            registered (the message says how to fix that).
    """
    if feasibility is ROBOT:
        if _default_provider is None:
            raise ParameterError(
                "feasibility=ROBOT (the default) checks every gait and chunk on the project's "
                "robot, but no robot check is registered: import cipm_core.wholebody (it "
                "registers RobotFeasibility of the project's URDF), or pass a check of your own "
                "(feasibility=RobotFeasibility(...)), or turn the check off with "
                "feasibility=POINT_MASS_ONLY (the point-mass reach check only)"
            )
        return _default_provider()
    if feasibility is not None and not isinstance(feasibility, GaitFeasibility):
        raise ParameterError(
            f"feasibility {feasibility!r} ({type(feasibility).__name__}) must be ROBOT, a "
            "GaitFeasibility (require_gait, check_walk: e.g. RobotFeasibility) or "
            "POINT_MASS_ONLY (None)"
        )
    return feasibility
