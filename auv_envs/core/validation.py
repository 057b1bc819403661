"""One place for the checks that turn bad input into clear errors naming the parameter."""

from __future__ import annotations

import math
from typing import Any


def check_finite(name: str, value: Any) -> float:
    """Return ``value`` as a float; raise ``ValueError`` naming ``name`` if it is not finite."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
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
    """Finite ``value`` within the stated interval, else ``ValueError`` with the accepted range."""
    v = check_finite(name, value)
    ok_low = v >= low if low_inclusive else v > low
    ok_high = v <= high if high_inclusive else v < high
    if not (ok_low and ok_high):
        lb = "[" if low_inclusive else "("
        hb = "]" if high_inclusive else ")"
        u = f" {unit}" if unit else ""
        raise ValueError(f"{name} must be in {lb}{low}, {high}{hb}{u}, got {value!r}")
    return v


def check_positive(name: str, value: Any, unit: str = "") -> float:
    """Finite and strictly positive."""
    return check_range(name, value, 0.0, math.inf, low_inclusive=False, unit=unit)


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")
    return value
