"""Viscous anisotropic ground friction, eqs. (10)-(11) of the paper (the default).

In the CM frame of link i (t along the link, n normal to it), with (v_t, v_n) the CM
velocity there, the force on the link is

    f_i = -[c_t,i v_t, c_n,i v_n]   [N],

a force at the CM only (no torque about the link's own CM).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Environment, EnvironmentTables, link_values, per_link
from .forces import VISCOUS

__all__ = ["ViscousGround"]


@dataclass(frozen=True)
class ViscousGround(Environment):
    """Anisotropic viscous friction (10)-(11).

    Attributes:
        c_t: Tangential coefficient(s) [N s/m], one number or one per link (tail first).
        c_n: Normal coefficient(s) [N s/m], likewise.

    Example:
        >>> ViscousGround(c_t=1.0, c_n=10.0).tables(4, np.full(4, 0.3)).link_params[0, :, 1]
        array([10., 10., 10., 10.])
    """

    c_t: float | tuple[float, ...] = 1.0  # [N s/m]
    c_n: float | tuple[float, ...] = 10.0  # [N s/m]

    def __post_init__(self) -> None:
        object.__setattr__(self, "c_t", link_values(self.c_t, "c_t", "N s/m"))
        object.__setattr__(self, "c_n", link_values(self.c_n, "c_n", "N s/m"))

    def tables(self, n_links: int, masses: np.ndarray) -> EnvironmentTables:
        table = EnvironmentTables.component(VISCOUS, n_links)
        table.link_params[0, :, 0] = per_link(self.c_t, n_links, "c_t", "N s/m")
        table.link_params[0, :, 1] = per_link(self.c_n, n_links, "c_n", "N s/m")
        return table
