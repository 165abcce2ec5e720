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

The CM acceleration of link i follows by differentiating ``p_i`` twice,

    a_i = pddot + sum_j K_ij (thetaddot_j e_j^perp - thetadot_j^2 e_j),

with ``e_j^perp = (-sin theta_j, cos theta_j)``; at ``xddot = 0`` this is the closed-form
``Jdot_i xdot = -sum_j K_ij thetadot_j^2 e_j`` that the added-mass bias needs.

Environments (force laws)
-------------------------
The forces of the ground or of the water on the links are small frozen dataclasses,
``RefViscous``, ``RefCoulomb``, ``RefWater`` and their sum ``RefSum``; a plain list or
tuple of laws is read as their sum. Each law gives, at ``(x, xdot)``:

* ``link_forces(snake, x, xdot)`` (N, 2): WORLD-frame force on each link CM [N], the
  acceleration-independent part (drag for water);
* ``link_torques(snake, x, xdot)`` (N,): torque on each link about its CM [N m],
  acceleration-independent part (water: ``-lambda_2 thd - lambda_3 thd |thd|``);
* ``dissipative_force(snake, x, xdot)`` (N+2,): ``sum_i J_i^T f_i + Jth_i^T tau_i`` of the two;
* ``added_mass(snake, x)`` (N+2, N+2) and ``added_mass_bias(snake, x, xdot)`` (N+2,): the
  acceleration-dependent force is ``-(added_mass xddot + added_mass_bias)``;
* ``generalized_force(snake, x, xdot)`` = ``dissipative_force - added_mass_bias``, so the
  total generalised force of the environment is ``generalized_force - added_mass xddot``;
* ``added_energy(snake, x, xdot)`` [J]: the kinetic energy carried by the added mass.

With an environment ``env`` the equations of motion read

    (M_rigid + added_mass) xddot + C xdot - generalized_force = B tau,

i.e. ``mass_matrix(x, env)`` includes the added mass and
``bias(x, xdot, env) = C xdot - generalized_force``. ``env=None`` is the snake's own
viscous friction ``RefViscous(c_t, c_n)`` (the paper's model), so every method without
``env`` behaves as before.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

#: Default gravitational acceleration normal to the plane [m/s^2].
STANDARD_GRAVITY = 9.81


def _as_vector(value, n: int, name: str) -> np.ndarray:
    """Return ``value`` as a read-only float array of shape ``(n,)``."""
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    arr.setflags(write=False)
    return arr


def _frozen(arr: np.ndarray) -> np.ndarray:
    """Mark a (cached) constant array read-only and return it."""
    arr.setflags(write=False)
    return arr


def _coefficient(value, name: str) -> np.ndarray:
    """Validate a force-law coefficient: one number or one per link, finite and >= 0.

    Returns a read-only 1-D float array (length 1 or N; broadcast by ``_per_link``).
    """
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    if np.any(arr < 0):
        raise ValueError(f"{name} must be >= 0, got {arr}")
    arr.setflags(write=False)
    return arr


def _per_link(arr: np.ndarray, n: int, name: str) -> np.ndarray:
    """Broadcast a validated coefficient (length 1 or n) to shape (n,)."""
    if arr.shape[0] == 1:
        return np.full(n, arr[0])
    if arr.shape[0] != n:
        raise ValueError(f"{name} must be one number or one per link ({n}), got {arr.shape[0]}")
    return arr


@dataclass(frozen=True)
class ReferenceSnake:
    """Closed-form dynamics of a planar N-link snake robot.

    Its own ``c_t``, ``c_n`` give the default environment (the paper's viscous friction);
    every dynamics method also takes ``env=`` (a force law below, or a list of them).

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

    @cached_property
    def K(self) -> np.ndarray:
        """Constant (N, N) matrix with ``p_i = p + sum_j K_ij (cos theta_j, sin theta_j)`` [m]."""
        n = self.n_links
        L = self.lengths
        A = np.tril(np.ones((n, n)), -1) * L[None, :] + np.diag(0.5 * L)
        P = np.eye(n) - np.outer(np.ones(n), self.masses) / self.total_mass
        return _frozen(P @ A)

    @cached_property
    def Q(self) -> np.ndarray:
        """Constant symmetric (N, N) matrix ``K^T diag(m) K`` [kg m^2]."""
        K = self.K
        return _frozen(K.T @ (self.masses[:, None] * K))

    @cached_property
    def H(self) -> np.ndarray:
        """Constant (N, N) map ``theta = H [q; theta_N]`` (upper-triangular ones)."""
        return _frozen(np.triu(np.ones((self.n_links, self.n_links))))

    @cached_property
    def T(self) -> np.ndarray:
        """Constant (N+2, N+2) map ``(theta, p) = T x`` (and the same for velocities)."""
        n = self.n_links
        T = np.zeros((n + 2, n + 2))
        T[:n, :n] = self.H
        T[n:, n:] = np.eye(2)
        return _frozen(T)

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

    def link_angle_jacobian(self) -> np.ndarray:
        """Constant Jacobian ``d thetadot / d xdot`` (N, N+2) = ``[H, 0]`` [1]."""
        n = self.n_links
        return np.hstack((self.H, np.zeros((n, 2))))

    def link_frames(self, x) -> tuple[np.ndarray, np.ndarray]:
        """WORLD-frame unit tangents ``t_i`` and normals ``n_i`` of the links, each (N, 2).

        ``t_i = (cos theta_i, sin theta_i)`` (tail to head), ``n_i = (-sin theta_i, cos theta_i)``.
        """
        theta = self.link_angles(x)
        c, s = np.cos(theta), np.sin(theta)
        return np.column_stack((c, s)), np.column_stack((-s, c))

    def link_accelerations(self, x, xdot, xddot=None) -> np.ndarray:
        """Link CM accelerations in the world frame, (N, 2) [m/s^2], in closed form.

        ``a_i = pddot + sum_j K_ij (thetaddot_j e_j^perp - thetadot_j^2 e_j)``. With
        ``xddot=None`` (zero) this is ``Jdot_i xdot = -sum_j K_ij thetadot_j^2 e_j``.
        """
        theta, _ = self._split(x)
        thetadot, _ = self._split(xdot)
        if xddot is None:
            thetadd, pdd = np.zeros(self.n_links), np.zeros(2)
        else:
            thetadd, pdd = self._split(xddot)
        K = self.K
        c, s = np.cos(theta), np.sin(theta)
        w2 = thetadot**2
        ax = pdd[0] - K @ (s * thetadd + c * w2)
        ay = pdd[1] + K @ (c * thetadd - s * w2)
        return np.column_stack((ax, ay))

    def generalized_link_force(self, x, forces, torques=None) -> np.ndarray:
        """Generalised force ``sum_i J_i^T f_i + Jth_i^T tau_i`` in x coordinates (N+2,).

        ``forces`` (N, 2) are WORLD-frame forces at the link CMs [N], ``torques`` (N,) torques
        on the links about their CMs [N m] (``None``: zero).
        """
        f = np.asarray(forces, dtype=float)
        theta = self.link_angles(x)
        K = self.K
        n = self.n_links
        # (theta, p) coordinates: d pdot_i / d thetadot_j = K_ij (-sin theta_j, cos theta_j)
        F_theta = -np.sin(theta) * (K.T @ f[:, 0]) + np.cos(theta) * (K.T @ f[:, 1])
        if torques is not None:
            F_theta = F_theta + np.asarray(torques, dtype=float)
        F = np.zeros(n + 2)
        F[:n] = self.H.T @ F_theta
        F[n:] = f.sum(axis=0)
        return F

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
    def environment(self, env=None):
        """The force law used for ``env``: ``None`` is the snake's own viscous friction
        ``RefViscous(c_t, c_n)``; a list or tuple of laws is their ``RefSum``."""
        if env is None:
            return RefViscous(self.c_t, self.c_n)
        if isinstance(env, (list, tuple)):
            return RefSum(tuple(env))
        return env

    def rigid_mass_matrix(self, x) -> np.ndarray:
        """Rigid-body mass matrix ``blockdiag(H^T M_theta H, m_tot I_2)`` (N+2, N+2)."""
        theta = self.link_angles(x)
        n = self.n_links
        H = self.H
        M = np.zeros((n + 2, n + 2))
        M[:n, :n] = H.T @ self.mass_matrix_theta(theta) @ H
        M[n:, n:] = self.total_mass * np.eye(2)
        return M

    def mass_matrix(self, x, env=None) -> np.ndarray:
        """Generalised mass matrix (N+2, N+2): rigid part plus the environment's added mass.

        Units per block: [kg m^2] (angles), [kg m] (angle-position), [kg] (positions).
        """
        return self.rigid_mass_matrix(x) + self.environment(env).added_mass(self, x)

    def coriolis(self, x, xdot) -> np.ndarray:
        """Coriolis/centripetal generalised force ``C(x, xdot) xdot`` (N+2,) [N m or N]."""
        theta = self.link_angles(x)
        thetadot = self.link_angular_velocities(xdot)
        n = self.n_links
        c = np.zeros(n + 2)
        c[:n] = self.H.T @ self.coriolis_theta(theta, thetadot)
        return c

    def friction_force(self, x, xdot) -> np.ndarray:
        """Generalised friction force ``F_fric = sum_i J_i^T f_i`` in x coordinates (N+2,).

        The snake's own viscous friction (``c_t``, ``c_n``), whatever the environment.
        """
        return self.generalized_link_force(x, self.friction_forces(x, xdot))

    def environment_force(self, x, xdot, env=None) -> np.ndarray:
        """Acceleration-independent generalised force of the environment (N+2,).

        The environment's total generalised force is this minus ``added_mass @ xddot``.
        """
        return self.environment(env).generalized_force(self, x, xdot)

    def bias(self, x, xdot, env=None) -> np.ndarray:
        """``h = C(x, xdot) xdot - environment_force(x, xdot, env)`` (N+2,).

        With ``env=None``: ``C xdot - F_fric`` (the paper's viscous friction).
        """
        return self.coriolis(x, xdot) - self.environment_force(x, xdot, env)

    def energy(self, x, xdot, env=None) -> float:
        """Rigid kinetic energy plus the environment's added-mass energy [J].

        For water: ``T + sum_i 1/2 mu_n,i v_rn,i^2 + sum_i 1/2 lambda_1,i thetadot_i^2``
        (``v_rn`` relative to the current). With no current and no torques its rate is
        ``xdot . dissipative_force <= 0``.
        """
        return self.kinetic_energy(x, xdot) + float(
            self.environment(env).added_energy(self, x, xdot)
        )

    @property
    def actuation_matrix(self) -> np.ndarray:
        """Actuator matrix ``B = [I_{N-1}; 0_{3x(N-1)}]`` (N+2, N-1)."""
        return np.vstack((np.eye(self.n_joints), np.zeros((3, self.n_joints))))

    def forward_dynamics(self, x, xdot, tau, env=None) -> np.ndarray:
        """Generalised accelerations ``xddot = M^-1 (B tau - h)`` (N+2,).

        ``tau`` (N-1,) are the joint torques [N m]; ``M`` and ``h`` include ``env``.
        """
        tau = np.asarray(tau, dtype=float).reshape(-1)
        if tau.shape != (self.n_joints,):
            raise ValueError(f"tau must have shape ({self.n_joints},), got {tau.shape}")
        env = self.environment(env)
        rhs = self.actuation_matrix @ tau - self.bias(x, xdot, env)
        return np.linalg.solve(self.mass_matrix(x, env), rhs)

    def partial_linearization(self, x, xdot, env=None) -> dict[str, np.ndarray]:
        """Collocated partial feedback linearisation terms (paper (14)-(18)).

        From the full ``M`` and ``h`` (added mass included), returns a dict with
        ``alpha = m11 - m12 m22^-1 m21`` (N-1, N-1),
        ``zeta = h1 - m12 m22^-1 h2`` (N-1,),
        ``coupling = -m22^-1 m21`` (3, N-1),
        ``beta`` = first row of ``coupling`` (N-1,), and
        ``f = -m22^-1 h2`` (3,) = ``[f_thetaN, f_x, f_y]``,
        so that with ``tau = alpha v + zeta``: ``qddot = v`` and
        ``[thetaN_ddot, pddot] = f + coupling v``. Without added mass the last two rows of
        ``coupling`` vanish (``pddot = f[1:]``, as in the paper); with water's added mass
        they do not.
        """
        k = self.n_joints
        env = self.environment(env)
        M = self.mass_matrix(x, env)
        h = self.bias(x, xdot, env)
        m11, m12 = M[:k, :k], M[:k, k:]
        m21, m22 = M[k:, :k], M[k:, k:]
        h1, h2 = h[:k], h[k:]
        m22_inv_m21 = np.linalg.solve(m22, m21)
        m22_inv_h2 = np.linalg.solve(m22, h2)
        return {
            "alpha": m11 - m12 @ m22_inv_m21,
            "zeta": h1 - m12 @ m22_inv_h2,
            "beta": -m22_inv_m21[0, :],
            "coupling": -m22_inv_m21,
            "f": -m22_inv_h2,
        }

    def joint_torques(self, x, xdot, vartheta, env=None) -> np.ndarray:
        """Joint torques ``psi = alpha vartheta + zeta`` (N-1,) [N m].

        ``vartheta`` (N-1,) is the desired joint acceleration [rad/s^2]; applying ``psi``
        gives ``qddot = vartheta`` (in the environment ``env``).
        """
        pl = self.partial_linearization(x, xdot, env)
        return pl["alpha"] @ np.asarray(vartheta, dtype=float) + pl["zeta"]


# =========================================================================== force laws
class _ForceLaw:
    """Common part of the force laws: defaults for laws without torque or added mass.

    All methods take the ``ReferenceSnake`` first, then ``x`` (N+2,) and ``xdot`` (N+2,).
    Forces are WORLD-frame, at the link CMs, links tail first.
    """

    def link_forces(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def link_torques(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        """Torques on the links about their CMs (N,) [N m]: none by default."""
        return np.zeros(snake.n_links)

    def dissipative_force(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        """``sum_i J_i^T f_i + Jth_i^T tau_i`` of ``link_forces`` and ``link_torques`` (N+2,)."""
        return snake.generalized_link_force(
            x, self.link_forces(snake, x, xdot), self.link_torques(snake, x, xdot)
        )

    def added_mass(self, snake: ReferenceSnake, x) -> np.ndarray:
        """Added-mass matrix (N+2, N+2): none by default."""
        return np.zeros((snake.nv, snake.nv))

    def added_mass_bias(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        """Acceleration-independent part of the added-mass reaction (N+2,): none by default."""
        return np.zeros(snake.nv)

    def generalized_force(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        """``dissipative_force - added_mass_bias`` (N+2,); the total generalised force of the
        environment is this minus ``added_mass(snake, x) @ xddot``."""
        return self.dissipative_force(snake, x, xdot) - self.added_mass_bias(snake, x, xdot)

    def added_energy(self, snake: ReferenceSnake, x, xdot) -> float:
        """Kinetic energy of the added mass [J]: none by default."""
        return 0.0


def _to_world(t: np.ndarray, n: np.ndarray, f_t: np.ndarray, f_n: np.ndarray) -> np.ndarray:
    """World-frame (N, 2) forces from their link-frame components."""
    return f_t[:, None] * t + f_n[:, None] * n


@dataclass(frozen=True, eq=False)
class RefViscous(_ForceLaw):
    """Viscous anisotropic friction (paper (10)-(11)).

    In link i's frame ``f_i = -[c_t,i v_t, c_n,i v_n]`` with ``v_t = t_i . v_i``,
    ``v_n = n_i . v_i`` (``v_i`` the WORLD CM velocity of link i).

    Attributes: ``c_t``, ``c_n`` [N s/m], each one number or one per link, >= 0.
    """

    c_t: np.ndarray = 0.0
    c_n: np.ndarray = 0.0

    def __post_init__(self) -> None:
        for name in ("c_t", "c_n"):
            object.__setattr__(self, name, _coefficient(getattr(self, name), name))

    def link_forces(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        """WORLD-frame friction force on each link CM (N, 2) [N]."""
        nl = snake.n_links
        t, n = snake.link_frames(x)
        v = snake.link_velocities(x, xdot)
        v_t, v_n = np.sum(t * v, axis=1), np.sum(n * v, axis=1)
        c_t, c_n = _per_link(self.c_t, nl, "c_t"), _per_link(self.c_n, nl, "c_n")
        return _to_world(t, n, -c_t * v_t, -c_n * v_n)


@dataclass(frozen=True, eq=False)
class RefCoulomb(_ForceLaw):
    """Smoothed Coulomb friction on the ground (Liljebäck et al. 2013, ch. 2).

    In link i's frame ``f_i = -m_i g [mu_t,i s(v_t), mu_n,i s(v_n)]`` with
    ``s(v) = tanh(v / eps)``, the smooth stand-in for the set-valued ``sgn``.

    Attributes
    ----------
    mu_t, mu_n : tangential and normal friction coefficients [1], one or one per link, >= 0.
    eps : smoothing velocity [m/s], > 0; ``|s(v) - sgn(v)| <= 2 exp(-2 |v| / eps)``.
    g : gravitational acceleration normal to the plane [m/s^2], >= 0 (default 9.81).
    """

    mu_t: np.ndarray = 0.0
    mu_n: np.ndarray = 0.0
    eps: float = 1e-3
    g: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        for name in ("mu_t", "mu_n"):
            object.__setattr__(self, name, _coefficient(getattr(self, name), name))
        eps, g = float(self.eps), float(self.g)
        if not (np.isfinite(eps) and eps > 0):
            raise ValueError(f"eps must be finite and > 0 [m/s], got {self.eps}")
        if not (np.isfinite(g) and g >= 0):
            raise ValueError(f"g must be finite and >= 0 [m/s^2], got {self.g}")
        object.__setattr__(self, "eps", eps)
        object.__setattr__(self, "g", g)

    def link_forces(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        """WORLD-frame Coulomb friction force on each link CM (N, 2) [N]."""
        nl = snake.n_links
        t, n = snake.link_frames(x)
        v = snake.link_velocities(x, xdot)
        v_t, v_n = np.sum(t * v, axis=1), np.sum(n * v, axis=1)
        w = snake.masses * self.g
        f_t = -w * _per_link(self.mu_t, nl, "mu_t") * np.tanh(v_t / self.eps)
        f_n = -w * _per_link(self.mu_n, nl, "mu_n") * np.tanh(v_n / self.eps)
        return _to_world(t, n, f_t, f_n)


@dataclass(frozen=True, eq=False)
class RefWater(_ForceLaw):
    """Water (Kelasidi, Pettersen, Gravdahl, Liljebäck, ICRA 2014, their simplification).

    With the constant WORLD current ``V_c`` and ``v_r = v_i - V_c``,
    ``v_rt = t_i . v_r``, ``v_rn = n_i . v_r``, per link i:

    * drag, link frame: ``f_D = -[c_t v_rt + c_t2 |v_rt| v_rt, c_n v_rn + c_n2 |v_rn| v_rn]``;
    * added mass along the normal only: ``F_A = -mu_n n_i d/dt(v_rn)`` with
      ``d/dt v_rn = n_i . a_i - thd_i t_i . (v_i - V_c)``; in the equations of motion it is
      ``mu_n J_n^T J_n`` in the mass matrix (``J_n = n_i^T J_i``) and
      ``mu_n J_n^T (n_i . Jdot_i xdot - thd_i t_i . (v_i - V_c))`` in the bias;
    * fluid torque: ``tau_i = -lambda_1 thdd_i - lambda_2 thd_i - lambda_3 thd_i |thd_i|``,
      ``lambda_1`` entering the mass matrix as ``lambda_1 H_i^T H_i`` (row i of ``[H, 0]``).

    Attributes (each one number or one per link, >= 0)
    ----------
    c_t, c_n : linear drag [N s/m].  c_t2, c_n2 : quadratic drag [N s^2/m^2].
    mu_n : normal added mass [kg].  lambda_1 : added moment of inertia [kg m^2].
    lambda_2 : linear torque damping [kg m^2/s].  lambda_3 : quadratic torque damping [kg m^2].
    current : constant current ``V_c`` (2,) in WORLD [m/s].
    """

    c_t: np.ndarray = 0.0
    c_n: np.ndarray = 0.0
    c_t2: np.ndarray = 0.0
    c_n2: np.ndarray = 0.0
    mu_n: np.ndarray = 0.0
    lambda_1: np.ndarray = 0.0
    lambda_2: np.ndarray = 0.0
    lambda_3: np.ndarray = 0.0
    current: np.ndarray = field(default_factory=lambda: np.zeros(2))

    _COEFFICIENTS = ("c_t", "c_n", "c_t2", "c_n2", "mu_n", "lambda_1", "lambda_2", "lambda_3")

    def __post_init__(self) -> None:
        for name in self._COEFFICIENTS:
            object.__setattr__(self, name, _coefficient(getattr(self, name), name))
        current = np.array(self.current, dtype=float).reshape(-1)
        if current.shape != (2,) or not np.all(np.isfinite(current)):
            raise ValueError(f"current must be a finite (2,) vector [m/s], got {self.current}")
        current.setflags(write=False)
        object.__setattr__(self, "current", current)

    @classmethod
    def from_fluid(
        cls, rho, C_f, C_d, C_m, a, b, l, current=(0.0, 0.0), drag: str = "quadratic"
    ) -> RefWater:
        """Water law with the coefficients of ``water_coefficients`` (see there)."""
        return cls(**water_coefficients(rho, C_f, C_d, C_m, a, b, l, drag=drag), current=current)

    def _get(self, name: str, n: int) -> np.ndarray:
        return _per_link(getattr(self, name), n, name)

    def _relative(self, snake: ReferenceSnake, x, xdot):
        t, n = snake.link_frames(x)
        v_r = snake.link_velocities(x, xdot) - self.current[None, :]
        return t, n, np.sum(t * v_r, axis=1), np.sum(n * v_r, axis=1)

    def link_forces(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        """WORLD-frame drag force on each link CM (N, 2) [N] (added mass excluded)."""
        nl = snake.n_links
        t, n, v_rt, v_rn = self._relative(snake, x, xdot)
        f_t = -(self._get("c_t", nl) * v_rt + self._get("c_t2", nl) * np.abs(v_rt) * v_rt)
        f_n = -(self._get("c_n", nl) * v_rn + self._get("c_n2", nl) * np.abs(v_rn) * v_rn)
        return _to_world(t, n, f_t, f_n)

    def link_torques(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        """Fluid damping torque ``-lambda_2 thd - lambda_3 thd |thd|`` on each link (N,) [N m]."""
        nl = snake.n_links
        w = snake.link_angular_velocities(xdot)
        return -(self._get("lambda_2", nl) * w + self._get("lambda_3", nl) * np.abs(w) * w)

    def normal_jacobians(self, snake: ReferenceSnake, x) -> np.ndarray:
        """``J_n,i = n_i^T J_i`` (N, N+2) [m]: ``v_n,i = J_n,i xdot``."""
        _, n = snake.link_frames(x)
        return np.einsum("ia,iak->ik", n, snake.link_jacobians(x))

    def added_mass(self, snake: ReferenceSnake, x) -> np.ndarray:
        """``sum_i mu_n,i J_n,i^T J_n,i + lambda_1,i Jth_i^T Jth_i`` (N+2, N+2)."""
        nl = snake.n_links
        Jn = self.normal_jacobians(snake, x)
        Jth = snake.link_angle_jacobian()
        mu, lam = self._get("mu_n", nl), self._get("lambda_1", nl)
        return Jn.T @ (mu[:, None] * Jn) + Jth.T @ (lam[:, None] * Jth)

    def added_mass_bias(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        """``sum_i mu_n,i J_n,i^T (n_i . Jdot_i xdot - thd_i t_i . (v_i - V_c))`` (N+2,)."""
        nl = snake.n_links
        t, n, v_rt, _ = self._relative(snake, x, xdot)
        a0 = snake.link_accelerations(x, xdot)  # Jdot_i xdot, closed form
        w = snake.link_angular_velocities(xdot)
        dvrn0 = np.sum(n * a0, axis=1) - w * v_rt
        return self.normal_jacobians(snake, x).T @ (self._get("mu_n", nl) * dvrn0)

    def added_energy(self, snake: ReferenceSnake, x, xdot) -> float:
        """``sum_i 1/2 mu_n,i v_rn,i^2 + 1/2 lambda_1,i thd_i^2`` [J]."""
        nl = snake.n_links
        _, _, _, v_rn = self._relative(snake, x, xdot)
        w = snake.link_angular_velocities(xdot)
        return float(
            0.5 * np.sum(self._get("mu_n", nl) * v_rn**2)
            + 0.5 * np.sum(self._get("lambda_1", nl) * w**2)
        )


@dataclass(frozen=True, eq=False)
class RefSum(_ForceLaw):
    """Sum of force laws: forces, torques, added masses and energies add.

    Attributes: ``laws``, a tuple of force laws (a list is accepted and stored as a tuple).
    """

    laws: tuple = ()

    def __post_init__(self) -> None:
        if not isinstance(self.laws, Sequence):
            raise ValueError("laws must be a sequence of force laws")
        object.__setattr__(self, "laws", tuple(self.laws))

    def _sum(self, method: str, snake: ReferenceSnake, *args):
        parts = [getattr(law, method)(snake, *args) for law in self.laws]
        return sum(parts[1:], parts[0]) if parts else None

    def link_forces(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        out = self._sum("link_forces", snake, x, xdot)
        return np.zeros((snake.n_links, 2)) if out is None else out

    def link_torques(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        out = self._sum("link_torques", snake, x, xdot)
        return np.zeros(snake.n_links) if out is None else out

    def added_mass(self, snake: ReferenceSnake, x) -> np.ndarray:
        out = self._sum("added_mass", snake, x)
        return np.zeros((snake.nv, snake.nv)) if out is None else out

    def added_mass_bias(self, snake: ReferenceSnake, x, xdot) -> np.ndarray:
        out = self._sum("added_mass_bias", snake, x, xdot)
        return np.zeros(snake.nv) if out is None else out

    def added_energy(self, snake: ReferenceSnake, x, xdot) -> float:
        return float(sum(law.added_energy(snake, x, xdot) for law in self.laws))


# =========================================================================== water helper
def water_coefficients(rho, C_f, C_d, C_m, a, b, l, drag: str = "quadratic") -> dict:
    """Hydrodynamic coefficients of elliptic-cylinder links, as written in NOTES.md.

    Inputs (SI; ``a``, ``b``, ``l`` may be per-link arrays):
    ``rho`` fluid density [kg/m^3]; ``C_f`` skin-friction, ``C_d`` drag and ``C_m``
    added-mass coefficients [1]; ``a``, ``b`` half-axes of the elliptic cross-section [m]
    (``a`` the one across the normal flow); ``l`` HALF the link length [m] (link = 2l).

    The formulas (Kelasidi et al. 2014 as quoted in NOTES.md), with the SI units they
    actually produce:

    * ``C_T = 0.5 rho pi C_f (a+b)/2 * 2l``      [kg/m]      (= N s^2/m^2)
    * ``C_N = 0.5 rho C_d 2a * 2l``              [kg/m]      (= N s^2/m^2)
    * ``mu_n = rho pi C_m a^2 * 2l``             [kg]
    * ``lambda_1 = 1/12 rho pi C_m (a^2-b^2)^2 l^3``  [kg m^4]  (!= kg m^2 it should be)
    * ``lambda_2 = 1/6 rho pi C_f (a+b) l^3``    [kg m]      (!= kg m^2/s it should be)
    * ``lambda_3 = 1/8 rho pi C_f (a+b) l^4``    [kg m^2]    (consistent)

    ``C_T``, ``C_N`` are dimensionally QUADRATIC drag coefficients (0.5 rho C A), so with
    ``drag="quadratic"`` (default) they are returned as ``c_t2``, ``c_n2`` with
    ``c_t = c_n = 0``; ``drag="linear"`` puts the same numbers in ``c_t``, ``c_n`` (NOTES.md's
    literal reading, units mismatched) with ``c_t2 = c_n2 = 0``. Returns a dict with the
    eight keys of ``RefWater``'s coefficients; values are arrays (broadcast of the inputs).
    """
    if drag not in ("quadratic", "linear"):
        raise ValueError(f"drag must be 'quadratic' or 'linear', got {drag!r}")
    vals = [np.asarray(v, dtype=float) for v in (rho, C_f, C_d, C_m, a, b, l)]
    for name, v in zip(("rho", "C_f", "C_d", "C_m", "a", "b", "l"), vals):
        if not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ValueError(f"{name} must be finite and >= 0, got {v}")
    rho, C_f, C_d, C_m, a, b, l = vals
    C_T = 0.5 * rho * np.pi * C_f * (a + b) / 2.0 * 2.0 * l
    C_N = 0.5 * rho * C_d * 2.0 * a * 2.0 * l
    zero = np.zeros_like(C_T)
    out = {
        "c_t": C_T if drag == "linear" else zero,
        "c_n": C_N if drag == "linear" else zero,
        "c_t2": C_T if drag == "quadratic" else zero,
        "c_n2": C_N if drag == "quadratic" else zero,
        "mu_n": rho * np.pi * C_m * a**2 * 2.0 * l,
        "lambda_1": rho * np.pi * C_m * (a**2 - b**2) ** 2 * l**3 / 12.0,
        "lambda_2": rho * np.pi * C_f * (a + b) * l**3 / 6.0,
        "lambda_3": rho * np.pi * C_f * (a + b) * l**4 / 8.0,
    }
    return {k: np.broadcast_to(v, C_T.shape).copy() for k, v in out.items()}
