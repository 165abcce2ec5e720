"""Angle wrapping: the one law of both packages, compiled.

An angle in [-pi, pi) is returned unchanged (no rounding); any other is mapped into that
range by (a + pi) mod 2 pi - pi, Python's float modulo (the result has the sign of 2 pi).
nan stays nan, +-inf gives nan; an angle just below -pi can round to pi itself (the modulo
of a number a hair below 2 pi rounds up to it).
"""

from __future__ import annotations

import math

import numpy as np

from .compile import compiled

__all__ = ["wrap_angle", "wrap_angle_array"]


@compiled
def wrap_angle(a):
    """The angle ``a`` [rad] wrapped to [-pi, pi) (unchanged if it is in that range)."""
    if -math.pi <= a < math.pi:
        return a
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@compiled
def wrap_angle_array(values):
    """:func:`wrap_angle` of each entry of the 1-D float array ``values`` [rad] (a new
    array)."""
    out = np.empty_like(values)
    for i in range(values.shape[0]):
        out[i] = wrap_angle(values[i])
    return out
