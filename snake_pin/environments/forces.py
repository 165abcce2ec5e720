"""The force laws of the environments, compiled: one kernel for every kind of component.

An environment (:mod:`snake_pin.environments`) becomes a table of components; each row is
one force law with per-link and global parameters. :func:`environment_forces` evaluates
them all at the link CMs; :mod:`snake_pin.kernels` applies them through the planar CM
Jacobians and adds the added-mass terms to the mass matrix.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..compile import compiled

__all__ = [
    "ADDED_MASS",
    "COULOMB",
    "EnvironmentTables",
    "ISOTROPIC_COULOMB",
    "N_LINK_PARAMS",
    "QUADRATIC_DRAG",
    "VISCOUS",
    "environment_forces",
]

# Kinds of force-law components (rows of an environment table, see snake_pin.environments).
#: Linear anisotropic drag -[c_t v_t, c_n v_n] (link frame), relative to the current.
VISCOUS = 0
#: Smooth Coulomb friction -[F_t tanh(v_t / eps), F_n tanh(v_n / eps)] (link frame).
COULOMB = 1
#: Quadratic drag -[c_t2 |v_t| v_t, c_n2 |v_n| v_n] relative to the current.
QUADRATIC_DRAG = 2
#: Added mass mu_n along the link normal and the fluid torques lambda_1..3.
ADDED_MASS = 3
#: Isotropic Coulomb friction -F v / sqrt(|v|^2 + eps^2) and its rotational torque
#: -T w / sqrt(w^2 + w_eps^2) (Liljebaeck 2010, (10)-(15)); per-link columns [F, T, w_eps].
ISOTROPIC_COULOMB = 4

#: Per-link parameters of one component: [c_t | F_t, c_n | F_n, mu_n, lambda_1,
#: lambda_2, lambda_3] (the first two columns by kind; see snake_pin.environments).
N_LINK_PARAMS = 6


class EnvironmentTables(NamedTuple):
    """The typed record :func:`environment_forces` reads: one row per component (force law).

    Attributes:
        kind: (C,) int: the law of each component (VISCOUS, COULOMB, ...).
        link_params: (C, N, N_LINK_PARAMS) per-link parameters of each component.
        current: (C,) complex: the current V_c = V_x + i V_y [m/s], WORLD.
        eps: (C,) smoothing velocity [m/s] (COULOMB).
    """

    kind: np.ndarray
    link_params: np.ndarray
    current: np.ndarray
    eps: np.ndarray

    @staticmethod
    def empty(n_links: int) -> EnvironmentTables:
        """No forces at all (a snake in vacuum)."""
        return EnvironmentTables(
            np.zeros(0, dtype=np.int64),
            np.zeros((0, n_links, N_LINK_PARAMS)),
            np.zeros(0, dtype=np.complex128),
            np.zeros(0),
        )

    @staticmethod
    def component(
        kind: int, n_links: int, current: Sequence[float] = (0.0, 0.0), eps: float = 0.0
    ) -> EnvironmentTables:
        """One component of law ``kind``, its per-link parameters zero (fill ``link_params[0]``)."""
        return EnvironmentTables(
            np.array([kind], dtype=np.int64),
            np.zeros((1, n_links, N_LINK_PARAMS)),
            np.array([complex(float(current[0]), float(current[1]))]),
            np.array([float(eps)]),
        )

    @staticmethod
    def concatenate(parts: Sequence[EnvironmentTables]) -> EnvironmentTables:
        """The components of several tables together."""
        return EnvironmentTables(*(np.concatenate(column) for column in zip(*parts, strict=True)))


@compiled
def environment_forces(rate, E, cdot, cdd, tables):
    """The forces of the environment on each link, from its components.

    ``tables`` is the :class:`EnvironmentTables` record: component c is one force law, of
    kind ``tables.kind[c]``, per-link parameters ``tables.link_params[c]`` (N,
    N_LINK_PARAMS), current ``tables.current[c]`` [m/s] WORLD and ``tables.eps[c]`` [m/s].
    With v_r = cdot_i - V_c and (v_t, v_n) its components along the link and its normal:

    * VISCOUS: f = -[c_t v_t, c_n v_n] (link frame);
    * COULOMB: f = -[F_t tanh(v_t / eps), F_n tanh(v_n / eps)], F = m_i g mu;
    * QUADRATIC_DRAG: f = -[c_t2 |v_t| v_t, c_n2 |v_n| v_n];
    * ISOTROPIC_COULOMB: f = -F v_r / sqrt(|v_r|^2 + eps^2) with F = mu m_i g (columns
      [F, T, w_eps]), and the torque -T theta_i' / sqrt(theta_i'^2 + w_eps^2), T = mu m_i g
      l_i / 2, w_eps = eps / l_i [rad/s];
    * ADDED_MASS: F_A = -mu_n n_i (d/dt v_n), d/dt v_n = n_i . a_i - theta_i' t_i . v_r:
      its acceleration part -mu_n n_i (n_i . J_i xddot) is returned as ``added_mass`` (it
      goes into the mass matrix), the rest as a force; and the fluid torque
      -lambda_1 theta_i'' - lambda_2 theta_i' - lambda_3 theta_i' |theta_i'|, whose
      lambda_1 part is returned as ``added_inertia``.

    Returns:
        F (N,) complex WORLD forces at the CMs [N], torque (N,) [N m], added_mass (N,) [kg]
        and added_inertia (N,) [kg m^2].
    """
    n = E.shape[0]
    F = np.zeros(n, dtype=np.complex128)
    torque = np.zeros(n)
    added_mass = np.zeros(n)
    added_inertia = np.zeros(n)
    for comp in range(tables.kind.shape[0]):
        kind = tables.kind[comp]
        lp = tables.link_params[comp]
        current = tables.current[comp]
        eps = tables.eps[comp]
        for i in range(n):
            vr = (cdot[i] - current) * E[i].conjugate()  # v_t + i v_n, link frame
            vt, vn = vr.real, vr.imag
            if kind == VISCOUS:
                ft = -lp[i, 0] * vt
                fn = -lp[i, 1] * vn
            elif kind == COULOMB:
                ft = -lp[i, 0] * math.tanh(vt / eps)
                fn = -lp[i, 1] * math.tanh(vn / eps)
            elif kind == ISOTROPIC_COULOMB:
                speed = math.sqrt(vt * vt + vn * vn + eps * eps)
                ft = -lp[i, 0] * vt / speed
                fn = -lp[i, 0] * vn / speed
                w = rate[i]
                torque[i] -= lp[i, 1] * w / math.sqrt(w * w + lp[i, 2] * lp[i, 2])
            elif kind == QUADRATIC_DRAG:
                ft = -lp[i, 0] * abs(vt) * vt
                fn = -lp[i, 1] * abs(vn) * vn
            else:  # ADDED_MASS
                mu_n = lp[i, 2]
                # -mu_n (n . J_dot xdot - theta' t . v_r) along n; n . a = n . (J xddot) + that
                n_dot_cdd0 = (cdd[i] * E[i].conjugate()).imag
                ft = 0.0
                fn = -mu_n * (n_dot_cdd0 - rate[i] * vt)
                added_mass[i] += mu_n
                added_inertia[i] += lp[i, 3]
                torque[i] -= lp[i, 4] * rate[i] + lp[i, 5] * rate[i] * abs(rate[i])
            F[i] += complex(ft, fn) * E[i]
    return F, torque, added_mass, added_inertia
