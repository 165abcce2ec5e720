"""Paths to follow: a straight line, a circle, way-points and a smooth spline.

Each path is a frozen, validated dataclass that gives, for a CM position p [m] (WORLD):
the signed cross-track error (positive to the LEFT of the direction of travel), the
tangent angle [rad] and the along-track progress [m] of its closest point, through the
one compiled closest-point frame of :mod:`snake_control.path_kernels` (which the
controller uses too). ``kernel()`` returns the arrays the kernels take.

Example:
    >>> Circle(center=(0.0, 0.0), radius=2.0).cross_track_error((0.0, 1.0))
    1.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .errors import PathError
from .path_kernels import (
    CIRCLE,
    LINE,
    POLYLINE,
    SPLINE,
    cross_track_errors,
    path_frame,
    waypoint_switch,
)

__all__ = [
    "Circle",
    "Line",
    "MAX_COORDINATE",
    "PATH_KINDS",
    "Path",
    "Spline",
    "Waypoints",
    "parse_path",
    "path_from_dict",
]

_F64 = np.dtype(np.float64)

#: Largest |coordinate| of a path's points and largest circle radius [m] (1000 km): far
#: beyond any snake's course, and far from overflow in the closest-point geometry.
MAX_COORDINATE = 1e6

#: The command-line path kinds of :func:`parse_path` and their forms (the one list).
PATH_KINDS = {
    "line": "line:X,Y,DX,DY",
    "circle": "circle:X,Y,R[,cw]",
    "waypoints": "waypoints:X,Y;X,Y;...",
    "spline": "spline:X,Y;...",
    "spline-closed": "spline-closed:X,Y;...",
}


def _kinds() -> str:
    return ", ".join(PATH_KINDS)


def _point(value: ArrayLike, name: str, bound: float = math.inf) -> tuple[float, float]:
    """``value`` as two finite floats (x, y) [m] within +-``bound`` (PathError otherwise)."""
    if type(value) is np.ndarray and value.shape == (2,) and value.dtype == _F64:
        x, y = value.tolist()  # the common case (a CM position): no array conversion
    else:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise PathError(f"{name} must be two numbers [m], got {value!r}") from None
        if arr.shape != (2,):
            raise PathError(f"{name} must be two finite numbers [m], got {value!r}")
        x, y = arr.tolist()
    if not (math.isfinite(x) and math.isfinite(y)):
        raise PathError(f"{name} must be two finite numbers [m], got {value!r}")
    if not (abs(x) <= bound and abs(y) <= bound):
        raise PathError(f"{name} must be within +-{bound:g} m, got {value!r}")
    return x, y


def _xy_rows(value: ArrayLike, name: str) -> np.ndarray:
    """``value`` as a float array (T, 2) of (x, y) rows [m] (PathError naming ``name``)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PathError(f"{name} must be a list of (x, y) points [m], got {value!r}") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise PathError(f"{name} must be a list of (x, y) points [m], got shape {arr.shape}")
    return arr


def _point_rows(value: ArrayLike) -> np.ndarray:
    """``value`` as finite points (T, 2) [m] (PathError otherwise)."""
    arr = _xy_rows(value, "points")
    if not np.all(np.isfinite(arr)):
        raise PathError("points must be finite [m]")
    return np.ascontiguousarray(arr)


def _points(value: ArrayLike, name: str, minimum: int = 2) -> tuple[tuple[float, float], ...]:
    arr = _xy_rows(value, name)
    if len(arr) < minimum:
        raise PathError(f"{name} needs at least {minimum} points, got {len(arr)}")
    if len(arr) > 10_000:
        raise PathError(f"{name} has {len(arr)} points, more than 10,000")
    if not np.all(np.isfinite(arr)):
        raise PathError(f"{name} has non-finite coordinates")
    if not np.all(np.abs(arr) <= MAX_COORDINATE):
        raise PathError(f"{name} has coordinates beyond +-{MAX_COORDINATE:g} m")
    gaps = np.hypot(*np.diff(arr, axis=0).T)
    if np.any(~(gaps > 1e-9)):
        k = int(np.flatnonzero(~(gaps > 1e-9))[0])
        raise PathError(f"{name}: points {k} and {k + 1} are the same point {arr[k].tolist()}")
    return tuple((float(a), float(b)) for a, b in arr)


def _count(value: object, name: str, low: int, high: int) -> int:
    """``value`` as a whole number in [low, high] (PathError for anything else: NaN, inf...)."""
    number = value if isinstance(value, (int, float, np.integer, np.floating)) else math.nan
    if isinstance(value, bool) or not (low <= number <= high) or number != int(number):
        raise PathError(f"{name} must be a whole number in [{low}, {high}], got {value!r:.100}")
    return int(number)


class Path:
    """Base class: the geometry every path shares through :func:`path_frame`."""

    def kernel(self) -> tuple[np.ndarray, np.ndarray]:
        """(path_params, path_points) for the compiled kernels."""
        raise NotImplementedError

    def describe(self) -> dict:
        """A JSON-friendly description (type and parameters), enough to rebuild it."""
        raise NotImplementedError

    def frame(self, p: ArrayLike, segment: int = 0) -> tuple[float, float, float, float]:
        """(cross-track error e [m], tangent angle [rad], curvature [1/m], its arc-length
        derivative [1/m^2]) at the point of the path closest to p."""
        params, points = self._kernel
        p = _point(p, "p")
        return tuple(path_frame(params, points, p[0], p[1], float(segment)))

    def cross_track_error(self, p: ArrayLike) -> float:
        """Signed distance of p from the path [m], positive to the left of travel."""
        return float(self.frame(p)[0])

    def cross_track_of(self, points: ArrayLike) -> np.ndarray:
        """:meth:`cross_track_error` of each row of ``points`` (T, 2) [m], WORLD: (T,) [m]
        (one compiled call; PathError unless the rows are finite points)."""
        params, path_points = self._kernel
        return cross_track_errors(params, path_points, _point_rows(points))

    def lap_length(self) -> float | None:
        """Arc length of one lap of a closed course [m]; None for an open path."""
        return None

    def next_segment(self, p: ArrayLike, segment: int) -> int:
        """The active segment once the CM is at p [m], WORLD (way-point switching; a path
        without segments keeps 0)."""
        return int(segment)

    def tangent_angle(self, p: ArrayLike) -> float:
        """Angle of the direction of travel at the closest point [rad]."""
        return float(self.frame(p)[1])

    def along_track(self, p: ArrayLike) -> float:
        """Arc length from the path's start to the point closest to p [m] (see subclasses)."""
        raise NotImplementedError

    def along_track_of(self, points: ArrayLike) -> np.ndarray:
        """:meth:`along_track` of each row of ``points`` (T, 2) [m], WORLD: (T,) [m]."""
        return np.array([self.along_track(p) for p in np.asarray(points, dtype=float)])

    def draw_points(self, n: int = 200) -> np.ndarray:
        """Points (n, 2) [m] along the path, for figures and viewers."""
        raise NotImplementedError

    @property
    def _kernel(self) -> tuple[np.ndarray, np.ndarray]:
        cached = self.__dict__.get("_kernel_cache")
        if cached is None:
            cached = self.kernel()
            object.__setattr__(self, "_kernel_cache", cached)
        return cached


@dataclass(frozen=True)
class Line(Path):
    """The straight line through ``point`` along ``direction`` (the paper's path: the x-axis).

    Attributes:
        point: A point on the line [m], WORLD (|x|, |y| <= MAX_COORDINATE).
        direction: Direction of travel (normalised on construction).
    """

    point: tuple[float, float] = (0.0, 0.0)  # [m]
    direction: tuple[float, float] = (1.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _point(self.point, "point", MAX_COORDINATE))
        d = np.asarray(_point(self.direction, "direction"))
        norm = float(np.hypot(*d))
        if not (norm > 1e-12):
            raise PathError(f"direction must be a nonzero 2-vector, got {self.direction!r}")
        object.__setattr__(self, "direction", (float(d[0] / norm), float(d[1] / norm)))

    def kernel(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([LINE, *self.point, *self.direction], dtype=float), np.zeros((0, 2))

    def along_track(self, p: ArrayLike) -> float:
        p = _point(p, "p")
        return float(self.along_track_of(np.array([p]))[0])

    def along_track_of(self, points: ArrayLike) -> np.ndarray:
        """(p - point) . direction of each row of ``points`` (T, 2) [m] at once: (T,) [m]."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        (x0, y0), (dx, dy) = self.point, self.direction
        return (pts[:, 0] - x0) * dx + (pts[:, 1] - y0) * dy

    def draw_points(self, n: int = 200, span: tuple[float, float] = (-10.0, 10.0)) -> np.ndarray:
        s = np.linspace(span[0], span[1], n)
        return np.asarray(self.point) + s[:, None] * np.asarray(self.direction)

    def describe(self) -> dict:
        return {"type": "Line", "point": list(self.point), "direction": list(self.direction)}


@dataclass(frozen=True)
class Circle(Path):
    """A circle travelled counter-clockwise (or clockwise), starting at angle 0 from the centre.

    Attributes:
        center: Its centre [m], WORLD (|x|, |y| <= MAX_COORDINATE).
        radius: Its radius [m] (0 < R <= MAX_COORDINATE).
        clockwise: Travel clockwise instead.
    """

    center: tuple[float, float] = (0.0, 0.0)  # [m]
    radius: float = 2.0  # [m]
    clockwise: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point(self.center, "center", MAX_COORDINATE))
        try:
            radius = float(self.radius)
        except (TypeError, ValueError):
            raise PathError(f"radius must be a number [m], got {self.radius!r}") from None
        if not (0 < radius <= MAX_COORDINATE):
            raise PathError(
                f"radius must be finite and > 0 [m], at most {MAX_COORDINATE:g}, got "
                f"{self.radius!r}"
            )
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "clockwise", bool(self.clockwise))

    def kernel(self) -> tuple[np.ndarray, np.ndarray]:
        s = -1.0 if self.clockwise else 1.0
        return np.array([CIRCLE, *self.center, self.radius, s]), np.zeros((0, 2))

    def along_track(self, p: ArrayLike) -> float:
        """Arc length from angle 0, in [0, 2 pi R) (unwrap over time for laps)."""
        p = _point(p, "p")
        phi = math.atan2(p[1] - self.center[1], p[0] - self.center[0])
        if self.clockwise:
            phi = -phi
        return self.radius * (phi % (2.0 * math.pi))

    def lap_length(self) -> float | None:
        """2 pi R [m]."""
        return 2.0 * math.pi * self.radius

    def draw_points(self, n: int = 200) -> np.ndarray:
        a = np.linspace(0.0, 2.0 * math.pi, n)
        return np.asarray(self.center) + self.radius * np.column_stack([np.cos(a), np.sin(a)])

    def describe(self) -> dict:
        return {"type": "Circle", "center": list(self.center), "radius": self.radius,
                "clockwise": self.clockwise}  # fmt: skip


@dataclass(frozen=True)
class Waypoints(Path):
    """A polyline through way-points, followed segment by segment.

    The controller holds the active segment as a state and switches to the next one once
    the CM is within ``accept_radius`` of the segment's end (circle of acceptance); after
    the last way-point it loops back to the first segment (``loop``) or keeps the last
    segment's line. Between switches the guidance is LOS on the active segment's line; at a
    switch theta_ref jumps (see README, "Guidance on any path").

    Attributes:
        points: The way-points (M >= 2, consecutive points distinct) [m], WORLD.
        accept_radius: Radius of the circle of acceptance [m] (> 0).
        loop: Start again at the first segment after the last way-point.
    """

    points: tuple[tuple[float, float], ...] = ((0.0, 0.0), (5.0, 0.0))
    accept_radius: float = 0.5  # [m]
    loop: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", _points(self.points, "points"))
        r = float(self.accept_radius)
        if not (r > 0) or not math.isfinite(r):
            raise PathError(f"accept_radius must be finite and > 0 [m], got {self.accept_radius!r}")
        object.__setattr__(self, "accept_radius", r)
        object.__setattr__(self, "loop", bool(self.loop))

    def kernel(self) -> tuple[np.ndarray, np.ndarray]:
        params = np.array([POLYLINE, self.accept_radius, 1.0 if self.loop else 0.0])
        return params, np.asarray(self.points, dtype=float)

    def course(self) -> np.ndarray:
        """The course's polygon (M', 2) [m], WORLD: the points, and with ``loop`` the leg from
        the last point back to the first unless they coincide (the course the metrics and
        the drawings measure; the controller follows the segments' lines)."""
        pts = np.asarray(self.points, dtype=float)
        if self.loop and np.hypot(*(pts[-1] - pts[0])) > 1e-9:
            pts = np.vstack([pts, pts[:1]])
        return pts

    def closest_segment(self, p: ArrayLike) -> tuple[int, float]:
        """(segment k of :meth:`course`, arc length) of the closest point over all segments."""
        p = np.asarray(_point(p, "p"))
        pts = self.course()
        a, b = pts[:-1], pts[1:]
        d = b - a
        length = np.hypot(d[:, 0], d[:, 1])
        u = np.clip(np.einsum("ij,ij->i", p - a, d) / length**2, 0.0, 1.0)
        dist = np.hypot(*(a + u[:, None] * d - p).T)
        k = int(np.argmin(dist))
        return k, float(np.sum(length[:k]) + u[k] * length[k])

    def cross_track_of(self, points: ArrayLike) -> np.ndarray:
        """:meth:`cross_track_error` (the nearest segment's) of each row of ``points``
        (T, 2) [m], WORLD: (T,) [m]."""
        return np.array([self.cross_track_error(p) for p in _point_rows(points)])

    def cross_track_error(self, p: ArrayLike) -> float:
        """Signed distance to the closest point of the polyline (any segment) [m]."""
        k, _ = self.closest_segment(p)
        pts = self.course()
        a, b = pts[k], pts[k + 1]
        d = (b - a) / np.hypot(*(b - a))
        q = np.asarray(_point(p, "p")) - a
        u = float(np.clip(q @ d, 0.0, np.hypot(*(b - a))))
        r = q - u * d
        side = 1.0 if (-d[1] * q[0] + d[0] * q[1]) >= 0 else -1.0
        return side * float(np.hypot(*r))

    def tangent_angle(self, p: ArrayLike) -> float:
        k, _ = self.closest_segment(p)
        pts = self.course()
        a, b = pts[k], pts[k + 1]
        return float(math.atan2(b[1] - a[1], b[0] - a[0]))

    def along_track(self, p: ArrayLike) -> float:
        return self.closest_segment(p)[1]

    def next_segment(self, p: ArrayLike, segment: int) -> int:
        """The next segment once p [m] is within ``accept_radius`` of the active segment's
        end (after the last: the first if ``loop``, else the last is kept)."""
        p = _point(p, "p")
        points = self._kernel[1]
        return int(waypoint_switch(points, np.asarray(p), segment, self.accept_radius, self.loop))

    def lap_length(self) -> float | None:
        """With ``loop``: the polyline's length plus the leg from its last point back to its
        first (zero when it closes itself) [m]; None without."""
        if not self.loop:
            return None
        return float(np.sum(np.hypot(*np.diff(self.course(), axis=0).T)))

    def draw_points(self, n: int = 200) -> np.ndarray:
        return self.course()

    def describe(self) -> dict:
        return {"type": "Waypoints", "points": [list(q) for q in self.points],
                "accept_radius": self.accept_radius, "loop": self.loop}  # fmt: skip


@dataclass(frozen=True)
class Spline(Path):
    """A smooth (C2) cubic spline through points, parametrised by chord length.

    Attributes:
        points: The points (>= 3, consecutive points distinct) [m], WORLD; for a closed
            spline the last point must equal the first.
        closed: A periodic spline (a closed course).
        samples: Samples per piece of the closest-point search (then Newton's method).
    """

    points: tuple[tuple[float, float], ...] = ((0.0, 0.0), (4.0, 1.0), (8.0, 0.0))
    closed: bool = False
    samples: int = 16
    _pieces: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        closed = bool(self.closed)
        if closed and pts.ndim == 2 and len(pts) >= 2 and np.allclose(pts[0], pts[-1]):
            pts = pts[:-1]  # checked without the repeated end point
        checked = np.asarray(_points(pts, "points", minimum=3))
        if closed:
            checked = np.vstack([checked, checked[:1]])
            if not (np.hypot(*(checked[-1] - checked[-2])) > 1e-9):
                raise PathError("points: the last point repeats the first; a closed spline "
                                "closes itself")  # fmt: skip
        object.__setattr__(self, "points", tuple(map(tuple, checked.tolist())))
        object.__setattr__(self, "closed", closed)
        object.__setattr__(self, "samples", _count(self.samples, "samples", 2, 1000))
        from scipy.interpolate import CubicSpline

        chord = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(checked, axis=0).T))])
        cs = CubicSpline(chord, checked, bc_type="periodic" if closed else "not-a-knot")
        h = np.diff(chord)
        c = cs.c  # (4, K, 2): c[m] multiplies (s - s_k)^(3 - m)
        pieces = np.empty((len(h), 8))
        for dim in range(2):
            pieces[:, 4 * dim + 0] = c[3, :, dim]
            pieces[:, 4 * dim + 1] = c[2, :, dim] * h
            pieces[:, 4 * dim + 2] = c[1, :, dim] * h**2
            pieces[:, 4 * dim + 3] = c[0, :, dim] * h**3
        object.__setattr__(self, "_pieces", pieces)

    def kernel(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([SPLINE, float(self.samples)]), self._pieces

    def _position(self, k: int, u: np.ndarray) -> np.ndarray:
        X, Y = self._pieces[k, :4], self._pieces[k, 4:]
        powers = np.vander(np.atleast_1d(u), 4, increasing=True)
        return np.column_stack([powers @ X, powers @ Y])

    def along_track(self, p: ArrayLike) -> float:
        """Arc length to the closest point [m] (Gauss-Legendre quadrature on the pieces)."""
        from .path_kernels import _spline_closest

        p = _point(p, "p")
        k, u = _spline_closest(self._pieces, self.samples, p[0], p[1])
        return sum(self._length(j, 1.0) for j in range(k)) + self._length(k, u)

    def _length(self, piece: int, upper: float) -> float:
        """Arc length of ``piece`` from u = 0 to ``upper`` [m] (8-point Gauss-Legendre)."""
        nodes, weights = np.polynomial.legendre.leggauss(8)
        X, Y = self._pieces[piece, :4], self._pieces[piece, 4:]
        s = 0.5 * upper * (nodes + 1.0)
        dx = X[1] + 2 * X[2] * s + 3 * X[3] * s**2
        dy = Y[1] + 2 * Y[2] * s + 3 * Y[3] * s**2
        return float(0.5 * upper * np.sum(weights * np.hypot(dx, dy)))

    def lap_length(self) -> float | None:
        """The closed spline's length [m]; None for an open one."""
        if not self.closed:
            return None
        return sum(self._length(j, 1.0) for j in range(len(self._pieces)))

    def draw_points(self, n: int = 200) -> np.ndarray:
        per = max(2, n // len(self._pieces))
        u = np.linspace(0.0, 1.0, per, endpoint=False)
        parts = [self._position(k, u) for k in range(len(self._pieces))]
        parts.append(self._position(len(self._pieces) - 1, np.array([1.0])))
        return np.vstack(parts)

    def describe(self) -> dict:
        return {"type": "Spline", "points": [list(q) for q in self.points],
                "closed": self.closed, "samples": self.samples}  # fmt: skip


_PATHS = {"Line": Line, "Circle": Circle, "Waypoints": Waypoints, "Spline": Spline}


def path_from_dict(data: dict) -> Path:
    """Rebuild a path from its ``describe()`` dict (e.g. a trajectory's record)."""
    if not isinstance(data, dict) or data.get("type") not in _PATHS:
        raise PathError(f"a path record needs a type among {', '.join(_PATHS)}, got {data!r}")
    kwargs = {k: v for k, v in data.items() if k != "type"}
    try:
        return _PATHS[data["type"]](**kwargs)
    except TypeError as exc:
        raise PathError(f"bad parameters for {data['type']}: {exc}") from None


def parse_path(text: str) -> Path:
    """A path from the command-line form: ``line:X,Y,DX,DY``, ``circle:X,Y,R`` (``circle:X,Y,R,cw``
    for clockwise), ``waypoints:X,Y;X,Y;...`` or ``spline:X,Y;X,Y;...`` (``spline-closed:...``)."""
    kind, sep, rest = str(text).partition(":")
    if not sep:
        raise PathError(f"a path is KIND:VALUES ({_kinds()}), got {text!r}")

    def numbers(part: str) -> list[float]:
        try:
            return [float(v) for v in part.split(",") if v.strip()]
        except ValueError:
            raise PathError(f"{text!r}: {part!r} is not a list of numbers") from None

    kind = kind.strip().lower()
    if kind == "line":
        v = numbers(rest)
        if len(v) != 4:
            raise PathError(f"line:X,Y,DX,DY takes 4 numbers, got {len(v)} in {text!r}")
        return Line(point=(v[0], v[1]), direction=(v[2], v[3]))
    if kind == "circle":
        parts = rest.split(",")
        clockwise = parts[-1].strip().lower() == "cw"
        v = numbers(",".join(parts[:-1] if clockwise else parts))
        if len(v) != 3:
            raise PathError(f"circle:X,Y,R takes 3 numbers, got {len(v)} in {text!r}")
        return Circle(center=(v[0], v[1]), radius=v[2], clockwise=clockwise)
    if kind in ("waypoints", "spline", "spline-closed"):
        given = [numbers(q) for q in rest.split(";") if q.strip()]
        if any(len(q) != 2 for q in given):
            raise PathError(f"{kind}: each point is X,Y, separated by ';', got {text!r}")
        pts = tuple((q[0], q[1]) for q in given)
        if kind == "waypoints":
            return Waypoints(points=pts)
        return Spline(points=pts, closed=kind == "spline-closed")
    raise PathError(f"unknown path kind {kind!r} ({_kinds()})")
