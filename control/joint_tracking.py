"""Joint tracking, eq. (24): vartheta_i = qddot_ref_i + k_d qtilde_dot_i + k_p qtilde_i.

With the partial linearisation qddot = vartheta (15) the joint errors obey
qtilde_ddot + k_d qtilde_dot + k_p qtilde = 0 (25). :class:`JointTracking` holds the gains
and the actuator limit; the law itself is compiled once, in
:func:`snake_control.kernels.tracking_input` (the path-following and the Gymnasium gait
laws call it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_pin.checks import positive_number
from snake_pin.errors import ControllerError

__all__ = ["JointTracking", "positive_gain"]


def positive_gain(name: str, value: float) -> float:
    """Return ``value`` as a float, or raise ControllerError unless finite and > 0."""
    try:
        value = float(value)
    except OverflowError:  # an int beyond 1.8e308
        raise ControllerError(
            f"gain {name} must be finite and > 0, got a huge integer", name
        ) from None
    except (TypeError, ValueError):
        raise ControllerError(f"gain {name} must be a number, got {value!r}", name) from None
    if not math.isfinite(value) or value <= 0:
        raise ControllerError(f"gain {name} must be finite and > 0, got {value}", name)
    return value


def _torque_limit_error(message: str) -> ControllerError:
    return ControllerError(message, "torque_limit")


@dataclass(frozen=True)
class JointTracking:
    """PD tracking of joint references through the linearised joints (24).

    Attributes:
        k_p: Proportional gain [1/s^2] (> 0).
        k_d: Derivative gain [1/s] (> 0).
        torque_limit: Actuator limit [N m] (> 0): the controller's torques (14) are clipped
            to +- it, entry by entry (a real robot's motors saturate); None (the paper's):
            unbounded. The law is otherwise unchanged: its compensator state z and its
            signals (vartheta, sigma) are those of the unclipped torques, so (25) and the
            analysis of :mod:`snake_control.analysis` hold only while no torque is clipped.
    """

    k_p: float = 5.0  # [1/s^2]
    k_d: float = 5.0  # [1/s]
    torque_limit: float | None = None  # [N m]

    def __post_init__(self) -> None:
        object.__setattr__(self, "k_p", positive_gain("k_p", self.k_p))
        object.__setattr__(self, "k_d", positive_gain("k_d", self.k_d))
        if self.torque_limit is not None:
            limit = positive_number("torque_limit", self.torque_limit, "N m",
                                    error=_torque_limit_error)  # fmt: skip
            object.__setattr__(self, "torque_limit", limit)

    @property
    def limit(self) -> float:
        """The torque limit [N m] as the compiled laws take it (inf when unbounded)."""
        return math.inf if self.torque_limit is None else self.torque_limit

    def error_eigenvalues(self) -> np.ndarray:
        """Roots of s^2 + k_d s + k_p: the decay rates of the joint errors (25) [1/s]."""
        return np.roots([1.0, self.k_d, self.k_p])
