"""Compiled arithmetic between the Pinocchio calls: one code path for every N.

Everything here is a numba ``njit(cache=True)`` function on typed records: the snake's
constants in a :class:`Geometry` (built here, :func:`make_geometry`), its environment's
:class:`~snake_pin.environments.EnvironmentTables` (built next to the force laws) and the
:class:`~snake_pin.linearization.DynamicsTerms` it writes. Pinocchio supplies the mass
matrix (CRBA) and the nonlinear effects, and these kernels do the rest of the work of one
dynamics evaluation (:mod:`snake_pin.workspace` carries the records into them in one
argument; :mod:`snake_pin.closed_loop` fuses them with a controller's law):

1. :func:`root_configuration`: Pinocchio's q of the paper's x, with the root at the
   world origin (the dynamics are invariant under translations of the plane);
2. :func:`root_velocity`: Pinocchio's v of xdot, in closed form (before any Pinocchio
   call: the root origin's velocity from the planar kinematics below);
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
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .compile import compiled
from .environments.forces import environment_forces
from .linalg import all_finite as _all_finite
from .linalg import inverse3, solve_spd

__all__ = [
    "Geometry",
    "dynamics_terms",
    "forward_from_terms",
    "generalized_force",
    "link_kinematics",
    "make_geometry",
    "root_configuration",
    "root_velocity",
    "solve_spd",
    "stack_derivative",
]


class Geometry(NamedTuple):
    """The constants of one snake, as every kernel reads them (built by :func:`make_geometry`
    from :func:`snake_pin.state.kernel_geometry`, once per Snake).

    Joint k = 0..N-2 joins links k and k + 1; link i = 0..N-1, tail to head.

    Attributes:
        n_links: N.
        n_q: The size of Pinocchio's q.
        head_offset: gamma_N [rad]: theta_N = phi_root + gamma_N + sum_k head_path_k q_pin_k.
        total_mass: m [kg].
        root_link: The link the planar root joint carries (the URDF root).
        root_origin: The root joint's origin in the CM frame of ``root_link`` [m] (complex
            x + iy).
        joint_sign: d_k (N-1,): Pinocchio's angle of joint k is q_pin_k = d_k (x_k - c_k).
        joint_offset: c_k (N-1,) [rad].
        head_path: a_k (N-1,) (see head_offset).
        q_index: (N-1,) int: where joint k's angle is in Pinocchio's q.
        q_pair: (N-1,) bool: joint k is stored as (cos, sin) in q (a continuous joint).
        w_index: (N-1,) int: joint k's rate in w = v[2:] (w[0] is the root's rate).
        joint_in_link: (N-1,) complex: joint k in the CM frame of link k [m].
        joint_in_next: (N-1,) complex: joint k in the CM frame of link k + 1 [m].
        mass_above: mu_k (N-1,) = sum_{l > k} m_l / m [-].
        link_mass: (N,) link masses [kg].
        q_template: (nq,) Pinocchio's neutral q with the root at the origin.
    """

    n_links: int
    n_q: int
    head_offset: float
    total_mass: float
    root_link: int
    root_origin: complex
    joint_sign: np.ndarray
    joint_offset: np.ndarray
    head_path: np.ndarray
    q_index: np.ndarray
    q_pair: np.ndarray
    w_index: np.ndarray
    joint_in_link: np.ndarray
    joint_in_next: np.ndarray
    mass_above: np.ndarray
    link_mass: np.ndarray
    q_template: np.ndarray


def make_geometry(sign: ArrayLike, offset: ArrayLike, head_path: ArrayLike, head_offset: float,
                  q_index: ArrayLike, q_pair: ArrayLike, w_index: ArrayLike,
                  q_template: np.ndarray, a: np.ndarray, b: np.ndarray, masses: ArrayLike,
                  root_link: int, root_origin: complex) -> Geometry:  # fmt: skip
    """The :class:`Geometry` record of one snake (arrays copied, contiguous, read-only).

    Args:
        sign, offset, head_path: d_k, c_k [rad], a_k per joint (see :class:`Geometry`).
        head_offset: gamma_N [rad].
        q_index, q_pair, w_index: Where joint k lives in Pinocchio's q and v[2:].
        q_template: Pinocchio's neutral q with the root at the origin (nq,).
        a, b: (N-1,) complex: joint k in the CM frames of links k and k + 1 [m].
        masses: (N,) link masses [kg].
        root_link, root_origin: The root joint's link and its origin there [m].
    """

    def frozen(values, dtype) -> np.ndarray:
        arr = np.array(values, dtype=dtype).reshape(-1)
        arr.setflags(write=False)
        return arr

    mass = frozen(masses, np.float64)
    total = float(mass.sum())
    return Geometry(
        n_links=int(mass.size),
        n_q=len(q_template),
        head_offset=float(head_offset),
        total_mass=total,
        root_link=int(root_link),
        root_origin=complex(root_origin),
        joint_sign=frozen(sign, np.float64),
        joint_offset=frozen(offset, np.float64),
        head_path=frozen(head_path, np.float64),
        q_index=frozen(q_index, np.int64),
        q_pair=frozen(q_pair, np.bool_),
        w_index=frozen(w_index, np.int64),
        joint_in_link=frozen(a, np.complex128),
        joint_in_next=frozen(b, np.complex128),
        mass_above=frozen((total - np.cumsum(mass)[:-1]) / total, np.float64),
        link_mass=mass,
        q_template=frozen(q_template, np.float64),
    )


@compiled
def _link_angles(x, xdot, n):
    """theta_i = theta_N + sum_{j >= i} q_j (N,) [rad] and its rates [rad/s] from x, xdot
    (snake_pin.state's layout): the one accumulation of the link angles."""
    n_joints = n - 1
    theta = np.empty(n)
    rate = np.empty(n)
    theta[n_joints] = x[n_joints]
    rate[n_joints] = xdot[n_joints]
    for i in range(n_joints - 1, -1, -1):
        theta[i] = theta[i + 1] + x[i]
        rate[i] = rate[i + 1] + xdot[i]
    return theta, rate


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
    n_joints = geo.n_links - 1
    q[:] = geo.q_template
    phi = x[n_joints] - geo.head_offset
    for k in range(n_joints):
        angle = geo.joint_sign[k] * (x[k] - geo.joint_offset[k])
        phi -= geo.head_path[k] * angle
        j = geo.q_index[k]
        if geo.q_pair[k]:
            q[j] = math.cos(angle)
            q[j + 1] = math.sin(angle)
        else:
            q[j] = angle
    cos_phi, sin_phi = math.cos(phi), math.sin(phi)
    q[2] = cos_phi
    q[3] = sin_phi
    return cos_phi, sin_phi, _all_finite(x) and _all_finite(xdot)


@compiled
def root_velocity(x, xdot, cos_phi, sin_phi, geo, v):
    """Write Pinocchio's v (nv,) of (x, xdot) into ``v``, in closed form (no mass matrix).

    v[2:] = w = G xdot[:N] (the root's rate, then Pinocchio's joint rates); v[:2] is the
    velocity of the root joint's origin in the root's LOCAL frame: the root link's CM
    velocity (the planar kinematics of the module docstring) plus its rate times the
    origin's lever, turned by -phi ((cos_phi, sin_phi) of the root angle phi).
    """
    n = geo.n_links
    n_joints = n - 1
    root_rate = xdot[n_joints]
    for k in range(n_joints):
        joint_rate = geo.joint_sign[k] * xdot[k]
        v[2 + geo.w_index[k]] = joint_rate
        root_rate -= geo.head_path[k] * joint_rate
    v[2] = root_rate
    theta, rate = _link_angles(x, xdot, n)
    root = geo.root_link
    # c_r' = p' + sum_k W[r, k] D_k',  W[r, k] = [k < r] - mu_k
    velocity = complex(xdot[n], xdot[n + 1])
    for k in range(n_joints):
        ea = complex(math.cos(theta[k]), math.sin(theta[k])) * geo.joint_in_link[k]
        eb = complex(math.cos(theta[k + 1]), math.sin(theta[k + 1])) * geo.joint_in_next[k]
        weight = (1.0 if k < root else 0.0) - geo.mass_above[k]
        velocity += weight * 1j * (rate[k] * ea - rate[k + 1] * eb)
    heading = complex(math.cos(theta[root]), math.sin(theta[root]))
    velocity += 1j * rate[root] * heading * geo.root_origin
    local = velocity * complex(cos_phi, -sin_phi)
    v[0] = local.real
    v[1] = local.imag


@compiled
def link_kinematics(x, xdot, geo):
    """Link angles, rates, CM positions, velocities and velocity-product accelerations.

    Returns:
        theta (N,) [rad], theta_dot (N,) [rad/s], E = exp(i theta) (N,) complex,
        c (N,) complex CM positions [m] and cdot (N,) complex CM velocities [m/s],
        both WORLD, and the CM accelerations at zero generalised acceleration
        c_ddot0 (N,) complex [m/s^2] (the J_dot xdot terms), WORLD.
    """
    n = geo.n_links
    n_joints = n - 1
    theta, rate = _link_angles(x, xdot, n)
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
    for k in range(n_joints):
        ea = E[k] * geo.joint_in_link[k]
        eb = E[k + 1] * geo.joint_in_next[k]
        D = ea - eb
        Dd = 1j * (rate[k] * ea - rate[k + 1] * eb)
        Ddd = -(rate[k] ** 2) * ea + rate[k + 1] ** 2 * eb
        c[k + 1] = c[k] + D
        cdot[k + 1] = cdot[k] + Dd
        cdd[k + 1] = cdd[k] + Ddd
        mu = geo.mass_above[k]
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
    n_joints = n - 1
    total = 0j
    for i in range(n):
        total += F[i]
    Q = torque.copy()  # on the link angles theta
    S = 0j  # sum_{i > k} F_i
    for k in range(n_joints - 1, -1, -1):
        S += F[k + 1]
        G = (S - geo.mass_above[k] * total).conjugate()
        Q[k] += (G * 1j * E[k] * geo.joint_in_link[k]).real
        Q[k + 1] -= (G * 1j * E[k + 1] * geo.joint_in_next[k]).real
    # theta = U x[:N]: the force on x[:N] is U^T Q (prefix sums; theta_N in every row)
    out = np.empty(n + 2)
    acc = 0.0
    for j in range(n_joints):
        acc += Q[j]
        out[j] = acc
    out[n_joints] = acc + Q[n_joints]
    out[n] = total.real
    out[n + 1] = total.imag
    return out


@compiled
def generalized_force(x, xdot, geo, tables):
    """The environment's generalised force on x (N+2,), velocity-dependent part only
    [N m, N]; with added mass, the part that multiplies xddot is in :func:`dynamics_terms`.

    Args:
        x, xdot: The state and its rate (N+2,).
        geo: The snake's :class:`Geometry`.
        tables: The environment's :class:`~snake_pin.environments.EnvironmentTables`.
    """
    theta, rate, E, c, cdot, cdd = link_kinematics(x, xdot, geo)
    F, torque, am, ai = environment_forces(rate, E, cdot, cdd, tables)
    return _generalized(F, torque, E, geo)


@compiled
def _added_mass_matrix(E, added_mass, added_inertia, geo):
    """sum_i mu_n,i J_n,i^T J_n,i + U^T diag(lambda_1) U on x, (N+2, N+2)."""
    n = E.shape[0]
    n_joints = n - 1
    R = np.zeros((n, n + 2))  # row i: n_i^T J_i on x
    for i in range(n):
        if added_mass[i] == 0.0:
            continue
        nrm_c = (1j * E[i]).conjugate()
        # d c_i / d theta_j = W[i, j] i E_j a_j - W[i, j-1] i E_j b_{j-1}
        row_theta = np.zeros(n)
        for k in range(n_joints):
            w = (1.0 if k < i else 0.0) - geo.mass_above[k]
            row_theta[k] += (nrm_c * (w * 1j * E[k] * geo.joint_in_link[k])).real
            row_theta[k + 1] -= (nrm_c * (w * 1j * E[k + 1] * geo.joint_in_next[k])).real
        acc = 0.0
        for j in range(n_joints):
            acc += row_theta[j]
            R[i, j] = acc
        R[i, n_joints] = acc + row_theta[n_joints]
        R[i, n] = nrm_c.real  # n_i . (d c_i / d p) = n_i
        R[i, n + 1] = -nrm_c.imag
    A = R.T @ (R * added_mass.reshape(n, 1))
    for i in range(n):  # U^T diag(lambda_1) U: theta_i = x_nj + sum_{i <= j < nj} x_j
        lam = added_inertia[i]
        if lam == 0.0:
            continue
        for j in range(i, n):
            jj = j if j < n_joints else n_joints
            for k in range(i, n):
                kk = k if k < n_joints else n_joints
                A[jj, kk] += lam
    return A


@compiled
def dynamics_terms(M, nle, x, xdot, geo, tables, terms):
    """The equations of motion in the paper's coordinates and their partial linearisation.

    From Pinocchio's M and nonlinear effects at the root-at-origin configuration and
    v = :func:`root_velocity`:

    * the angular block relative to the CM, K = A - B^T B / m, y = nle_w - B^T nle_l / m
      (v = [v_l, w], M = [[m I, B], [B^T, A]]), mapped to x[:N] through w = G xdot[:N];
      the p block is m I and decouples (p is the CM), with no Coriolis term;
    * minus the environment's generalised force, plus its added-mass matrix;
    * the Schur complement on x = [q_a, q_u], q_u = (theta_N, p_x, p_y) (14)-(18).

    Args:
        M, nle: Pinocchio's mass matrix (both triangles) and nonlinear effects.
        x, xdot: The state and its rate (N+2,).
        geo: The snake's :class:`Geometry`; tables: its environment's
            :class:`~snake_pin.environments.EnvironmentTables`.
        terms: The :class:`~snake_pin.linearization.DynamicsTerms` to write: M_x, h_x with
            M_x xddot + h_x = [tau; 0], and (14)-(18): alpha, zeta, coupling = -m22^-1 m21
            (row 0 is beta) and f.
    """
    n = geo.n_links
    n_joints = n - 1
    m = geo.total_mass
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
        for k in range(n_joints):
            wk = geo.w_index[k]
            KG[r, k] = geo.joint_sign[k] * (K[r, wk] - geo.head_path[k] * K[r, 0])
        KG[r, n_joints] = K[r, 0]
    Mx, hx = terms.mass_matrix, terms.bias
    Mx[:, :] = 0.0
    hx[:] = 0.0
    for k in range(n_joints):
        wk = geo.w_index[k]
        dk = geo.joint_sign[k]
        hk = geo.head_path[k]
        for s in range(n):
            Mx[k, s] = dk * (KG[wk, s] - hk * KG[0, s])
        hx[k] = dk * (y[wk] - hk * y[0])
    for s in range(n):
        Mx[n_joints, s] = KG[0, s]
    hx[n_joints] = y[0]
    Mx[n, n] = m
    Mx[n + 1, n + 1] = m
    # the environment
    theta, rate, E, c, cdot, cdd = link_kinematics(x, xdot, geo)
    F, torque, am, ai = environment_forces(rate, E, cdot, cdd, tables)
    hx -= _generalized(F, torque, E, geo)
    if np.any(am != 0.0) or np.any(ai != 0.0):
        Mx += _added_mass_matrix(E, am, ai, geo)
    _schur(terms)


@compiled
def _schur(terms):
    """The partial linearisation (14)-(18) of ``terms``' M_x and h_x, written into its alpha,
    zeta, coupling and f: the Schur complement on the unactuated (theta_N, p)."""
    Mx, hx = terms.mass_matrix, terms.bias
    alpha, zeta, coupling, f = terms.alpha, terms.zeta, terms.coupling, terms.f
    n_joints = zeta.shape[0]
    inv22 = inverse3(Mx[n_joints:, n_joints:])
    coupling[:, :] = 0.0
    f[:] = 0.0
    for r in range(3):
        for s in range(3):
            w = inv22[r, s]
            f[r] -= w * hx[n_joints + s]
            for k in range(n_joints):
                coupling[r, k] -= w * Mx[n_joints + s, k]
    for k in range(n_joints):
        z = hx[k]
        for r in range(3):
            z += Mx[k, n_joints + r] * f[r]
        zeta[k] = z
        for j in range(n_joints):
            a = Mx[k, j]
            for r in range(3):
                a += Mx[k, n_joints + r] * coupling[r, j]
            alpha[k, j] = a


@compiled
def forward_from_terms(terms, tau):
    """xddot (N+2,) under joint torques tau (N-1,) [N m] from the
    :class:`~snake_pin.linearization.DynamicsTerms` ``terms``: alpha qddot = tau - zeta and
    (theta_N, p)'' = f + coupling qddot, (14)-(18) read backwards (alpha is the Schur
    complement of a positive definite mass matrix, so it is positive definite). All nan if
    a torque is not finite."""
    n_joints = tau.shape[0]
    out = np.empty(n_joints + 3)
    if not _all_finite(tau):
        out[:] = np.nan
        return out
    qdd = solve_spd(terms.alpha, tau - terms.zeta)
    out[:n_joints] = qdd
    for r in range(3):
        acc = terms.f[r]
        for k in range(n_joints):
            acc += terms.coupling[r, k] * qdd[k]
        out[n_joints + r] = acc
    return out
