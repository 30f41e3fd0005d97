"""Checks the typed configs share: one rule for numbers (finite and in range), a (low, high) range, a count.

Every float a config holds must be finite: NaN passes every ``x <= 0`` test (all comparisons with NaN are
false) and inf passes every ``x > 0`` one, so a range check alone lets them through. ``require_finite`` walks a
config (nested dataclasses, tuples, mappings) and names the first non-finite number; ``require_float`` checks
one number against its range, finite included; ``as_range`` and ``require_count`` do the same for pairs and
counts.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from typing import Any

Range = tuple[float, float]
"""(low, high), in the unit of the field that holds it."""


def _bounds_text(low: float, high: float, open_low: bool, open_high: bool, name: str) -> str:
    lower = f"{low:g} {'<' if open_low else '<='} " if low > -math.inf else ""
    upper = f" {'<' if open_high else '<='} {high:g}" if high < math.inf else ""
    return f"{lower}{name}{upper}"


def require_float(name: str, value: Any, *, low: float = -math.inf, high: float = math.inf,
                  open_low: bool = False, open_high: bool = False) -> float:
    """``value`` as a finite float with low <= value <= high (strict with ``open_low`` / ``open_high``).

    Raises:
      ValueError: not a real number (bools included), NaN or infinite, or outside the bounds (the message
        names ``name``).
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    low_ok = number > low if open_low else number >= low
    high_ok = number < high if open_high else number <= high
    if not (low_ok and high_ok):
        raise ValueError(f"{name} must satisfy {_bounds_text(low, high, open_low, open_high, name)}, got {value!r}")
    return number


def require_finite(value: Any, where: str = "config") -> None:
    """Raises ValueError naming the first non-finite float in ``value``: a dataclass (every field, nested
    dataclasses included), a mapping, a sequence or a number. Other leaves (str, int, None, ...) pass."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for field in dataclasses.fields(value):
            require_finite(getattr(value, field.name), f"{where}.{field.name}")
    elif isinstance(value, Mapping):
        for key, item in value.items():
            require_finite(item, f"{where}.{key}")
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            require_finite(item, f"{where}[{i}]")
    elif isinstance(value, numbers.Real) and not isinstance(value, (bool, numbers.Integral)):
        if not math.isfinite(float(value)):
            raise ValueError(f"{where} must be a finite number, got {value!r}")


def as_range(name: str, value: Any, *, low_bound: float = -math.inf, high_bound: float = math.inf,
             open_low: bool = False) -> Range:
    """``value`` as a (low, high) pair of finite floats with low_bound <= low <= high <= high_bound
    (low_bound < low with ``open_low``).

    Raises:
      ValueError: not a pair of numbers, not finite, or outside the bounds (the message names ``name``).
    """
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a (low, high) pair of numbers, got {value!r}") from err
    if not (math.isfinite(low) and math.isfinite(high)):
        raise ValueError(f"{name} must be a (low, high) pair of finite numbers, got {value!r}")
    low_ok = low > low_bound if open_low else low >= low_bound
    if not (low_ok and low <= high <= high_bound):
        lower = f"{low_bound:g} {'<' if open_low else '<='} " if low_bound > -math.inf else ""
        upper = f" <= {high_bound:g}" if high_bound < math.inf else ""
        raise ValueError(f"{name} must satisfy {lower}low <= high{upper}, got {value!r}")
    return (low, high)


def require_count(name: str, value: Any, least: int = 1, most: int | None = None) -> None:
    """Raises ValueError unless ``value`` is an int (not a bool) with least <= value (<= most if given)."""
    if (isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least
            or (most is not None and value > most)):
        upper = f" and <= {most}" if most is not None else ""
        raise ValueError(f"{name} must be an int >= {least}{upper}, got {value!r}")


def count_from_float(name: str, value: Any, least: int = 1) -> int:
    """A count given as a float (a command line's ``--num_timesteps 5e7``) as an int >= ``least``.

    Raises:
      ValueError: NaN, infinite, not a whole number, or below ``least`` (the message names ``name``).
    """
    number = require_float(name, value, low=least)
    if not number.is_integer():
        raise ValueError(f"{name} must be a whole number, got {value!r}")
    return int(number)
