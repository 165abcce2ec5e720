"""Field values of a run spec: numbers, vectors, designs and JSON, checked one by one.

Each function returns the value in its canonical form (floats, tuples, a design name or a
:class:`snake_pin.SnakeDesign`) or raises :class:`snake_control.errors.ExperimentError` naming
the field. A value quoted in a message is cut to :data:`MAX_SHOWN_CHARS` (:func:`shown`).

The bounded run fields have one documented range each, :data:`RUN_RANGES`, which
``snake-pin simulate`` uses for its options too: ``t_final`` in (0, :data:`MAX_T_FINAL`],
``dt_sample`` in (0, t_final] with at most :data:`MAX_SAMPLES` samples, ``rtol`` in
[:data:`MIN_RTOL`, :data:`MAX_RTOL`], ``atol`` in [:data:`MIN_ATOL`, :data:`MAX_ATOL`] and
the integer ``max_rhs`` in [1, :data:`MAX_RHS`].
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Mapping
from numbers import Integral, Real

from snake_pin import SnakeDesign, get_design

# the bounds and the message shortener live with the configuration tree (one table)
from ..config.bounds import (
    MAX_ATOL,
    MAX_PATH_CHARS,
    MAX_PATH_POINTS,
    MAX_RHS,
    MAX_RTOL,
    MAX_SAMPLES,
    MAX_SHOWN_CHARS,
    MAX_T_FINAL,
    MIN_ATOL,
    MIN_RTOL,
    RUN_RANGES,
    sample_count,
    shorten,
    shown,
)
from ..errors import ExperimentError

__all__ = [
    "MAX_ATOL",
    "MAX_PATH_CHARS",
    "MAX_PATH_POINTS",
    "MAX_RHS",
    "MAX_RTOL",
    "MAX_SAMPLES",
    "MAX_SHOWN_CHARS",
    "MAX_T_FINAL",
    "MIN_ATOL",
    "MIN_RTOL",
    "RUN_RANGES",
    "coerce_design",
    "design_json",
    "integer",
    "json_value",
    "number",
    "path_value",
    "ranged",
    "run_length",
    "sample_count",
    "shorten",
    "shown",
    "vector",
]


def _invalid(name: str, value_text: str, reason: str) -> ExperimentError:
    """ExperimentError ``invalid NAME=VALUE: REASON``, with its ``parameter`` and ``reason``."""
    return ExperimentError(f"invalid {name}={value_text}: {reason}", name, reason)


def number(name: str, value, *, positive=False, nonneg=False) -> float:
    """``value`` as a finite float (> 0 if ``positive``, >= 0 if ``nonneg``).

    Raises:
        ExperimentError: Not a real number (bools are refused), not finite (an integer
            too large for a float included) or out of range.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise _invalid(name, shown(value), "must be a real number")
    try:
        value = float(value)
    except OverflowError:  # an int (or Fraction) beyond 1.8e308
        raise _invalid(name, shown(value), "must be finite") from None
    if not math.isfinite(value):
        raise _invalid(name, repr(value), "must be finite")
    if positive and not (value > 0.0):
        raise _invalid(name, repr(value), "must be > 0")
    if nonneg and not (value >= 0.0):
        raise _invalid(name, repr(value), "must be >= 0")
    return value


def ranged(name: str, value) -> float:
    """``value`` as a float in the documented range of ``name`` (:data:`RUN_RANGES`).

    Raises:
        ExperimentError: Not a finite real number or outside the range (named, with it).
    """
    low, high, unit = RUN_RANGES[name]
    v = number(name, value)
    inside = (v > low if low == 0.0 else v >= low) and v <= high
    if not inside:
        opening = "(" if low == 0.0 else "["
        raise _invalid(name, repr(v), f"must be in {opening}{low:g}, {high:g}] [{unit}]")
    return v


def run_length(t_final, dt_sample) -> tuple[float, float]:
    """(t_final, dt_sample) as floats in their ranges, with at most MAX_SAMPLES samples
    (the limit ``snake_pin.simulate`` enforces, counted the same way).

    Raises:
        ExperimentError: t_final or dt_sample out of range, dt_sample > t_final, or too
            many samples (named: dt_sample).
    """
    t_final = ranged("t_final", t_final)
    dt = ranged("dt_sample", dt_sample)
    if dt > t_final:
        raise ExperimentError(
            f"invalid dt_sample={dt!r}: must be <= t_final={t_final!r} [s]", "dt_sample"
        )
    n = sample_count(t_final, dt)
    if n > MAX_SAMPLES:
        raise ExperimentError(
            f"invalid dt_sample={dt!r}: t_final / dt_sample = {t_final:g} / {dt:g} asks for "
            f"{n:.3g} samples, more than MAX_SAMPLES = {MAX_SAMPLES:,}",
            "dt_sample",
        )
    return t_final, dt


def path_value(text):
    """The :mod:`snake_control.paths` path of a spec's ``path`` text, its size
    (MAX_PATH_CHARS, MAX_PATH_POINTS) bounded before it is parsed.

    Raises:
        ExperimentError: Not a text, too long, too many points, or not a path.
    """
    from ..errors import PathError
    from ..paths import parse_path

    if not isinstance(text, str):
        raise ExperimentError(f"invalid path={shown(text)}: a text like 'circle:0,0,2'", "path")
    if len(text) > MAX_PATH_CHARS:
        raise ExperimentError(
            f"invalid path={shown(text)}: {len(text):,} characters, more than "
            f"MAX_PATH_CHARS = {MAX_PATH_CHARS:,}",
            "path",
        )
    points = text.count(";") + 1
    if points > MAX_PATH_POINTS:
        raise ExperimentError(
            f"invalid path={shown(text)}: {points:,} points, more than "
            f"MAX_PATH_POINTS = {MAX_PATH_POINTS:,}",
            "path",
        )
    try:
        return parse_path(text)
    except PathError as exc:
        raise ExperimentError(f"invalid path={shown(text)}: {shorten(str(exc))}", "path") from None


def integer(name: str, value, low: int, high: int) -> int:
    """``value`` as an int in [low, high] (a float with an integer value is accepted: the
    columns of a table read back as floats).

    Raises:
        ExperimentError: Not an integer (bools are refused) or outside [low, high].
    """
    v = value
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, Integral) or not (low <= int(v) <= high):
        raise ExperimentError(
            f"invalid {name}={shown(value)}: must be an integer in [{low}, {high}]", name
        )
    return int(v)


def vector(name: str, value, size: int | None) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise _invalid(name, shown(value), "must be a sequence of numbers")
    out = tuple(number(name, v) for v in value)
    if size is not None and len(out) != size:
        raise _invalid(name, shown(value), f"expected {size} numbers")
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
            raise ExperimentError(f"invalid design {shown(value)}: {exc}", "design") from None
    if isinstance(value, str):
        if len(value) > MAX_SHOWN_CHARS:  # no shipped design has such a name
            raise ExperimentError(f"invalid design={shown(value)}: not a design name", "design")
        get_design(value)  # DesignNotFoundError lists the shipped names
        return value
    raise ExperimentError(
        f"invalid design={shown(value)}: a shipped design name or a SnakeDesign", "design"
    )


def json_value(name: str, text: str):
    try:
        return json.loads(text)
    except ValueError:
        raise _invalid(name, shown(text), "not JSON") from None
