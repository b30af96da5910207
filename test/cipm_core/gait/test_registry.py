"""The model registry is the one list of models, and builds and sizes each of them."""

import pytest

from cipm_core.errors import ParameterError
from cipm_core.gait import (
    MODEL_NAMES,
    MODELS,
    CipmParameters,
    make_model,
    model_parameters,
    model_spec,
)


def test_registry_lists_the_three_models() -> None:
    """LIPM, CIPM and IPM are registered under their command-line names."""
    assert MODEL_NAMES == ("lipm", "cipm", "ipm")
    assert {spec.size_field for spec in MODELS.values()} == {"com_height", "radius"}


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_parameters_round_trip_through_the_registry(name: str) -> None:
    """model_parameters sets the size field; model_spec finds the entry again from them."""
    parameters = model_parameters(name, 0.2)
    spec = model_spec(parameters)
    assert spec.name == name
    assert getattr(parameters, spec.size_field) == 0.2
    assert isinstance(make_model(parameters), spec.model_class)
    assert spec.default_size() == getattr(spec.parameters_class(), spec.size_field)


def test_unknown_model_names_the_allowed_ones() -> None:
    """An unknown name is a ParameterError listing the registered names."""
    with pytest.raises(ParameterError, match="lipm, cipm, ipm"):
        model_parameters("spring", 0.2)


def test_unknown_parameters_type_is_refused() -> None:
    """Parameters that are not a registered model's are refused by make_model."""
    with pytest.raises(ParameterError, match="not the parameters"):
        make_model(object())  # type: ignore[arg-type]


def test_size_refused_by_the_parameters_is_a_parameter_error() -> None:
    """A size the model's own validation refuses raises its ParameterError."""
    with pytest.raises(ParameterError):
        model_parameters("cipm", -1.0)
    assert model_parameters("cipm") == CipmParameters()
