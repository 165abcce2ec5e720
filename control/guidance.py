"""Line-of-sight guidance on any path: LOS (26) and integral LOS.

At the point of the path closest to the CM, with gamma_p the path's tangent angle and e
the signed cross-track error (positive to the left of travel),

    LOS (26):   theta_ref = gamma_p - atan(e / Delta)
    ILOS:       theta_ref = gamma_p - atan((e + sigma y_int) / Delta),
                y_int' = Delta e / ((e + sigma y_int)^2 + Delta^2)

(Kelasidi et al., "Integral line-of-sight guidance for path following control of
underwater snake robots", IEEE T-RO). For the paper's path (the x-axis) LOS is
theta_ref = -atan(p_y / Delta). Under a constant drift (a current, a model error) LOS
keeps a steady cross-track offset; ILOS removes it. y_int is a controller state.

theta_ref' and theta_ref'' follow exactly from the path's closest-point frame
(:mod:`snake_control.path_kernels`); theta_ref'' = dd0 + g . p_ddot is linear in the CM
acceleration, which the controller takes from its model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from snake_pin.errors import ControllerError

from .errors import GuidanceError, PathError
from .joint_tracking import positive_gain
from .path_kernels import los_reference
from .paths import Line, Path

__all__ = ["IntegralLOS", "LOSGuidance", "MAX_LOOK_AHEAD", "MIN_LOOK_AHEAD"]

#: Smallest look-ahead distance Delta [m] (1 micrometre). The law divides by Delta and by
#: (e^2 + Delta^2)^2, which underflows to 0 for Delta below ~1e-77 m on the path.
MIN_LOOK_AHEAD = 1e-6
#: Largest look-ahead distance Delta [m] (1000 km, like the paths' coordinates).
MAX_LOOK_AHEAD = 1e6

#: The default of LOSGuidance.path: __post_init__ replaces it by Line(point, direction)
#: (typed Any so that the field is a Path once constructed).
_DEFAULT_PATH: Any = None


@dataclass(frozen=True)
class LOSGuidance:
    """LOS guidance (26) on a path (default: the x-axis, travelled in +x).

    Attributes:
        look_ahead: Look-ahead distance Delta [m], MIN_LOOK_AHEAD (1e-6) <= Delta <=
            MAX_LOOK_AHEAD (1e6).
        path: The path (:mod:`snake_control.paths`); default ``Line(point, direction)``.
        point, direction: Shorthand for a straight path: a point on it [m] and the
            direction of travel (WORLD). Ignored when ``path`` is given.
    """

    look_ahead: float = 3.0  # [m]
    point: tuple[float, float] = (0.0, 0.0)  # [m]
    direction: tuple[float, float] = (1.0, 0.0)
    path: Path = _DEFAULT_PATH
    sigma: float = field(default=0.0, init=False)  # [m/s] 0: plain LOS

    def __post_init__(self) -> None:
        try:
            delta = positive_gain("look_ahead Delta [m]", self.look_ahead)
        except ControllerError as exc:  # re-raised as the guidance error it is
            raise GuidanceError(str(exc), "look_ahead") from None
        if not (MIN_LOOK_AHEAD <= delta <= MAX_LOOK_AHEAD):
            raise GuidanceError(
                f"look_ahead Delta must be in [{MIN_LOOK_AHEAD:g}, {MAX_LOOK_AHEAD:g}] m, "
                f"got {delta:g}",
                "look_ahead",
            )
        object.__setattr__(self, "look_ahead", delta)
        path = self.path
        if path is None:
            try:
                path = Line(point=self.point, direction=self.direction)
            except PathError as exc:
                raise GuidanceError(str(exc), "path") from None
        if not isinstance(path, Path):
            raise GuidanceError(f"path must be a snake_control.paths.Path, got {path!r}", "path")
        object.__setattr__(self, "path", path)
        if isinstance(path, Line):
            object.__setattr__(self, "point", path.point)
            object.__setattr__(self, "direction", path.direction)

    @property
    def path_angle(self) -> float:
        """gamma of a straight path [rad] (its tangent angle; for a curved path, use
        ``path.tangent_angle(p)``)."""
        return float(np.arctan2(self.direction[1], self.direction[0]))

    @property
    def state_names(self) -> tuple[str, ...]:
        """The guidance's own controller states (none for LOS)."""
        return ()

    def cross_track_error(self, p: ArrayLike) -> float:
        """Signed distance of the CM p from the path [m], positive to the path's left."""
        return self.path.cross_track_error(p)

    def along_track(self, p: ArrayLike) -> float:
        """Progress of the CM's closest point along the path [m]."""
        return self.path.along_track(p)

    def reference(
        self,
        p: ArrayLike,
        p_dot: ArrayLike,
        p_ddot: np.ndarray,
        y_int: float = 0.0,
        segment: int = 0,
    ) -> tuple[float, float, float]:
        """theta_ref [rad] and its first two time derivatives [rad/s, rad/s^2].

        Args:
            p, p_dot, p_ddot: CM position [m], velocity [m/s], acceleration [m/s^2], WORLD.
            y_int: The ILOS integral state [s] (ignored by plain LOS).
            segment: The active segment of a way-point path.
        """
        theta, dtheta, dd0, gx, gy, _, _ = self.terms(p, p_dot, y_int, segment)
        return theta, dtheta, dd0 + gx * p_ddot[0] + gy * p_ddot[1]

    def terms(
        self, p: ArrayLike, p_dot: ArrayLike, y_int: float = 0.0, segment: int = 0
    ) -> tuple[float, float, float, float, float, float, float]:
        """(theta_ref, theta_ref', dd0, g_x, g_y, y_int', e): theta_ref'' = dd0 + g . p_ddot."""
        params, points = self.path._kernel
        return los_reference(params, points, np.asarray(p, dtype=float),
                             np.asarray(p_dot, dtype=float), float(y_int), float(segment),
                             self.look_ahead, self.sigma)  # fmt: skip

    def describe(self) -> dict:
        """Parameters as a JSON-friendly dict."""
        out = {"type": type(self).__name__, "look_ahead": self.look_ahead,
               "path": self.path.describe()}  # fmt: skip
        if isinstance(self.path, Line):
            out["point"] = list(self.point)
            out["direction"] = list(self.direction)
        return out


@dataclass(frozen=True)
class IntegralLOS(LOSGuidance):
    """Integral LOS on a path: LOS plus the integral state y_int, which cancels a steady drift.

    Attributes:
        look_ahead: Delta [m], in [MIN_LOOK_AHEAD, MAX_LOOK_AHEAD].
        integral_gain: sigma [m/s] (>= 0; 0 is plain LOS): sigma y_int is a
            cross-track offset [m], y_int' = Delta e / (...) is dimensionless, so y_int is
            in [s].
        path, point, direction: As :class:`LOSGuidance`.
    """

    integral_gain: float = 1.0  # [m/s]

    def __post_init__(self) -> None:
        super().__post_init__()
        try:
            sigma = float(self.integral_gain)
        except OverflowError:  # an int beyond 1.8e308
            raise GuidanceError(
                "integral_gain sigma must be finite, got a huge integer", "integral_gain"
            ) from None
        except (TypeError, ValueError):
            raise GuidanceError(
                f"integral_gain must be a number, got {self.integral_gain!r}", "integral_gain"
            ) from None
        if not (sigma >= 0) or not np.isfinite(sigma):
            raise GuidanceError(
                f"integral_gain sigma must be finite and >= 0, got {self.integral_gain!r}",
                "integral_gain",
            )
        object.__setattr__(self, "integral_gain", sigma)
        object.__setattr__(self, "sigma", sigma)

    @property
    def state_names(self) -> tuple[str, ...]:
        return ("y_int",)

    def describe(self) -> dict:
        out = super().describe()
        out["integral_gain"] = self.integral_gain
        return out
