"""Line-of-sight guidance, eq. (26), for a straight path.

For the path through ``point`` with unit ``direction`` (path angle gamma),
the cross-track error is e = n . (p - point) with n the direction turned by
+90 deg, and

    theta_ref = gamma - atan(e / Delta).

For the paper's path (the x-axis) this is theta_ref = -atan(p_y / Delta).
With u = e / Delta the derivatives are
theta_ref' = -u' / (1 + u^2) and theta_ref'' = -u'' / (1 + u^2) + 2 u u'^2 / (1 + u^2)^2,
where e' = n . p_dot and e'' = n . p_ddot (p_ddot = (f_x, f_y) of (17)-(18)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from snake_pin.errors import ControllerError

from .joint_tracking import positive_gain
from .kernels import los_terms

__all__ = ["LOSGuidance"]


@dataclass(frozen=True)
class LOSGuidance:
    """LOS guidance law for a straight line.

    Attributes:
        look_ahead: Look-ahead distance Delta [m] (> 0).
        point: A point on the path, WORLD frame [m].
        direction: Direction of travel along the path, WORLD frame (normalised).
    """

    look_ahead: float = 3.0  # [m]
    point: tuple[float, float] = (0.0, 0.0)  # [m]
    direction: tuple[float, float] = (1.0, 0.0)
    _normal: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(
            self, "look_ahead", positive_gain("look_ahead Delta [m]", self.look_ahead)
        )
        point = np.asarray(self.point, dtype=float)
        d = np.asarray(self.direction, dtype=float)
        if point.shape != (2,) or not np.all(np.isfinite(point)):
            raise ControllerError(f"point must be two finite numbers [m], got {self.point!r}")
        if d.shape != (2,) or not np.all(np.isfinite(d)) or np.hypot(*d) < 1e-12:
            raise ControllerError(f"direction must be a nonzero 2-vector, got {self.direction!r}")
        d = d / np.hypot(*d)
        object.__setattr__(self, "point", (float(point[0]), float(point[1])))
        object.__setattr__(self, "direction", (float(d[0]), float(d[1])))
        object.__setattr__(self, "_normal", np.array([-d[1], d[0]]))

    @property
    def path_angle(self) -> float:
        """gamma, the angle of the path direction from the world x-axis [rad]."""
        return math.atan2(self.direction[1], self.direction[0])

    def cross_track_error(self, p) -> float:
        """Signed distance e of the CM p from the path [m], positive to the path's left."""
        return float(self._normal @ (np.asarray(p, dtype=float) - self.point))

    def along_track(self, p) -> float:
        """Position of the CM along the path from ``point`` [m]."""
        return float(np.asarray(self.direction) @ (np.asarray(p, dtype=float) - self.point))

    def reference(self, p, p_dot, p_ddot) -> tuple[float, float, float]:
        """theta_ref [rad] and its first two time derivatives [rad/s, rad/s^2].

        Args:
            p: CM position (2,) [m], WORLD frame.
            p_dot: CM velocity (2,) [m/s].
            p_ddot: CM acceleration (2,) [m/s^2] (from the model: (f_x, f_y)).
        """
        theta, dtheta, dd0, gx, gy = self.terms(p, p_dot)
        return theta, dtheta, dd0 + gx * p_ddot[0] + gy * p_ddot[1]

    def terms(self, p, p_dot) -> tuple[float, float, float, float, float]:
        """(theta_ref, theta_ref', dd0, g_x, g_y) with theta_ref'' = dd0 + g . p_ddot.

        Args:
            p: CM position (2,) [m], WORLD frame.
            p_dot: CM velocity (2,) [m/s], WORLD frame.

        Returns:
            [rad], [rad/s], [rad/s^2] and the gradient g [rad/m] (theta_ref'' is linear in
            the CM acceleration, so a controller whose model has added mass can solve for it).
        """
        nx, ny = -self.direction[1], self.direction[0]
        e = nx * (p[0] - self.point[0]) + ny * (p[1] - self.point[1])
        e_dot = nx * p_dot[0] + ny * p_dot[1]
        theta, dtheta, dd0, k = los_terms(self.path_angle, e, e_dot, self.look_ahead)
        return theta, dtheta, dd0, k * nx, k * ny
