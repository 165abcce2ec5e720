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
from numpy.typing import ArrayLike

from .errors import StateError
from .kernels import Geometry, make_geometry
from .model import SnakeChain

__all__ = ["StateLayout", "StateMap", "check_vector", "kernel_geometry"]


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
    def names(self) -> tuple[str, ...]:
        """Names of the entries of x, in order: ``q_1``..``q_{N-1}``, ``theta_N``, ``p_x``,
        ``p_y`` (the entries of xdot are their rates, in the same order)."""
        return (*(f"q_{i}" for i in range(1, self.n_links)), "theta_N", "p_x", "p_y")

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

    # Whole-trajectory accessors: x may be one state (N+2,) or many (..., N+2); each
    # returns a view on the last axis, so no caller needs a raw column index.
    def joint_angles(self, x: np.ndarray) -> np.ndarray:
        """q_1..q_{N-1} [rad] (or their rates, of xdot) of states (..., N+2) -> (..., N-1)."""
        return np.asarray(x)[..., self.q]

    def head_angle(self, x: np.ndarray) -> np.ndarray:
        """theta_N [rad] (or its rate, of xdot) of states (..., N+2) -> (...)."""
        return np.asarray(x)[..., self.theta_n]

    def cm_position(self, x: np.ndarray) -> np.ndarray:
        """p = (p_x, p_y) [m] WORLD (or pdot [m/s], of xdot) of states (..., N+2) -> (..., 2)."""
        return np.asarray(x)[..., self.p]

    def link_angles(self, x: np.ndarray) -> np.ndarray:
        """Absolute link angles theta_1..theta_N [rad] of states (..., N+2) -> (..., N):
        theta_i = theta_N + sum_{j >= i} q_j (or their rates, of xdot)."""
        x = np.asarray(x, dtype=float)
        q = x[..., self.q]
        tail_sums = np.cumsum(q[..., ::-1], axis=-1)[..., ::-1]
        zero = np.zeros(q.shape[:-1] + (1,))
        return x[..., self.theta_n, None] + np.concatenate([tail_sums, zero], axis=-1)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
        """Return (q, theta_N, p) views of a state vector."""
        return x[self.q], float(x[self.theta_n]), x[self.p]

    def join(self, q: ArrayLike, theta_n: float, p: ArrayLike) -> np.ndarray:
        """Assemble x from joint angles, head angle and CM position."""
        x = np.empty(self.size)
        x[self.q] = q
        x[self.theta_n] = theta_n
        x[self.p] = p
        return x


def check_vector(value: ArrayLike, size: int, name: str) -> np.ndarray:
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


def kernel_geometry(chain: SnakeChain, data: pin.Data) -> Geometry:
    """The :class:`snake_pin.kernels.Geometry` record of a snake, read off Pinocchio once.

    Every link's CM frame has its z-axis along the plane normal and its x-axis at the
    absolute link angle theta_i (see :mod:`snake_pin.model`), and every joint is fixed in
    both links it joins; so the joint k (between links k and k + 1) has constant
    in-plane coordinates a_k in the CM frame of link k and b_k in that of link k + 1.
    ``data`` is scratch space (a Data costs O(N^3) memory: see :mod:`snake_pin.pin_data`).
    """
    model = chain.model
    pin.forwardKinematics(model, data, pin.neutral(model))
    pin.updateFramePlacements(model, data)

    def in_cm_frame(link: int, point: np.ndarray) -> complex:
        frame = data.oMf[chain.cm_frame_ids[link]]
        local = frame.rotation.T @ (point - frame.translation)
        return complex(local[0], local[1])

    joints = [np.array(data.oMi[j].translation) for j in chain.joint_ids]
    pin_joints = [model.joints[j] for j in chain.joint_ids]
    template = pin.neutral(model)
    template[:2] = 0.0
    root_joint = next(j for j in range(1, model.njoints) if model.parents[j] == 0)
    root_link = next(i for i, f in enumerate(chain.cm_frame_ids)
                     if model.frames[f].parentJoint == root_joint)  # fmt: skip
    return make_geometry(
        sign=chain.joint_sign,
        offset=chain.joint_offset,
        head_path=chain.head_path,
        head_offset=float(chain.head_offset),
        q_index=[j.idx_q for j in pin_joints],
        q_pair=[j.nq == 2 for j in pin_joints],
        w_index=[j.idx_v - 2 for j in pin_joints],
        q_template=template,
        a=np.array([in_cm_frame(k, o) for k, o in enumerate(joints)], dtype=complex),
        b=np.array([in_cm_frame(k + 1, o) for k, o in enumerate(joints)], dtype=complex),
        masses=chain.masses,
        root_link=root_link,
        root_origin=in_cm_frame(root_link, np.array(data.oMi[root_joint].translation)),
    )


class StateMap:
    """Maps between the paper's (x, xdot) and Pinocchio's (q, v) for one snake.

    Args:
        chain: The loaded model (chain order, signs and offsets).
        data: Pinocchio data to use as scratch space (owned by the caller).

    Attributes:
        v_index: Index of each paper joint in Pinocchio's v.
    """

    def __init__(self, chain: SnakeChain, data: pin.Data):
        self.sm = chain
        self.model = chain.model
        self.data = data
        self.layout = StateLayout(chain.n_links)
        model = self.model
        self.d = chain.joint_sign
        self.c = chain.joint_offset
        self.head_path = chain.head_path
        self.head_offset = chain.head_offset
        joints = [model.joints[j] for j in chain.joint_ids]
        self.v_index = np.array([j.idx_v for j in joints])
        bounded = [i for i, j in enumerate(joints) if j.nq == 1]
        unbounded = [i for i, j in enumerate(joints) if j.nq == 2]
        self._bounded = np.array(bounded, dtype=int)
        self._bounded_q = np.array([joints[i].idx_q for i in bounded], dtype=int)
        self._unbounded = np.array(unbounded, dtype=int)
        self._unbounded_q = np.array([joints[i].idx_q for i in unbounded], dtype=int)
        self._q0 = pin.neutral(model)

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

    def to_pinocchio(
        self, x: np.ndarray, xdot: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Convert (x, xdot) to Pinocchio's (q, v); v is None when xdot is None."""
        q = self.configuration(x)
        if xdot is None:
            return q, None
        return q, self.velocity_matrix_inverse(q) @ xdot

    def from_pinocchio(
        self, q: np.ndarray, v: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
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
