"""Anisotropic Coulomb ground friction (Liljebäck et al., "Snake Robots", 2013, ch. 2).

In the CM frame of link i (t along the link, n normal), with (v_t, v_n) the CM velocity
there and g the gravity normal to the plane,

    f_i = -m_i g [mu_t,i s(v_t), mu_n,i s(v_n)]   [N],   s(v) = tanh(v / eps).

sgn is set-valued at 0; the smooth stand-in s keeps the ODE integrable, with
``|s(v) - sgn(v)| <= 2 exp(-2 |v| / eps)``: below |v| ~ eps the friction is viscous-like
(slope m g mu / eps), above it the set-valued law to within that bound. Smaller eps is
closer to Coulomb and stiffer to integrate (``tests/test_environments.py`` shows the
convergence as eps shrinks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Environment, EnvironmentTables, check_scalar, link_values, per_link
from .forces import COULOMB

__all__ = ["STANDARD_GRAVITY", "CoulombGround"]

#: Standard gravity [m/s^2].
STANDARD_GRAVITY = 9.81


@dataclass(frozen=True)
class CoulombGround(Environment):
    """Anisotropic Coulomb friction with a smooth sign.

    Attributes:
        mu_t: Tangential friction coefficient(s) [-], one number or one per link (tail first).
        mu_n: Normal friction coefficient(s) [-], likewise.
        eps: Smoothing velocity of tanh(v / eps) [m/s] (> 0).
        g: Gravity normal to the plane [m/s^2] (>= 0).
    """

    mu_t: float | tuple[float, ...] = 0.1  # [-]
    mu_n: float | tuple[float, ...] = 0.5  # [-]
    eps: float = 1e-3  # [m/s]
    g: float = STANDARD_GRAVITY  # [m/s^2]

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu_t", link_values(self.mu_t, "mu_t", "-"))
        object.__setattr__(self, "mu_n", link_values(self.mu_n, "mu_n", "-"))
        object.__setattr__(self, "eps", check_scalar(self.eps, "eps", "m/s", positive=True))
        object.__setattr__(self, "g", check_scalar(self.g, "g", "m/s^2"))

    def tables(self, n_links: int, masses: np.ndarray) -> EnvironmentTables:
        table = EnvironmentTables.component(COULOMB, n_links, eps=self.eps)
        weight = np.asarray(masses, dtype=float) * self.g  # [N]
        table.link_params[0, :, 0] = weight * per_link(self.mu_t, n_links, "mu_t", "-")
        table.link_params[0, :, 1] = weight * per_link(self.mu_n, n_links, "mu_n", "-")
        return table
