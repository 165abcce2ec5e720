"""Closed-form reference dynamics of a planar N-link snake robot.

This module is deliberately independent of Pinocchio and of ``snake_pin``: it is
used by the tests to check the Pinocchio-based model. The derivation follows
Liljebäck et al., *Snake Robots* (Springer, 2013), ch. 2, generalised to
non-uniform links (different lengths, masses and inertias per link).

Conventions (the project's contract)
------------------------------------
* Links are numbered 1 (tail) .. N (head); joint i connects link i and link i+1.
* ``theta_i`` is the absolute angle of link i (world x-axis to the forward
  tangent, which points from the link's tail end to its head end) [rad].
* ``q_i = theta_i - theta_{i+1}`` [rad], so ``theta_i = theta_N + sum_{j>=i} q_j``.
* Generalised coordinates ``x = [q_1..q_{N-1}, theta_N, p_x, p_y]`` with ``p`` the
  mass-weighted centre of mass of the whole robot [m].
* Equations of motion ``M(x) xddot + h(x, xdot) = B tau`` with
  ``B = [I_{N-1}; 0]`` and ``h = C(x, xdot) xdot - F_fric(x, xdot)``.

Derivation summary
------------------
Let ``e_j = (cos theta_j, sin theta_j)`` and ``l_j = L_j / 2``. Chaining from the tail
end ``r_0`` of link 1, the CM of link i is ``r_0 + sum_j A_ij e_j`` with

    A_ij = L_j  (j < i),   A_ii = l_i,   A_ij = 0  (j > i).

Subtracting the mass-weighted mean ``p = sum_i m_i p_i / m_tot`` gives

    p_i = p + sum_j K_ij e_j,    K = (I - 1 m^T / m_tot) A,

a constant matrix with ``m^T K = 0``. Hence the kinetic energy separates,

    T = 1/2 m_tot |pdot|^2 + 1/2 thetadot^T M_theta(theta) thetadot,
    M_theta = diag(J) + S K^T D K S + C K^T D K C,   D = diag(m),

i.e. ``(M_theta)_jk = J_j delta_jk + Q_jk cos(theta_j - theta_k)`` with ``Q = K^T D K``.
Lagrange's equations then give the Coriolis/centripetal vector in closed form

    c_theta = W(theta) thetadot^2,   W = S Q C - C Q S,   W_jk = Q_jk sin(theta_j - theta_k),

(``thetadot^2`` element-wise), and no Coriolis term on ``p``. The coordinates
``(theta, p)`` are related to ``x`` by the constant map ``theta = H [q; theta_N]`` with
``H`` the upper-triangular matrix of ones, so with ``T = blockdiag(H, I_2)``:
``M_x = T^T M_(theta,p) T`` and ``h_x = T^T h_(theta,p)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _as_vector(value, n: int, name: str) -> np.ndarray:
    """Return ``value`` as a read-only float array of shape ``(n,)``."""
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class ReferenceSnake:
    """Closed-form dynamics of a planar N-link snake robot with viscous friction.

    Attributes
    ----------
    lengths : (N,) full link lengths ``L_i = 2 l_i`` [m], tail first.
    masses : (N,) link masses ``m_i`` [kg].
    inertias : (N,) link moments of inertia about the CM, normal to the plane [kg m^2].
    c_t : (N,) tangential viscous friction coefficients [N s/m].
    c_n : (N,) normal viscous friction coefficients [N s/m].
    """

    lengths: np.ndarray
    masses: np.ndarray
    inertias: np.ndarray
    c_t: np.ndarray
    c_n: np.ndarray

    def __post_init__(self) -> None:
        n = np.asarray(self.lengths).reshape(-1).shape[0]
        if n < 2:
            raise ValueError("a snake needs at least 2 links")
        for name in ("lengths", "masses", "inertias", "c_t", "c_n"):
            object.__setattr__(self, name, _as_vector(getattr(self, name), n, name))
        if np.any(self.lengths <= 0) or np.any(self.masses <= 0) or np.any(self.inertias < 0):
            raise ValueError("lengths and masses must be > 0, inertias >= 0")

    # ------------------------------------------------------------------ construction
    @classmethod
    def uniform(
        cls,
        n_links: int,
        link_length: float,
        link_mass: float,
        link_inertia: float,
        c_t: float = 0.0,
        c_n: float = 0.0,
    ) -> ReferenceSnake:
        """Snake with ``n_links`` identical links.

        Parameters: full link length [m], link mass [kg], link inertia about the CM
        [kg m^2], tangential and normal friction coefficients [N s/m].
        """
        ones = np.ones(int(n_links))
        return cls(
            lengths=link_length * ones,
            masses=link_mass * ones,
            inertias=link_inertia * ones,
            c_t=c_t * ones,
            c_n=c_n * ones,
        )

    # ------------------------------------------------------------------ sizes / constants
    @property
    def n_links(self) -> int:
        """Number of links N."""
        return int(self.lengths.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of joints N - 1."""
        return self.n_links - 1

    @property
    def total_mass(self) -> float:
        """Total mass of the robot [kg]."""
        return float(np.sum(self.masses))

    @property
    def nv(self) -> int:
        """Dimension of the generalised coordinates, N + 2."""
        return self.n_links + 2

    @property
    def K(self) -> np.ndarray:
        """Constant (N, N) matrix with ``p_i = p + sum_j K_ij (cos theta_j, sin theta_j)`` [m]."""
        n = self.n_links
        L = self.lengths
        A = np.tril(np.ones((n, n)), -1) * L[None, :] + np.diag(0.5 * L)
        P = np.eye(n) - np.outer(np.ones(n), self.masses) / self.total_mass
        return P @ A

    @property
    def Q(self) -> np.ndarray:
        """Constant symmetric (N, N) matrix ``K^T diag(m) K`` [kg m^2]."""
        K = self.K
        return K.T @ (self.masses[:, None] * K)

    @property
    def H(self) -> np.ndarray:
        """Constant (N, N) map ``theta = H [q; theta_N]`` (upper-triangular ones)."""
        return np.triu(np.ones((self.n_links, self.n_links)))

    @property
    def T(self) -> np.ndarray:
        """Constant (N+2, N+2) map ``(theta, p) = T x`` (and the same for velocities)."""
        n = self.n_links
        T = np.zeros((n + 2, n + 2))
        T[:n, :n] = self.H
        T[n:, n:] = np.eye(2)
        return T

    # ------------------------------------------------------------------ helpers
    def _split(self, x) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (self.nv,):
            raise ValueError(f"expected a vector of shape ({self.nv},), got {x.shape}")
        n = self.n_links
        return self.H @ x[:n], x[n:].copy()

    # ------------------------------------------------------------------ kinematics
    def link_angles(self, x) -> np.ndarray:
        """Absolute link angles ``theta`` (N,) [rad] from ``x``."""
        return self._split(x)[0]

    def link_angular_velocities(self, xdot) -> np.ndarray:
        """Absolute link angular velocities ``thetadot`` (N,) [rad/s] from ``xdot``."""
        return self._split(xdot)[0]

    def link_positions(self, x) -> np.ndarray:
        """Link CM positions in the world frame, shape (N, 2) [m]."""
        theta, p = self._split(x)
        K = self.K
        return p[None, :] + np.column_stack((K @ np.cos(theta), K @ np.sin(theta)))

    def link_velocities(self, x, xdot) -> np.ndarray:
        """Link CM velocities in the world frame, shape (N, 2) [m/s]."""
        theta, _ = self._split(x)
        thetadot, pdot = self._split(xdot)
        K = self.K
        vx = pdot[0] - K @ (np.sin(theta) * thetadot)
        vy = pdot[1] + K @ (np.cos(theta) * thetadot)
        return np.column_stack((vx, vy))

    def link_jacobians(self, x) -> np.ndarray:
        """CM velocity Jacobians ``J_i = d pdot_i / d xdot``, shape (N, 2, N+2) [m]."""
        theta, _ = self._split(x)
        n = self.n_links
        K = self.K
        J_theta = np.zeros((n, 2, n))
        J_theta[:, 0, :] = -K * np.sin(theta)[None, :]
        J_theta[:, 1, :] = K * np.cos(theta)[None, :]
        J = np.zeros((n, 2, n + 2))
        J[:, :, :n] = J_theta @ self.H
        J[:, :, n:] = np.eye(2)[None, :, :]
        return J

    # ------------------------------------------------------------------ energy / momenta
    def kinetic_energy(self, x, xdot) -> float:
        """Kinetic energy ``sum 1/2 m_i |pdot_i|^2 + 1/2 J_i thetadot_i^2`` [J]."""
        v = self.link_velocities(x, xdot)
        thetadot = self.link_angular_velocities(xdot)
        return float(
            0.5 * np.sum(self.masses * np.sum(v**2, axis=1))
            + 0.5 * np.sum(self.inertias * thetadot**2)
        )

    def linear_momentum(self, x, xdot) -> np.ndarray:
        """Total linear momentum ``sum m_i pdot_i`` (2,) [kg m/s]."""
        return self.masses @ self.link_velocities(x, xdot)

    def angular_momentum(self, x, xdot) -> float:
        """Total angular momentum about the world origin, z component [kg m^2/s]."""
        r = self.link_positions(x)
        v = self.link_velocities(x, xdot)
        thetadot = self.link_angular_velocities(xdot)
        orbital = self.masses * (r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0])
        return float(np.sum(orbital) + np.sum(self.inertias * thetadot))

    # ------------------------------------------------------------------ dynamics in (theta, p)
    def mass_matrix_theta(self, theta) -> np.ndarray:
        """``M_theta(theta) = diag(J) + S Q S + C Q C`` (N, N) [kg m^2]."""
        theta = np.asarray(theta, dtype=float)
        dtheta = theta[:, None] - theta[None, :]
        return np.diag(self.inertias) + self.Q * np.cos(dtheta)

    def coriolis_theta(self, theta, thetadot) -> np.ndarray:
        """Coriolis/centripetal vector ``W(theta) thetadot^2`` (N,) [N m]."""
        theta = np.asarray(theta, dtype=float)
        thetadot = np.asarray(thetadot, dtype=float)
        W = self.Q * np.sin(theta[:, None] - theta[None, :])
        return W @ thetadot**2

    def friction_forces(self, x, xdot) -> np.ndarray:
        """World-frame friction force on each link CM, (N, 2) [N].

        ``f_i = -R_i diag(c_t_i, c_n_i) R_i^T pdot_i`` with ``R_i`` the rotation by ``theta_i``.
        """
        theta = self.link_angles(x)
        v = self.link_velocities(x, xdot)
        c, s = np.cos(theta), np.sin(theta)
        v_t = c * v[:, 0] + s * v[:, 1]
        v_n = -s * v[:, 0] + c * v[:, 1]
        f_t = -self.c_t * v_t
        f_n = -self.c_n * v_n
        return np.column_stack((c * f_t - s * f_n, s * f_t + c * f_n))

    # ------------------------------------------------------------------ dynamics in x
    def mass_matrix(self, x) -> np.ndarray:
        """Generalised mass matrix ``M_x = blockdiag(H^T M_theta H, m_tot I_2)`` (N+2, N+2)."""
        theta = self.link_angles(x)
        n = self.n_links
        H = self.H
        M = np.zeros((n + 2, n + 2))
        M[:n, :n] = H.T @ self.mass_matrix_theta(theta) @ H
        M[n:, n:] = self.total_mass * np.eye(2)
        return M

    def coriolis(self, x, xdot) -> np.ndarray:
        """Coriolis/centripetal generalised force ``C(x, xdot) xdot`` (N+2,) [N m or N]."""
        theta = self.link_angles(x)
        thetadot = self.link_angular_velocities(xdot)
        n = self.n_links
        c = np.zeros(n + 2)
        c[:n] = self.H.T @ self.coriolis_theta(theta, thetadot)
        return c

    def friction_force(self, x, xdot) -> np.ndarray:
        """Generalised friction force ``F_fric = sum_i J_i^T f_i`` in x coordinates (N+2,)."""
        f = self.friction_forces(x, xdot)
        theta = self.link_angles(x)
        K = self.K
        n = self.n_links
        # (theta, p) coordinates: d pdot_i / d thetadot_j = K_ij (-sin theta_j, cos theta_j)
        F_theta = -np.sin(theta) * (K.T @ f[:, 0]) + np.cos(theta) * (K.T @ f[:, 1])
        F = np.zeros(n + 2)
        F[:n] = self.H.T @ F_theta
        F[n:] = f.sum(axis=0)
        return F

    def bias(self, x, xdot) -> np.ndarray:
        """``h = C(x, xdot) xdot - F_fric(x, xdot)`` (N+2,)."""
        return self.coriolis(x, xdot) - self.friction_force(x, xdot)

    @property
    def actuation_matrix(self) -> np.ndarray:
        """Actuator matrix ``B = [I_{N-1}; 0_{3x(N-1)}]`` (N+2, N-1)."""
        return np.vstack((np.eye(self.n_joints), np.zeros((3, self.n_joints))))

    def forward_dynamics(self, x, xdot, tau) -> np.ndarray:
        """Generalised accelerations ``xddot = M^-1 (B tau - h)`` (N+2,).

        ``tau`` (N-1,) are the joint torques [N m].
        """
        tau = np.asarray(tau, dtype=float).reshape(-1)
        if tau.shape != (self.n_joints,):
            raise ValueError(f"tau must have shape ({self.n_joints},), got {tau.shape}")
        rhs = self.actuation_matrix @ tau - self.bias(x, xdot)
        return np.linalg.solve(self.mass_matrix(x), rhs)

    def partial_linearization(self, x, xdot) -> dict[str, np.ndarray]:
        """Collocated partial feedback linearisation terms.

        Returns a dict with
        ``alpha = m11 - m12 m22^-1 m21`` (N-1, N-1),
        ``zeta = h1 - m12 m22^-1 h2`` (N-1,),
        ``beta`` = first row of ``-m22^-1 m21`` (N-1,), and
        ``f = -m22^-1 h2`` (3,) = ``[f_thetaN, f_x, f_y]``,
        so that with ``tau = alpha v + zeta``: ``qddot = v``,
        ``thetaN_ddot = f[0] + beta . v`` and ``pddot = f[1:]``.
        """
        k = self.n_joints
        M = self.mass_matrix(x)
        h = self.bias(x, xdot)
        m11, m12 = M[:k, :k], M[:k, k:]
        m21, m22 = M[k:, :k], M[k:, k:]
        h1, h2 = h[:k], h[k:]
        m22_inv_m21 = np.linalg.solve(m22, m21)
        m22_inv_h2 = np.linalg.solve(m22, h2)
        return {
            "alpha": m11 - m12 @ m22_inv_m21,
            "zeta": h1 - m12 @ m22_inv_h2,
            "beta": -m22_inv_m21[0, :],
            "f": -m22_inv_h2,
        }

    def joint_torques(self, x, xdot, vartheta) -> np.ndarray:
        """Joint torques ``psi = alpha vartheta + zeta`` (N-1,) [N m].

        ``vartheta`` (N-1,) is the desired joint acceleration [rad/s^2]; applying ``psi``
        gives ``qddot = vartheta``.
        """
        pl = self.partial_linearization(x, xdot)
        return pl["alpha"] @ np.asarray(vartheta, dtype=float) + pl["zeta"]
