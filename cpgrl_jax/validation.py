"""Checks the typed configs share: a (low, high) range and a count."""

from __future__ import annotations

import math
from typing import Any

Range = tuple[float, float]
"""(low, high), in the unit of the field that holds it."""


def as_range(name: str, value: Any, *, low_bound: float = -math.inf, high_bound: float = math.inf,
             open_low: bool = False) -> Range:
    """``value`` as a (low, high) pair of floats with low_bound <= low <= high <= high_bound
    (low_bound < low with ``open_low``).

    Raises:
      ValueError: not a pair of numbers, or outside the bounds (the message names ``name``).
    """
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a (low, high) pair of numbers, got {value!r}") from err
    low_ok = low > low_bound if open_low else low >= low_bound
    if not (low_ok and low <= high <= high_bound):
        lower = f"{low_bound:g} {'<' if open_low else '<='} " if low_bound > -math.inf else ""
        upper = f" <= {high_bound:g}" if high_bound < math.inf else ""
        raise ValueError(f"{name} must satisfy {lower}low <= high{upper}, got {value!r}")
    return (low, high)


def require_count(name: str, value: Any, least: int = 1) -> None:
    """Raises ValueError unless ``value`` is an int (not a bool) >= ``least``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise ValueError(f"{name} must be an int >= {least}, got {value!r}")
