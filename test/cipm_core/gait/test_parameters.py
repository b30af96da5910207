"""Bad input raises the project's exceptions, naming the parameter."""

from __future__ import annotations

import math

import pytest

from cipm_core.errors import CipmError, InfeasibleStepError, ParameterError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    Cipm,
    CipmParameters,
    GaitParameters,
    GaitPlanner,
    IpmParameters,
    LipmParameters,
)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("step_length", 0.0),
        ("step_period", 0.0),
        ("step_period", -1.0),
        ("double_support_ratio", 0.0),
        ("double_support_ratio", 1.0),
        ("double_support_ratio", 1.5),
        ("foot_separation", 0.0),
        ("swing_height", -0.01),
        ("dt", 0.0),
        ("dt", 0.1),
        ("num_steps", 1),
        ("mass", 0.0),
        ("gravity", -9.81),
        ("step_length", math.nan),
        ("step_period", math.inf),
        ("dt", math.nan),
        ("swing_height", 0.3),
    ],
)
def test_invalid_gait_parameter_raises_with_its_name(field: str, value: float) -> None:
    """Each invalid GaitParameters field raises ParameterError whose message names it."""
    with pytest.raises(ParameterError, match=field):
        GaitParameters(**{field: value})


@pytest.mark.parametrize(
    ("factory", "field"),
    [
        (lambda v: LipmParameters(com_height=v), "com_height"),
        (lambda v: CipmParameters(radius=v), "radius"),
        (lambda v: IpmParameters(radius=v), "radius"),
    ],
)
@pytest.mark.parametrize("value", [0.0, -0.2, math.nan, math.inf])
def test_invalid_model_parameter_raises(factory: object, field: str, value: float) -> None:
    """Non-positive or non-finite heights and radii raise ParameterError naming the field."""
    with pytest.raises(ParameterError, match=field):
        factory(value)  # type: ignore[operator]


@pytest.mark.parametrize(
    ("model", "field"),
    [
        (LipmParameters(com_height=0.25), "com_height"),
        (CipmParameters(radius=0.24), "radius"),
        (IpmParameters(radius=0.3), "radius"),
    ],
)
def test_height_the_leg_cannot_reach_is_refused(model: object, field: str) -> None:
    """A height or radius at or beyond max_leg_length raises ParameterError naming it."""
    with pytest.raises(ParameterError, match=f"{field}.*max_leg_length"):
        GaitPlanner(GaitParameters(), model, feasibility=POINT_MASS_ONLY)  # type: ignore[arg-type]


def test_step_beyond_reach_is_infeasible() -> None:
    """A step whose legs would need more than max_leg_length raises InfeasibleStepError."""
    with pytest.raises(InfeasibleStepError, match="step_length.*max_leg_length"):
        GaitPlanner(GaitParameters(step_length=0.2), LipmParameters(), feasibility=POINT_MASS_ONLY)


def test_cipm_needs_half_excursion_below_radius() -> None:
    """CIPM: a step needing a >= r raises InfeasibleStepError mentioning a < r."""
    with pytest.raises(InfeasibleStepError, match="a < r"):
        Cipm(CipmParameters(radius=0.05)).steady_step(0.5, 0.06, 0.64, 0.16)


@pytest.mark.parametrize("linearized", [False, True])
def test_cipm_lateral_coefficient_must_be_positive(linearized: bool) -> None:
    """CIPM: a step so fast that 3 g cos(phi) - 2C <= 0 raises InfeasibleStepError."""
    model = Cipm(CipmParameters(linearized=linearized))
    with pytest.raises(InfeasibleStepError, match=r"3 g cos\(phi\) - 2C"):
        model.steady_step(0.2, 0.06, 0.1, 0.02)


@pytest.mark.parametrize("bad", [(math.nan, 0.0), (0.0, math.inf)])
def test_non_finite_boundary_is_refused(bad: tuple[float, float]) -> None:
    """solve() rejects NaN/inf boundary positions with ParameterError."""
    with pytest.raises(ParameterError, match="finite"):
        Cipm().solve(bad, (0.03, -0.02), 0.64)


def test_errors_share_the_root() -> None:
    """Every error raised on purpose derives from CipmError."""
    assert issubclass(ParameterError, CipmError) and issubclass(InfeasibleStepError, CipmError)
