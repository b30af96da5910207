"""The exception hierarchy has one root."""

import pytest

import cipm_core
from cipm_core.errors import CipmError


@pytest.mark.parametrize(
    "error",
    [
        cipm_core.ParameterError,
        cipm_core.InfeasibleStepError,
        cipm_core.UnreachableError,
        cipm_core.JointLimitError,
        cipm_core.MessageError,
        cipm_core.SimulationError,
    ],
)
def test_every_error_derives_from_cipm_error(error: type[Exception]) -> None:
    """Catching CipmError catches every error the project raises on purpose."""
    assert issubclass(error, CipmError)
