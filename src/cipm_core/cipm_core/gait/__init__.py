"""Walking-pattern generation with the LIPM, CIPM and IPM pendulum models (no rclpy).

Typical use::

    import cipm_core.wholebody  # the robot check plan_walk runs by default (feasibility=ROBOT)
    from cipm_core.gait import CipmParameters, GaitParameters, plan_walk

    walk = plan_walk(GaitParameters(step_length=0.10, step_period=0.8), CipmParameters())

A walk whose subject is the point mass alone passes ``feasibility=POINT_MASS_ONLY``
(:mod:`cipm_core.gait.robot_check`).
"""

from cipm_core.gait.analysis import (
    SingleSupportAnalysis,
    analyze_single_supports,
    leg_force,
    leg_length,
    leg_length_rate,
    point_mass_zmp,
    stance_pivot,
    support_margin,
    work_integral,
)
from cipm_core.gait.cipm import Cipm, CipmArc, LinearizedCipmArc
from cipm_core.gait.ipm import Ipm, IpmArc
from cipm_core.gait.lipm import Lipm, LipmArc
from cipm_core.gait.parameters import (
    CipmParameters,
    GaitParameters,
    IpmParameters,
    LipmParameters,
    ModelParameters,
)
from cipm_core.gait.pattern import GaitPlanner, Phase, plan_walk, validate_reach
from cipm_core.gait.pendulum import PendulumModel, SingleSupportArc, SteadyStep
from cipm_core.gait.registry import (
    MODEL_NAMES,
    MODELS,
    ModelSpec,
    make_model,
    model_parameters,
    model_spec,
)
from cipm_core.gait.robot_check import POINT_MASS_ONLY, ROBOT, GaitFeasibility
from cipm_core.gait.trajectory import Footstep, SupportPhase, WalkTrajectory

__all__ = [
    "Cipm",
    "CipmArc",
    "CipmParameters",
    "Footstep",
    "GaitFeasibility",
    "GaitParameters",
    "GaitPlanner",
    "Ipm",
    "IpmArc",
    "IpmParameters",
    "LinearizedCipmArc",
    "Lipm",
    "LipmArc",
    "LipmParameters",
    "MODELS",
    "MODEL_NAMES",
    "POINT_MASS_ONLY",
    "ROBOT",
    "ModelParameters",
    "ModelSpec",
    "PendulumModel",
    "Phase",
    "SingleSupportAnalysis",
    "SingleSupportArc",
    "SteadyStep",
    "SupportPhase",
    "WalkTrajectory",
    "analyze_single_supports",
    "leg_force",
    "leg_length",
    "leg_length_rate",
    "make_model",
    "model_parameters",
    "model_spec",
    "plan_walk",
    "point_mass_zmp",
    "stance_pivot",
    "support_margin",
    "validate_reach",
    "work_integral",
]
