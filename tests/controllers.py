"""Controllers the tests share (not collected: no test_ prefix)."""

from __future__ import annotations

import numpy as np

import snake_pin
from snake_pin import ControlOutput

__all__ = ["ZeroTorque"]


class ZeroTorque(snake_pin.Controller):
    """u = 0 [N m] at every joint of a snake of any size (len(x) - 3 = N - 1 joints of
    x = [q_1..q_{N-1}, theta_N, p_x, p_y]); no states."""

    def control(self, t, x, xdot, z):
        return ControlOutput(tau=np.zeros(len(x) - 3), z_dot=np.zeros(0))
