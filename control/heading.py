"""The head-angle dynamic compensator, eqs. (29) and (32).

The joint offset phi_o of (23) is a controller state. Its acceleration (29),
read as in the project's notes (the ``2 k_p phi_o + 2 k_d phi_o'`` terms inside
the beta-weighted sum, sigma outside)::

    phi_o'' = ( -f_thetaN
                - sum_i beta_i (S_i'' + k_d S_i' + k_p S_i - k_p q_i - k_d q_i'
                                + 2 k_p phi_o + 2 k_d phi_o')
                + sigma ) / sum_i beta_i

with the head-angle law (32), k_theta_d multiplying the derivative of the error::

    sigma = theta_ref'' + k_theta_d (theta_ref' - theta_N') + k_theta_p (theta_ref - theta_N).

Substituting into (28) gives, exactly and at every state (not only once the
joint errors vanish),

    theta_tilde'' + k_theta_d theta_tilde' + k_theta_p theta_tilde
        = (sum_i beta_i) (k_p phi_o + k_d phi_o'),

i.e. f_Theta = (sum beta)(k_p phi_o + k_d phi_o'), which is the paper's (34)
only when sum beta = -1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from snake_pin.angles import wrap_angle as _wrap
from snake_pin.angles import wrap_angle_array as _wrap_all
from snake_pin.errors import ControllerError

from .joint_tracking import positive_gain
from .kernels import compensator

__all__ = [
    "HeadingController",
    "compensator_acceleration",
    "head_error_perturbation",
    "wrap_angle",
    "wrap_angles",
]


def wrap_angle(a: float) -> float:
    """An angle wrapped to [-pi, pi) [rad], unchanged if it is in that range already
    (:func:`snake_pin.angles.wrap_angle`, the law the compiled controllers call)."""
    return float(_wrap(float(a)))


def wrap_angles(a) -> np.ndarray:
    """Angles (any shape) wrapped to [-pi, pi) [rad] (a new array), each as
    :func:`wrap_angle` wraps it (one compiled pass)."""
    a = np.asarray(a, dtype=float)
    return _wrap_all(np.ascontiguousarray(a).reshape(-1)).reshape(a.shape)


@dataclass(frozen=True)
class HeadingController:
    """The gains of the head-angle law sigma (32); the law itself is compiled once, in
    :func:`snake_control.kernels.path_following_law`.

    Attributes:
        k_theta_p: Proportional gain on the head-angle error [1/s^2] (> 0).
        k_theta_d: Derivative gain [1/s] (> 0).
        wrap: Wrap theta_ref - theta_N into [-pi, pi) (so a snake that has
            turned a full circle is not unwound); the paper does not wrap.
    """

    k_theta_p: float = 500.0  # [1/s^2]
    k_theta_d: float = 500.0  # [1/s]
    wrap: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "k_theta_p", positive_gain("k_theta_p", self.k_theta_p))
        object.__setattr__(self, "k_theta_d", positive_gain("k_theta_d", self.k_theta_d))

    def error(self, theta_ref: float, theta_n: float) -> float:
        """theta_tilde = theta_ref - theta_N (21) [rad], wrapped if ``wrap``."""
        e = theta_ref - theta_n
        return wrap_angle(e) if self.wrap else e


def compensator_acceleration(
    beta: np.ndarray,
    f_theta_n: float,
    S: np.ndarray,
    dS: np.ndarray,
    ddS: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    phi_o: float,
    dphi_o: float,
    sigma: float,
    k_p: float,
    k_d: float,
) -> float:
    """phi_o'' of (29) [rad/s^2].

    Args:
        beta: beta_i(q) of (16), (N-1,).
        f_theta_n: f_thetaN of (16) [rad/s^2].
        S, dS, ddS: Gait terms S_i and derivatives [rad, rad/s, rad/s^2].
        q, dq: Joint angles and rates [rad, rad/s].
        phi_o, dphi_o: Compensator state [rad, rad/s].
        sigma: Head-angle input (32) [rad/s^2].
        k_p, k_d: Joint tracking gains of (24).

    Raises:
        ControllerError: If sum(beta) is zero (the compensator is undefined).
    """
    beta = np.asarray(beta, dtype=float)
    e = np.asarray(ddS + k_d * (dS - dq) + k_p * (S - q), dtype=float)
    out = compensator(beta, float(f_theta_n), e, float(phi_o), float(dphi_o), float(sigma),
                      float(k_p), float(k_d))  # fmt: skip
    if math.isnan(out):
        raise ControllerError("sum(beta) = 0: the dynamic compensator (29) is undefined here")
    return float(out)


def head_error_perturbation(
    sum_beta: float, phi_o: ArrayLike, dphi_o: ArrayLike, k_p: float, k_d: float
) -> np.ndarray:
    """f_Theta = (sum beta)(k_p phi_o + k_d phi_o'): the exact right-hand side of (33)."""
    return sum_beta * (k_p * np.asarray(phi_o) + k_d * np.asarray(dphi_o))
