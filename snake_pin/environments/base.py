"""The environment: the forces of the ground or the water on each link of a snake.

An :class:`Environment` is a frozen, validated parameter set with one value per link
(or one for all), independent of any particular snake; :meth:`Environment.tables` turns
it into the plain arrays of :func:`snake_pin.environments.forces.environment_forces` for a snake of
N links. Environments add: ``ground + water`` is a :class:`SumEnvironment`, whose forces
(and added masses) add. Every force acts at a link CM, through the link's CM frame
(x-axis along the link, the paper's (v_t, v_n) of eq. (9)).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ForceModelError
from .forces import EnvironmentTables

__all__ = [
    "Environment",
    "EnvironmentTables",
    "MAX_PARAMETER",
    "MAX_SPEED",
    "SumEnvironment",
    "check_pair",
    "check_scalar",
    "link_values",
    "per_link",
]

#: Largest value of any environment coefficient (friction, drag, added mass, eps, g), in
#: its unit: like snake_pin.design.MAX_FRICTION, far beyond any physical value and far from
#: float overflow in the forces (coefficient x velocity x mass).
MAX_PARAMETER = 1e9
#: Largest |component| of a current [m/s].
MAX_SPEED = 1e6


def _floats(value: Any, name: str, unit: str, what: str = "numbers") -> np.ndarray:
    """``value`` as a float array, or ForceModelError: the one conversion of every
    environment parameter. Refuses what numpy would silently turn into numbers: strings and
    bytes (``"12"`` is not (1, 2)), bools, and complex values."""
    items = value if isinstance(value, (list, tuple)) else [value]
    for v in items:
        if isinstance(v, (str, bytes, bytearray, bool, np.bool_, complex, np.complexfloating)):
            raise ForceModelError(f"{name} must be {what} [{unit}], got {value!r}", name)
    if isinstance(value, np.ndarray) and value.dtype.kind not in "iuf":
        raise ForceModelError(f"{name} must be {what} [{unit}], got {value!r}", name)
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ForceModelError(f"{name} must be {what} [{unit}], got {value!r}", name) from None


def per_link(
    value: ArrayLike, n_links: int, name: str, unit: str, *, positive: bool = False
) -> np.ndarray:
    """``value`` as N finite numbers >= 0 (> 0 if ``positive``), tail first, or ForceModelError.

    Args:
        value: One number (for every link) or one per link.
        n_links: N.
        name: Parameter name, for the message.
        unit: Its unit, for the message.
        positive: Require > 0 instead of >= 0.
    """
    arr = _floats(value, name, unit)
    if arr.ndim == 0:
        arr = np.full(n_links, float(arr))
    elif arr.shape == (1,) and n_links != 1:
        raise ForceModelError(
            f"{name}: one value for a snake of {n_links} links; give a number", name
        )
    if arr.shape != (n_links,):
        raise ForceModelError(
            f"{name} must be one number or {n_links} numbers (one per link, tail first), "
            f"got {arr.size} for a snake of {n_links} links",
            name,
        )
    bad = ~(arr > 0) if positive else ~(arr >= 0)
    if np.any(bad) or not np.all(arr <= MAX_PARAMETER):
        need = "> 0" if positive else ">= 0"
        raise ForceModelError(
            f"{name} must be {need} and <= {MAX_PARAMETER:g} [{unit}], got {arr.tolist()}",
            name,
        )
    return arr


def link_values(
    value: ArrayLike, name: str, unit: str, *, positive: bool = False
) -> float | tuple[float, ...]:
    """Validate a dataclass field given as one number or a per-link sequence.

    Returns a float, or a tuple of floats (length checked later against the snake, by
    :func:`per_link`).
    """
    arr = _floats(value, name, unit)
    if arr.ndim > 1 or arr.size == 0:
        raise ForceModelError(
            f"{name} must be one number or one per link [{unit}], got {value!r}", name
        )
    checked = per_link(arr, max(arr.size, 1), name, unit, positive=positive)
    return float(checked[0]) if arr.ndim == 0 else tuple(checked.tolist())


def check_scalar(value: float, name: str, unit: str, *, positive: bool = False) -> float:
    """``value`` as a float >= 0 (> 0 if ``positive``) and <= MAX_PARAMETER, or
    ForceModelError."""
    arr = _floats(value, name, unit, "a number")
    if arr.ndim != 0:
        raise ForceModelError(f"{name} must be a number [{unit}], got {value!r}", name)
    value = float(arr)
    ok = value > 0 if positive else value >= 0
    if not ok or not (value <= MAX_PARAMETER):
        need = "> 0" if positive else ">= 0"
        raise ForceModelError(
            f"{name} must be {need} and <= {MAX_PARAMETER:g} [{unit}], got {value}",
            name,
        )
    return value


def check_pair(value: Any, name: str, unit: str, bound: float = MAX_SPEED) -> tuple[float, float]:
    """``value`` as two floats within +-``bound`` (e.g. a current), or ForceModelError."""
    arr = _floats(value, name, unit, "two numbers")
    if arr.shape != (2,) or not np.all(np.abs(arr) <= bound):
        raise ForceModelError(
            f"{name} must be two numbers within +-{bound:g} [{unit}], got {value!r}",
            name,
        )
    return float(arr[0]), float(arr[1])


class Environment:
    """Base class of the force models. Subclasses are frozen dataclasses."""

    def tables(self, n_links: int, masses: np.ndarray) -> EnvironmentTables:
        """The kernel arrays for a snake of ``n_links`` links with these masses [kg].

        Raises:
            ForceModelError: A per-link parameter of another length, or invalid values.
        """
        raise NotImplementedError

    def link_tables(
        self, n_links: int, masses: np.ndarray, lengths: np.ndarray
    ) -> EnvironmentTables:
        """The kernel arrays for a snake with these link masses [kg] and lengths [m] (what
        the Snake calls): :meth:`tables` unless the law needs the lengths too."""
        return self.tables(n_links, masses)

    def describe(self) -> dict[str, Any]:
        """A JSON-friendly description (type and parameters), enough to rebuild it."""
        from dataclasses import asdict

        out: dict[str, Any] = {"type": type(self).__name__}
        for key, value in asdict(self).items():  # type: ignore[call-overload]
            out[key] = list(value) if isinstance(value, tuple) else value
        return out

    def __add__(self, other: Environment) -> SumEnvironment:
        if not isinstance(other, Environment):
            return NotImplemented
        mine = self.parts if isinstance(self, SumEnvironment) else (self,)
        theirs = other.parts if isinstance(other, SumEnvironment) else (other,)
        return SumEnvironment(mine + theirs)


@dataclass(frozen=True)
class SumEnvironment(Environment):
    """Several environments at once: their forces and added masses add.

    Attributes:
        parts: The environments.
    """

    parts: tuple[Environment, ...]

    def __post_init__(self) -> None:
        parts = tuple(self.parts)
        if not parts or not all(isinstance(p, Environment) for p in parts):
            raise ForceModelError("a sum of environments needs one or more Environment objects")
        object.__setattr__(self, "parts", parts)

    def tables(self, n_links: int, masses: np.ndarray) -> EnvironmentTables:
        return EnvironmentTables.concatenate([p.tables(n_links, masses) for p in self.parts])

    def link_tables(
        self, n_links: int, masses: np.ndarray, lengths: np.ndarray
    ) -> EnvironmentTables:
        parts = [p.link_tables(n_links, masses, lengths) for p in self.parts]
        return EnvironmentTables.concatenate(parts)

    def describe(self) -> dict[str, Any]:
        return {"type": "SumEnvironment", "parts": [p.describe() for p in self.parts]}
