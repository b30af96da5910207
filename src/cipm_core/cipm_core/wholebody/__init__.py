"""The whole body on a planned walk: the walk IK, the robot check, multibody ZMP tracking.

What needs both the robot (:mod:`cipm_core.robot`: URDF, kinematics, soles) and the gait
(:mod:`cipm_core.gait`: planned walks): dependencies go one way, robot <- gait <- wholebody.

Importing it registers the planner's default check (``feasibility=ROBOT`` of
:func:`~cipm_core.gait.pattern.plan_walk`, :class:`~cipm_core.gait.pattern.GaitPlanner`,
:class:`~cipm_core.gait.online.OnlineWalk`): :func:`.feasibility.default_robot_feasibility`.
"""

from cipm_core.wholebody.feasibility import (
    KNEE_MARGIN,
    FeasibilityResult,
    RobotFeasibility,
    check_gait_feasibility,
    check_walk_feasibility,
    default_robot_feasibility,
    require_feasible,
)
from cipm_core.wholebody.walk_ik import (
    WalkJointPlan,
    leg_reach_margin,
    place_pelvis,
    single_support_knee_angles,
    solve_walk_ik,
    solve_walk_trajectory_ik,
    stance_knee_angle,
)
from cipm_core.wholebody.zmp_tracking import (
    WalkZmpTracking,
    ZmpTrackingParameters,
    ZmpTrackingResult,
    track_multibody_zmp,
    track_walk_zmp,
)

__all__ = [
    "KNEE_MARGIN",
    "FeasibilityResult",
    "RobotFeasibility",
    "WalkJointPlan",
    "WalkZmpTracking",
    "ZmpTrackingParameters",
    "ZmpTrackingResult",
    "check_gait_feasibility",
    "check_walk_feasibility",
    "default_robot_feasibility",
    "leg_reach_margin",
    "place_pelvis",
    "require_feasible",
    "single_support_knee_angles",
    "solve_walk_ik",
    "solve_walk_trajectory_ik",
    "stance_knee_angle",
    "track_multibody_zmp",
    "track_walk_zmp",
]
