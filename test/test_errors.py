"""The exception hierarchy has one root."""

import pytest

import cipm_planner
from cipm_planner.errors import CipmError


@pytest.mark.parametrize(
    "error",
    [
        cipm_planner.ParameterError,
        cipm_planner.InfeasibleStepError,
        cipm_planner.UnreachableError,
        cipm_planner.JointLimitError,
        cipm_planner.MessageError,
        cipm_planner.SimulationError,
    ],
)
def test_every_error_derives_from_cipm_error(error: type[Exception]) -> None:
    """Catching CipmError catches every error the project raises on purpose."""
    assert issubclass(error, CipmError)
