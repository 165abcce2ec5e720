"""Isotropic Coulomb ground friction of Liljebaeck et al. (T-RO 2010), (10)-(15).

At the CM of link i (mass m_i, half length l_i), with v_i its WORLD velocity and
theta_i' its angular rate, the paper's law is

    f_i = -mu m_i g v_i / |v_i|   (0 at rest)            (10)-(12)   [N]
    tau_i = -(1/2) mu m_i g l_i sgn(theta_i')             (13)-(15)   [N m]

(isotropic: one mu along and across the link; the torque counts only the rotation).
Both are discontinuous at rest. The smooth stand-ins used here (ambiguity 10 of
OBSTACLES.md) are

    f_i = -mu m_i g v_i / sqrt(|v_i|^2 + eps^2),
    tau_i = -(1/2) mu m_i g l_i s(theta_i'),   s(w) = w / sqrt(w^2 + (eps / l_i)^2),

so eps [m/s] is a speed: the force is within a factor 1 - eps^2 / (2 |v|^2) of (10) above
|v| ~ eps, and the torque's smoothing rate eps / l_i is the rate at which the link ends
move at speed eps. As eps -> 0 both converge to (10)-(15) (pointwise away from rest; the
error is O(eps^2 / |v|^2)); tests/test_contact_ground.py shows it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ForceModelError
from .base import Environment, EnvironmentTables, check_scalar
from .coulomb import STANDARD_GRAVITY
from .forces import ISOTROPIC_COULOMB

__all__ = ["IsotropicCoulombGround"]


@dataclass(frozen=True)
class IsotropicCoulombGround(Environment):
    """Isotropic Coulomb friction at the link CMs and its rotational torque, smoothed.

    Attributes:
        mu: Ground friction coefficient [-] (>= 0).
        eps: Smoothing speed [m/s] (> 0).
        g: Gravity normal to the plane [m/s^2] (>= 0).
    """

    mu: float = 0.3
    eps: float = 1e-3  # [m/s]: the configuration's eps (one default for both Coulomb laws)
    g: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", check_scalar(self.mu, "mu", "-"))
        object.__setattr__(self, "eps", check_scalar(self.eps, "eps", "m/s", positive=True))
        object.__setattr__(self, "g", check_scalar(self.g, "g", "m/s^2"))

    def tables(self, n_links: int, masses: np.ndarray) -> EnvironmentTables:
        raise ForceModelError(
            "IsotropicCoulombGround needs the link lengths (its torque (14)): use "
            "link_tables(n_links, masses, lengths), as the Snake does"
        )

    def link_tables(
        self, n_links: int, masses: np.ndarray, lengths: np.ndarray
    ) -> EnvironmentTables:
        table = EnvironmentTables.component(ISOTROPIC_COULOMB, n_links, eps=self.eps)
        weight = self.mu * np.asarray(masses, dtype=float) * self.g  # [N]
        half = 0.5 * np.asarray(lengths, dtype=float)  # l_i [m]
        table.link_params[0, :, 0] = weight
        table.link_params[0, :, 1] = 0.5 * weight * half
        table.link_params[0, :, 2] = self.eps / half
        return table
