"""The model registry: the one list of cipm's pendulum models.

Every place that names, lists, builds or sizes a model (the planner node's ``model``
parameter, the runner's and the experiment's ``--model`` choices, the launch argument, the
fairness rule, the benchmarks) reads :data:`MODELS`; adding a model is one entry here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from cipm_core.constants import GRAVITY
from cipm_core.errors import ParameterError
from cipm_core.gait.cipm import Cipm
from cipm_core.gait.ipm import Ipm
from cipm_core.gait.lipm import Lipm
from cipm_core.gait.parameters import (
    CipmParameters,
    IpmParameters,
    LipmParameters,
    ModelParameters,
)
from cipm_core.gait.pendulum import PendulumModel
from cipm_core.validation import real


@dataclass(frozen=True)
class ModelSpec:
    """One pendulum model of the family.

    Attributes:
        name: Its name in parameters, configs and on the command line (``lipm``, ...).
        label: Its name in tables and figures (``LIPM``, ...).
        parameters_class: Its parameters dataclass.
        model_class: The :class:`PendulumModel` built from those parameters.
        size_field: The parameter that sets its height: ``com_height`` (h) or ``radius`` (r)
            [m].
    """

    name: str
    label: str
    parameters_class: type[ModelParameters]
    model_class: type[PendulumModel]
    size_field: str

    def parameters(self, size: float | None = None) -> ModelParameters:
        """The model's parameters, defaults except ``size_field`` = ``size`` [m] if given."""
        if size is None:
            return self.parameters_class()
        size_only: dict[str, float] = {self.size_field: real(self.size_field, size, "m")}
        return self.parameters_class(**size_only)  # type: ignore[arg-type]

    def default_size(self) -> float:
        """The default of ``size_field`` [m]."""
        return float(getattr(self.parameters_class(), self.size_field))


MODELS: Mapping[str, ModelSpec] = MappingProxyType(
    {
        spec.name: spec
        for spec in (
            ModelSpec("lipm", "LIPM", LipmParameters, Lipm, "com_height"),
            ModelSpec("cipm", "CIPM", CipmParameters, Cipm, "radius"),
            ModelSpec("ipm", "IPM", IpmParameters, Ipm, "radius"),
        )
    }
)
MODEL_NAMES: tuple[str, ...] = tuple(MODELS)


def model_spec(model: str | ModelParameters) -> ModelSpec:
    """The registry entry of a model name or of a parameters object.

    Raises:
        ParameterError: For a name or type that is not in the registry.
    """
    if isinstance(model, str):
        spec = MODELS.get(model)
        if spec is None:
            raise ParameterError(f"model {model!r} unknown; allowed: {', '.join(MODEL_NAMES)}")
        return spec
    for spec in MODELS.values():
        if type(model) is spec.parameters_class:
            return spec
    raise ParameterError(
        f"model {model!r} is not the parameters of one of {', '.join(MODEL_NAMES)}"
    )


def model_parameters(model: str, size: float | None = None) -> ModelParameters:
    """The parameters of ``model`` with its size field (h or r) = ``size`` [m] if given.

    Raises:
        ParameterError: Unknown model, or a size its parameters refuse.
    """
    return model_spec(model).parameters(size)


def make_model(model: PendulumModel | ModelParameters, gravity: float = GRAVITY) -> PendulumModel:
    """Build a pendulum model from its parameters (a model is returned unchanged).

    Args:
        model: A model, or the parameters of a registered model.
        gravity: g [m/s^2].

    Returns:
        The model.

    Raises:
        ParameterError: Unknown type, a gravity that is not a finite number > 0, or a model
            whose gravity differs from ``gravity``.
    """
    if not real("gravity", gravity, "m/s^2") > 0.0:
        raise ParameterError(f"gravity {gravity} m/s^2 is not allowed; it must be > 0 m/s^2")
    if isinstance(model, PendulumModel):
        if model.gravity != gravity:
            raise ParameterError(
                f"model gravity {model.gravity} m/s^2 differs from gravity {gravity} m/s^2"
            )
        return model
    spec = model_spec(model)
    return spec.model_class(model, gravity)  # type: ignore[call-arg]
