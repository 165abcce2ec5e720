"""The contact rows of the links' CM kinematics in one compiled pass (the flow LCP's hot path).

For x = [q_1..q_{N-1}, theta_N, p_x, p_y] and the WORLD CM velocities cdot_i = J_i(x) xdot
(complex, c = x + i y), this computes what (37), (39) and (49) need:

* C (N, N+2): row i = Im(conj(e_i) J_i), the CM velocity along link i's local +y axis (37);
* C_t (N, N+2): row i = Re(conj(e_i) J_i), along its local +x axis (the v_t of (49));
* the drift (dC/dt) xdot (N,) [m/s^2] = Im(conj(e_i) c_i'') - theta_i' Re(conj(e_i) c_i')
  with c_i'' at xddot = 0 (as :func:`snake_pin.contact.model.normal_drift`);
* v_t (N,) [m/s], the tangential CM velocities.

J is built from the same recurrence as :func:`snake_pin.kernels.link_kinematics` (the CM of
link k+1 is that of link k plus e_k a_k - e_{k+1} b_k, the mass-weighted mean removed so
that p is the robot's CM): d cdot_i / d theta_m' accumulates i e_k a_k (m = k) and
-i e_{k+1} b_k (m = k + 1) over the joints k < i, and theta_m' = sum_{j >= m} xdot_j
(j < N) gives the columns of J as running sums. It replaces Pinocchio's LOCAL CM
Jacobians times T^-1(x) (the same numbers to rounding; tests/test_contact_model.py checks
C against the closed form (37) and the drift against finite differences) at about a
tenth of their cost.
"""

from __future__ import annotations

import numpy as np

from ..compile import compiled
from ..kernels import link_kinematics

__all__ = ["contact_kinematics"]


@compiled
def contact_kinematics(x, xdot, geo):
    """(C, C_t, drift, v_t) at (x, xdot): see the module docstring (WORLD, link frames)."""
    n = geo.n_links
    _, rate, E, _, cdot, cdd = link_kinematics(x, xdot, geo)
    G = np.zeros((n, n), dtype=np.complex128)  # d cdot_i / d theta_m'
    mean = np.zeros(n, dtype=np.complex128)
    for k in range(n - 1):
        ea = 1j * E[k] * geo.joint_in_link[k]
        eb = 1j * E[k + 1] * geo.joint_in_next[k]
        for m in range(n):
            G[k + 1, m] = G[k, m]
        G[k + 1, k] += ea
        G[k + 1, k + 1] -= eb
        mu = geo.mass_above[k]
        mean[k] += mu * ea
        mean[k + 1] -= mu * eb
    C = np.empty((n, n + 2))
    Ct = np.empty((n, n + 2))
    drift = np.empty(n)
    v_t = np.empty(n)
    for i in range(n):
        ec = E[i].conjugate()
        run = 0j
        for j in range(n):
            run += G[i, j] - mean[j]
            v = run * ec
            C[i, j] = v.imag
            Ct[i, j] = v.real
        C[i, n] = (ec).imag
        Ct[i, n] = (ec).real
        C[i, n + 1] = (1j * ec).imag
        Ct[i, n + 1] = (1j * ec).real
        local = cdot[i] * ec
        v_t[i] = local.real
        drift[i] = (cdd[i] * ec).imag - rate[i] * local.real
    return C, Ct, drift, v_t
