"""Lateral undulation, eq. (23): q_ref_i = alpha sin(omega t + (i-1) delta) + phi_o.

The gait supplies the sinusoidal part S_i and its first two time derivatives;
the offset phi_o comes from the heading controller (eq. (27)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_pin.errors import ControllerError

from .kernels import lateral_undulation

__all__ = ["LateralUndulation", "MAX_ALPHA", "MAX_OMEGA", "optimize"]  # noqa: F822 (lazy)


def __getattr__(name: str):
    """``optimize``: :func:`snake_control.optimize.optimize`, imported on first use (the
    gait search imports the experiment engine and, when it runs, cma)."""
    if name == "optimize":
        from .optimize import optimize

        return optimize
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Largest gait amplitude |alpha| [rad] and angular frequency |omega| [rad/s]: beyond them
#: S'' = -alpha omega^2 sin(...) and the torques it asks for leave any physical range (and,
#: far beyond, overflow to inf).
MAX_ALPHA = 1e3
MAX_OMEGA = 1e6


def _finite(name: str, value) -> float:
    try:
        value = float(value)
    except OverflowError:  # an int beyond 1.8e308
        raise ControllerError(f"{name} must be finite, got an integer too large", name) from None
    except (TypeError, ValueError):
        raise ControllerError(f"{name} must be a number, got {value!r}", name) from None
    if not math.isfinite(value):
        raise ControllerError(f"{name} must be finite, got {value}", name)
    return value


@dataclass(frozen=True)
class LateralUndulation:
    """Lateral undulation gait (23).

    Attributes:
        alpha: Amplitude of the joint oscillation [rad] (0 <= alpha <= MAX_ALPHA = 1e3).
        omega: Angular frequency [rad/s] (|omega| <= MAX_OMEGA = 1e6).
        delta: Phase shift between consecutive joints [rad].

    Example:
        >>> gait = LateralUndulation(alpha=np.deg2rad(30), omega=np.pi, delta=np.deg2rad(120))
        >>> S, dS, ddS = gait.evaluate(0.0, n_joints=3)
    """

    alpha: float = math.radians(30.0)  # [rad]
    omega: float = math.pi  # [rad/s]
    delta: float = math.radians(120.0)  # [rad]

    def __post_init__(self) -> None:
        for name in ("alpha", "omega", "delta"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        if not (0 <= self.alpha <= MAX_ALPHA):
            raise ControllerError(
                f"alpha must be >= 0 and <= {MAX_ALPHA:g} [rad], got {self.alpha}", "alpha"
            )
        if not (abs(self.omega) <= MAX_OMEGA):
            raise ControllerError(
                f"omega must be within +-{MAX_OMEGA:g} [rad/s], got {self.omega}", "omega"
            )

    def evaluate(self, t: float, n_joints: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """S_i, dS_i/dt, d2S_i/dt2 for i = 1..n_joints at time t [s].

        Returns:
            Three (n_joints,) arrays [rad], [rad/s], [rad/s^2].
        """
        return lateral_undulation(float(t), int(n_joints), self.alpha, self.omega, self.delta)
