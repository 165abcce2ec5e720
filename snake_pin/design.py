"""Snake designs: the physical parameters of an N-link planar snake robot.

A :class:`SnakeDesign` is a frozen, validated description from which
:mod:`snake_pin.urdf` generates a URDF. Every per-link parameter is either one
number for all links or one number per link, ordered tail (link 1) to head
(link N); after construction every per-link field holds a tuple of N floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from numbers import Real

import numpy as np

from .errors import DesignError

__all__ = ["SnakeDesign", "PAPER_DESIGN"]

_PER_LINK = ("link_length", "link_mass", "link_inertia", "c_t", "c_n")
_POSITIVE = ("link_length", "link_mass", "link_inertia")
_VISUAL_SHAPES = ("box", "capsule")


def _broadcast(name: str, value, n_links: int) -> tuple[float, ...]:
    """Return ``value`` as a tuple of ``n_links`` finite floats, or raise DesignError."""
    if isinstance(value, Real) and not isinstance(value, bool):
        values = (float(value),) * n_links
    else:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise DesignError(name, value, "expected a number or a sequence of numbers") from None
        if arr.ndim != 1 or arr.shape[0] != n_links:
            raise DesignError(
                name, value, f"expected one number or {n_links} numbers (one per link, tail first)"
            )
        values = tuple(float(v) for v in arr)
    if not all(math.isfinite(v) for v in values):
        raise DesignError(name, value, "values must be finite")
    return values


@dataclass(frozen=True)
class SnakeDesign:
    """Physical parameters of a planar N-link snake robot.

    Links are numbered 1 (tail) to N (head); per-link sequences are given in
    that order. Each link is a straight rigid body with its centre of mass at
    its midpoint.

    Attributes:
        n_links: Number of links N (>= 2); the snake has N - 1 joints.
        link_length: Full length 2l of each link [m] (> 0).
        link_mass: Mass of each link [kg] (> 0).
        link_inertia: Moment of inertia of each link about its CM, normal to
            the plane [kg m^2] (> 0).
        c_t: Viscous friction coefficient along each link [N s/m] (>= 0).
        c_n: Viscous friction coefficient normal to each link [N s/m] (>= 0).
        name: Robot name written into the URDF.
        visual: Visual geometry of the links, ``"box"`` or ``"capsule"``.
        link_width: Width and height of the visual geometry [m]; ``None``
            means 0.3 times the shortest link.

    Example:
        >>> d = SnakeDesign(n_links=4, link_length=0.14, link_mass=0.3, link_inertia=0.0016)
        >>> d.link_mass
        (0.3, 0.3, 0.3, 0.3)
    """

    n_links: int
    link_length: float | tuple[float, ...]
    link_mass: float | tuple[float, ...]
    link_inertia: float | tuple[float, ...]
    c_t: float | tuple[float, ...] = 1.0
    c_n: float | tuple[float, ...] = 10.0
    name: str = "snake"
    visual: str = "box"
    link_width: float | None = field(default=None)

    def __post_init__(self):
        n = self.n_links
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise DesignError("n_links", n, "must be an integer >= 2 (a snake needs a joint)")
        object.__setattr__(self, "n_links", int(n))
        for name in _PER_LINK:
            values = _broadcast(name, getattr(self, name), int(n))
            if name in _POSITIVE and min(values) <= 0.0:
                raise DesignError(name, getattr(self, name), "every value must be > 0")
            if name not in _POSITIVE and min(values) < 0.0:
                raise DesignError(name, getattr(self, name), "every value must be >= 0")
            object.__setattr__(self, name, values)
        if (
            not isinstance(self.name, str)
            or not self.name.strip()
            or any(c in self.name for c in "<>&\"'")
        ):
            raise DesignError("name", self.name, "must be a non-empty string without XML markup")
        if self.visual not in _VISUAL_SHAPES:
            raise DesignError("visual", self.visual, f"must be one of {', '.join(_VISUAL_SHAPES)}")
        width = self.link_width
        if width is None:
            width = 0.3 * min(self.link_length)
        elif (
            isinstance(width, bool)
            or not isinstance(width, Real)
            or not math.isfinite(width)
            or width <= 0
        ):
            raise DesignError("link_width", width, "must be a finite number > 0 [m]")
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

    def replace(self, **changes) -> SnakeDesign:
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
