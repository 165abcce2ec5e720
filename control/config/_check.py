"""Leaf checks of the configuration tree: each names the dotted key it checks.

Every function returns the value in its canonical form (float, tuple, bool, str) or raises
:class:`snake_control.errors.ExperimentError` whose message and ``parameter`` name the dotted
key (``controller.guidance.look_ahead``) and whose message gives the unit.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from numbers import Integral, Real

from snake_pin.errors import SnakePinError

from ..errors import ExperimentError
from . import bounds
from .bounds import sample_count, shorten, shown

__all__ = [
    "bounded_path",
    "choice",
    "flag",
    "integer",
    "number",
    "ranged",
    "renamed",
    "sample_count",
    "shorten",
    "shown",
    "vector",
]


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def number(key: str, value, unit: str = "", *, positive=False, nonneg=False) -> float:
    """``value`` as a finite float (> 0 if ``positive``, >= 0 if ``nonneg``).

    Raises:
        ExperimentError: Not a real number (bools are refused), not finite or out of range.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ExperimentError(f"{key} must be a real number{_unit(unit)}, got {shown(value)}", key)
    try:
        v = float(value)
    except OverflowError:  # an int beyond 1.8e308
        message = f"{key} must be finite{_unit(unit)}, got {shown(value)}"
        raise ExperimentError(message, key) from None
    if not math.isfinite(v):
        raise ExperimentError(f"{key} must be finite{_unit(unit)}, got {shown(v)}", key)
    if positive and not (v > 0.0):
        raise ExperimentError(f"{key} must be > 0{_unit(unit)}, got {shown(v)}", key)
    if nonneg and not (v >= 0.0):
        raise ExperimentError(f"{key} must be >= 0{_unit(unit)}, got {shown(v)}", key)
    return v


def vector(key: str, value, size: int | None, unit: str = "", **bounds) -> tuple[float, ...]:
    """``value`` as a tuple of finite floats (``size`` of them unless None)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ExperimentError(
            f"{key} must be a sequence of numbers{_unit(unit)}, got {shown(value)}", key
        )
    out = tuple(number(key, v, unit, **bounds) for v in value)
    if size is not None and len(out) != size:
        raise ExperimentError(
            f"{key} must have {size} numbers{_unit(unit)}, got {shown(value)}", key
        )
    return out


def ranged(key: str, value, name: str) -> float:
    """``value`` as a float in the documented range of the run field ``name``
    (``bounds.RUN_RANGES``: a low bound of 0 is exclusive)."""
    low, high, unit = bounds.RUN_RANGES[name]
    v = number(key, value, unit)
    if not ((v > low if low == 0.0 else v >= low) and v <= high):
        opening = "(" if low == 0.0 else "["
        raise ExperimentError(
            f"{key} must be in {opening}{low:g}, {high:g}] [{unit}], got {v!r}", key
        )
    return v


def integer(key: str, value, low: int, high: int | None = None) -> int:
    """``value`` as an int in [low, high] (an integral float such as 5.0 is accepted);
    ``high`` None: ``bounds.MAX_RHS``."""
    high = bounds.MAX_RHS if high is None else high
    v = value
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, Integral) or not (low <= int(v) <= high):
        raise ExperimentError(
            f"{key} must be an integer in [{low}, {high}], got {shown(value)}", key
        )
    return int(v)


def bounded_path(key: str, text: str) -> str:
    """``text`` if its size is within ``bounds``' MAX_PATH_CHARS and
    MAX_PATH_POINTS (checked before it is parsed)."""
    v = bounds
    if len(text) > v.MAX_PATH_CHARS:
        raise ExperimentError(
            f"{key} has {len(text):,} characters, more than {v.MAX_PATH_CHARS:,}: {shown(text)}",
            key,
        )
    points = text.count(";") + 1
    if points > v.MAX_PATH_POINTS:
        raise ExperimentError(
            f"{key} has {points:,} points, more than {v.MAX_PATH_POINTS:,}: {shown(text)}", key
        )
    return text


def flag(key: str, value) -> bool:
    """``value`` as a bool (0.0 and 1.0, a table's 0/1 column, are accepted)."""
    if isinstance(value, float) and value in (0.0, 1.0):
        return bool(value)
    if not isinstance(value, bool):
        raise ExperimentError(f"{key} must be true or false, got {shown(value)}", key)
    return value


def choice(key: str, value, options: Iterable[str]) -> str:
    """``value`` if it is one of ``options``."""
    options = tuple(options)
    if not isinstance(value, str) or value not in options:
        raise ExperimentError(
            f"{key} must be one of {', '.join(map(repr, options))}, got {shown(value)}", key
        )
    return value


def renamed(exc: SnakePinError, key: str, value) -> SnakePinError:
    """An error of the same class as ``exc`` whose message names the dotted ``key``.

    Used for a node the tree reuses from the controllers (a gait, tracking or heading
    dataclass), whose own messages name the bare field; ``parameter`` is set to ``key``.
    """
    message = f"invalid {key}={shown(value)}: {shorten(str(exc))}"
    new: SnakePinError
    if isinstance(exc, ExperimentError):
        new = ExperimentError(message, key)
    else:
        try:
            new = type(exc)(message)
        except TypeError:  # a class with other constructor arguments
            new = ExperimentError(message, key)
    new.parameter = key  # type: ignore[attr-defined]
    return new
