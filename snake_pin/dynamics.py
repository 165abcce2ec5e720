"""The Snake: exact planar dynamics from Pinocchio plus viscous link friction.

Equations of motion in the paper's coordinates (7)::

    M(x) xddot + C(x, xdot) xdot = B tau - tau_ext,   B = [I_{N-1}; 0_{3 x (N-1)}]

Pinocchio supplies the mass matrix (CRBA), the nonlinear effects and the
articulated-body forward dynamics in its own coordinates (q, v); the
friction force of each link is applied at its CM through the LOCAL Jacobian
of the link's CM frame (x-axis along the link), eqs. (9)-(11):

    (v_t, v_n) = J_i^LOCAL[:2] v,   f_i = -(c_t v_t, c_n v_n),   F_fric = sum_i J_i^T f_i

and everything is mapped to x through xdot = T(q) v (see :mod:`snake_pin.state`).

How it is computed (the results are the same to rounding; tests/test_fast_paths.py
checks them against the straightforward path to 1e-12):

* The dynamics are invariant under translations of the plane (no gravity), so
  Pinocchio is called at the configuration with the root at the origin, and
  v = T^-1 xdot comes from M's momentum rows (no T^-1, no CM Jacobian).
* p is the CM, so M_x's p block is m I and decouples from the angles, C's p rows
  vanish and p_ddot is the total friction force over m: the angular equations are
  Pinocchio's with the root's linear velocity eliminated (``cm_reduced_terms``).
* The friction J_i^T f_i, summed over links, is a closed-form planar sum over the CM
  frames (:class:`snake_pin.state.PlanarChain`; the same Jacobians as Pinocchio's
  ``getFrameJacobian(..., LOCAL)``, without a call per link). :meth:`Snake.cm_jacobians`
  and :meth:`Snake.friction_force_pin` keep the per-frame Pinocchio computation.
* :meth:`Snake.factored_linearization`, what the controller calls once per
  right-hand side, needs beta, f and psi(vartheta) only; for a few links it runs
  straight-line Python generated for the snake at construction
  (:func:`snake_pin.linearization.scalar_linearization`), since numpy's per-call overhead
  exceeds the arithmetic there.
* :meth:`Snake.forward_dynamics` stays on Pinocchio's ABA, an independent path from the
  CRBA of the other methods.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pinocchio as pin

from .design import SnakeDesign
from .errors import FrictionError, StateError, URDFError
from .linearization import (
    FactoredLinearization,
    PartialLinearization,
    ScalarSpec,
    cm_reduced_terms,
    factored_linearization,
    reduced_linearization,
    scalar_linearization,
)
from .model import SnakeModel, build_snake_model
from .state import StateLayout, StateMap, check_vector
from .urdf import read_friction, urdf_string

__all__ = ["SCALAR_MAX_LINKS", "Snake"]

#: Snakes with at most this many links take the pure-Python path of
#: :meth:`Snake.factored_linearization` (Python numbers instead of numpy arrays: numpy's
#: per-call overhead dominates for a few links); longer ones the numpy path. Chosen
#: from benchmarks/bench.py, where the two cost the same near N = 20.
SCALAR_MAX_LINKS = 20

# CRBA's WORLD variant gives the same M as LOCAL (to 1e-15 relative) and is ~2.5x faster
# at N = 64 (measured with benchmarks/bench.py, Pinocchio 4.1); it is equal at N = 4.
_CRBA_CONVENTION = pin.Convention.WORLD
_F64 = np.dtype(np.float64)


def _per_link(value, n_links: int, name: str, link_names) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n_links, float(arr))
    if arr.shape != (n_links,):
        raise FrictionError(
            f"{name} must be one number or {n_links} numbers (one per link, tail first: "
            f"{', '.join(link_names)}), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise FrictionError(f"{name} must be finite and >= 0 [N s/m], got {arr}")
    return arr


class Snake:
    """A planar snake robot: Pinocchio model, state maps, dynamics and friction.

    Build one with :meth:`from_design` or :meth:`from_urdf`. All methods take
    the paper's state ``x = [q_1..q_{N-1}, theta_N, p_x, p_y]`` and ``xdot``
    (see :class:`snake_pin.StateLayout`). The Pinocchio ``data`` is owned by
    this object: do not share one Snake between threads.

    Attributes:
        model: The ``pin.Model`` (planar root joint, gravity zero).
        data: Its ``pin.Data`` scratch space.
        layout: Named slices of x.
        link_names: URDF names of the links, tail (1) to head (N).
        joint_names: URDF names of the joints, joint i between links i and i+1.
        link_lengths, link_masses, link_inertias: Per link, tail first [m], [kg], [kg m^2].
        c_t, c_n: Friction coefficients per link [N s/m].
        design: The :class:`SnakeDesign` it was built from, or None for a URDF.
        source: Path of the URDF, or ``"<design NAME>"``.
    """

    def __init__(
        self,
        snake_model: SnakeModel,
        c_t,
        c_n,
        design: SnakeDesign | None = None,
        source: str = "<string>",
    ):
        self.snake_model = snake_model
        self.model = snake_model.model
        self.data = self.model.createData()
        self.layout = StateLayout(snake_model.n_links)
        self.map = StateMap(snake_model, self.data)
        self.link_names = snake_model.link_names
        self.joint_names = snake_model.joint_names
        self.c_t = _per_link(c_t, self.n_links, "c_t", self.link_names)
        self.c_n = _per_link(c_n, self.n_links, "c_n", self.link_names)
        self.design = design
        self.source = source
        self._friction_diag = np.column_stack([self.c_t, self.c_n]).reshape(-1)
        self._frames = snake_model.cm_frame_ids
        # the fast path (see _reduced): viscous friction in the complex form of PlanarChain
        self._chain = self.map.chain
        self._neg_c = -np.column_stack([self.c_t, self.c_n]).reshape(-1)
        self._q_buf = pin.neutral(self.model)
        self._q_buf[:2] = 0.0
        self._P_T = np.ascontiguousarray(self.map.P.T)
        self._G_T = np.ascontiguousarray(self.map.G.T)
        jpos = self.map.joint_pos
        self._joint_pos = None if np.array_equal(jpos, np.arange(self.n_joints)) else jpos
        self._joint_sign = self.map._sign  # one float when all joints have the same sign
        # factored_linearization: generated straight-line Python for a few links
        self._scalar = None
        self.scalar_source = None  # the generated code, for N <= SCALAR_MAX_LINKS
        if self.n_links <= SCALAR_MAX_LINKS:
            (self._scalar, self._scalar_friction, self._scalar_forward, self.scalar_source) = (
                scalar_linearization(self._scalar_spec(), self.model, self.data, _CRBA_CONVENTION)
            )

    def _scalar_spec(self) -> ScalarSpec:
        smap, chain = self.map, self._chain
        joints = tuple(
            (float(d), float(c), float(hp), int(iq), bool(iq in smap._unbounded_q), int(pos))
            for d, c, hp, iq, pos in zip(
                smap.d,
                smap.c,
                smap.head_path,
                [self.model.joints[j].idx_q for j in self.snake_model.joint_ids],
                smap.joint_pos,
                strict=True,
            )
        )
        template = pin.neutral(self.model)
        template[:2] = 0.0
        return ScalarSpec(
            n_links=self.n_links,
            joints=joints,
            q_template=tuple(template.tolist()),
            head_offset=float(smap.head_offset),
            total_mass=chain.total_mass,
            head_side=tuple(chain._head_i),
            tail_side=tuple(chain._tail_i),
            mu=tuple(chain._mu),
            c_t=tuple(self.c_t.tolist()),
            c_n=tuple(self.c_n.tolist()),
        )

    # -- construction ---------------------------------------------------
    @classmethod
    def from_design(cls, design: SnakeDesign) -> Snake:
        """Build the snake of a :class:`SnakeDesign` (through its generated URDF)."""
        if not isinstance(design, SnakeDesign):
            raise TypeError(f"expected a SnakeDesign, got {type(design).__name__}")
        text = urdf_string(design)
        sm = build_snake_model(text, source=f"<design {design.name}>")
        return cls(sm, design.c_t, design.c_n, design=design, source=f"<design {design.name}>")

    @classmethod
    def from_urdf(cls, path: str | os.PathLike, *, c_t=None, c_n=None, head: str = "tip") -> Snake:
        """Load a snake from a URDF file.

        Args:
            path: The URDF file.
            c_t: Tangential friction coefficient(s) [N s/m], one or one per link
                (tail first). ``None`` reads them from the URDF's
                ``<viscous_friction>`` elements (see :mod:`snake_pin.urdf`).
            c_n: Normal friction coefficient(s) [N s/m], likewise.
            head: ``"tip"`` (the link farthest from the URDF root, default) or
                ``"root"`` (the URDF root link is the head).

        Raises:
            URDFError: The file is missing or not a planar snake (subclasses
                name the offending link or joint).
            FrictionError: Friction is neither given nor in the URDF, or invalid.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise URDFError(
                f"cannot read URDF {str(path)!r}: {exc.strerror}", name=str(path)
            ) from None
        sm = build_snake_model(text, source=str(path), head=head)
        if c_t is None or c_n is None:
            import xml.etree.ElementTree as ET

            stored = read_friction(ET.fromstring(text))
            missing = [name for name in sm.link_names if name not in stored]
            if missing and (c_t is None or c_n is None):
                raise FrictionError(
                    f"{path}: no <viscous_friction> for link(s) {', '.join(missing)}; pass c_t=... "
                    "and c_n=... [N s/m] (0 for frictionless)"
                )
            if c_t is None:
                c_t = [stored[name][0] for name in sm.link_names]
            if c_n is None:
                c_n = [stored[name][1] for name in sm.link_names]
        return cls(sm, c_t, c_n, source=str(path))

    # -- sizes and parameters ------------------------------------------
    @property
    def n_links(self) -> int:
        """Number of links N."""
        return self.layout.n_links

    @property
    def n_joints(self) -> int:
        """Number of joints N - 1."""
        return self.snake_model.n_joints

    @property
    def link_lengths(self) -> np.ndarray:
        """Link lengths [m], tail first."""
        return self.snake_model.lengths.copy()

    @property
    def link_masses(self) -> np.ndarray:
        """Link masses [kg], tail first."""
        return self.snake_model.masses.copy()

    @property
    def link_inertias(self) -> np.ndarray:
        """Link moments of inertia about their CM, normal to the plane [kg m^2]."""
        return self.snake_model.inertias.copy()

    @property
    def total_mass(self) -> float:
        """Total mass [kg]."""
        return float(np.sum(self.snake_model.masses))

    @property
    def head_link(self) -> str:
        """URDF name of the head link (link N)."""
        return self.link_names[-1]

    def __repr__(self) -> str:
        return (
            f"Snake(n_links={self.n_links}, total_mass={self.total_mass:.4g} kg, "
            f"head={self.head_link!r}, source={self.source!r})"
        )

    # -- input checks ----------------------------------------------------
    def check_state(self, x, xdot=None):
        """Validate x (and xdot) as finite vectors of length N + 2; return arrays."""
        x = check_vector(x, self.layout.size, "x")
        if xdot is None:
            return x, None
        return x, check_vector(xdot, self.layout.size, "xdot")

    # -- coordinates ------------------------------------------------------
    def to_pinocchio(self, x, xdot=None):
        """Pinocchio's (q, v) of the paper's (x, xdot); v root part in LOCAL frame."""
        x, xdot = self.check_state(x, xdot)
        return self.map.to_pinocchio(x, xdot)

    def from_pinocchio(self, q, v=None):
        """The paper's (x, xdot) of Pinocchio's (q, v)."""
        q = check_vector(q, self.model.nq, "q")
        if v is not None:
            v = check_vector(v, self.model.nv, "v")
        return self.map.from_pinocchio(q, v)

    def link_angles(self, x) -> np.ndarray:
        """Absolute link angles theta_1..theta_N [rad]: theta_i = theta_N + sum_{j>=i} q_j."""
        x, _ = self.check_state(x)
        q = x[self.layout.q]
        tail_sums = np.concatenate([np.cumsum(q[::-1])[::-1], [0.0]])
        return x[self.layout.theta_n] + tail_sums

    def _kinematics(self, q, v=None):
        if v is None:
            pin.forwardKinematics(self.model, self.data, q)
        else:
            pin.forwardKinematics(self.model, self.data, q, v)
        pin.updateFramePlacements(self.model, self.data)

    def link_positions(self, x) -> np.ndarray:
        """Link CM positions in the world frame, (N, 2) [m], tail first."""
        q, _ = self.to_pinocchio(x)
        self._kinematics(q)
        return np.array([self.data.oMf[f].translation[:2] for f in self._frames])

    def link_velocities(self, x, xdot) -> np.ndarray:
        """Link CM velocities in the WORLD frame, (N, 2) [m/s], tail first."""
        q, v = self.to_pinocchio(x, xdot)
        self._kinematics(q, v)
        return np.array(
            [
                pin.getFrameVelocity(self.model, self.data, f, pin.LOCAL_WORLD_ALIGNED).linear[:2]
                for f in self._frames
            ]
        )

    def link_tangent_velocities(self, x, xdot) -> np.ndarray:
        """(v_t, v_n) of each link CM in its link frame (LOCAL), (N, 2) [m/s], eq. (9)."""
        q, v = self.to_pinocchio(x, xdot)
        self._kinematics(q, v)
        return np.array(
            [
                pin.getFrameVelocity(self.model, self.data, f, pin.LOCAL).linear[:2]
                for f in self._frames
            ]
        )

    def center_of_mass(self, x) -> np.ndarray:
        """The robot's CM (p_x, p_y) [m], computed by Pinocchio from the configuration."""
        q, _ = self.to_pinocchio(x)
        return np.array(pin.centerOfMass(self.model, self.data, q)[:2])

    def kinetic_energy(self, x, xdot) -> float:
        """Kinetic energy (4)-(5) [J]."""
        q, v = self.to_pinocchio(x, xdot)
        return float(pin.computeKineticEnergy(self.model, self.data, q, v))

    def linear_momentum(self, x, xdot) -> np.ndarray:
        """Total linear momentum in the WORLD frame (2,) [kg m/s]."""
        x, xdot = self.check_state(x, xdot)
        return self.total_mass * xdot[self.layout.p]

    def angular_momentum(self, x, xdot) -> float:
        """Total angular momentum about the world origin, z component [kg m^2/s]."""
        q, v = self.to_pinocchio(x, xdot)
        pin.computeCentroidalMomentum(self.model, self.data, q, v)
        h_g = self.data.hg  # about the CM, world-aligned axes
        com = self.data.com[0]
        lin = np.array(h_g.linear)
        return float(h_g.angular[2] + com[0] * lin[1] - com[1] * lin[0])

    # -- dynamics in Pinocchio coordinates -------------------------------
    def cm_jacobians(self, q) -> np.ndarray:
        """Stacked (2N, nv) LOCAL Jacobians of the link CM frames, rows (v_t, v_n) per link.

        Expressed in each link's CM frame (pin.LOCAL), x along the link.
        """
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return np.vstack(
            [pin.getFrameJacobian(self.model, self.data, f, pin.LOCAL)[:2] for f in self._frames]
        )

    def friction_force_pin(self, q, v, J=None) -> np.ndarray:
        """Generalised friction force in Pinocchio's velocity coordinates (nv,) [N, N m]."""
        if J is None:
            J = self.cm_jacobians(q)
        return -J.T @ (self._friction_diag * (J @ v))

    def joint_torques_pin(self, tau) -> np.ndarray:
        """Generalised force on Pinocchio's v (nv,) of the paper's joint torques tau [N m]."""
        out = np.zeros(self.model.nv)
        out[self.map.v_index] = self.map.d * tau
        return out

    def aba_pin(self, q, v, tau) -> np.ndarray:
        """Pinocchio's acceleration dv/dt under joint torques tau [N m] and friction."""
        tau_v = self.joint_torques_pin(tau) + self.friction_force_pin(q, v)
        return np.array(pin.aba(self.model, self.data, q, v, tau_v))

    # -- the CM-reduced equations: one pass, used by everything below -------------------
    def _reduced(self, x, xdot, friction: bool = True):
        """(K, y, Q, F): the angular equations of motion relative to the CM.

        One CRBA and one nonlinear-effects call at the configuration with the root at
        the origin (the dynamics are translation invariant), v = T^-1 xdot from M's
        momentum rows (no Jacobian of the CM), then :func:`cm_reduced_terms`:
        K w_pin_dot + y = [0; d tau] in the order of v[2:], friction included in y.
        Q (N,) is the friction's generalised force on the link angles and F the total
        friction force (complex, WORLD) [N], from :class:`snake_pin.state.PlanarChain`.
        """
        smap = self.map
        q, c, s = smap.shape_configuration(x, self._q_buf)
        M = pin.crba(self.model, self.data, q, _CRBA_CONVENTION)
        v = smap.velocity_from_momentum(xdot, M[:2, 2:], c, s)
        nle = pin.nonLinearEffects(self.model, self.data, q, v)
        K, y = cm_reduced_terms(M, nle, self._chain.total_mass)
        if not friction:
            return K, y, None, 0j
        Q, F = self._friction(x, xdot)
        return K, y - self._P_T @ Q, Q, F

    def _friction(self, x: np.ndarray, xdot: np.ndarray) -> tuple[np.ndarray, complex]:
        """(Q, total friction force) of PlanarChain.friction; the generated scalar code of
        the same sums for a few links (fewer numpy calls)."""
        if self._scalar is not None:
            Q, total = self._scalar_friction(x.tolist(), xdot.tolist())
            return np.array(Q), total
        return self._chain.friction(x, xdot, self._neg_c)

    def _paper_mass_matrix(self, K) -> np.ndarray:
        # M_x = blockdiag(G^T K G, m I): the p block decouples because p is the CM.
        # (Not on the simulation path, so the two small matrix products stay.)
        n = self.n_links
        Mx = np.zeros((n + 2, n + 2))
        Mx[:n, :n] = self._G_T @ K @ self.map.G
        Mx[n, n] = Mx[n + 1, n + 1] = self._chain.total_mass
        return Mx

    # -- dynamics in the paper's coordinates -----------------------------
    def mass_matrix(self, x) -> np.ndarray:
        """M(x) of (7), (N+2, N+2), in the paper's coordinates [kg, kg m, kg m^2]."""
        x, _ = self.check_state(x)
        q, _, _ = self.map.shape_configuration(x)
        M = pin.crba(self.model, self.data, q, _CRBA_CONVENTION)
        Bm = M[:2, 2:] / self._chain.total_mass
        return self._paper_mass_matrix(M[2:, 2:] - M[:2, 2:].T @ Bm)

    def _paper_friction(self, Q, F) -> np.ndarray:
        n = self.n_links
        out = np.empty(n + 2)
        out[:n] = self._chain.U.T @ Q
        out[n] = F.real
        out[n + 1] = F.imag
        return out

    def coriolis(self, x, xdot) -> np.ndarray:
        """C(x, xdot) xdot of (7), (N+2,) in the paper's coordinates."""
        x, xdot = self.check_state(x, xdot)
        _, y, _, _ = self._reduced(x, xdot, friction=False)
        out = np.zeros(self.layout.size)
        out[: self.n_links] = self._G_T @ y  # C's p rows vanish: p is the CM
        return out

    def friction_force(self, x, xdot) -> np.ndarray:
        """Generalised friction force F_fric = -tau_ext of (11), (N+2,) in the paper's coordinates.

        F_fric = sum_i J_i^T f_i with f_i the friction force on link i (it
        opposes the motion: ``xdot . F_fric <= 0``).
        """
        x, xdot = self.check_state(x, xdot)
        Q, F = self._friction(x, xdot)
        return self._paper_friction(Q, F)

    def bias(self, x, xdot) -> np.ndarray:
        """h(x, xdot) = C xdot + tau_ext = C xdot - F_fric, so that M xddot + h = B tau."""
        x, xdot = self.check_state(x, xdot)
        _, y, _, F = self._reduced(x, xdot)
        n = self.n_links
        out = np.empty(n + 2)
        out[:n] = self._G_T @ y
        out[n] = -F.real
        out[n + 1] = -F.imag
        return out

    def forward_dynamics(self, x, xdot, tau) -> np.ndarray:
        """Accelerations xddot (N+2,) under joint torques tau (N-1,) [N m] and friction.

        Args:
            x: State (N+2,), layout of :class:`StateLayout`.
            xdot: Its time derivative (N+2,).
            tau: Joint torques [N m], tau_i acting on q_i (+tau_i on link i,
                -tau_i on link i+1).

        Returns:
            xddot [rad/s^2, m/s^2].
        """
        # Pinocchio's ABA (not the CRBA of the other methods: two independent paths),
        # at the root-at-origin configuration; v and the friction force mapped with the
        # CM Jacobian, the CM acceleration from Pinocchio.
        x, xdot = self.check_state(x, xdot)
        tau = check_vector(tau, self.n_joints, "tau")
        if self._scalar is not None:  # a few links: the same, generated (scalar_linearization)
            return self._scalar_forward(x.tolist(), xdot.tolist(), tau.tolist())
        smap = self.map
        model, data = self.model, self.data
        n = self.n_links
        q, c, s = smap.shape_configuration(x)
        Jc = pin.jacobianCenterOfMass(model, data, q, False)[:2, 2:]
        w = smap.G @ xdot[:n]
        px, py = xdot[n : n + 2] - Jc @ w
        v = np.empty(n + 2)
        v[0] = c * px + s * py
        v[1] = c * py - s * px
        v[2:] = w
        # generalised forces on v: joint torques, and friction F_v = T^T F_x
        Q, F = self._friction(x, xdot)
        fx, fy = F.real, F.imag
        tau_v = np.empty(n + 2)
        tau_v[0] = c * fx + s * fy
        tau_v[1] = c * fy - s * fx
        tau_v[2:] = self._P_T @ Q + Jc.T @ np.array([fx, fy])
        tau_v[smap.v_index] += smap.d * tau
        a = pin.aba(model, data, q, v, tau_v)
        pin.centerOfMass(model, data, q, v, a, False)
        qdd = a[smap.v_index]
        xddot = np.empty(n + 2)
        xddot[: n - 1] = smap.d * qdd
        xddot[n - 1] = a[2] + smap.head_path @ qdd
        xddot[n:] = data.acom[0][:2]
        return xddot

    def _linearization_terms(self, x, xdot):
        """(alpha, zeta, beta, f) of :meth:`partial_linearization`."""
        x, xdot = self.check_state(x, xdot)
        K, y, _, F = self._reduced(x, xdot)
        m = self._chain.total_mass
        alpha, zeta, beta, f_theta = reduced_linearization(
            K, y, self._joint_sign, self.map.head_path, self._joint_pos
        )
        return alpha, zeta, beta, np.array((f_theta, F.real / m, F.imag / m))

    def factored_linearization(self, x, xdot) -> FactoredLinearization:
        """beta, f and the torques of (14)-(18) at (x, xdot), without forming alpha.

        The fast path for a controller's right-hand side (see
        :class:`snake_pin.linearization.FactoredLinearization`): one CRBA and one
        nonlinear-effects call, the friction in closed form, O(N) besides the products
        with M. For N <= :data:`SCALAR_MAX_LINKS` it computes on Python numbers (``beta``
        is then a list), else on numpy arrays. Same numbers as
        :meth:`partial_linearization` (to rounding).
        """
        size = self.layout.n_links + 2
        if (
            type(x) is np.ndarray
            and type(xdot) is np.ndarray
            and x.dtype is _F64
            and xdot.dtype is _F64
            and x.shape == xdot.shape == (size,)
        ):
            if self._scalar is not None:
                X, V = x.tolist(), xdot.tolist()
                if math.isfinite(sum(X) + sum(V)):
                    return self._scalar(X, V)
            elif math.isfinite(x @ x + xdot @ xdot):  # else the full check decides
                return self._factored_np(x, xdot)
        x, xdot = self.check_state(x, xdot)  # raises StateError, or converts
        if self._scalar is not None:
            return self._scalar(x.tolist(), xdot.tolist())
        return self._factored_np(x, xdot)

    def _factored_np(self, x: np.ndarray, xdot: np.ndarray) -> FactoredLinearization:
        smap = self.map
        q, c, s = smap.shape_configuration(x, self._q_buf)
        M = pin.crba(self.model, self.data, q, _CRBA_CONVENTION)
        v = smap.velocity_from_momentum(xdot, M[:2, 2:], c, s)
        nle = pin.nonLinearEffects(self.model, self.data, q, v)
        Q, total = self._chain.friction(x, xdot, self._neg_c)
        return factored_linearization(
            M, nle, self._P_T @ Q, total, self._chain.total_mass,
            self._joint_pos, self._joint_sign, smap.head_path,
        )  # fmt: skip

    def partial_linearization(self, x, xdot) -> PartialLinearization:
        """The terms alpha, zeta, beta, f of (14)-(18) at (x, xdot)."""
        if self._scalar is not None:  # a few links: the generated code, then alpha, zeta
            return self.factored_linearization(x, xdot).partial_linearization()
        alpha, zeta, beta, f = self._linearization_terms(x, xdot)
        coupling = np.zeros((3, self.n_joints))
        coupling[0] = beta  # the p rows vanish: p is the CM
        return PartialLinearization(alpha=alpha, zeta=zeta, beta=beta, f=f, coupling=coupling)

    def joint_torques(self, x, xdot, vartheta) -> np.ndarray:
        """Torques psi = alpha vartheta + zeta (14) [N m] that give qddot = vartheta [rad/s^2]."""
        vartheta = check_vector(vartheta, self.n_joints, "vartheta")
        return self.partial_linearization(x, xdot).torques(vartheta)

    def straight_state(self, theta_n: float = 0.0, p=(0.0, 0.0)) -> np.ndarray:
        """x of the straight snake (q = 0) with head angle theta_n [rad] and CM p [m]."""
        if not np.isfinite(theta_n):
            raise StateError(f"theta_n must be finite, got {theta_n}")
        return self.layout.join(np.zeros(self.n_joints), theta_n, check_vector(p, 2, "p"))
