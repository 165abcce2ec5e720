"""Field values of a run spec: numbers, vectors, designs and JSON, checked one by one.

Each function returns the value in its canonical form (floats, tuples, a design name or a
:class:`snake_pin.SnakeDesign`) or raises :class:`snake_pin.errors.ExperimentError` naming
the field.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Mapping
from numbers import Real

from snake_pin import SnakeDesign, get_design
from snake_pin.errors import ExperimentError

__all__ = ["coerce_design", "design_json", "json_value", "number", "vector"]


def number(name: str, value, *, positive=False, nonneg=False) -> float:
    """``value`` as a finite float (> 0 if ``positive``, >= 0 if ``nonneg``).

    Raises:
        ExperimentError: Not a real number (bools are refused), not finite or out of range.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ExperimentError(f"invalid {name}={value!r}: must be a real number", name)
    value = float(value)
    if not math.isfinite(value):
        raise ExperimentError(f"invalid {name}={value!r}: must be finite", name)
    if positive and value <= 0.0:
        raise ExperimentError(f"invalid {name}={value!r}: must be > 0", name)
    if nonneg and value < 0.0:
        raise ExperimentError(f"invalid {name}={value!r}: must be >= 0", name)
    return value


def vector(name: str, value, size: int | None) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ExperimentError(f"invalid {name}={value!r}: must be a sequence of numbers", name)
    out = tuple(number(name, v) for v in value)
    if size is not None and len(out) != size:
        raise ExperimentError(f"invalid {name}={value!r}: expected {size} numbers", name)
    return out


def design_json(design: SnakeDesign) -> dict:
    """A design as the JSON-friendly ``{"snake_design": {...}}`` of rows and run_ids."""
    return {"snake_design": dataclasses.asdict(design)}


def coerce_design(value) -> str | SnakeDesign:
    if isinstance(value, SnakeDesign):
        return value
    if isinstance(value, str) and value.lstrip().startswith("{"):
        try:
            value = json.loads(value)
        except ValueError as exc:
            raise ExperimentError(f"invalid design JSON: {exc}", "design") from None
    if isinstance(value, Mapping):
        data = value.get("snake_design", value)
        try:
            return SnakeDesign(**data)
        except TypeError as exc:
            raise ExperimentError(f"invalid design {value!r}: {exc}", "design") from None
    if isinstance(value, str):
        get_design(value)  # DesignNotFoundError lists the shipped names
        return value
    raise ExperimentError(
        f"invalid design={value!r}: a shipped design name or a SnakeDesign", "design"
    )


def json_value(name: str, text: str):
    try:
        return json.loads(text)
    except ValueError:
        raise ExperimentError(f"invalid {name}={text!r}: not JSON", name) from None
