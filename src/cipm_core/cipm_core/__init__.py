"""cipm_core: the pure library of cipm (no ROS import anywhere in this package).

Subpackages and modules:
    errors: the one exception hierarchy (:class:`CipmError` and its subclasses).
    gait: LIPM, CIPM and IPM single supports, the walking pattern, online planning, analysis.
    robot: the URDF and what is derived from it (description, kinematics, IK, multibody ZMP).
    fairness: the rule that sizes each model's COM height or radius.
    energy: integration of joint torques into the paper's measures.
"""

from cipm_core.errors import (
    CipmError,
    InfeasibleStepError,
    JointLimitError,
    MessageError,
    ParameterError,
    SimulationError,
    UnreachableError,
)

__all__ = [
    "CipmError",
    "InfeasibleStepError",
    "JointLimitError",
    "MessageError",
    "ParameterError",
    "SimulationError",
    "UnreachableError",
]
