"""The paper's coordinates (x, xdot) and Pinocchio's (q, v): one source of truth.

State layout (length N + 2, N links, N - 1 joints), as in eq. (1) of the paper::

    x = [q_1, ..., q_{N-1}, theta_N, p_x, p_y]

* q_i = theta_i - theta_{i+1} [rad]: joint angles, link 1 the tail, link N the head;
* theta_N [rad]: absolute head angle, world x-axis to the head's forward tangent;
* (p_x, p_y) [m]: the robot's (mass-weighted) centre of mass in the world frame.

``xdot`` is its time derivative ([rad/s], [m/s]). Use :class:`StateLayout`
for the slices instead of raw indices.

Pinocchio's configuration ``q = [X, Y, cos(phi), sin(phi), joints...]`` puts
the root link's frame at (X, Y) with angle phi; ``v = [v_x, v_y, omega,
joint rates...]`` has (v_x, v_y) in the root's LOCAL frame. :class:`StateMap`
converts between the two; the map of velocities ``xdot = T(q) v`` is linear
and invertible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import StateError
from .model import SnakeModel

__all__ = ["PlanarChain", "StateLayout", "StateMap", "check_vector"]


@dataclass(frozen=True)
class StateLayout:
    """Named slices of the paper's state vector x (and of xdot, xddot).

    Attributes:
        n_links: Number of links N.
    """

    n_links: int

    @property
    def n_joints(self) -> int:
        """Number of joints N - 1."""
        return self.n_links - 1

    @property
    def size(self) -> int:
        """Length of x: N + 2."""
        return self.n_links + 2

    @property
    def q(self) -> slice:
        """Joint angles q_1..q_{N-1} (the actuated shape variables q_a)."""
        return slice(0, self.n_joints)

    @property
    def theta_n(self) -> int:
        """Index of the head angle theta_N."""
        return self.n_joints

    @property
    def p(self) -> slice:
        """CM position (p_x, p_y)."""
        return slice(self.n_joints + 1, self.n_joints + 3)

    @property
    def unactuated(self) -> slice:
        """The unactuated position variables q_u = (theta_N, p_x, p_y)."""
        return slice(self.n_joints, self.n_joints + 3)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
        """Return (q, theta_N, p) views of a state vector."""
        return x[self.q], float(x[self.theta_n]), x[self.p]

    def join(self, q, theta_n: float, p) -> np.ndarray:
        """Assemble x from joint angles, head angle and CM position."""
        x = np.empty(self.size)
        x[self.q] = q
        x[self.theta_n] = theta_n
        x[self.p] = p
        return x


def check_vector(value, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``size`` or raise StateError."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,):
        # the common case, cheaply: a sum of finite numbers is finite unless it overflows
        # (then the full check below decides)
        if math.isfinite(value.sum()):
            return value
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise StateError(f"{name} must be a vector of {size} numbers, got {value!r}") from None
    if arr.shape != (size,):
        raise StateError(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise StateError(f"{name} has non-finite entries: {arr}")
    return arr


class PlanarChain:
    """The link CMs' planar kinematics in numpy, from constants read off Pinocchio once.

    Every link's CM frame has its z-axis along the plane normal and its x-axis at the
    absolute link angle theta_i (see :mod:`snake_pin.model`), and every joint is fixed
    in both links it joins. So, writing a 2-vector (a, b) as the complex number a + ib,
    the CM of link i and its velocity are, with theta = U x[:N] and thetadot = U xdot[:N],

        c_i = p + sum_j lam[i, j] exp(i theta_j),
        cdot_i = pdot + sum_j Z[i, j] thetadot_j,   Z[i, j] = i lam[i, j] exp(i theta_j),

    where the constant ``lam`` holds the in-plane positions of the joints in the link
    CM frames, mass-weighted so that sum_i m_i c_i = m p (see :meth:`__init__`).
    (v_t + i v_n) of link i is exp(-i theta_i) cdot_i, and a force F_i (WORLD) at the
    CM of link i does the virtual work Re(conj(F_i) dc_i), i.e. the generalised force
    Re(F^H Z) on theta. Nothing here loops over links.

    Args:
        snake_model: The loaded model (chain order, CM frames, masses).

    Attributes:
        n_links: N.
        masses: Link masses [kg], tail first; total_mass their sum.
        U: (N, N) with theta = U x[:N] (theta_i = theta_N + sum_{j >= i} q_j).
        lam: (N, N) complex [m], as above.
    """

    def __init__(self, snake_model: SnakeModel):
        model = snake_model.model
        n = snake_model.n_links
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        pin.updateFramePlacements(model, data)

        def in_cm_frame(link: int, point: np.ndarray) -> complex:
            frame = data.oMf[snake_model.cm_frame_ids[link]]
            local = frame.rotation.T @ (point - frame.translation)
            return complex(local[0], local[1])

        # joint k (between links k and k+1, 0-based) in the CM frames of both links:
        # head_side[k] in link k, tail_side[k] in link k + 1
        joints = [np.array(data.oMi[j].translation) for j in snake_model.joint_ids]
        head_side = np.array([in_cm_frame(k, o) for k, o in enumerate(joints)])
        tail_side = np.array([in_cm_frame(k + 1, o) for k, o in enumerate(joints)])
        self.n_links = n
        self.masses = np.array(snake_model.masses, dtype=float)
        self.total_mass = float(self.masses.sum())
        # D_k = c_{k+1} - c_k = E_k head_side_k - E_{k+1} tail_side_k (E = exp(i theta)),
        # c_i = p + sum_k W[i, k] D_k with W[i, k] = [k < i] - (sum_{l > k} m_l) / m
        k = np.arange(n - 1)
        mu = (self.total_mass - np.cumsum(self.masses)[:-1]) / self.total_mass
        W = (k[None, :] < np.arange(n)[:, None]).astype(float) - mu[None, :]
        lam = np.zeros((n, n), dtype=complex)
        lam[:, :-1] += W * head_side[None, :]
        lam[:, 1:] -= W * tail_side[None, :]
        self.lam = lam
        self._lam_i = 1j * lam
        U = np.triu(np.ones((n, n)))
        U[:, -1] = 1.0
        self.U = U
        # friction() works with i head_side, i tail_side and mu (O(N), no N x N arrays);
        # so does the generated scalar code (snake_pin.linearization.scalar_linearization)
        self._head_a = 1j * head_side
        self._tail_a = 1j * tail_side
        self._mu_a = mu
        self._mu_c = mu.astype(complex)
        self._head_i = self._head_a.tolist()
        self._tail_i = self._tail_a.tolist()
        self._mu = mu.tolist()

    def angles(self, x: np.ndarray) -> np.ndarray:
        """Absolute link angles theta (N,) [rad] of the state x."""
        return self.U @ x[: self.n_links]

    def positions(self, x: np.ndarray) -> np.ndarray:
        """Link CM positions c_i (N,) complex [m], WORLD frame."""
        n = self.n_links
        return self.lam @ np.exp(1j * (self.U @ x[:n])) + complex(x[n], x[n + 1])

    def cm_jacobian(self, x: np.ndarray) -> np.ndarray:
        """Z = d c / d theta (N, N) complex [m/rad]: cdot = pdot + Z thetadot."""
        return self._lam_i * np.exp(1j * (self.U @ x[: self.n_links]))

    def velocities(self, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """Link CM velocities cdot_i (N,) complex [m/s], WORLD frame."""
        n = self.n_links
        return self.cm_jacobian(x) @ (self.U @ xdot[:n]) + complex(xdot[n], xdot[n + 1])

    def tangent_velocities(self, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """v_t + i v_n (N,) complex [m/s]: CM velocities in the link (CM-frame) axes."""
        return self.velocities(x, xdot) * np.exp(-1j * self.angles(x))

    def friction(
        self, x: np.ndarray, xdot: np.ndarray, neg_c: np.ndarray
    ) -> tuple[np.ndarray, complex]:
        """Viscous link friction: generalised force on the link angles and the total force.

        O(N), with D_k = c_{k+1} - c_k = E_k a_k - E_{k+1} b_k (E = exp(i theta); a_k, b_k
        the joint k in the CM frames of links k and k + 1):
        cdot_i = pdot - mu . Ddot + sum_{k < i} Ddot_k; the local force on link i is
        -(c_t v_t, c_n v_n) with v_t + i v_n = conj(E_i) cdot_i, E_i times it in WORLD; and
        the virtual work of the forces F_i through dD_k is Re(conj(G_k) dD_k),
        G_k = sum_{i > k} F_i - mu_k sum_i F_i.

        Args:
            x, xdot: State and its derivative.
            neg_c: (2N,) [-c_t1, -c_n1, -c_t2, ...] [N s/m], applied to the interleaved
                (real, imaginary) parts of v_t + i v_n.

        Returns:
            Q (N,) [N m], the generalised friction force on theta (sum_i J_i^T f_i), and
            the total friction force sum_i f_i (complex, WORLD) [N].
        """
        n = self.n_links
        theta = self.U @ x[:n]
        rate = self.U @ xdot[:n]
        E = np.exp(1j * theta)
        EA = E[:-1] * self._head_a
        EB = E[1:] * self._tail_a
        Dd = rate[:-1] * EA - rate[1:] * EB
        cdot = np.empty(n, dtype=complex)
        cdot[0] = 0.0
        np.add.accumulate(Dd, out=cdot[1:])  # (np.cumsum's wrapper costs 3x here)
        cdot += complex(xdot[n], xdot[n + 1]) - np.dot(self._mu_c, Dd)
        local = ((cdot * E.conj()).view(np.float64) * neg_c).view(np.complex128)
        F = local * E
        total = complex(np.add.reduce(F))
        G = (np.add.accumulate(F[:0:-1])[::-1] - self._mu_a * total).conj()
        Q = np.zeros(n)
        Q[:-1] = (G * EA).real
        Q[1:] -= (G * EB).real
        return Q, total


class StateMap:
    """Maps between the paper's (x, xdot) and Pinocchio's (q, v) for one snake.

    Args:
        snake_model: The loaded model (chain order, signs and offsets).
        data: Pinocchio data to use as scratch space (owned by the caller).

    Attributes:
        chain: The :class:`PlanarChain` of the link CMs.
        G, G_inv: (N, N) constant maps w_pin = v[2:] = G xdot[:N] and back.
        P: (N, N) U G^-1: thetadot = P w_pin (so P^T turns a force on the link angles
            into one on w_pin).
        joint_pos: Position of each paper joint among Pinocchio's joints (v[3:]).
    """

    def __init__(self, snake_model: SnakeModel, data: pin.Data):
        self.sm = snake_model
        self.model = snake_model.model
        self.data = data
        self.layout = StateLayout(snake_model.n_links)
        model = self.model
        self.d = snake_model.joint_sign
        self.c = snake_model.joint_offset
        self.head_path = snake_model.head_path
        self.head_offset = snake_model.head_offset
        joints = [model.joints[j] for j in snake_model.joint_ids]
        self.v_index = np.array([j.idx_v for j in joints])
        bounded = [i for i, j in enumerate(joints) if j.nq == 1]
        unbounded = [i for i, j in enumerate(joints) if j.nq == 2]
        self._bounded = np.array(bounded, dtype=int)
        self._bounded_q = np.array([joints[i].idx_q for i in bounded], dtype=int)
        self._unbounded = np.array(unbounded, dtype=int)
        self._unbounded_q = np.array([joints[i].idx_q for i in unbounded], dtype=int)
        self._q0 = pin.neutral(model)
        self.chain = PlanarChain(snake_model)
        # Angular velocities in Pinocchio's order, w_pin = v[2:] = [omega, joint rates...],
        # from w = xdot[:N] = [qdot, thetaN_dot]: qdot_pin_k = d_k qdot_k and
        # omega = thetaN_dot - head_path . qdot_pin. G is constant; so is P = U G^-1
        # (thetadot = P w_pin), since theta = U x[:N].
        n = snake_model.n_links
        jpos = self.v_index - 2  # position of each paper joint in w_pin
        G = np.zeros((n, n))
        G[jpos, np.arange(n - 1)] = self.d
        G[0, n - 1] = 1.0
        G[0, : n - 1] = -self.head_path * self.d
        G_inv = np.zeros((n, n))
        G_inv[np.arange(n - 1), jpos] = self.d
        G_inv[n - 1, 0] = 1.0
        G_inv[n - 1, jpos] = self.head_path
        self.G = G
        self.G_inv = G_inv
        self.P = self.chain.U @ G_inv
        self.joint_pos = jpos - 1  # position of each paper joint among the joints of w_pin
        # the fast configuration of shape_configuration: where the joint angles go in q
        self._all_bounded = len(unbounded) == 0
        self._sign = float(self.d[0]) if np.all(self.d == self.d[0]) else self.d
        self._has_offset = bool(np.any(self.c != 0.0))
        # q[4:] holds the joints in chain order, one number (revolute) or a (cos, sin)
        # pair (continuous) each; when they are all of one kind and in the paper's order
        # or its reverse, one slice assignment writes them
        self._joint_slice = None
        self._pairs_reversed = None
        if self._all_bounded:
            bq = self._bounded_q
            if np.array_equal(bq, np.arange(4, 4 + n - 1)):
                self._joint_slice = slice(4, None)
            elif np.array_equal(bq, np.arange(4 + n - 2, 3, -1)):
                self._joint_slice = slice(None, 3, -1)
        elif len(bounded) == 0:
            uq = self._unbounded_q
            if np.array_equal(uq, np.arange(4, 4 + 2 * (n - 1), 2)):
                self._pairs_reversed = False
            elif np.array_equal(uq, np.arange(4 + 2 * (n - 2), 3, -2)):
                self._pairs_reversed = True

    # -- configurations -------------------------------------------------
    def pin_joint_angles(self, q_pin_config: np.ndarray) -> np.ndarray:
        """Pinocchio joint angles [rad] of the snake joints (paper order) from a configuration."""
        angles = np.empty(self.layout.n_joints)
        angles[self._bounded] = q_pin_config[self._bounded_q]
        uq = self._unbounded_q
        angles[self._unbounded] = np.arctan2(q_pin_config[uq + 1], q_pin_config[uq])
        return angles

    def _config(self, joint_angles: np.ndarray, phi: float) -> np.ndarray:
        q = self._q0.copy()
        q[2], q[3] = np.cos(phi), np.sin(phi)
        q[self._bounded_q] = joint_angles[self._bounded]
        uq = self._unbounded_q
        q[uq] = np.cos(joint_angles[self._unbounded])
        q[uq + 1] = np.sin(joint_angles[self._unbounded])
        return q

    def shape_configuration(
        self, x: np.ndarray, out: np.ndarray | None = None
    ) -> tuple[np.ndarray, float, float]:
        """Pinocchio's q of x with the root frame at the world origin, and cos, sin of phi.

        Everything that does not depend on where the robot is (mass matrix, nonlinear
        effects, Jacobians and accelerations in the velocity coordinates v) can use it:
        gravity is zero, so the dynamics are invariant under translations of the plane.

        Args:
            x: State.
            out: Optional buffer (model.nq,) to write q into (its first two entries must
                be zero); a new array otherwise.
        """
        n = self.layout.n_joints
        qa = x[:n] - self.c if self._has_offset else x[:n]
        qa = qa * self._sign
        phi = x[n] - self.head_offset - self.head_path @ qa
        c, s = math.cos(phi), math.sin(phi)
        q = self._q0.copy() if out is None else out
        q[2] = c
        q[3] = s
        if self._pairs_reversed is not None:  # continuous joints: (cos, sin) pairs
            if self._pairs_reversed:
                qa = qa[::-1]
            np.cos(qa, out=q[4::2])
            np.sin(qa, out=q[5::2])
        elif self._joint_slice is not None:
            q[self._joint_slice] = qa
        elif self._all_bounded:
            q[self._bounded_q] = qa
        else:
            q[self._bounded_q] = qa[self._bounded]
            uq = self._unbounded_q
            q[uq] = np.cos(qa[self._unbounded])
            q[uq + 1] = np.sin(qa[self._unbounded])
        return q, c, s

    def velocity_from_momentum(
        self, xdot: np.ndarray, B: np.ndarray, c: float, s: float
    ) -> np.ndarray:
        """v = T^-1 xdot without forming T^-1, from B = M[:2, 2:] of the mass matrix.

        The first two rows of M v are the total linear momentum in the root frame,
        m R^T pdot, and M[:2, :2] = m I; so v[:2] = R^T pdot - B v[2:] / m with
        v[2:] = G xdot[:N]. (c, s) = (cos phi, sin phi).
        """
        n = self.layout.n_links
        v = np.empty(n + 2)
        w = v[2:]
        np.dot(self.G, xdot[:n], out=w)
        bx, by = (B @ w).tolist()
        px, py = xdot[n:].tolist()
        m = self.chain.total_mass
        v[0] = c * px + s * py - bx / m
        v[1] = c * py - s * px - by / m
        return v

    def configuration(self, x: np.ndarray) -> np.ndarray:
        """Pinocchio configuration q (length model.nq) of the paper's state x."""
        lay = self.layout
        qa = self.d * (x[lay.q] - self.c)
        phi = x[lay.theta_n] - self.head_offset - self.head_path @ qa
        q = self._config(qa, phi)
        com = pin.centerOfMass(self.model, self.data, q, False)
        q[0:2] = x[lay.p] - com[:2]
        return q

    def velocity_matrix(self, q: np.ndarray) -> np.ndarray:
        """T(q) with xdot = T v; v is Pinocchio's velocity (root part LOCAL).

        Rows are the layout of x; columns Pinocchio's v. The CM rows are the
        WORLD-frame CM Jacobian.
        """
        lay = self.layout
        nv = self.model.nv
        T = np.zeros((lay.size, nv))
        T[lay.q, self.v_index] = np.diag(self.d)
        T[lay.theta_n, 2] = 1.0
        T[lay.theta_n, self.v_index] = self.head_path
        T[lay.p, :] = pin.jacobianCenterOfMass(self.model, self.data, q, False)[:2]
        return T

    def velocity_matrix_inverse(self, q: np.ndarray, T: np.ndarray | None = None) -> np.ndarray:
        """T(q)^{-1} in closed form, so that v = T^{-1} xdot."""
        if T is None:
            T = self.velocity_matrix(q)
        lay = self.layout
        nv = self.model.nv
        Ti = np.zeros((nv, lay.size))
        # joint rates: qdot_pin = d * qdot
        Ti[self.v_index, lay.q] = np.diag(self.d)
        # omega = thetaN_dot - head_path . qdot_pin
        Ti[2, lay.theta_n] = 1.0
        Ti[2, lay.q] = -self.head_path * self.d
        # root linear velocity (LOCAL): R^T (pdot - Jc[:, 2:] [omega, qdot_pin])
        c, s = q[2], q[3]
        Rt = np.array([[c, s], [-s, c]])
        Jrest = T[lay.p, 2:]
        Ti[0:2, lay.p] = Rt
        Ti[0:2, :] -= Rt @ Jrest @ Ti[2:, :]
        return Ti

    def to_pinocchio(self, x: np.ndarray, xdot: np.ndarray | None = None):
        """Convert (x, xdot) to Pinocchio's (q, v); v is None when xdot is None."""
        q = self.configuration(x)
        if xdot is None:
            return q, None
        return q, self.velocity_matrix_inverse(q) @ xdot

    def from_pinocchio(self, q: np.ndarray, v: np.ndarray | None = None):
        """Convert Pinocchio's (q, v) to (x, xdot); xdot is None when v is None.

        theta_N is returned in (-pi, pi] plus the joint contributions; unwrap a
        time series with ``np.unwrap`` if needed.
        """
        lay = self.layout
        qa = self.pin_joint_angles(q)
        phi = np.arctan2(q[3], q[2])
        x = np.empty(lay.size)
        x[lay.q] = self.c + self.d * qa
        x[lay.theta_n] = phi + self.head_offset + self.head_path @ qa
        x[lay.p] = pin.centerOfMass(self.model, self.data, q, False)[:2]
        if v is None:
            return x, None
        return x, self.velocity_matrix(q) @ v
