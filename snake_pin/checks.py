"""Checks of scalar inputs: one rule for "a number", "a positive number" and "a non-negative
number", raised as each caller's own error class.

The simulator (:func:`snake_pin.simulate`'s times and tolerances), the physical contact
model's parameters and the Gymnasium environment's options call these with their error
factory, so that the same input gets the same answer and the same message everywhere: bools
and strings are not numbers, NaN is never positive, and an infinite value is refused.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .errors import SnakePinError

__all__ = ["nonnegative_number", "positive_number", "real_number"]

#: Builds the caller's exception from the message (e.g. ``SimulationError``, or a lambda that
#: adds the caller's field name).
ErrorFactory = Callable[[str], Exception]


def real_number(name: str, value, unit: str, error: ErrorFactory = SnakePinError) -> float:
    """``value`` as a float, or ``error`` naming ``name`` and ``unit`` (bools, strings and
    what float() refuses, an integer beyond 1.8e308 included, are not numbers)."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise error(f"{name} must be a number [{unit}], got {value!r:.100}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name} must be a number [{unit}], got {value!r:.100}") from None


def positive_number(name: str, value, unit: str, upper: float = math.inf, *,
                    error: ErrorFactory = SnakePinError) -> float:  # fmt: skip
    """``value`` as a finite float in (0, ``upper``] [``unit``], or ``error`` (NaN fails)."""
    number = real_number(name, value, unit, error)
    if not (number > 0) or not (number <= upper) or not math.isfinite(number):
        bound = "" if upper == math.inf else f" and <= {upper:g}"
        raise error(f"{name} must be finite, > 0{bound} [{unit}], got {number}")
    return number


def nonnegative_number(name: str, value, unit: str, *,
                       error: ErrorFactory = SnakePinError) -> float:  # fmt: skip
    """``value`` as a finite float >= 0 [``unit``], or ``error`` (NaN fails)."""
    number = real_number(name, value, unit, error)
    if not (math.isfinite(number) and number >= 0):
        raise error(f"{name} must be finite and >= 0 [{unit}], got {number}")
    return number
