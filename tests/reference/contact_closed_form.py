"""Closed-form reference of the obstacle contact model (Liljebäck et al., T-RO 2010, Sec. IV-V).

An independent oracle for ``snake_pin.contact``: numpy only, no Pinocchio, no snake_pin. The
equation numbers are those of ``/work/shared/paper/OBSTACLES.md`` (the T-RO numbers).

Coordinates
-----------
The book's generalized coordinates are ``q = (theta, p)`` (absolute link angles [rad], the
robot's CM [m]); the project's are ``x = [q_1..q_{N-1}, theta_N, p_x, p_y]`` with
``q_i = theta_i - theta_{i+1}``. They are related by the constant map ``(theta, p) = T x``,
``T = blockdiag(H, I_2)``, ``H`` the upper-triangular matrix of ones (:func:`to_theta_p`,
:func:`to_x`). Velocities and accelerations map by the same ``T``; a generalized force ``F``
in ``(theta, p)`` is ``T^T F`` in ``x``; the Jacobian ``C`` of (37) is ``C T`` in ``x``.
Links are indexed 0..N-1 in code, tail first.

Non-identical links
-------------------
The notes write the model for identical links with ``x = -l N^T cos(theta) + e p_x`` (8).
For per-link half lengths ``l_i``, masses ``m_i`` and inertias ``J_i`` the CM kinematics are
``r_i = p + sum_j K_ij (cos theta_j, sin theta_j)`` with the constant matrix
``K = (I - e m^T / m_tot) A``, ``A_ij = 2 l_j (j < i)``, ``A_ii = l_i`` (so ``K = -l N^T``
for identical links; :func:`book_matrices` holds the literal book forms the tests compare
with). Every ``-l N^T`` of the book becomes ``K``:

* (24) ``M_theta = diag(J) + Q o cos(theta_i - theta_j)``, ``Q = K^T diag(m) K`` (``= m l^2 V``);
* (25) ``W = -Q o sin(theta_i - theta_j)`` (force side: ``M_theta thetaddot = W thetadot^2 + ...``);
* (29) ``B(theta) = [[-S K^T, C K^T], [e^T, 0], [0, e^T]]`` (``l S N = -S K^T``);
* (37) ``C(q) = [K o cos(theta_i - theta_j), -sin theta, cos theta]``;
* (39) ``dC/dt = [-K o sin(theta_i - theta_j) (thetadot_i - thetadot_j), -C thd, -S thd]``.

Force laws of the ground
------------------------
:class:`GroundViscous` (paper (10)-(11) of the project) and :class:`GroundIsotropicCoulomb`
((10)-(15) of the notes). ``eps = 0`` is the raw law (sgn, ``v/|v|``, zero at rest); ``eps > 0``
the contract's smoothing ``v / sqrt(|v|^2 + eps^2)`` and ``w / sqrt(w^2 + (eps/l_i)^2)``.

The LCPs
--------
``y = a + A x, x >= 0, y >= 0, x.y = 0`` is solved by enumerating the ``2^m`` complementary
bases (:func:`solve_lcp_enumeration`); the P-matrix test is the sign of all principal minors
(:func:`is_p_matrix`). Flow (53) with ``Lambda`` of (51) built with ``|S_c|`` (ambiguity 4);
impulse (58)-(59), frictionless (A10). The hybrid plant built on them is in
``contact_hybrid.py``.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = [
    "ContactReference",
    "GroundIsotropicCoulomb",
    "GroundViscous",
    "RefFlow",
    "RefImpact",
    "RefLCP",
    "alpha_tilde",
    "book_matrices",
    "is_p_matrix",
    "segment_circle_distance",
    "solve_lcp_enumeration",
    "to_theta_p",
    "to_x",
]

STANDARD_GRAVITY = 9.81  # [m/s^2]


# =========================================================================== coordinates
def to_theta_p(x: np.ndarray) -> np.ndarray:
    """``(theta, p) = T x`` for a state, velocity or acceleration vector (N+2,)."""
    x = np.asarray(x, dtype=float)
    n = x.shape[0] - 2
    out = x.copy()
    out[:n] = np.cumsum(x[:n][::-1])[::-1]  # theta_i = theta_N + sum_{j>=i} q_j
    return out


def to_x(qp: np.ndarray) -> np.ndarray:
    """``x = T^{-1} (theta, p)``: ``q_i = theta_i - theta_{i+1}``, then ``theta_N``, ``p``."""
    qp = np.asarray(qp, dtype=float)
    n = qp.shape[0] - 2
    out = qp.copy()
    out[: n - 1] = qp[: n - 1] - qp[1:n]
    return out


def t_matrix(n: int) -> np.ndarray:
    """The constant (N+2, N+2) ``T = blockdiag(H, I_2)`` with ``(theta, p) = T x``."""
    T = np.eye(n + 2)
    T[:n, :n] = np.triu(np.ones((n, n)))
    return T


# =========================================================================== LCP
class RefLCP(NamedTuple):
    """Solution of ``y = a + A x``, ``x, y >= 0``, ``x.y = 0``.

    Attributes: ``x`` (m,), ``y`` (m,), ``n_solutions`` (the number of complementary bases
    that gave a solution within the tolerance; 1 for a P-matrix away from degeneracy).
    """

    x: np.ndarray
    y: np.ndarray
    n_solutions: int


@functools.cache
def _bases(m: int, k: int) -> np.ndarray:
    """All k-subsets of range(m), shape (C(m, k), k) (cached, read-only)."""
    if k == 0:
        out = np.zeros((1, 0), dtype=int)
    else:
        out = np.array(list(itertools.combinations(range(m), k)), dtype=int)
    out.setflags(write=False)
    return out


def _solve_bases(A: np.ndarray, a: np.ndarray, S: np.ndarray) -> np.ndarray:
    """x (count, m) with x_S = -A_SS^-1 a_S for each row S, zero elsewhere (NaN if singular)."""
    count, k = S.shape
    x = np.zeros((count, a.shape[0]))
    if k == 0:
        return x
    blocks = A[S[:, :, None], S[:, None, :]]  # (count, k, k)
    rhs = -a[S][:, :, None]
    try:
        sol = np.linalg.solve(blocks, rhs)[:, :, 0]
    except np.linalg.LinAlgError:  # some basis singular: one at a time
        sol = np.full((count, k), np.nan)
        for j in range(count):
            try:
                sol[j] = np.linalg.solve(blocks[j], rhs[j, :, 0])
            except np.linalg.LinAlgError:
                pass
    np.put_along_axis(x, S, sol, axis=1)
    return x


def solve_lcp_enumeration(A: np.ndarray, a: np.ndarray, tol: float = 1e-12) -> RefLCP:
    """Solve the LCP by enumerating all ``2^m`` complementary bases.

    For each subset S (x free on S, zero elsewhere) solve ``A_SS x_S = -a_S``; keep the
    bases with ``x >= -tol s`` and ``y >= -tol s`` (``s`` the scale of the data) and return the
    one with the smallest violation; ``n_solutions`` counts the feasible bases (all of them
    are visited). Raises ``ValueError`` if no basis is feasible.
    """
    A = np.asarray(A, dtype=float)
    a = np.asarray(a, dtype=float)
    m = a.shape[0]
    if m == 0:
        return RefLCP(np.zeros(0), np.zeros(0), 1)
    limit = tol * max(1.0, float(np.abs(a).max()))
    best, best_violation, found = None, np.inf, 0
    for k in range(m + 1):
        S = _bases(m, k)
        x = _solve_bases(A, a, S)
        y = a[None, :] + x @ A.T
        np.put_along_axis(y, S, 0.0, axis=1)  # zero by construction (to round-off)
        violation = np.maximum(0.0, np.maximum(-x.min(axis=1), -y.min(axis=1)))
        violation[np.isnan(violation)] = np.inf
        found += int(np.count_nonzero(violation <= limit))
        j = int(np.argmin(violation))
        if violation[j] < best_violation:
            best, best_violation = (x[j], y[j]), float(violation[j])
    if best is None or best_violation > limit:
        raise ValueError(f"no complementary basis is feasible (best violation {best_violation})")
    return RefLCP(best[0], best[1], found)


def is_p_matrix(A: np.ndarray) -> bool:
    """True iff every principal minor of ``A`` is positive (all ``2^m - 1`` of them)."""
    A = np.asarray(A, dtype=float)
    m = A.shape[0]
    for k in range(1, m + 1):
        S = _bases(m, k)
        if not np.all(np.linalg.det(A[S[:, :, None], S[:, None, :]]) > 0):
            return False
    return True


# =========================================================================== geometry
def segment_circle_distance(centre, half_length: float, theta: float, peg_centre) -> float:
    """Distance [m] from ``peg_centre`` to the segment of half length ``l`` through ``centre``
    at angle ``theta`` (31); the link touches a peg of radius R iff this is <= R (30)."""
    c = np.asarray(centre, dtype=float)
    t = np.array([np.cos(theta), np.sin(theta)])
    d = np.asarray(peg_centre, dtype=float) - c
    s = float(np.clip(d @ t, -half_length, half_length))
    return float(np.linalg.norm(d - s * t))


def alpha_tilde(centre, half_length: float, theta: float, pegs) -> int:
    """Side of contact (32) of a link: ``-sgn(n_i . r)``, r from the link CM to the peg centre.

    ``pegs`` is a sequence of ``(x, y, R)``. The peg is the one intersecting the link
    (ambiguity 7; the closest to the segment if several), or, if none does, the nearest centre
    (the literal (32)). Returns -1, 0 (centre exactly on the link's axis) or +1.
    """
    c = np.asarray(centre, dtype=float)
    pegs = np.asarray(pegs, dtype=float).reshape(-1, 3)
    dist = np.array([segment_circle_distance(c, half_length, theta, pg[:2]) for pg in pegs])
    gap = dist - pegs[:, 2]
    touching = np.flatnonzero(gap <= 0.0)
    if touching.size:
        j = int(touching[np.argmin(gap[touching])])
    else:
        j = int(np.argmin(np.linalg.norm(pegs[:, :2] - c, axis=1)))
    n = np.array([-np.sin(theta), np.cos(theta)])
    return int(-np.sign(n @ (pegs[j, :2] - c)))


# =========================================================================== ground laws
@dataclass(frozen=True)
class GroundViscous:
    """Viscous anisotropic ground: in link i's frame ``f_i = -(c_t,i v_t, c_n,i v_n)`` [N].

    Attributes: ``c_t``, ``c_n`` [N s/m], one number or one per link.
    """

    c_t: float | tuple = 0.0
    c_n: float | tuple = 0.0

    def link_forces(self, ref: ContactReference, theta, v) -> np.ndarray:
        """WORLD forces (N, 2) [N] at the CMs with CM velocities ``v`` (N, 2) [m/s]."""
        c, s = np.cos(theta), np.sin(theta)
        v_t = c * v[:, 0] + s * v[:, 1]
        v_n = -s * v[:, 0] + c * v[:, 1]
        f_t = -np.broadcast_to(self.c_t, v_t.shape) * v_t
        f_n = -np.broadcast_to(self.c_n, v_n.shape) * v_n
        return np.column_stack((c * f_t - s * f_n, s * f_t + c * f_n))

    def link_torques(self, ref: ContactReference, thetadot) -> np.ndarray:
        """No torque about the CMs (N,)."""
        return np.zeros(ref.n_links)


@dataclass(frozen=True)
class GroundIsotropicCoulomb:
    """Isotropic Coulomb ground (10)-(15): ``f_i = -mu m_i g v_i/|v_i|``,
    ``tau_i = -(1/2) mu m_i g l_i sgn(thetadot_i)``.

    Attributes: ``mu`` [-]; ``eps`` [m/s]: 0 is the raw law (zero at rest), > 0 the
    contract's smoothing ``v/sqrt(|v|^2+eps^2)`` and ``w/sqrt(w^2+(eps/l_i)^2)``; ``g`` [m/s^2].
    """

    mu: float = 0.3
    eps: float = 0.0
    g: float = STANDARD_GRAVITY

    def link_forces(self, ref: ContactReference, theta, v) -> np.ndarray:
        """WORLD forces (N, 2) [N] at the CMs with CM velocities ``v`` (N, 2) [m/s]."""
        speed = np.linalg.norm(v, axis=1)
        if self.eps > 0:
            vhat = 1.0 / np.sqrt(speed**2 + self.eps**2)
        else:
            vhat = np.where(speed > 0, 1.0 / np.where(speed > 0, speed, 1.0), 0.0)  # (11)
        return -(self.mu * self.g * ref.masses * vhat)[:, None] * v  # (12)

    def link_torques(self, ref: ContactReference, thetadot) -> np.ndarray:
        """Rotational friction (15) on each link about its CM (N,) [N m]."""
        w = np.asarray(thetadot, dtype=float)
        if self.eps > 0:
            s = w / np.sqrt(w**2 + (self.eps / ref.half_lengths) ** 2)
        else:
            s = np.sign(w)
        return -0.5 * self.mu * ref.masses * self.g * ref.half_lengths * s


# =========================================================================== results
class RefFlow(NamedTuple):
    """Flow LCP (53) solution. ``qddot`` in (theta, p) and ``xddot`` in the project's x;
    ``lam`` (m,) [N]; ``a_n`` (m,) [m/s^2]; ``links`` (m,) with alpha != 0; ``A``, ``a`` the LCP;
    ``p_matrix`` the principal-minor test of ``A``."""

    qddot: np.ndarray
    xddot: np.ndarray
    lam: np.ndarray
    a_n: np.ndarray
    links: np.ndarray
    A: np.ndarray
    a: np.ndarray
    p_matrix: bool


class RefImpact(NamedTuple):
    """Impulse LCP (58) solution: ``qdot_plus`` (theta, p), ``xdot_plus`` (x), ``impulse``
    (m,) [N s], ``v_n_plus`` (m,) [m/s], ``links`` (m,)."""

    qdot_plus: np.ndarray
    xdot_plus: np.ndarray
    impulse: np.ndarray
    v_n_plus: np.ndarray
    links: np.ndarray


# =========================================================================== the model
@dataclass(frozen=True, eq=False)
class ContactReference:
    """Closed-form contact dynamics of an N-link snake in (theta, p).

    Attributes: ``half_lengths`` (N,) ``l_i`` [m] (a link is ``2 l_i`` long), ``masses`` (N,)
    [kg], ``inertias`` (N,) about the CMs [kg m^2], tail first.
    """

    half_lengths: np.ndarray
    masses: np.ndarray
    inertias: np.ndarray

    def __post_init__(self) -> None:
        for name in ("half_lengths", "masses", "inertias"):
            arr = np.array(getattr(self, name), dtype=float).reshape(-1)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        n = self.half_lengths.shape[0]
        if n < 2 or self.masses.shape != (n,) or self.inertias.shape != (n,):
            raise ValueError("need N >= 2 links and one mass and inertia per link")
        A = np.tril(np.ones((n, n)), -1) * (2 * self.half_lengths)[None, :]
        A += np.diag(self.half_lengths)
        P = np.eye(n) - np.outer(np.ones(n), self.masses) / self.masses.sum()
        object.__setattr__(self, "K", P @ A)
        object.__setattr__(self, "Q", self.K.T @ (self.masses[:, None] * self.K))

    @classmethod
    def identical(cls, n: int, l: float, m: float, J: float) -> ContactReference:
        """n identical links of half length ``l`` [m], mass ``m`` [kg], inertia ``J`` [kg m^2]."""
        return cls(np.full(n, l), np.full(n, m), np.full(n, J))

    @property
    def n_links(self) -> int:
        """Number of links N."""
        return int(self.half_lengths.shape[0])

    @property
    def total_mass(self) -> float:
        """Total mass [kg]."""
        return float(self.masses.sum())

    # ------------------------------------------------------------ kinematics (8), (9)
    def cm_positions(self, theta, p) -> np.ndarray:
        """WORLD CM positions of the links (N, 2) [m], (8)."""
        return np.asarray(p)[None, :] + np.column_stack(
            (self.K @ np.cos(theta), self.K @ np.sin(theta))
        )

    def cm_velocities(self, theta, thetadot, pdot) -> np.ndarray:
        """WORLD CM velocities of the links (N, 2) [m/s], (9)."""
        return np.asarray(pdot)[None, :] + np.column_stack(
            (-self.K @ (np.sin(theta) * thetadot), self.K @ (np.cos(theta) * thetadot))
        )

    def tangential_velocities(self, theta, thetadot, pdot) -> np.ndarray:
        """``v_t`` (N,) [m/s]: CM velocities along the links' local x."""
        v = self.cm_velocities(theta, thetadot, pdot)
        return np.cos(theta) * v[:, 0] + np.sin(theta) * v[:, 1]

    # ------------------------------------------------------------ dynamics (24)-(29)
    def mass_matrix(self, theta) -> np.ndarray:
        """``M = blockdiag(M_theta, m_tot I_2)`` (28) in (theta, p)."""
        n = self.n_links
        M = np.zeros((n + 2, n + 2))
        d = np.subtract.outer(theta, theta)
        M[:n, :n] = np.diag(self.inertias) + self.Q * np.cos(d)
        M[n:, n:] = self.total_mass * np.eye(2)
        return M

    def force_map(self, theta) -> np.ndarray:
        """``B(theta)`` (N+2, 2N) of (29): generalized force of CM forces ``[f_x; f_y]``."""
        n = self.n_links
        B = np.zeros((n + 2, 2 * n))
        B[:n, :n] = -np.sin(theta)[:, None] * self.K.T
        B[:n, n:] = np.cos(theta)[:, None] * self.K.T
        B[n, :n] = 1.0
        B[n + 1, n:] = 1.0
        return B

    def f_u(self, theta, thetadot, pdot, u, ground=None, f_ext=None) -> np.ndarray:
        """``f_u = B f_R + [W thetadot^2 + tau_R + D^T u; 0; 0]`` (29), (N+2,).

        ``u`` (N-1,) joint torques [N m] (the project's tau); ``ground`` a law above or
        None; ``f_ext`` optional (N, 2) extra WORLD forces at the CMs [N].
        """
        n = self.n_links
        f = np.zeros((n, 2)) if f_ext is None else np.array(f_ext, dtype=float)
        tq = np.zeros(n)
        if ground is not None:
            f = f + ground.link_forces(self, theta, self.cm_velocities(theta, thetadot, pdot))
            tq = tq + ground.link_torques(self, thetadot)
        out = self.force_map(theta) @ np.concatenate((f[:, 0], f[:, 1]))
        W = -self.Q * np.sin(np.subtract.outer(theta, theta))  # (25): m l^2 (C V S - S V C)
        Dtu = np.zeros(n)
        Dtu[:-1] += u
        Dtu[1:] -= u
        out[:n] += W @ thetadot**2 + tq + Dtu
        return out

    # ------------------------------------------------------------ contact (37)-(51)
    def normal_matrix(self, theta) -> np.ndarray:
        """``C(q)`` (N, N+2) of (37): ``C qdot`` = CM velocities along local +y [m/s]."""
        n = self.n_links
        C = np.zeros((n, n + 2))
        C[:, :n] = self.K * np.cos(np.subtract.outer(theta, theta))
        C[:, n] = -np.sin(theta)
        C[:, n + 1] = np.cos(theta)
        return C

    def normal_matrix_dot(self, theta, thetadot) -> np.ndarray:
        """``dC/dt`` (N, N+2) of (39) (all rows; select with ``S_c``)."""
        n = self.n_links
        Cd = np.zeros((n, n + 2))
        Cd[:, :n] = -self.K * np.sin(np.subtract.outer(theta, theta))
        Cd[:, :n] *= np.subtract.outer(thetadot, thetadot)
        Cd[:, n] = -np.cos(theta) * thetadot
        Cd[:, n + 1] = -np.sin(theta) * thetadot
        return Cd

    @staticmethod
    def selector(alpha) -> np.ndarray:
        """``S_c(alpha)`` (m, N): the nonzero rows of ``diag(alpha)`` (38)."""
        alpha = np.asarray(alpha, dtype=int)
        return np.diag(alpha.astype(float))[alpha != 0]

    def friction_matrix(self, theta, thetadot, pdot, alpha) -> np.ndarray:
        """``Lambda`` (N+2, m) of (51) with ``|S_c|`` (ambiguity 4); sgn(0) = 0."""
        Sc = np.abs(self.selector(alpha))
        vt = self.tangential_velocities(theta, thetadot, pdot)
        CS = np.concatenate((np.diag(np.cos(theta)), np.diag(np.sin(theta))))
        return self.force_map(theta) @ CS @ np.diag(np.sign(vt)) @ Sc.T

    def flow(self, theta, p, thetadot, pdot, u, alpha, mu_o=0.0, ground=None, f_ext=None):
        """Solve the flow LCP (53) and return :class:`RefFlow` (qddot from (52)).

        If ``A`` is not a P-matrix, ``p_matrix`` is False and the accelerations and forces
        are NaN (the LCP may have no or several solutions; snake_pin raises ContactError).
        """
        Sc = self.selector(alpha)
        M = self.mass_matrix(theta)
        qdot = np.concatenate((thetadot, pdot))
        fu = self.f_u(theta, thetadot, pdot, u, ground, f_ext)
        Cb = Sc @ self.normal_matrix(theta)
        Cbd = Sc @ self.normal_matrix_dot(theta, thetadot)
        G = Cb.T - mu_o * self.friction_matrix(theta, thetadot, pdot, alpha)
        A = Cb @ np.linalg.solve(M, G)
        a = Cb @ np.linalg.solve(M, fu) + Cbd @ qdot
        links = np.flatnonzero(np.asarray(alpha) != 0)
        if not is_p_matrix(A):  # Proposition 18 fails: no unique solution; NaN results
            nan = np.full(links.size, np.nan)
            qnan = np.full(self.n_links + 2, np.nan)
            return RefFlow(qnan, qnan, nan, nan, links, A, a, False)
        sol = solve_lcp_enumeration(A, a)
        qddot = np.linalg.solve(M, fu + G @ sol.x)
        return RefFlow(qddot, to_x(qddot), sol.x, sol.y, links, A, a, True)

    def impact(self, theta, thetadot, pdot, alpha_plus) -> RefImpact:
        """Solve the impulse LCP (58) with the post-impact ``alpha_plus``; jump map (59)."""
        Sc = self.selector(alpha_plus)
        M = self.mass_matrix(theta)
        qdot = np.concatenate((thetadot, pdot))
        Cb = Sc @ self.normal_matrix(theta)
        A = Cb @ np.linalg.solve(M, Cb.T)
        sol = solve_lcp_enumeration(A, Cb @ qdot)
        qdot_plus = qdot + np.linalg.solve(M, Cb.T @ sol.x)
        links = np.flatnonzero(np.asarray(alpha_plus) != 0)
        return RefImpact(qdot_plus, to_x(qdot_plus), sol.x, Cb @ qdot_plus, links)

    def kinetic_energy(self, theta, thetadot, pdot) -> float:
        """``1/2 qdot^T M qdot`` [J]."""
        qdot = np.concatenate((thetadot, pdot))
        return float(0.5 * qdot @ self.mass_matrix(theta) @ qdot)

    # ------------------------------------------------------------ the project's x
    def _split(self, x, xdot):
        n = self.n_links
        qp, qpd = to_theta_p(x), to_theta_p(xdot)
        return qp[:n], qp[n:], qpd[:n], qpd[n:]

    def normal_jacobian_x(self, x) -> np.ndarray:
        """``C`` of (37) in the project's coordinates, ``C T`` (N, N+2)."""
        theta = to_theta_p(x)[: self.n_links]
        return self.normal_matrix(theta) @ t_matrix(self.n_links)

    def ground_force_x(self, x, xdot, ground) -> np.ndarray:
        """Generalized force of the ground (forces and torques) in x, ``T^T B f + T^T tau``."""
        theta, _, thd, pd = self._split(x, xdot)
        n = self.n_links
        F = self.f_u(theta, thd, pd, np.zeros(n - 1), ground)
        F -= self.f_u(theta, thd, pd, np.zeros(n - 1), None)  # remove W thetadot^2
        return t_matrix(n).T @ F

    def forward_dynamics_x(self, x, xdot, tau, ground=None) -> np.ndarray:
        """xddot without contacts: ``T^{-1} M^{-1} f_u``."""
        theta, _, thd, pd = self._split(x, xdot)
        return to_x(np.linalg.solve(self.mass_matrix(theta), self.f_u(theta, thd, pd, tau, ground)))

    def flow_x(self, x, xdot, tau, alpha, mu_o=0.0, ground=None) -> RefFlow:
        """:meth:`flow` at the project's ``(x, xdot)`` with joint torques ``tau`` (N-1,)."""
        theta, p, thd, pd = self._split(x, xdot)
        return self.flow(theta, p, thd, pd, tau, alpha, mu_o, ground)

    def impact_x(self, x, xdot_minus, alpha_plus) -> RefImpact:
        """:meth:`impact` at the project's ``(x, xdot_minus)``."""
        theta, _, thd, pd = self._split(x, xdot_minus)
        return self.impact(theta, thd, pd, alpha_plus)


# ================================================================== the book's literal forms
class BookMatrices(NamedTuple):
    """The literal matrices of the notes for identical links (A, D, N, V of (26)-(27))."""

    M_theta: np.ndarray
    W: np.ndarray
    C: np.ndarray
    C_dot: np.ndarray
    N: np.ndarray


def book_matrices(n: int, l: float, m: float, J: float, theta, thetadot) -> BookMatrices:
    """(24), (25), (37), (39) written exactly as in the notes (identical links only)."""
    A = np.zeros((n - 1, n))
    D = np.zeros((n - 1, n))
    for i in range(n - 1):
        A[i, i] = A[i, i + 1] = 1.0
        D[i, i], D[i, i + 1] = 1.0, -1.0
    N = A.T @ np.linalg.solve(D @ D.T, D)  # (26)
    V = A.T @ np.linalg.solve(D @ D.T, A)  # (27)
    S, Cc = np.diag(np.sin(theta)), np.diag(np.cos(theta))
    M_theta = J * np.eye(n) + m * l**2 * (S @ V @ S + Cc @ V @ Cc)  # (24)
    W = m * l**2 * (Cc @ V @ S - S @ V @ Cc)  # (25)
    C = np.hstack(
        (-l * (S @ N.T @ S + Cc @ N.T @ Cc), -np.sin(theta)[:, None], np.cos(theta)[:, None])
    )  # (37)
    Nt = np.diag(thetadot) @ N.T - N.T @ np.diag(thetadot)
    C_dot = np.hstack(
        (l * (S @ Nt @ Cc - Cc @ Nt @ S), -(Cc @ thetadot)[:, None], -(S @ thetadot)[:, None])
    )  # (39)
    return BookMatrices(M_theta, W, C, C_dot, N)
