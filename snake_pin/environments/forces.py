"""The force laws of the environments, compiled: one kernel for every kind of component.

An environment (:mod:`snake_pin.environments`) becomes a table of components; each row is
one force law with per-link and global parameters. :func:`environment_forces` evaluates
them all at the link CMs; :mod:`snake_pin.kernels` applies them through the planar CM
Jacobians and adds the added-mass terms to the mass matrix.
"""

from __future__ import annotations

import math

import numpy as np

from ..compile import compiled

__all__ = [
    "ADDED_MASS",
    "COULOMB",
    "ISOTROPIC_COULOMB",
    "N_GLOBAL_PARAMS",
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
#: Global parameters of one component: [current_x, current_y (WORLD, m/s), eps (m/s), kind].
N_GLOBAL_PARAMS = 4


@compiled
def environment_forces(rate, E, cdot, cdd, link_params, global_params):
    """The forces of the environment on each link, from its components.

    Each component c is one force law: its kind is ``global_params[c, 3]``, its per-link
    parameters ``link_params[c]`` (N, N_LINK_PARAMS) and its current and eps
    ``global_params[c, :3]`` ((V_x, V_y) [m/s] WORLD, eps [m/s]). With v_r = cdot_i - V_c
    and (v_t, v_n) its components along the link and its normal:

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
    for comp in range(link_params.shape[0]):
        kind = int(global_params[comp, 3])
        lp = link_params[comp]
        current = complex(global_params[comp, 0], global_params[comp, 1])
        eps = global_params[comp, 2]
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
