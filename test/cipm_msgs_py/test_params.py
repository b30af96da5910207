"""Dataclass -> ROS parameter binding of cipm_msgs_py.params."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest

from cipm_core.errors import ParameterError
from cipm_msgs_py.params import (
    attribute_descriptions,
    declare_parameters_from_dataclass,
    flatten_dataclass,
    replace_from_flat,
)


@dataclass(frozen=True)
class Motor:
    """Motor constants.

    Attributes:
        resistance: Winding resistance [ohm].
        gains: Feedback gains, one per axis.
    """

    resistance: float = 2.0  # [ohm]
    gains: tuple[float, ...] = (0.6, 0.02)


@dataclass(frozen=True)
class Settings:
    """Settings of a fake node.

    Attributes:
        com_height: COM height [m], at most
            0.3 m.
        steps: Number of steps.
        model: Pendulum model.
        enabled: Switch.
        motor: Motor constants.
    """

    com_height: float = 0.21  # [m]
    steps: int = 20
    model: str = "cipm"
    enabled: bool = True
    motor: Motor = field(default_factory=Motor)

    def __post_init__(self) -> None:
        if self.com_height > 0.3:
            raise ParameterError(f"com_height {self.com_height} m exceeds the reachable 0.3 m")


def test_flatten_nested_dataclass() -> None:
    """Nested fields flatten to dotted names under the prefix, in field order."""
    flat = flatten_dataclass(Settings(), "gait")
    assert list(flat) == [
        "gait.com_height", "gait.steps", "gait.model", "gait.enabled",
        "gait.motor.resistance", "gait.motor.gains",
    ]
    assert flat["gait.motor.gains"] == (0.6, 0.02)


def test_replace_from_flat_builds_a_new_instance() -> None:
    """Changed leaves, nested ones included, produce a new validated instance."""
    new = replace_from_flat(Settings(), {"g.steps": 10, "g.motor.gains": [1.0, 2.0]}, "g")
    assert new.steps == 10
    assert new.motor.gains == (1.0, 2.0)


def test_replace_from_flat_runs_validation() -> None:
    """An invalid value raises the dataclass's ParameterError."""
    with pytest.raises(ParameterError, match="exceeds"):
        replace_from_flat(Settings(), {"com_height": 0.4})


def test_replace_from_flat_rejects_nan() -> None:
    """A NaN float parameter is rejected, not stored."""
    with pytest.raises(ParameterError, match="not finite"):
        replace_from_flat(Settings(), {"com_height": float("nan")})


def test_attribute_descriptions_joins_continuation_lines() -> None:
    """Docstring attribute entries become descriptions, continuation lines included."""
    docs = attribute_descriptions(Settings)
    assert docs["com_height"] == "COM height [m], at most 0.3 m."
    assert docs["motor"] == "Motor constants."


def test_unsupported_field_type_is_refused() -> None:
    """A field that cannot be a ROS parameter (a dict) raises TypeError."""

    @dataclass(frozen=True)
    class Bad:
        table: dict[str, float] = field(default_factory=dict)

    with pytest.raises(TypeError):
        flatten_dataclass(Bad())


@pytest.fixture
def node(ros_context: Any) -> Iterator[Any]:
    """An rclpy node in the suite's isolated domain."""
    import rclpy
    from rclpy.parameter import Parameter

    n = rclpy.create_node(
        "params_test",
        context=ros_context,
        parameter_overrides=[
            Parameter("gait.steps", value=12),
            Parameter("bad.com_height", value=0.4),
        ],
    )
    yield n
    n.destroy_node()


@pytest.mark.ros
def test_declaration_takes_overrides_descriptions_and_ranges(node: Any) -> None:
    """Declared parameters carry the override value, the docstring text and the range."""
    binding = declare_parameters_from_dataclass(
        node, "gait", Settings(), ranges={"com_height": (0.1, 0.5), "steps": (1, 100)}
    )
    assert binding.value.steps == 12
    descriptor = node.describe_parameter("gait.com_height")
    assert descriptor.description.startswith("COM height [m]")
    assert descriptor.floating_point_range[0].to_value == 0.5
    assert node.describe_parameter("gait.steps").integer_range[0].from_value == 1


@pytest.mark.ros
def test_invalid_set_is_rejected_with_reason_and_keeps_value(node: Any) -> None:
    """A value the dataclass refuses returns the ParameterError message; old value stays."""
    from rclpy.parameter import Parameter

    binding = declare_parameters_from_dataclass(node, "gait", Settings())
    [result] = node.set_parameters([Parameter("gait.com_height", value=0.4)])
    assert not result.successful
    assert "exceeds the reachable 0.3 m" in result.reason
    assert binding.value.com_height == 0.21
    assert node.get_parameter("gait.com_height").value == 0.21


@pytest.mark.ros
def test_out_of_range_set_is_rejected(node: Any) -> None:
    """A value outside the declared range is refused by rclpy with a reason."""
    from rclpy.parameter import Parameter

    binding = declare_parameters_from_dataclass(
        node, "gait", Settings(), ranges={"steps": (1, 100)}
    )
    [result] = node.set_parameters([Parameter("gait.steps", value=500)])
    assert not result.successful
    assert "out of range" in result.reason
    assert binding.value.steps == 12


@pytest.mark.ros
def test_valid_set_updates_value_and_calls_back(node: Any) -> None:
    """A valid change updates the binding and reaches on_change once."""
    from rclpy.parameter import Parameter

    seen: list[Settings] = []
    binding = declare_parameters_from_dataclass(node, "gait", Settings(), on_change=seen.append)
    [result] = node.set_parameters([Parameter("gait.motor.gains", value=[1.0, 0.1])])
    assert result.successful
    assert binding.value.motor.gains == (1.0, 0.1)
    assert [s.motor.gains for s in seen] == [(1.0, 0.1)]


@pytest.mark.ros
def test_invalid_startup_value_raises(node: Any) -> None:
    """A start-up override that the dataclass refuses makes declaration fail loudly."""
    with pytest.raises(ParameterError, match="exceeds"):
        declare_parameters_from_dataclass(node, "bad", Settings())


@dataclass(frozen=True)
class WithOptional:
    """Settings with a field no ROS parameter can hold.

    Attributes:
        damping: Joint damping [N·m·s/rad], None for the URDF's.
        gain: A gain.
    """

    damping: float | None = None
    gain: float = 1.0


def test_excluded_fields_are_not_parameters() -> None:
    """Excluded fields are left out of the flattening and keep their value."""
    assert flatten_dataclass(WithOptional(), "s", exclude=("s.damping",)) == {"s.gain": 1.0}
    with pytest.raises(TypeError):
        flatten_dataclass(WithOptional(), "s")


@pytest.mark.ros
def test_binding_with_exclude(node: Any) -> None:
    """A dataclass with an Optional field binds once that field is excluded."""
    binding = declare_parameters_from_dataclass(node, "s", WithOptional(), exclude=("damping",))
    assert node.has_parameter("s.gain") and not node.has_parameter("s.damping")
    assert binding.value.damping is None
