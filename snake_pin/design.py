"""Snake designs: the physical parameters of an N-link planar snake robot.

A :class:`SnakeDesign` is a frozen, validated description from which
:mod:`snake_pin.urdf` generates a URDF. Every per-link parameter is either one
number for all links or one number per link, ordered tail (link 1) to head
(link N); after construction every per-link field holds a tuple of N floats.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from numbers import Real
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np

from .errors import DesignError

__all__ = [
    "SnakeDesign",
    "PAPER_DESIGN",
    "MAX_LINKS",
    "MAX_LINK_LENGTH",
    "MAX_LINK_MASS",
    "MAX_LINK_INERTIA",
    "MAX_FRICTION",
]

#: Most links a snake may have (SnakeDesign and loaded URDFs alike).
MAX_LINKS = 1000
#: Largest link length, link width and URDF origin offset [m].
MAX_LINK_LENGTH = 1e3
#: Largest mass of one link [kg].
MAX_LINK_MASS = 1e6
#: Largest moment of inertia of one link, and largest |inertia tensor entry| [kg m^2].
MAX_LINK_INERTIA = 1e12
#: Largest friction coefficient c_t, c_n [N s/m].
MAX_FRICTION = 1e9
#: Longest robot name (characters).
MAX_NAME_LENGTH = 200

# Bounds keep every derived total (total mass <= 1e9 kg, total length <= 1e6 m,
# M ~ m l^2 <= 1e21) far from float overflow, so NaN/inf cannot appear downstream.
_PER_LINK = ("link_length", "link_mass", "link_inertia", "c_t", "c_n")
_POSITIVE = ("link_length", "link_mass", "link_inertia")
_UPPER = {
    "link_length": (MAX_LINK_LENGTH, "m"),
    "link_mass": (MAX_LINK_MASS, "kg"),
    "link_inertia": (MAX_LINK_INERTIA, "kg m^2"),
    "c_t": (MAX_FRICTION, "N s/m"),
    "c_n": (MAX_FRICTION, "N s/m"),
}
_VISUAL_SHAPES = ("box", "capsule")


#: A per-link parameter as given: one number for all links, or one per link (tail first).
PerLink: TypeAlias = float | Sequence[float] | np.ndarray


def _default(value: object) -> Any:
    """A dataclass default that __post_init__ converts (typed Any for that reason)."""
    return value


def _length(value: Any) -> int | None:
    try:
        return len(value)
    except TypeError:  # no len(), or a 0-d array
        return None


def _shown(value: object) -> object:
    """The value for an error message: a long sequence is summarised, not printed."""
    n = _length(value)
    if n is not None and n > MAX_LINKS and not isinstance(value, str):
        return f"<{type(value).__name__} of {n} items>"
    return value


def _broadcast(name: str, value: object, n_links: int) -> tuple[float, ...]:
    """Return ``value`` as a tuple of ``n_links`` finite floats, or raise DesignError."""
    if isinstance(value, Real) and not isinstance(value, bool):
        values = (float(value),) * n_links
    elif isinstance(value, (str, bytes)):
        raise DesignError(name, value, "expected a number or a sequence of numbers")
    else:
        n = _length(value)
        if n is not None and n != n_links:  # before converting a huge sequence
            raise DesignError(
                name,
                _shown(value),
                f"expected one number or {n_links} numbers (one per link, tail first)",
            )
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise DesignError(name, value, "expected a number or a sequence of numbers") from None
        if arr.ndim != 1 or arr.shape[0] != n_links:
            raise DesignError(
                name, value, f"expected one number or {n_links} numbers (one per link, tail first)"
            )
        values = tuple(float(v) for v in arr)
    for i, v in enumerate(values, start=1):
        if not math.isfinite(v):
            raise DesignError(name, value, f"link {i}: {v!r} is not finite")
    return values


@dataclass(frozen=True)
class SnakeDesign:
    """Physical parameters of a planar N-link snake robot.

    Links are numbered 1 (tail) to N (head); per-link sequences are given in
    that order. Each link is a straight rigid body with its centre of mass at
    its midpoint.

    Every value is bounded so that nothing derived from it (total mass, total
    length, mass matrix) can overflow: see the module constants.

    Attributes:
        n_links: Number of links N, 2 <= N <= ``MAX_LINKS`` (1000); the snake
            has N - 1 joints.
        link_length: Full length 2l of each link [m] (0 < 2l <= ``MAX_LINK_LENGTH`` = 1e3).
        link_mass: Mass of each link [kg] (0 < m <= ``MAX_LINK_MASS`` = 1e6).
        link_inertia: Moment of inertia of each link about its CM, normal to
            the plane [kg m^2] (0 < J <= ``MAX_LINK_INERTIA`` = 1e12).
        c_t: Viscous friction coefficient along each link [N s/m]
            (0 <= c_t <= ``MAX_FRICTION`` = 1e9).
        c_n: Viscous friction coefficient normal to each link [N s/m] (likewise).
        name: Robot name written into the URDF (printable, at most 200 characters).
        visual: Visual geometry of the links, ``"box"`` or ``"capsule"``.
        link_width: Width and height of the visual geometry [m] (0 < w <= 1e3);
            ``None`` means 0.3 times the shortest link.

    Example:
        >>> d = SnakeDesign(n_links=4, link_length=0.14, link_mass=0.3, link_inertia=0.0016)
        >>> d.link_mass
        (0.3, 0.3, 0.3, 0.3)
    """

    # After construction every per-link field holds a tuple of N floats and link_width
    # a float; the constructor (typed below) also takes one number for all links and
    # link_width=None. The defaults are typed Any: __post_init__ replaces them.
    n_links: int
    link_length: tuple[float, ...]
    link_mass: tuple[float, ...]
    link_inertia: tuple[float, ...]
    c_t: tuple[float, ...] = _default(1.0)
    c_n: tuple[float, ...] = _default(10.0)
    name: str = "snake"
    visual: str = "box"
    link_width: float = _default(None)

    if TYPE_CHECKING:
        # What the generated __init__ accepts (mypy reads this one; at run time the
        # dataclass __init__ is generated as usual).
        def __init__(
            self,
            n_links: int,
            link_length: PerLink,
            link_mass: PerLink,
            link_inertia: PerLink,
            c_t: PerLink = 1.0,
            c_n: PerLink = 10.0,
            name: str = "snake",
            visual: str = "box",
            link_width: float | None = None,
        ) -> None: ...

    def __post_init__(self) -> None:
        n = self.n_links
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise DesignError("n_links", n, "must be an integer >= 2 (a snake needs a joint)")
        if n > MAX_LINKS:
            raise DesignError("n_links", n, f"at most {MAX_LINKS} links are supported")
        object.__setattr__(self, "n_links", int(n))
        for name in _PER_LINK:
            values = _broadcast(name, getattr(self, name), int(n))
            upper, unit = _UPPER[name]
            for i, v in enumerate(values, start=1):
                if name in _POSITIVE and not (v > 0.0):
                    raise DesignError(
                        name, getattr(self, name), f"link {i}: {v!r} {unit}; must be > 0"
                    )
                if name not in _POSITIVE and not (v >= 0.0):
                    raise DesignError(
                        name, getattr(self, name), f"link {i}: {v!r} {unit}; must be >= 0"
                    )
                if not (v <= upper):
                    raise DesignError(
                        name,
                        getattr(self, name),
                        f"link {i}: {v!r} {unit} is above the bound {upper:g} {unit}",
                    )
            object.__setattr__(self, name, values)
        if (
            not isinstance(self.name, str)
            or not self.name.strip()
            or len(self.name) > MAX_NAME_LENGTH
            or not self.name.isprintable()
            or any(c in self.name for c in "<>&\"'")
        ):
            raise DesignError(
                "name",
                self.name if not isinstance(self.name, str) else self.name[:MAX_NAME_LENGTH],
                f"must be a non-empty printable string of at most {MAX_NAME_LENGTH} characters "
                "without XML markup",
            )
        if self.visual not in _VISUAL_SHAPES:
            raise DesignError("visual", self.visual, f"must be one of {', '.join(_VISUAL_SHAPES)}")
        width = self.link_width
        if width is None:
            width = 0.3 * min(self.link_length)
        elif (
            isinstance(width, bool)
            or not isinstance(width, Real)
            or not (0 < width <= MAX_LINK_LENGTH)
        ):
            raise DesignError(
                "link_width", width, f"must be a number in (0, {MAX_LINK_LENGTH:g}] [m]"
            )
        object.__setattr__(self, "link_width", float(width))

    @property
    def n_joints(self) -> int:
        """Number of joints, N - 1."""
        return self.n_links - 1

    @property
    def total_mass(self) -> float:
        """Total mass of the robot [kg]."""
        return float(sum(self.link_mass))

    @property
    def total_length(self) -> float:
        """Length of the straight robot, tail end to head end [m]."""
        return float(sum(self.link_length))

    @property
    def is_uniform(self) -> bool:
        """True when all links have the same length, mass, inertia and friction."""
        return all(len(set(getattr(self, name))) == 1 for name in _PER_LINK)

    def replace(self, **changes: Any) -> SnakeDesign:
        """Return a copy with some fields changed (validated again).

        When ``n_links`` changes, per-link fields that are the same for every
        link carry over as that one value; a non-uniform field must then be
        given anew (DesignError otherwise).
        """
        current = {f.name: getattr(self, f.name) for f in fields(self)}
        if "n_links" in changes and changes["n_links"] != self.n_links:
            for name in _PER_LINK:
                if name in changes:
                    continue
                values = current[name]
                if len(set(values)) != 1:
                    raise DesignError(
                        name,
                        values,
                        f"differs between links; give {name} for the new n_links="
                        f"{changes['n_links']!r}",
                    )
                current[name] = values[0]
        if "link_length" in changes and "link_width" not in changes:
            current["link_width"] = None  # re-derive from the new lengths
        current.update(changes)
        return SnakeDesign(**current)


#: The robot of the paper's Section VI: N = 4, 2l = 0.14 m, m = 0.3 kg,
#: J = 0.0016 kg m^2, c_t = 1 N s/m, c_n = 10 N s/m.
PAPER_DESIGN = SnakeDesign(
    n_links=4,
    link_length=0.14,  # [m]
    link_mass=0.3,  # [kg]
    link_inertia=0.0016,  # [kg m^2]
    c_t=1.0,  # [N s/m]
    c_n=10.0,  # [N s/m]
    name="paper_snake",
)
