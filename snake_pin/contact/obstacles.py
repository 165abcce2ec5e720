"""Circular pegs in the plane and the named peg fields of obstacle-aided locomotion.

A :class:`Peg` is a circle (centre [m] WORLD, radius [m]); a :class:`PegField` is a set of
pegs with the obstacle Coulomb coefficient mu_o (assumption A5) and the detach hysteresis
of ambiguity 8 (OBSTACLES.md). :meth:`PegField.check` tests a field against a snake and
its initial state: assumption A4 (edge gaps between pegs >= the link length 2l, unless
``allow_narrow_gaps``) and no peg overlapping the initial snake.

Named fields (:func:`named_field`), from the reading notes of Liljebaeck et al. 2010:

* ``"structured"`` (VIII-B): three rows at y = +0.25, 0, -0.25 m of pegs with R = 5 cm
  (ambiguity 1: the text's 10 cm is the diameter), 0.25 m apart; the outer rows at
  x = -0.586 + 0.25 k, the middle row at x = -0.460 + 0.25 k, extended to x >= 4 m
  (ambiguity 2).
* ``"unstructured"`` (VIII-B, Appendix B): the 25 circles digitised from Fig. 12 (as
  digitised; not extended beyond x = 2.23 m). As digitised (+-1 cm) two pairs are closer
  than 2l = 0.14 m of the paper robot (0.127 m and 0.140 m edge to edge), so this field
  comes with ``allow_narrow_gaps=True`` (a two-sided contact still stops a run).
* ``"transeth2008"`` (VIII-A, Appendix A): seven pegs of R = 0.125 m in a zig-zag.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import NarrowGapError, ObstacleError, ObstacleOverlapError

__all__ = [
    "FIELD_NAMES",
    "MAX_PEGS",
    "Peg",
    "PegField",
    "named_field",
]

#: Most pegs in one field.
MAX_PEGS = 100_000
_MAX_COORD = 1e6  # |centre| bound [m]


def _number(value: Any, name: str) -> float:
    """``value`` as a finite float, or ObstacleError (strings, bools, complex refused)."""
    if isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating)):
        raise ObstacleError(f"{name} must be a number, got {value!r}", name, value)
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ObstacleError(f"{name} must be a number, got {value!r}", name, value) from None
    if not math.isfinite(out):
        raise ObstacleError(f"{name} must be finite, got {out}", name, value)
    return out


@dataclass(frozen=True)
class Peg:
    """A circular peg (assumption A3).

    Attributes:
        x: Centre x [m], WORLD.
        y: Centre y [m], WORLD.
        radius: Radius [m] (> 0).
    """

    x: float
    y: float
    radius: float

    def __post_init__(self) -> None:
        for name in ("x", "y"):
            v = _number(getattr(self, name), f"peg {name}")
            if not (abs(v) <= _MAX_COORD):
                raise ObstacleError(
                    f"peg {name} must be within +-{_MAX_COORD:g} m, got {v}", name, v
                )
            object.__setattr__(self, name, v)
        r = _number(self.radius, "peg radius")
        if not (r > 0) or not (r <= _MAX_COORD):
            raise ObstacleError(
                f"peg radius must be > 0 and <= {_MAX_COORD:g} [m], got {r}", "radius", r
            )
        object.__setattr__(self, "radius", r)


@dataclass(frozen=True)
class PegField:
    """A set of pegs, the obstacle friction and the contact hysteresis.

    Attributes:
        pegs: The pegs (one or more).
        mu: Obstacle Coulomb coefficient mu_o [-] in [0, 1] (A5).
        allow_narrow_gaps: Accept pegs closer than a link length (A4 broken); a contact on
            both sides of a link then stops the run with TwoSidedContactError.
        detach_tolerance: A link in contact detaches when its distance to every peg
            exceeds the radius by this much [m] (ambiguity 8), > 0.
        name: The field's name, if it is a named one ("" otherwise).
        friction_eps: Smoothing speed of the obstacle friction's sgn(v_t) in (49)
            [m/s]: s(v) = v / sqrt(v^2 + friction_eps^2) (ambiguity 10; the raw sign, 0,
            makes the flow discontinuous where a link sticks to a peg, and the stepper
            crawls). >= 0.
    """

    pegs: tuple[Peg, ...]
    mu: float = 0.0
    allow_narrow_gaps: bool = False
    detach_tolerance: float = 1e-4
    name: str = ""
    friction_eps: float = 1e-3

    def __post_init__(self) -> None:
        pegs = tuple(self.pegs) if isinstance(self.pegs, (list, tuple)) else None
        if not pegs or not all(isinstance(p, Peg) for p in pegs):
            raise ObstacleError(
                "a PegField needs a tuple of one or more Peg objects",
                "pegs",
                type(self.pegs).__name__,
            )
        if len(pegs) > MAX_PEGS:
            raise ObstacleError(f"at most {MAX_PEGS} pegs, got {len(pegs)}", "pegs", len(pegs))
        object.__setattr__(self, "pegs", pegs)
        mu = _number(self.mu, "mu")
        if not (0.0 <= mu <= 1.0):
            raise ObstacleError(f"mu (mu_o) must be in [0, 1], got {mu}", "mu", mu)
        object.__setattr__(self, "mu", mu)
        if not isinstance(self.allow_narrow_gaps, (bool, np.bool_)):
            raise ObstacleError(
                f"allow_narrow_gaps must be a bool, got {self.allow_narrow_gaps!r}",
                "allow_narrow_gaps",
                self.allow_narrow_gaps,
            )
        object.__setattr__(self, "allow_narrow_gaps", bool(self.allow_narrow_gaps))
        tol = _number(self.detach_tolerance, "detach_tolerance")
        r_min = min(p.radius for p in pegs)
        if not (tol > 0) or not (tol < r_min):
            raise ObstacleError(
                f"detach_tolerance must be > 0 and below the smallest radius "
                f"{r_min:g} m, got {tol}",
                "detach_tolerance",
                tol,
            )
        object.__setattr__(self, "detach_tolerance", tol)
        eps = _number(self.friction_eps, "friction_eps")
        if not (0.0 <= eps <= 1.0):
            raise ObstacleError(
                f"friction_eps must be in [0, 1] m/s, got {eps}", "friction_eps", eps
            )
        object.__setattr__(self, "friction_eps", eps)
        if not isinstance(self.name, str):
            raise ObstacleError(f"name must be text, got {self.name!r}", "name", self.name)

    @property
    def centres(self) -> np.ndarray:
        """Peg centres (K, 2) [m], WORLD (a fresh array)."""
        return np.array([[p.x, p.y] for p in self.pegs])

    @property
    def radii(self) -> np.ndarray:
        """Peg radii (K,) [m] (a fresh array)."""
        return np.array([p.radius for p in self.pegs])

    def min_gap(self) -> tuple[float, tuple[int, int]]:
        """The smallest edge-to-edge gap between two pegs [m] and the pair (inf for one peg)."""
        c, r = self.centres, self.radii
        if len(r) < 2:
            return math.inf, (0, 0)
        best, pair = math.inf, (0, 0)
        for i in range(len(r) - 1):  # O(K^2) in blocks of one row: bounded memory
            gaps = np.hypot(*(c[i + 1 :] - c[i]).T) - r[i + 1 :] - r[i]
            j = int(np.argmin(gaps))
            if gaps[j] < best:
                best, pair = float(gaps[j]), (i, i + 1 + j)
        return best, pair

    def check(self, snake, x0) -> None:
        """Refuse this field for ``snake`` starting at ``x0`` [rad, rad, m].

        Raises:
            NarrowGapError: Two pegs closer than the longest link (A4) and narrow gaps
                not allowed.
            ObstacleOverlapError: A peg overlaps (or touches) a link of the initial snake.
        """
        from .geometry import link_segments, peg_gaps

        length = float(np.max(snake.link_lengths))
        if not self.allow_narrow_gaps:
            gap, (i, j) = self.min_gap()
            if gap < length:
                raise NarrowGapError(
                    f"pegs {i} and {j} are {gap:.4g} m apart edge to edge, less than the link "
                    f"length 2l = {length:.4g} m (assumption A4); pass allow_narrow_gaps=True "
                    "to accept it",
                    (i, j),
                    gap,
                )
        seg = link_segments(snake, np.asarray(x0, dtype=float))
        gaps, _ = peg_gaps(seg, self.centres, self.radii)
        link, peg = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
        if not (gaps[link, peg] > 0):
            raise ObstacleOverlapError(
                f"peg {peg} at ({self.pegs[peg].x:.4g}, {self.pegs[peg].y:.4g}) m overlaps link "
                f"{link + 1} (1-based) of the initial snake by {-gaps[link, peg]:.4g} m",
                int(peg),
                int(link),
            )

    def describe(self) -> dict[str, Any]:
        """A JSON-friendly description: type, pegs [[x, y, radius], ...], mu,
        allow_narrow_gaps, detach_tolerance, name."""
        return {
            "type": "PegField",
            "pegs": [[p.x, p.y, p.radius] for p in self.pegs],
            "mu": self.mu,
            "allow_narrow_gaps": self.allow_narrow_gaps,
            "detach_tolerance": self.detach_tolerance,
            "name": self.name,
            "friction_eps": self.friction_eps,
        }

    @classmethod
    def from_description(cls, d: dict) -> PegField:
        """The field of a :meth:`describe` dict.

        Raises:
            ObstacleError: Not such a dict, or invalid values.
        """
        if not isinstance(d, dict) or d.get("type") != "PegField":
            raise ObstacleError(f"not a PegField description: {d!r:.200}", "type", None)
        pegs = d.get("pegs")
        if not isinstance(pegs, (list, tuple)) or len(pegs) > MAX_PEGS:
            raise ObstacleError("a PegField description needs a list 'pegs'", "pegs", None)
        items = []
        for k, p in enumerate(pegs):
            if not isinstance(p, (list, tuple)) or len(p) != 3:
                raise ObstacleError(f"peg {k} must be [x, y, radius], got {p!r:.100}", "pegs", k)
            items.append(Peg(*p))
        keys = ("mu", "allow_narrow_gaps", "detach_tolerance", "name", "friction_eps")
        unknown = set(d) - {"type", "pegs", *keys}
        if unknown:
            raise ObstacleError(f"unknown PegField keys {sorted(unknown)}", "type", None)
        kw = {k: d[k] for k in keys if k in d}
        return cls(tuple(items), **kw)

    def mirrored(self) -> PegField:
        """The field mirrored about the x axis (y -> -y)."""
        pegs = tuple(Peg(p.x, -p.y, p.radius) for p in self.pegs)
        return dataclasses.replace(self, pegs=pegs)


def _structured() -> list[Peg]:
    pegs = []
    for y, x0 in ((0.25, -0.586), (0.0, -0.460), (-0.25, -0.586)):
        k_max = math.ceil((4.0 - x0) / 0.25)
        pegs += [Peg(round(x0 + 0.25 * k, 6), y, 0.05) for k in range(k_max + 1)]
    return pegs


_UNSTRUCTURED = (
    (-0.478, 0.320, 0.052),
    (-0.427, -0.330, 0.080),
    (-0.328, -0.029, 0.050),
    (-0.177, 0.219, 0.041),
    (-0.076, -0.281, 0.040),
    (-0.026, -0.030, 0.031),
    (0.125, 0.172, 0.080),
    (0.175, -0.331, 0.051),
    (0.224, -0.079, 0.050),
    (0.424, 0.200, 0.040),
    (0.446, -0.230, 0.041),
    (0.727, 0.319, 0.076),
    (0.776, -0.431, 0.081),
    (0.776, 0.069, 0.052),
    (0.875, -0.180, 0.041),
    (1.078, -0.029, 0.050),
    (1.125, -0.281, 0.041),
    (1.327, 0.172, 0.059),
    (1.379, -0.332, 0.051),
    (1.429, -0.079, 0.051),
    (1.627, 0.200, 0.040),
    (1.648, -0.230, 0.040),
    (1.879, -0.030, 0.079),
    (2.030, -0.479, 0.072),
    (2.229, -0.029, 0.050),
)

_TRANSETH = (
    (0.05, 0.18),
    (0.80, 0.18),
    (1.53, 0.18),
    (2.26, 0.18),
    (0.42, 0.0),
    (1.16, 0.0),
    (1.89, 0.0),
)

_BUILDERS = {
    "structured": _structured,
    "unstructured": lambda: [Peg(*p) for p in _UNSTRUCTURED],
    "transeth2008": lambda: [Peg(x, y, 0.125) for x, y in _TRANSETH],
}
#: The names :func:`named_field` knows.
FIELD_NAMES = tuple(_BUILDERS)


def named_field(name: str, **overrides: Any) -> PegField:
    """A named field of the reading notes (module docstring), mu_o = 0.2 (VIII-B) unless
    overridden.

    Args:
        name: One of :data:`FIELD_NAMES`.
        overrides: PegField fields to set (mu, allow_narrow_gaps, detach_tolerance,
            friction_eps).

    Raises:
        ObstacleError: Unknown name or bad overrides.
    """
    if name not in _BUILDERS:
        raise ObstacleError(
            f"unknown peg field {name!r}; known: {', '.join(FIELD_NAMES)}", "name", name
        )
    bad = set(overrides) - {"mu", "allow_narrow_gaps", "detach_tolerance", "friction_eps"}
    if bad:
        raise ObstacleError(f"named_field cannot override {sorted(bad)}", "overrides", sorted(bad))
    kw = {"mu": 0.2, "allow_narrow_gaps": name == "unstructured", **overrides}
    return PegField(tuple(_BUILDERS[name]()), name=name, **kw)
