"""Lateral undulation, eq. (23): q_ref_i = alpha_i sin(omega t + (i-1) delta) + phi_o.

The gait supplies the sinusoidal part S_i and its first two time derivatives;
the offset phi_o comes from the heading controller (eq. (27)). The paper's amplitude is
the same for every joint (alpha_i = alpha); an optional profile linear along the body,

    alpha_i = alpha (1 + s (2 i / (N - 2) - 1)),  i = 0..N-2 (tail first),

tilts it with the slope s = ``amplitude_slope`` in (-1, 1) about its mean alpha: the tail
joint has alpha (1 - s), the head joint alpha (1 + s) (s > 0: larger towards the head).
The law lives once, in the compiled kernel :func:`snake_control.kernels.lateral_undulation`
(and :func:`~snake_control.kernels.joint_amplitude`), which the controller's closed loop
and :meth:`LateralUndulation.evaluate` both call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_pin.errors import ControllerError

from .kernels import joint_amplitude, lateral_undulation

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
        alpha: Amplitude of the joint oscillation [rad] (0 <= alpha; the largest joint
            amplitude alpha (1 + |amplitude_slope|) <= MAX_ALPHA = 1e3).
        omega: Angular frequency [rad/s] (|omega| <= MAX_OMEGA = 1e6).
        delta: Phase shift between consecutive joints [rad].
        amplitude_slope: Slope s of the amplitude profile along the body [-] (-1 < s < 1;
            0, the default: the paper's constant amplitude): joint i = 0..N-2 (tail first)
            has the amplitude alpha (1 + s (2 i / (N - 2) - 1)) (see the module docstring).

    Example:
        >>> gait = LateralUndulation(alpha=np.deg2rad(30), omega=np.pi, delta=np.deg2rad(120))
        >>> S, dS, ddS = gait.evaluate(0.0, n_joints=3)
    """

    alpha: float = math.radians(30.0)  # [rad]
    omega: float = math.pi  # [rad/s]
    delta: float = math.radians(120.0)  # [rad]
    amplitude_slope: float = 0.0  # [-]

    def __post_init__(self) -> None:
        for name in ("alpha", "omega", "delta", "amplitude_slope"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        if not (0 <= self.alpha <= MAX_ALPHA):
            raise ControllerError(
                f"alpha must be >= 0 and <= {MAX_ALPHA:g} [rad], got {self.alpha}", "alpha"
            )
        if not (-1.0 < self.amplitude_slope < 1.0):
            raise ControllerError(
                f"amplitude_slope must be in (-1, 1) (every joint amplitude >= 0), got "
                f"{self.amplitude_slope}",
                "amplitude_slope",
            )
        if not (self.alpha * (1.0 + abs(self.amplitude_slope)) <= MAX_ALPHA):
            raise ControllerError(
                f"the largest joint amplitude alpha (1 + |amplitude_slope|) must be <= "
                f"{MAX_ALPHA:g} [rad], got {self.alpha * (1.0 + abs(self.amplitude_slope))}",
                "alpha",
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
        return lateral_undulation(float(t), int(n_joints), self.alpha, self.omega, self.delta,
                                  self.amplitude_slope)  # fmt: skip

    def amplitudes(self, n_joints: int) -> np.ndarray:
        """The joint amplitudes alpha_i, i = 0..n_joints-1 tail first (n_joints,) [rad]."""
        n = int(n_joints)
        return np.array([joint_amplitude(i, n, self.alpha, self.amplitude_slope)
                         for i in range(n)])  # fmt: skip

    def peak_amplitude(self, n_joints: int) -> float:
        """The largest joint amplitude max_i alpha_i [rad] (what a joint-angle limit sees):
        alpha (1 + |amplitude_slope|) for two or more joints."""
        return float(np.max(self.amplitudes(n_joints), initial=0.0))
