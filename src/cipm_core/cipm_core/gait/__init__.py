"""Walking-pattern generation with the LIPM, CIPM and IPM pendulum models (no rclpy).

Typical use::

    import cipm_core.wholebody  # the robot check plan_walk runs by default (feasibility=ROBOT)
    from cipm_core.gait import CipmParameters, GaitParameters, plan_walk

    walk = plan_walk(GaitParameters(step_length=0.10, step_period=0.8), CipmParameters())

A walk whose subject is the point mass alone passes ``feasibility=POINT_MASS_ONLY``
(:mod:`cipm_core.gait.robot_check`).

The names below load on first use (PEP 562): a process that needs one module of the package
(``cipm_core.gait.trajectory`` in the simulator, IK and energy nodes) does not pay for the
others, whose SciPy integrators alone take about 0.5 s to import.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

# Public name -> the module of this package that defines it.
_SOURCES = {
    "Cipm": "cipm",
    "CipmArc": "cipm",
    "CipmParameters": "parameters",
    "Footstep": "trajectory",
    "GaitFeasibility": "robot_check",
    "GaitParameters": "parameters",
    "GaitPlanner": "pattern",
    "Ipm": "ipm",
    "IpmArc": "ipm",
    "IpmParameters": "parameters",
    "LinearizedCipmArc": "cipm",
    "Lipm": "lipm",
    "LipmArc": "lipm",
    "LipmParameters": "parameters",
    "MODELS": "registry",
    "MODEL_NAMES": "registry",
    "ModelParameters": "parameters",
    "ModelSpec": "registry",
    "POINT_MASS_ONLY": "robot_check",
    "PendulumModel": "pendulum",
    "Phase": "pattern",
    "ROBOT": "robot_check",
    "SingleSupportAnalysis": "analysis",
    "SingleSupportArc": "pendulum",
    "SteadyStep": "pendulum",
    "SupportPhase": "trajectory",
    "WalkTrajectory": "trajectory",
    "analyze_single_supports": "analysis",
    "leg_force": "analysis",
    "leg_length": "analysis",
    "leg_length_rate": "analysis",
    "make_model": "registry",
    "model_parameters": "registry",
    "model_spec": "registry",
    "plan_walk": "pattern",
    "point_mass_zmp": "analysis",
    "stance_pivot": "analysis",
    "support_margin": "analysis",
    "validate_reach": "pattern",
    "work_integral": "analysis",
}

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


def __getattr__(name: str) -> Any:
    """Load the module of a public name on first access and keep the name here."""
    try:
        module = _SOURCES[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
