"""Water: drag, added mass and fluid torques relative to a constant current.

Kelasidi, Pettersen, Gravdahl, Liljebäck, "Modeling of underwater snake robots", ICRA
2014, with their simplification (added mass along the link normal only, mu_t = 0). For
link i, with (t_i, n_i) its tangent and normal (WORLD), v_i its CM velocity and V_c the
current [m/s] (WORLD, constant), v_r = v_i - V_c and (v_rt, v_rn) = (t_i . v_r, n_i . v_r):

* drag (link frame): f_D = -[c_t v_rt + c_t2 |v_rt| v_rt, c_n v_rn + c_n2 |v_rn| v_rn];
* added mass: F_A = -mu_n n_i d/dt(v_rn), with d/dt(v_rn) = n_i . a_i - theta_i' t_i . v_r;
  it adds sum_i mu_n J_n,i^T J_n,i to the mass matrix (J_n,i = n_i^T J_i) and the rest to
  the bias;
* fluid torque: tau_i = -lambda_1 theta_i'' - lambda_2 theta_i' - lambda_3 theta_i' |theta_i'|.

With no current and no torque, E = T + sum_i 1/2 mu_n v_rn^2 + sum_i 1/2 lambda_1
theta_i'^2 never rises. The simplification drops two workless terms of the full
ideal-fluid (Kirchhoff) equations, mu_n v_n theta' t_i and a torque -mu_n v_t v_n, so these
equations are not exactly Lagrange's for that E (``tests/reference`` measures the gap).

:meth:`Water.from_fluid` computes coefficients from rho, C_f, C_d, C_m and the ellipse
half-axes as in NOTES.md; the units of some of those formulas do not work out (see its
docstring), so give the coefficients directly when you have them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import Environment, EnvironmentTables, check_pair, check_scalar, link_values, per_link
from .forces import ADDED_MASS, QUADRATIC_DRAG, VISCOUS

__all__ = ["Water"]

_FIELDS = {  # name: unit
    "c_t": "N s/m",
    "c_n": "N s/m",
    "c_t2": "N s^2/m^2",
    "c_n2": "N s^2/m^2",
    "mu_n": "kg",
    "lambda_1": "kg m^2",
    "lambda_2": "N m s",
    "lambda_3": "N m s^2",
}


@dataclass(frozen=True)
class Water(Environment):
    """A planar snake swimming: drag, added mass and fluid torques, in a constant current.

    Attributes:
        c_t, c_n: Linear drag [N s/m] along and normal to each link.
        c_t2, c_n2: Quadratic drag [N s^2/m^2].
        mu_n: Added mass along the link normal [kg].
        lambda_1: Added moment of inertia [kg m^2]; lambda_2 [N m s], lambda_3 [N m s^2]
            the linear and quadratic torque damping.
        current: V_c, the current's velocity (x, y) [m/s], WORLD frame.

    Each coefficient is one number or one per link (tail first), >= 0 and <= MAX_PARAMETER
    (1e9); the current's components are within +-MAX_SPEED (1e6 m/s). Strings, bytes,
    bools and complex numbers are refused (ForceModelError).
    """

    c_t: float | tuple[float, ...] = 0.0
    c_n: float | tuple[float, ...] = 0.0
    c_t2: float | tuple[float, ...] = 0.0
    c_n2: float | tuple[float, ...] = 0.0
    mu_n: float | tuple[float, ...] = 0.0
    lambda_1: float | tuple[float, ...] = 0.0
    lambda_2: float | tuple[float, ...] = 0.0
    lambda_3: float | tuple[float, ...] = 0.0
    current: tuple[float, float] = (0.0, 0.0)  # [m/s] WORLD

    def __post_init__(self) -> None:
        for name, unit in _FIELDS.items():
            object.__setattr__(self, name, link_values(getattr(self, name), name, unit))
        object.__setattr__(self, "current", check_pair(self.current, "current", "m/s"))

    def tables(self, n_links: int, masses: np.ndarray) -> EnvironmentTables:
        def col(name: str) -> np.ndarray:
            return per_link(getattr(self, name), n_links, name, _FIELDS[name])

        drag = EnvironmentTables.component(VISCOUS, n_links, current=self.current)
        drag.link_params[0, :, 0], drag.link_params[0, :, 1] = col("c_t"), col("c_n")
        quadratic = EnvironmentTables.component(QUADRATIC_DRAG, n_links, current=self.current)
        quadratic.link_params[0, :, 0], quadratic.link_params[0, :, 1] = col("c_t2"), col("c_n2")
        added = EnvironmentTables.component(ADDED_MASS, n_links, current=self.current)
        added.link_params[0, :, 2], added.link_params[0, :, 3] = col("mu_n"), col("lambda_1")
        added.link_params[0, :, 4], added.link_params[0, :, 5] = col("lambda_2"), col("lambda_3")
        parts = [drag, quadratic, added]
        return EnvironmentTables.concatenate(parts)

    @classmethod
    def from_fluid(
        cls,
        rho: float,
        C_f: float,
        C_d: float,
        C_m: float,
        a: float,
        b: float,
        half_length: float,
        current: tuple[float, float] = (0.0, 0.0),
    ) -> Water:
        """Coefficients of elliptic-cylinder links from the fluid, as in NOTES.md.

        With l the half link length [m], a, b the half-axes [m], rho [kg/m^3]:
        c_t = 0.5 rho pi C_f (a + b)/2 2l, c_n = 0.5 rho C_d 2a 2l (used as the QUADRATIC
        drag c_t2, c_n2: their units are those of 1/2 rho C A, kg/m), mu_n = rho pi C_m a^2 2l,
        lambda_1 = rho pi C_m (a^2 - b^2)^2 l^3 / 12, lambda_2 = rho pi C_f (a + b) l^3 / 6,
        lambda_3 = rho pi C_f (a + b) l^4 / 8.

        The lambda formulas are the NOTES' as written; their units do not work out
        (lambda_1 comes out in kg m^4, lambda_2 in kg m): treat them as rough orders of
        magnitude, or pass measured coefficients to :class:`Water` directly.
        """
        units = {"rho": "kg/m^3", "C_f": "-", "C_d": "-", "C_m": "-", "a": "m", "b": "m",
                 "half_length": "m"}  # fmt: skip
        given = zip([rho, C_f, C_d, C_m, a, b, half_length], units.items(), strict=True)
        checked = [check_scalar(v, name, unit) for v, (name, unit) in given]
        rho, C_f, C_d, C_m, a, b, l = checked  # noqa: E741 - l: the paper's symbol
        return cls(
            c_t2=0.5 * rho * math.pi * C_f * (a + b) / 2.0 * 2.0 * l,
            c_n2=0.5 * rho * C_d * 2.0 * a * 2.0 * l,
            mu_n=rho * math.pi * C_m * a * a * 2.0 * l,
            lambda_1=rho * math.pi * C_m * (a * a - b * b) ** 2 * l**3 / 12.0,
            lambda_2=rho * math.pi * C_f * (a + b) * l**3 / 6.0,
            lambda_3=rho * math.pi * C_f * (a + b) * l**4 / 8.0,
            current=current,
        )
