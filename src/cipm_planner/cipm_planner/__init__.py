"""cipm_planner: walking patterns from the LIPM, CIPM and IPM pendulum models.

The library part (everything but the ``*_node`` modules) imports no rclpy.
"""

from cipm_planner.errors import (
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
