"""Compiled arithmetic between the Pinocchio calls: one code path for every N.

Everything here is a numba ``njit(cache=True)`` function on plain arrays; Pinocchio
supplies the mass matrix (CRBA) and the nonlinear effects, and these kernels do the
rest of the work of one dynamics evaluation:

1. :func:`root_configuration`: Pinocchio's q of the paper's x, with the root at the
   world origin (the dynamics are invariant under translations of the plane);
2. :func:`root_velocity`: Pinocchio's v of xdot, from the momentum rows of M;
3. :func:`link_kinematics`: the link angles, their rates and the link CM velocities
   (WORLD), in closed form;
4. :func:`environment_forces`: the forces of the environment on each link (see
   :mod:`snake_pin.environments`), applied at the CM through the planar Jacobians;
5. :func:`dynamics_terms`: the equations of motion in the paper's coordinates,
   ``M_x xddot + h_x = [tau; 0]``, and their partial linearisation (14)-(18);
6. :func:`forward_from_terms`: xddot under joint torques.

numba's on-disk cache of a kernel is keyed on the time stamp of the file that defines it
only, not on the files of the kernels it calls: the kernels here inline
:func:`environment_forces`, so a change of a force law in
:mod:`snake_pin.environments.forces` must come with a change of this file (e.g. this
list of the kinds: VISCOUS, COULOMB, QUADRATIC_DRAG, ADDED_MASS, ISOTROPIC_COULOMB), or
the cached kernels keep the old law.

Conventions (see :mod:`snake_pin.state`): x = [q_1..q_{N-1}, theta_N, p_x, p_y] with p
the mass-weighted CM; link i = 0..N-1 tail to head; joint k = 0..N-2 joins links k and
k + 1. Planar vectors are complex numbers a + ib (WORLD frame unless said otherwise).

Planar kinematics (no loop over pairs of links): with E_i = exp(i theta_i) and a_k, b_k
the position of joint k in the CM frame of link k and of link k + 1,
D_k = c_{k+1} - c_k = E_k a_k - E_{k+1} b_k and, since p is the CM,

    c_i = p + sum_k W[i, k] D_k,   W[i, k] = [k < i] - mu_k,   mu_k = sum_{l > k} m_l / m.

A WORLD force F_i at the CM of link i does the virtual work Re(conj(G_k) dD_k) summed
over k, G_k = sum_{i > k} F_i - mu_k sum_i F_i: that is ``sum_i J_i^T F_i`` with J_i the
CM Jacobian of link i, in O(N). ``tests/test_kernels.py`` checks every kernel against
Pinocchio's per-frame computation (``getFrameJacobian`` in LOCAL) and against the
independent closed-form model of ``tests/reference``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .compile import compiled
from .environments.forces import environment_forces

__all__ = [
    "pack_geometry",
    "dynamics_terms",
    "forward_from_terms",
    "generalized_force",
    "link_kinematics",
    "root_configuration",
    "root_velocity",
    "solve_spd",
    "stack_derivative",
    "terms_size",
    "unpack_terms",
]

# Rows of the packed geometry array (see :func:`pack_geometry`); columns are joints k
# (N-1 used), links i (N used) or Pinocchio's q entries (nq used).
ROW_SIGN = 0  # d_k: q_k = offset_k + d_k (Pinocchio angle of joint k)
ROW_OFFSET = 1  # c_k [rad]
ROW_HEAD_PATH = 2  # a_k: theta_N = phi_root + head_offset + sum_k a_k q_pin_k
ROW_Q_INDEX = 3  # index of joint k's angle in Pinocchio's q
ROW_Q_PAIR = 4  # 1 where joint k is stored as (cos, sin) (continuous joint)
ROW_W_INDEX = 5  # index of joint k in w = v[2:] (w[0] is the root's rate)
ROW_A_RE, ROW_A_IM = 6, 7  # joint k in the CM frame of link k [m]
ROW_B_RE, ROW_B_IM = 8, 9  # joint k in the CM frame of link k + 1 [m]
ROW_MU = 10  # mu_k = sum_{l > k} m_l / m
ROW_MASS = 11  # link masses [kg]
ROW_Q_TEMPLATE = 12  # Pinocchio's neutral q with the root at the origin (nq)
ROW_SCALARS = 13  # [head_offset gamma_N (rad), total mass m (kg), N, nq]
_N_ROWS = 14


def pack_geometry(sign: ArrayLike, offset: ArrayLike, head_path: ArrayLike, head_offset: float,
                  q_index: ArrayLike, q_pair: ArrayLike, w_index: ArrayLike,
                  q_template: np.ndarray, a: np.ndarray, b: np.ndarray,
                  masses: ArrayLike) -> np.ndarray:  # fmt: skip
    """The constants of one snake in one array (what every kernel takes as ``geo``).

    Args:
        sign, offset, head_path: d_k, c_k [rad], a_k per joint (see the ROW_* names).
        head_offset: gamma_N [rad].
        q_index, q_pair, w_index: Where joint k lives in Pinocchio's q and v[2:].
        q_template: Pinocchio's neutral q with the root at the origin (nq,).
        a, b: (N-1,) complex: joint k in the CM frames of links k and k + 1 [m].
        masses: (N,) link masses [kg].
    """
    mass = np.asarray(masses, dtype=float)
    n = mass.size
    nq = len(q_template)
    geo = np.zeros((_N_ROWS, max(n, nq, 4)))
    total = float(mass.sum())
    rows = {ROW_SIGN: sign, ROW_OFFSET: offset, ROW_HEAD_PATH: head_path, ROW_Q_INDEX: q_index,
            ROW_Q_PAIR: q_pair, ROW_W_INDEX: w_index, ROW_A_RE: np.real(a), ROW_A_IM: np.imag(a),
            ROW_B_RE: np.real(b), ROW_B_IM: np.imag(b),
            ROW_MU: (total - np.cumsum(mass)[:-1]) / total, ROW_MASS: mass,
            ROW_Q_TEMPLATE: q_template}  # fmt: skip
    for row, given in rows.items():
        values = np.asarray(given, dtype=float)
        geo[row, : values.size] = values
    geo[ROW_SCALARS, :4] = (head_offset, total, n, nq)
    return geo


@compiled
def _all_finite(v):
    for value in v:
        if not math.isfinite(value):
            return False
    return True


@compiled
def stack_derivative(xdot, xddot, z_dot):
    """dy = [xdot, xddot, z_dot] of the integrated state y = [x, xdot, z], and whether it is
    all finite (one pass; what simulate's right-hand side returns)."""
    n, m = xdot.shape[0], z_dot.shape[0]
    dy = np.empty(2 * n + m)
    dy[:n] = xdot
    dy[n : 2 * n] = xddot
    dy[2 * n :] = z_dot
    return dy, _all_finite(dy)


@compiled
def root_configuration(x, xdot, geo, q):
    """Write Pinocchio's q (nq,) of x, with the root frame at the world origin, into ``q``;
    return cos and sin of the root angle phi, and whether x and xdot are all finite."""
    nj = int(geo[ROW_SCALARS, 2]) - 1
    nq = int(geo[ROW_SCALARS, 3])
    q[:] = geo[ROW_Q_TEMPLATE, :nq]
    phi = x[nj] - geo[ROW_SCALARS, 0]
    for k in range(nj):
        qa = geo[ROW_SIGN, k] * (x[k] - geo[ROW_OFFSET, k])
        phi -= geo[ROW_HEAD_PATH, k] * qa
        j = int(geo[ROW_Q_INDEX, k])
        if geo[ROW_Q_PAIR, k] != 0.0:
            q[j] = math.cos(qa)
            q[j + 1] = math.sin(qa)
        else:
            q[j] = qa
    c, s = math.cos(phi), math.sin(phi)
    q[2] = c
    q[3] = s
    return c, s, _all_finite(x) and _all_finite(xdot)


@compiled
def root_velocity(xdot, M, c, s, geo, v):
    """Write Pinocchio's v (nv,) of xdot into ``v``.

    v[2:] = w = G xdot[:N] and v[:2] = R^T pdot - B w / m (root LOCAL frame).

    w is the root's rate and Pinocchio's joint rates; the first two rows of M v are the
    linear momentum in the root frame, m R^T pdot, with M[:2, :2] = m I and B = M[:2, 2:].
    (c, s) = (cos, sin) of the root angle. v[:2] is in the root's LOCAL frame.
    """
    n = int(geo[ROW_SCALARS, 2])
    nj = n - 1
    omega = xdot[nj]
    for k in range(nj):
        r = geo[ROW_SIGN, k] * xdot[k]
        v[2 + int(geo[ROW_W_INDEX, k])] = r
        omega -= geo[ROW_HEAD_PATH, k] * r
    v[2] = omega
    bx = 0.0
    by = 0.0
    for j in range(n):
        bx += M[0, 2 + j] * v[2 + j]
        by += M[1, 2 + j] * v[2 + j]
    m = geo[ROW_SCALARS, 1]
    px, py = xdot[n], xdot[n + 1]
    v[0] = c * px + s * py - bx / m
    v[1] = c * py - s * px - by / m


@compiled
def _a(geo, k):
    return complex(geo[ROW_A_RE, k], geo[ROW_A_IM, k])


@compiled
def _b(geo, k):
    return complex(geo[ROW_B_RE, k], geo[ROW_B_IM, k])


@compiled
def link_kinematics(x, xdot, geo):
    """Link angles, rates, CM positions, velocities and velocity-product accelerations.

    Returns:
        theta (N,) [rad], theta_dot (N,) [rad/s], E = exp(i theta) (N,) complex,
        c (N,) complex CM positions [m] and cdot (N,) complex CM velocities [m/s],
        both WORLD, and the CM accelerations at zero generalised acceleration
        c_ddot0 (N,) complex [m/s^2] (the J_dot xdot terms), WORLD.
    """
    n = int(geo[ROW_SCALARS, 2])
    nj = n - 1
    theta = np.empty(n)
    rate = np.empty(n)
    theta[nj] = x[nj]
    rate[nj] = xdot[nj]
    for i in range(nj - 1, -1, -1):
        theta[i] = theta[i + 1] + x[i]
        rate[i] = rate[i + 1] + xdot[i]
    E = np.empty(n, dtype=np.complex128)
    for i in range(n):
        E[i] = complex(math.cos(theta[i]), math.sin(theta[i]))
    c = np.empty(n, dtype=np.complex128)
    cdot = np.empty(n, dtype=np.complex128)
    cdd = np.empty(n, dtype=np.complex128)
    c[0] = 0.0
    cdot[0] = 0.0
    cdd[0] = 0.0
    mean = 0j
    mean_d = 0j
    mean_dd = 0j
    for k in range(nj):
        ea = E[k] * _a(geo, k)
        eb = E[k + 1] * _b(geo, k)
        D = ea - eb
        Dd = 1j * (rate[k] * ea - rate[k + 1] * eb)
        Ddd = -(rate[k] ** 2) * ea + rate[k + 1] ** 2 * eb
        c[k + 1] = c[k] + D
        cdot[k + 1] = cdot[k] + Dd
        cdd[k + 1] = cdd[k] + Ddd
        mu = geo[ROW_MU, k]
        mean += mu * D
        mean_d += mu * Dd
        mean_dd += mu * Ddd
    p = complex(x[n], x[n + 1])
    pd = complex(xdot[n], xdot[n + 1])
    for i in range(n):
        c[i] += p - mean
        cdot[i] += pd - mean_d
        cdd[i] -= mean_dd
    return theta, rate, E, c, cdot, cdd


@compiled
def _generalized(F, torque, E, geo):
    """sum_i J_i^T F_i + J_theta^T torque on x (N+2,): O(N) (see the module docstring)."""
    n = E.shape[0]
    nj = n - 1
    total = 0j
    for i in range(n):
        total += F[i]
    Q = torque.copy()  # on the link angles theta
    S = 0j  # sum_{i > k} F_i
    for k in range(nj - 1, -1, -1):
        S += F[k + 1]
        G = (S - geo[ROW_MU, k] * total).conjugate()
        Q[k] += (G * 1j * E[k] * _a(geo, k)).real
        Q[k + 1] -= (G * 1j * E[k + 1] * _b(geo, k)).real
    # theta = U x[:N]: the force on x[:N] is U^T Q (prefix sums; theta_N in every row)
    out = np.empty(n + 2)
    acc = 0.0
    for j in range(nj):
        acc += Q[j]
        out[j] = acc
    out[nj] = acc + Q[nj]
    out[n] = total.real
    out[n + 1] = total.imag
    return out


@compiled
def generalized_force(x, xdot, geo, link_params, global_params):
    """The environment's generalised force on x (N+2,), velocity-dependent part only
    [N m, N]; with added mass, the part that multiplies xddot is in :func:`dynamics_terms`."""
    theta, rate, E, c, cdot, cdd = link_kinematics(x, xdot, geo)
    F, torque, am, ai = environment_forces(rate, E, cdot, cdd, link_params, global_params)
    return _generalized(F, torque, E, geo)


@compiled
def _added_mass_matrix(E, added_mass, added_inertia, geo):
    """sum_i mu_n,i J_n,i^T J_n,i + U^T diag(lambda_1) U on x, (N+2, N+2)."""
    n = E.shape[0]
    nj = n - 1
    R = np.zeros((n, n + 2))  # row i: n_i^T J_i on x
    for i in range(n):
        if added_mass[i] == 0.0:
            continue
        nrm_c = (1j * E[i]).conjugate()
        # d c_i / d theta_j = W[i, j] i E_j a_j - W[i, j-1] i E_j b_{j-1}
        row_theta = np.zeros(n)
        for k in range(nj):
            w = (1.0 if k < i else 0.0) - geo[ROW_MU, k]
            row_theta[k] += (nrm_c * (w * 1j * E[k] * _a(geo, k))).real
            row_theta[k + 1] -= (nrm_c * (w * 1j * E[k + 1] * _b(geo, k))).real
        acc = 0.0
        for j in range(nj):
            acc += row_theta[j]
            R[i, j] = acc
        R[i, nj] = acc + row_theta[nj]
        R[i, n] = nrm_c.real  # n_i . (d c_i / d p) = n_i
        R[i, n + 1] = -nrm_c.imag
    A = R.T @ (R * added_mass.reshape(n, 1))
    for i in range(n):  # U^T diag(lambda_1) U: theta_i = x_nj + sum_{i <= j < nj} x_j
        lam = added_inertia[i]
        if lam == 0.0:
            continue
        for j in range(i, n):
            jj = j if j < nj else nj
            for k in range(i, n):
                kk = k if k < nj else nj
                A[jj, kk] += lam
    return A


def terms_size(n_links: int) -> int:
    """Length of the flat terms buffer of a snake of N links (see :func:`unpack_terms`)."""
    n, nj = n_links + 2, n_links - 1
    return n * n + n + nj * nj + nj + 3 * nj + 3


@compiled
def unpack_terms(buf, n_links):
    """Views (Mx, hx, alpha, zeta, coupling, f) into a flat terms buffer.

    Layout, all C-ordered: Mx (N+2, N+2), hx (N+2,), alpha (N-1, N-1), zeta (N-1,),
    coupling (3, N-1), f (3,).
    """
    n, nj = n_links + 2, n_links - 1
    i = 0
    Mx = buf[i : i + n * n].reshape((n, n))
    i += n * n
    hx = buf[i : i + n]
    i += n
    alpha = buf[i : i + nj * nj].reshape((nj, nj))
    i += nj * nj
    zeta = buf[i : i + nj]
    i += nj
    coupling = buf[i : i + 3 * nj].reshape((3, nj))
    i += 3 * nj
    f = buf[i : i + 3]
    return Mx, hx, alpha, zeta, coupling, f


@compiled
def dynamics_terms(M, nle, x, xdot, geo, link_params, global_params, buf):
    """The equations of motion in the paper's coordinates and their partial linearisation.

    From Pinocchio's M and nonlinear effects at the root-at-origin configuration and
    v = :func:`root_velocity`:

    * the angular block relative to the CM, K = A - B^T B / m, y = nle_w - B^T nle_l / m
      (v = [v_l, w], M = [[m I, B], [B^T, A]]), mapped to x[:N] through w = G xdot[:N];
      the p block is m I and decouples (p is the CM), with no Coriolis term;
    * minus the environment's generalised force, plus its added-mass matrix;
    * the Schur complement on x = [q_a, q_u], q_u = (theta_N, p_x, p_y) (14)-(18).

    Writes into ``buf`` (see :func:`unpack_terms`):
        Mx (N+2, N+2), hx (N+2,) with Mx xddot + hx = [tau; 0]; alpha (N-1, N-1),
        zeta (N-1,), coupling (3, N-1) = -m22^-1 m21 (row 0 is beta) and f (3,).
    """
    n = int(geo[ROW_SCALARS, 2])
    nj = n - 1
    m = geo[ROW_SCALARS, 1]
    # K and y in the order of w = v[2:]
    K = np.empty((n, n))
    y = np.empty(n)
    for r in range(n):
        br0 = M[0, 2 + r] / m
        br1 = M[1, 2 + r] / m
        y[r] = nle[2 + r] - br0 * nle[0] - br1 * nle[1]
        for s in range(n):
            K[r, s] = M[2 + r, 2 + s] - br0 * M[0, 2 + s] - br1 * M[1, 2 + s]
    # K G (columns: paper x[:N]), then G^T (K G) and G^T y
    KG = np.empty((n, n))
    for r in range(n):
        for k in range(nj):
            wk = int(geo[ROW_W_INDEX, k])
            KG[r, k] = geo[ROW_SIGN, k] * (K[r, wk] - geo[ROW_HEAD_PATH, k] * K[r, 0])
        KG[r, nj] = K[r, 0]
    Mx, hx, alpha, zeta, coupling, f = unpack_terms(buf, n)
    Mx[:, :] = 0.0
    hx[:] = 0.0
    for k in range(nj):
        wk = int(geo[ROW_W_INDEX, k])
        dk = geo[ROW_SIGN, k]
        hk = geo[ROW_HEAD_PATH, k]
        for s in range(n):
            Mx[k, s] = dk * (KG[wk, s] - hk * KG[0, s])
        hx[k] = dk * (y[wk] - hk * y[0])
    for s in range(n):
        Mx[nj, s] = KG[0, s]
    hx[nj] = y[0]
    Mx[n, n] = m
    Mx[n + 1, n + 1] = m
    # the environment
    theta, rate, E, c, cdot, cdd = link_kinematics(x, xdot, geo)
    F, torque, am, ai = environment_forces(rate, E, cdot, cdd, link_params, global_params)
    hx -= _generalized(F, torque, E, geo)
    if np.any(am != 0.0) or np.any(ai != 0.0):
        Mx += _added_mass_matrix(E, am, ai, geo)
    # partial linearisation: Schur complement on the unactuated (theta_N, p)
    inv22 = _inverse3(Mx[nj:, nj:])
    coupling[:, :] = 0.0
    f[:] = 0.0
    for r in range(3):
        for s in range(3):
            w = inv22[r, s]
            f[r] -= w * hx[nj + s]
            for k in range(nj):
                coupling[r, k] -= w * Mx[nj + s, k]
    for k in range(nj):
        z = hx[k]
        for r in range(3):
            z += Mx[k, nj + r] * f[r]
        zeta[k] = z
        for j in range(nj):
            a = Mx[k, j]
            for r in range(3):
                a += Mx[k, nj + r] * coupling[r, j]
            alpha[k, j] = a


@compiled
def _inverse3(A):
    """The inverse of a 3x3 matrix (the unactuated block, symmetric positive definite)."""
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co0 + b * co1 + c * co2
    out = np.empty((3, 3))
    out[0, 0], out[1, 0], out[2, 0] = co0 / det, co1 / det, co2 / det
    out[0, 1] = (c * h - b * i) / det
    out[1, 1] = (a * i - c * g) / det
    out[2, 1] = (b * g - a * h) / det
    out[0, 2] = (b * f - c * e) / det
    out[1, 2] = (c * d - a * f) / det
    out[2, 2] = (a * e - b * d) / det
    return out


@compiled
def solve_spd(A, b):
    """x with A x = b for a symmetric positive definite A (Cholesky, A = L L^T), or nan."""
    n = b.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not (d > 0.0):
            return np.full(n, np.nan)
        ljj = math.sqrt(d)
        L[j, j] = ljj
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / ljj
    y = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x


@compiled
def forward_from_terms(buf, tau):
    """xddot (N+2,) under joint torques tau (N-1,) [N m] from the terms in ``buf``:
    alpha qddot = tau - zeta and (theta_N, p)'' = f + coupling qddot, (14)-(18) read
    backwards (alpha is the Schur complement of a positive definite mass matrix, so it is
    positive definite). All nan if a torque is not finite."""
    nj = tau.shape[0]
    Mx, hx, alpha, zeta, coupling, f = unpack_terms(buf, nj + 1)
    out = np.empty(nj + 3)
    if not _all_finite(tau):
        out[:] = np.nan
        return out
    qdd = solve_spd(alpha, tau - zeta)
    out[:nj] = qdd
    for r in range(3):
        acc = f[r]
        for k in range(nj):
            acc += coupling[r, k] * qdd[k]
        out[nj + r] = acc
    return out
