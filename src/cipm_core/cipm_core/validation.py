"""Checks of the values that enter the library's public entry points (no rclpy).

Every public function and parameter class of cipm_core checks its arguments with these
helpers, so a wrong type, shape, size or a NaN raises a :class:`~cipm_core.errors.CipmError`
subclass that names the argument, the value and what is allowed, instead of a bare
``TypeError`` from deep inside numpy or a NaN result.

A ``bool`` is never a number here (``step_length=True`` is refused), and every limit is
compared so that NaN fails it (``not value <= limit``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import fields
from typing import Any

import numpy as np

from cipm_core.errors import CipmError, ParameterError
from cipm_core.types import FloatArray

MAX_SAMPLES: int = 10_000_000
"""Most samples a walk (and so any one step of it) may have [-]: about 2 GB of arrays."""

_NOT_BOOL = " (a bool is not a number)"
_NUMERIC_KINDS = "iuf"  # numpy dtype kinds taken as numbers: int, unsigned, float


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def is_real(value: object) -> bool:
    """Whether ``value`` is a real number (int or float, numpy ones too), not a bool.

    Args:
        value: Anything.

    Returns:
        True for ints and floats (NaN and inf included), False for bools and the rest.
    """
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def real(
    name: str, value: object, unit: str = "", error: type[CipmError] = ParameterError
) -> float:
    """Check that ``value`` is a finite real number and return it as a float.

    Args:
        name: Argument name for the message.
        value: The value to check.
        unit: Unit for the message, e.g. ``"m"``.
        error: Exception class to raise.

    Returns:
        ``float(value)``; a numpy float of less than double precision as its shortest
        decimal (``numpy.float32(0.1)`` gives 0.1).

    Raises:
        CipmError: ``error``, for a bool, a non-number, NaN, inf or an int too large for a
            float.
    """
    if type(value) is float and math.isfinite(value):
        return value
    suffix = f" {unit}" if unit else ""
    if not is_real(value):
        raise error(
            f"{name} {_shown(value)} ({type(value).__name__}) is not allowed; it must be a "
            f"finite number{suffix}{_NOT_BOOL if isinstance(value, (bool, np.bool_)) else ''}"
        )
    try:
        if isinstance(value, np.floating) and value.dtype.itemsize < 8:
            # A single- or half-precision number means its shortest decimal: float32(0.1)
            # is 0.1, not 0.10000000149011612 (which puts 0.1 s off the 2 ms sample grid).
            number = float(np.format_float_positional(value, unique=True, trim="-"))
        else:
            number = float(value)  # type: ignore[arg-type]
    except (OverflowError, ValueError, TypeError):
        number = math.inf
    if not math.isfinite(number):
        raise error(f"{name} is {_shown(value)}{suffix}; it must be a finite number{suffix}")
    return number


def integer(name: str, value: object, error: type[CipmError] = ParameterError) -> int:
    """Check that ``value`` is an integer (Python or numpy, not a bool) and return it.

    Args:
        name: Argument name for the message.
        value: The value to check.
        error: Exception class to raise.

    Returns:
        ``int(value)``.

    Raises:
        CipmError: ``error``, for anything but an integer.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise error(
            f"{name} {_shown(value)} ({type(value).__name__}) is not allowed; it must be an "
            f"integer{_NOT_BOOL if isinstance(value, (bool, np.bool_)) else ''}"
        )
    return int(value)


def flag(name: str, value: object, error: type[CipmError] = ParameterError) -> bool:
    """Check that ``value`` is a bool and return it.

    Args:
        name: Argument name for the message.
        value: The value to check.
        error: Exception class to raise.

    Returns:
        ``bool(value)``.

    Raises:
        CipmError: ``error``, for anything but True or False.
    """
    if not isinstance(value, (bool, np.bool_)):
        raise error(f"{name} {_shown(value)} must be a bool (True or False)")
    return bool(value)


def check_dataclass_fields(obj: object) -> None:
    """Check every field of a dataclass against its annotation and store it as that type.

    A ``float`` field takes a finite int or float (not a bool), an ``int`` field an
    integer (not a bool), a ``bool`` field True or False; numpy scalars are accepted and
    stored as the Python ``float``, ``int`` or ``bool`` (a ``numpy.float32`` step period
    would otherwise carry single precision into every sample time). Other fields are not
    checked.

    Args:
        obj: A dataclass instance whose annotations are the strings ``"float"``, ``"int"``
            or ``"bool"`` (``from __future__ import annotations``).

    Raises:
        ParameterError: A field has the wrong type or is not finite.
    """
    for f in fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
        if kind == "float":
            converted: object = real(f.name, value)
        elif kind == "int":
            converted = integer(f.name, value)
        elif kind == "bool":
            converted = flag(f.name, value)
        else:
            continue
        if type(value) is not type(converted):
            object.__setattr__(obj, f.name, converted)  # frozen dataclasses too


def float_array(
    name: str,
    value: object,
    shape: Sequence[int | None],
    error: type[CipmError] = ParameterError,
    finite: bool = True,
) -> FloatArray:
    """Convert ``value`` to a float64 array of a given shape, checking it on the way.

    Args:
        name: Argument name for the message.
        value: Array-like of numbers (not bools, strings or None).
        shape: Expected shape; ``None`` for an axis of any length.
        error: Exception class to raise.
        finite: Also require every element to be finite.

    Returns:
        The array (no copy when ``value`` already is a float64 array).

    Raises:
        CipmError: ``error``, for a non-numeric value, a wrong shape (expected vs got) or
            a NaN/inf element.
    """
    if type(value) is np.ndarray and value.dtype == np.float64:
        array: FloatArray = value  # what the conversions below return for it
    else:
        if value is None or isinstance(value, (str, bytes)):
            raise error(f"{name} {_shown(value)} is not allowed; it must be an array of shape "
                        f"{_shape_text(shape)} of finite numbers")
        try:
            raw = np.asarray(value)
        except (ValueError, TypeError) as exc:
            raise error(f"{name} is not an array of shape {_shape_text(shape)}: {exc}") from None
        if raw.dtype.kind not in _NUMERIC_KINDS:
            raise error(
                f"{name} holds {raw.dtype} values; it must be an array of shape "
                f"{_shape_text(shape)} of finite numbers (int or float, not bool, str or object)"
            )
        array = np.asarray(raw, dtype=np.float64)
    got = array.shape
    if len(got) != len(shape) or any(
        s is not None and n != s for n, s in zip(got, shape, strict=False)
    ):
        raise error(f"{name} has shape {got}; expected {_shape_text(shape)}")
    if finite and not np.isfinite(array).all():
        raise error(f"{name} contains NaN or infinite values; every element must be finite")
    return array


def _shape_text(shape: Sequence[int | None]) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"


def choice(name: str, value: object, allowed: Sequence[str]) -> str:
    """Check that ``value`` is one of the strings ``allowed`` and return it.

    Args:
        name: Argument name for the message.
        value: The value to check.
        allowed: The accepted strings.

    Returns:
        ``value``.

    Raises:
        ParameterError: ``value`` is not one of ``allowed``.
    """
    if not isinstance(value, str) or value not in allowed:
        raise ParameterError(
            f"{name} {_shown(value)} is not allowed; allowed: {', '.join(map(repr, allowed))}"
        )
    return value


def require_finite_result(name: str, *arrays: Any, error: type[CipmError]) -> None:
    """Raise ``error`` if a computed result holds NaN or inf (an overflow, say).

    Args:
        name: What the result is, for the message.
        *arrays: Arrays or numbers to check.
        error: Exception class to raise.

    Raises:
        CipmError: ``error``, if any element is not finite.
    """
    for array in arrays:
        if not np.isfinite(array).all():
            raise error(
                f"{name} is not finite (overflow or an undefined value); the inputs are "
                "too large or degenerate for a meaningful result"
            )
