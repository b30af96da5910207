"""Frozen dataclasses as ROS 2 parameters, validated so that a bad value is refused.

A node keeps its settings in frozen dataclasses whose ``__post_init__`` raises
:class:`~cipm_core.errors.ParameterError`. :class:`DataclassParameters` declares one ROS
parameter per field (``<prefix>.<field>``, nested dataclasses as ``<prefix>.<field>.<sub>``)
with a ParameterDescriptor (description, FloatingPointRange / IntegerRange, read-only flag),
reads the values the node was started with (YAML overrides), and on ``ros2 param set`` builds
the new dataclass first: if that raises, the set is refused with the error message as reason
and the node keeps its previous value.

The descriptions default to the dataclass docstring's Google-style ``Attributes:`` entries,
so a documented dataclass needs nothing more. What a descriptor advertises is what is
accepted: a field's metadata ``{"range": (low, high)}`` is a closed interval every value of
which the dataclass's own validation accepts (alone, the other fields at their defaults);
``{"choices": (...)}`` names every value of an enumerated field (``ros2 param describe``
shows them as ``additional_constraints``, and any other value is refused, with them); and
``{"constraint": "..."}`` states a rule that no range can hold (one that depends on another
parameter or on the robot), also shown in ``additional_constraints``.

The pure helpers (:func:`flatten_dataclass`, :func:`replace_from_flat`,
:func:`attribute_descriptions`) do not touch rclpy.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)

from cipm_core.errors import ParameterError

T = TypeVar("T")

Range = tuple[float, float] | tuple[float, float, float]

_SCALAR_TYPES = (bool, int, float, str)


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _leaf_fields(
    instance: Any, prefix: str = "", excluded: frozenset[str] = frozenset()
) -> Iterator[tuple[str, Any, dataclasses.Field[Any], Any]]:
    """Every leaf field of a nested dataclass instance, in field order.

    Yields:
        ``(flattened name, the dataclass instance owning the field, the field, its value)``;
        init=False fields and the names in ``excluded`` (leaves or whole nested dataclasses)
        are skipped.
    """
    for f in dataclasses.fields(instance):
        if not f.init:
            continue
        value = getattr(instance, f.name)
        name = _join(prefix, f.name)
        if name in excluded:
            continue
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            yield from _leaf_fields(value, name, excluded)
        else:
            yield name, instance, f, value


def _check_supported(name: str, value: Any) -> None:
    """Raise TypeError unless the value can be a ROS parameter."""
    if isinstance(value, _SCALAR_TYPES):
        return
    if isinstance(value, tuple) and value:
        kinds = {type(v) for v in value}
        if len(kinds) == 1 and next(iter(kinds)) in _SCALAR_TYPES:
            return
    raise TypeError(
        f"field {name} = {value!r} cannot be a ROS parameter; allowed: bool, int, float, str,"
        " or a non-empty tuple of one of them"
    )


def flatten_dataclass(
    instance: Any, prefix: str = "", exclude: Iterable[str] = ()
) -> dict[str, Any]:
    """Map every leaf field of a (possibly nested) dataclass instance to its parameter name.

    Args:
        instance: A dataclass instance; nested dataclass fields are flattened with dots.
        prefix: Name prefix (e.g. ``"gait"``), empty for none.
        exclude: Full (prefixed) names of fields to leave out, leaves or whole nested
            dataclasses (they keep their values and are not parameters).

    Returns:
        ``{"<prefix>.<field>[.<sub>]": value}`` in field order.

    Raises:
        TypeError: If ``instance`` is not a dataclass or a field type is not supported.
    """
    if not dataclasses.is_dataclass(instance) or isinstance(instance, type):
        raise TypeError(f"{instance!r} is not a dataclass instance")
    flat: dict[str, Any] = {}
    for name, _owner, _field, value in _leaf_fields(instance, prefix, frozenset(exclude)):
        _check_supported(name, value)
        flat[name] = value
    return flat


def _coerce(template: Any, value: Any, name: str) -> Any:
    """Convert a ROS parameter value to the Python type of the field's current value."""
    if isinstance(template, tuple):
        element = type(template[0])
        return tuple(element(v) for v in value)
    if isinstance(template, bool):
        if not isinstance(value, bool):
            raise ParameterError(f"{name} must be a bool; got {value!r}")
        return value
    if isinstance(template, float):
        result = float(value)
        if not math.isfinite(result):
            raise ParameterError(f"{name} = {result} is not finite; a finite number is required")
        return result
    return type(template)(value)


def replace_from_flat(instance: T, values: Mapping[str, Any], prefix: str = "") -> T:
    """Build a new dataclass from an old one and changed leaf values.

    Runs the dataclasses' ``__post_init__`` validation, so an invalid combination raises.

    Args:
        instance: Current value (a frozen dataclass instance, possibly nested).
        values: Changed leaves, keyed by their flattened names (as from
            :func:`flatten_dataclass` with the same prefix); unknown keys are ignored.
        prefix: Name prefix used when flattening.

    Returns:
        The new instance (``instance`` itself if nothing changed).

    Raises:
        ParameterError: If the new values are invalid (from ``__post_init__``, or a
            non-finite float).
    """
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(instance):  # type: ignore[arg-type]
        if not f.init:
            continue
        current = getattr(instance, f.name)
        name = _join(prefix, f.name)
        if dataclasses.is_dataclass(current) and not isinstance(current, type):
            new = replace_from_flat(current, values, name)
            if new is not current:
                changes[f.name] = new
        elif name in values:
            changes[f.name] = _coerce(current, values[name], name)
    if not changes:
        return instance
    try:
        return dataclasses.replace(instance, **changes)  # type: ignore[type-var]
    except ParameterError:
        raise
    except (TypeError, ValueError) as error:
        raise ParameterError(str(error)) from error


_ATTRIBUTE_LINE = re.compile(r"^(\s*)(\w+)(?:\s*\([^)]*\))?:\s*(.*)$")


def attribute_descriptions(cls: type) -> dict[str, str]:
    """Read the Google-style ``Attributes:`` section of a class docstring.

    Args:
        cls: The class.

    Returns:
        ``{attribute: description}`` with continuation lines joined by spaces; empty if the
        class has no such section.
    """
    doc = cls.__doc__ or ""
    lines = doc.expandtabs().splitlines()
    result: dict[str, str] = {}
    in_section = False
    entry_indent: int | None = None
    current: str | None = None
    for line in lines:
        stripped = line.strip()
        if stripped == "Attributes:":
            in_section = True
            entry_indent = None
            current = None
            continue
        if not in_section:
            continue
        if not stripped:
            continue
        indent = len(line) - len(line.lstrip())
        if entry_indent is None:
            entry_indent = indent
        if indent < entry_indent:
            break  # end of the section
        match = _ATTRIBUTE_LINE.match(line)
        if indent == entry_indent and match:
            current = match.group(2)
            result[current] = match.group(3).strip()
        elif current is not None and indent > entry_indent:
            result[current] = (result[current] + " " + stripped).strip()
        else:
            break
    return result


def _flat_descriptions(instance: Any, prefix: str = "") -> dict[str, str]:
    """Docstring descriptions of every leaf, keyed by flattened name."""
    docs: dict[type, dict[str, str]] = {}  # one docstring parse per dataclass type
    result: dict[str, str] = {}
    for name, owner, f, _value in _leaf_fields(instance, prefix):
        text = f.metadata.get("description") if f.metadata else None
        if not text:
            if type(owner) not in docs:
                docs[type(owner)] = attribute_descriptions(type(owner))
            text = docs[type(owner)].get(f.name, "")
        result[name] = str(text)
    return result


def _flat_metadata(instance: Any, key: str, prefix: str = "") -> dict[str, Any]:
    """The field metadata ``key`` of every leaf that has it, keyed by flattened name."""
    return {
        name: f.metadata[key]
        for name, _owner, f, _value in _leaf_fields(instance, prefix)
        if f.metadata and key in f.metadata
    }


def constraints_text(choices: Sequence[Any] | None, constraint: str | None) -> str:
    """The ``additional_constraints`` of a descriptor: the choices, then the rule."""
    parts = []
    if choices:
        parts.append("one of: " + ", ".join(str(c) for c in choices))
    if constraint:
        parts.append(constraint)
    return "; ".join(parts)


def _flat_ranges(instance: Any, prefix: str = "") -> dict[str, Range]:
    """Ranges given as dataclass field metadata ``{"range": (low, high[, step])}``."""
    return {
        name: tuple(f.metadata["range"])
        for name, _owner, f, _value in _leaf_fields(instance, prefix)
        if f.metadata and "range" in f.metadata
    }


def make_descriptor(
    name: str,
    value: Any,
    description: str,
    value_range: Range | None,
    read_only: bool,
    constraints: str = "",
) -> Any:
    """Build the rcl_interfaces ParameterDescriptor of one parameter.

    Args:
        name: Parameter name.
        value: Default value (its type decides integer or floating-point range).
        description: Human-readable description (with units).
        value_range: ``(low, high)`` or ``(low, high, step)``, inclusive, or ``None``.
        read_only: Whether the parameter can only be set at start-up.
        constraints: ``additional_constraints`` text (choices, rules no range can hold).

    Returns:
        The ParameterDescriptor.

    Raises:
        TypeError: If a range is given for a parameter that is not int or float.
        ParameterError: If the default value lies outside its range.
    """
    descriptor = ParameterDescriptor(
        description=description, read_only=read_only, additional_constraints=constraints
    )
    if value_range is None:
        return descriptor
    low, high = value_range[0], value_range[1]
    step = value_range[2] if len(value_range) == 3 else 0
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"range given for {name} = {value!r}; ranges apply to int and float")
    if not low <= value <= high:
        raise ParameterError(f"default {name} = {value} lies outside its range [{low}, {high}]")
    if isinstance(value, int):
        descriptor.integer_range = [
            IntegerRange(from_value=int(low), to_value=int(high), step=int(step))
        ]
    else:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(low), to_value=float(high), step=float(step))
        ]
    return descriptor


def _ros_value(value: Any) -> Any:
    """Tuples go to ROS as lists (rclpy infers the array type from them)."""
    return list(value) if isinstance(value, tuple) else value


class DataclassParameters(Generic[T]):
    """A frozen dataclass bound to the ROS parameters of a node.

    Construction declares the parameters (taking start-up overrides into account) and
    registers the validation callbacks. ``value`` is always a valid instance: a rejected
    ``set_parameters`` leaves it unchanged and returns ``successful=False`` with the
    :class:`~cipm_core.errors.ParameterError` message as reason.

    Args:
        node: The rclpy node.
        prefix: Parameter name prefix (``""`` for none).
        instance: Default value; its fields are the parameters.
        descriptions: Description per field (flattened name without the prefix, e.g.
            ``"com_height"`` or ``"motor.resistance"``); defaults to the dataclass docstring.
        ranges: ``(low, high[, step])`` per field, same keys; also read from field metadata
            ``{"range": ...}``.
        read_only: Fields that cannot change after start-up, same keys.
        on_change: Called with the new instance after a successful run-time change.
        exclude: Fields that are not parameters (they keep their default), same keys; for
            field types a ROS parameter cannot hold (None, empty tuples, nested objects).
        validator: Called with every candidate instance, the start-up one included; raises
            ParameterError to refuse it (a check that needs what the node knows).

    Raises:
        ParameterError: If the start-up values (defaults plus overrides) are invalid.
    """

    def __init__(
        self,
        node: Any,
        prefix: str,
        instance: T,
        descriptions: Mapping[str, str] | None = None,
        ranges: Mapping[str, Range] | None = None,
        read_only: Iterable[str] = (),
        on_change: Callable[[T], None] | None = None,
        exclude: Iterable[str] = (),
        validator: Callable[[T], None] | None = None,
    ) -> None:
        self._node = node
        self._prefix = prefix
        self._on_change = on_change
        self._validator = validator
        flat = flatten_dataclass(instance, prefix, {_join(prefix, key) for key in exclude})
        docs = _flat_descriptions(instance, prefix)
        field_ranges = {k: v for k, v in _flat_ranges(instance, prefix).items() if k in flat}
        for key, text in (descriptions or {}).items():
            docs[_join(prefix, key)] = text
        for key, value_range in (ranges or {}).items():
            field_ranges[_join(prefix, key)] = value_range
        fixed = {_join(prefix, key) for key in read_only}
        self._choices = {
            k: tuple(v) for k, v in _flat_metadata(instance, "choices", prefix).items()
        }
        rules = _flat_metadata(instance, "constraint", prefix)
        docs = {name: text for name, text in docs.items() if name in flat}
        unknown = (set(field_ranges) | fixed) - set(flat)
        if unknown:
            raise TypeError(f"descriptions/ranges/read_only name unknown fields {sorted(unknown)}")
        self._names = frozenset(flat)
        declared: dict[str, Any] = {}
        for name, default in flat.items():
            descriptor = make_descriptor(
                name, default, docs.get(name, ""), field_ranges.get(name), name in fixed,
                constraints_text(self._choices.get(name), rules.get(name)),
            )
            parameter = node.declare_parameter(name, _ros_value(default), descriptor)
            declared[name] = parameter.value
        self._check_choices(declared)
        self._value: T = replace_from_flat(instance, declared, prefix)
        if validator is not None:
            validator(self._value)  # start-up values the node cannot use: refuse to start
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._commit)

    @property
    def value(self) -> T:
        """The current, valid instance."""
        return self._value

    @property
    def names(self) -> frozenset[str]:
        """The full names of the parameters this binding owns."""
        return self._names

    def _check_choices(self, values: Mapping[str, Any]) -> None:
        """Refuse a value of an enumerated field that is not one of its choices."""
        for name, value in values.items():
            choices = self._choices.get(name)
            if choices and value not in choices:
                raise ParameterError(
                    f"{name} {value!r} is not allowed; allowed: {', '.join(map(str, choices))}"
                )

    def _mine(self, parameters: Sequence[Any]) -> dict[str, Any]:
        return {p.name: p.value for p in parameters if p.name in self._names}

    def _validate(self, parameters: list[Any]) -> Any:
        """on-set-parameters callback: accept only values that build a valid instance."""
        mine = self._mine(parameters)
        if not mine:
            return SetParametersResult(successful=True)
        try:
            self._check_choices(mine)
            new = replace_from_flat(self._value, mine, self._prefix)
            if self._validator is not None:
                self._validator(new)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _commit(self, parameters: list[Any]) -> None:
        """post-set-parameters callback: adopt the instance validated for these values."""
        mine = self._mine(parameters)
        if not mine:
            return
        new = replace_from_flat(self._value, mine, self._prefix)
        if new is self._value:
            return
        self._value = new
        if self._on_change is not None:
            self._on_change(new)


def declare_parameters_from_dataclass(
    node: Any,
    prefix: str,
    instance: T,
    descriptions: Mapping[str, str] | None = None,
    ranges: Mapping[str, Range] | None = None,
    read_only: Iterable[str] = (),
    on_change: Callable[[T], None] | None = None,
    exclude: Iterable[str] = (),
    validator: Callable[[T], None] | None = None,
) -> DataclassParameters[T]:
    """Declare one ROS parameter per dataclass field and validate run-time changes.

    Shorthand for :class:`DataclassParameters`; see there for the arguments.

    Args:
        node: The rclpy node.
        prefix: Parameter name prefix (``""`` for none).
        instance: Default value.
        descriptions: Description per field; defaults to the dataclass docstring.
        ranges: ``(low, high[, step])`` per field.
        read_only: Fields fixed after start-up.
        on_change: Called with the new instance after a successful change.
        exclude: Fields that are not parameters.
        validator: A check beyond the dataclass's own (one that needs what the node knows,
            e.g. the robot); it raises ParameterError to refuse a start-up value or a change
            (the old value is kept).

    Returns:
        The binding; ``binding.value`` is the current instance.

    Raises:
        ParameterError: If the start-up values are invalid.
    """
    return DataclassParameters(
        node, prefix, instance, descriptions, ranges, read_only, on_change, exclude, validator
    )
