"""The lexical layer of a URDF: numbers as urdfdom reads them.

:func:`urdf_number` is the one reader of every number in a URDF, the standard elements
(:mod:`snake_pin.urdf_chain`) and snake_pin's own ``<viscous_friction>``
(:func:`snake_pin.urdf.read_friction`) alike: what it accepts, urdfdom reads as the same
value.
"""

from __future__ import annotations

import math
import re

from .errors import SnakePinError, URDFError

__all__ = ["urdf_number"]

# A decimal number as urdfdom reads it (istringstream >> double): no inf, nan, hex,
# underscores or Unicode digits, all of which Python's float() would take.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def _short(text: str, limit: int = 60) -> str:
    return repr(text if len(text) <= limit else text[:limit] + "...")


def _fail(error: type[SnakePinError], message: str, name: str) -> SnakePinError:
    return error(message, name=name) if issubclass(error, URDFError) else error(message)


def urdf_number(
    text: str | None, what: str, name: str, error: type[SnakePinError] = URDFError
) -> float:
    """A scalar attribute, read as urdfdom reads it: leading blanks allowed, nothing after.

    Args:
        text: The attribute's value (None when it is missing).
        what: What it is, for the message (e.g. ``"link 'a' mass value"``).
        name: The offending element's name (``error.name`` of a :class:`URDFError`).
        error: The exception class to raise (a :class:`URDFError` subclass takes ``name``).

    Returns:
        The finite value, in the attribute's unit.

    Raises:
        error: The value is missing, not a plain decimal number (``inf``, ``nan``, hex,
            ``1_0``, Unicode digits, trailing blanks) or out of the range of a float.
    """
    if text is None:
        raise _fail(error, f"{what}: missing", name)
    stripped = text.lstrip(" \t\n\r")
    if not _NUMBER.fullmatch(stripped):
        raise _fail(error, f"{what}: {_short(text)} is not a decimal number", name)
    value = float(stripped)
    if not math.isfinite(value):
        raise _fail(error, f"{what}: {_short(text)} is out of the range of a float", name)
    return value
