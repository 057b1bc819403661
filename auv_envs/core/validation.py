"""One place for the checks that turn bad input into clear errors naming the parameter.

Numbers are checked strictly: a ``str`` (``"0.1"``), a ``bool`` where a number is meant, or a
list where a scalar is meant raise :class:`OptionTypeError` (a ``TypeError`` that is also a
``ValueError``, so code catching either sees it) naming the option, instead of being converted
silently and failing later inside NumPy or Numba.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any

import numpy as np

__all__ = [
    "OptionTypeError",
    "check_bool",
    "check_choice",
    "check_finite",
    "check_int",
    "check_num_envs",
    "check_positive",
    "check_range",
    "coerce_fields",
]


class OptionTypeError(TypeError, ValueError):
    """An option of the wrong type (a string, a bool or a list where a number is meant), or a
    mapping with unknown keys."""


def _type_name(value: Any) -> str:
    return type(value).__name__


def _scalar(name: str, value: Any, what: str = "a number") -> Any:
    """``value`` as a Python/NumPy scalar, or :class:`OptionTypeError` naming ``name``."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise OptionTypeError(f"{name} must be {what}, got {value!r} ({_type_name(value)})")
    return value


def check_finite(name: str, value: Any) -> float:
    """``value`` as a float; raise naming ``name`` if it is not a finite real number."""
    v = float(_scalar(name, value, "a finite number"))
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return v


def check_range(
    name: str,
    value: Any,
    low: float = -math.inf,
    high: float = math.inf,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
    unit: str = "",
) -> float:
    """Finite ``value`` within the stated interval, else an error with the accepted range."""
    lb = "[" if low_inclusive else "("
    hb = "]" if high_inclusive else ")"
    u = f" {unit}" if unit else ""
    accepted = f"{lb}{low}, {high}{hb}{u}"
    try:
        v = check_finite(name, value)
    except OptionTypeError:
        raise OptionTypeError(
            f"{name} must be a number in {accepted}, got {value!r} ({_type_name(value)})"
        ) from None
    except ValueError:
        raise ValueError(f"{name} must be a finite number in {accepted}, got {value!r}") from None
    ok_low = v >= low if low_inclusive else v > low
    ok_high = v <= high if high_inclusive else v < high
    if not (ok_low and ok_high):
        raise ValueError(f"{name} must be in {accepted}, got {value!r}")
    return v


def check_positive(name: str, value: Any, unit: str = "") -> float:
    """Finite and strictly positive."""
    return check_range(name, value, 0.0, math.inf, low_inclusive=False, unit=unit)


def check_int(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """An integer (not a bool, not a float) within ``[low, high]``."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if low is None and high is None:
        accepted = "an integer"
    elif high is None:
        accepted = f"an integer >= {low}"
    elif low is None:
        accepted = f"an integer <= {high}"
    else:
        accepted = f"an integer in [{low}, {high}]"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise OptionTypeError(f"{name} must be {accepted}, got {value!r} ({_type_name(value)})")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        raise ValueError(f"{name} must be {accepted}, got {value!r}")
    return v


def check_num_envs(value: Any) -> int:
    """The number of batched environments: an integer >= 1 (not a float, a string or a bool);
    the one check of every ``num_envs`` (the simulator's, and so every task's and vector env's,
    and the formation vector env's before it builds its options)."""
    return check_int("num_envs", value, 1)


def check_bool(name: str, value: Any) -> bool:
    """A bool (Python or NumPy), not a number or a string."""
    if not isinstance(value, (bool, np.bool_)):
        raise OptionTypeError(f"{name} must be True or False, got {value!r} ({_type_name(value)})")
    return bool(value)


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")
    return value


_FLOAT = {"float", "float | None"}
_INT = {"int", "int | None"}
_BOOL = {"bool"}
_STR = {"str", "str | None"}


def coerce_fields(obj: Any, prefix: str | None = None) -> None:
    """Type-check the scalar fields of a frozen dataclass from their annotations, in place.

    Fields annotated ``float`` (or ``float | None``, ``None`` allowed) must be real numbers (not
    ``bool``, not ``str``) and are stored as ``float``; ``int`` fields must be integers; ``bool``
    fields must be bools; ``str`` fields strings (the message names the accepted values where the
    field's metadata lists them: ``field(default=..., metadata={"choices": (...)})``). Ranges
    stay the job of each class's own checks. ``prefix`` (default: the class name) starts the
    option's name in the messages.
    """
    prefix = type(obj).__name__ if prefix is None else prefix
    for f in dataclasses.fields(obj):
        ann = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
        value = getattr(obj, f.name)
        name = f"{prefix}.{f.name}" if prefix else f.name
        if value is None and ann.endswith("| None"):
            continue
        if ann in _FLOAT:
            value = float(_scalar(name, value))
        elif ann in _INT:
            value = check_int(name, value)
        elif ann in _BOOL:
            value = check_bool(name, value)
        elif ann in _STR:
            if not isinstance(value, str):
                choices = f.metadata.get("choices")
                which = f"one of {tuple(choices)}" if choices else "a string"
                raise OptionTypeError(
                    f"{name} must be {which}, got {value!r} ({_type_name(value)})"
                )
        else:
            continue
        object.__setattr__(obj, f.name, value)
