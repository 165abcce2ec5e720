"""The Snake: exact planar dynamics from Pinocchio plus viscous link friction.

Equations of motion in the paper's coordinates (7)::

    M(x) xddot + C(x, xdot) xdot = B tau - tau_ext,   B = [I_{N-1}; 0_{3 x (N-1)}]

Pinocchio supplies the mass matrix (CRBA), the nonlinear effects and the
articulated-body forward dynamics in its own coordinates (q, v); the
friction force of each link is applied at its CM through the LOCAL Jacobian
of the link's CM frame (x-axis along the link), eqs. (9)-(11):

    (v_t, v_n) = J_i^LOCAL[:2] v,   f_i = -(c_t v_t, c_n v_n),   F_fric = sum_i J_i^T f_i

and everything is mapped to x through xdot = T(q) v (see :mod:`snake_pin.state`).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin

from .design import SnakeDesign
from .errors import FrictionError, StateError, URDFError
from .linearization import PartialLinearization, partial_linearization_terms
from .model import SnakeModel, build_snake_model
from .state import StateLayout, StateMap, check_vector
from .urdf import read_friction, urdf_string

__all__ = ["Snake"]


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
        self._B = np.zeros((self.layout.size, self.n_joints))
        self._B[self.layout.q, :] = np.eye(self.n_joints)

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
        return self.snake_model.n_links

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

    def _drift(self, q, v) -> np.ndarray:
        """xddot - T vdot: (N+2,), nonzero only in the CM rows (WORLD) [m/s^2]."""
        out = np.zeros(self.layout.size)
        pin.centerOfMass(self.model, self.data, q, v, np.zeros(self.model.nv))
        out[self.layout.p] = self.data.acom[0][:2]
        return out

    # -- dynamics in the paper's coordinates -----------------------------
    def mass_matrix(self, x) -> np.ndarray:
        """M(x) of (7), (N+2, N+2), in the paper's coordinates [kg, kg m, kg m^2]."""
        q, _ = self.to_pinocchio(x)
        Ti = self.map.velocity_matrix_inverse(q)
        M = pin.crba(self.model, self.data, q)
        return Ti.T @ M @ Ti

    def _terms(self, x, xdot):
        """M_x, h_x (h = C xdot - F_fric) and the Pinocchio state."""
        x, xdot = self.check_state(x, xdot)
        q, v = self.map.to_pinocchio(x, xdot)
        Ti = self.map.velocity_matrix_inverse(q)
        M = pin.crba(self.model, self.data, q)
        nle = pin.nonLinearEffects(self.model, self.data, q, v)
        fric = self.friction_force_pin(q, v)
        Mx = Ti.T @ M @ Ti
        hx = Ti.T @ (nle - fric) - Mx @ self._drift(q, v)
        return Mx, hx, Ti, fric

    def coriolis(self, x, xdot) -> np.ndarray:
        """C(x, xdot) xdot of (7), (N+2,) in the paper's coordinates."""
        Mx, hx, Ti, fric = self._terms(x, xdot)
        return hx + Ti.T @ fric

    def friction_force(self, x, xdot) -> np.ndarray:
        """Generalised friction force F_fric = -tau_ext of (11), (N+2,) in the paper's coordinates.

        F_fric = sum_i J_i^T f_i with f_i the friction force on link i (it
        opposes the motion: ``xdot . F_fric <= 0``).
        """
        x, xdot = self.check_state(x, xdot)
        q, v = self.map.to_pinocchio(x, xdot)
        Ti = self.map.velocity_matrix_inverse(q)
        return Ti.T @ self.friction_force_pin(q, v)

    def bias(self, x, xdot) -> np.ndarray:
        """h(x, xdot) = C xdot + tau_ext = C xdot - F_fric, so that M xddot + h = B tau."""
        return self._terms(x, xdot)[1]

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
        x, xdot = self.check_state(x, xdot)
        tau = check_vector(tau, self.n_joints, "tau")
        q, v = self.map.to_pinocchio(x, xdot)
        T = self.map.velocity_matrix(q)
        vdot = self.aba_pin(q, v, tau)
        return T @ vdot + self._drift(q, v)

    def partial_linearization(self, x, xdot) -> PartialLinearization:
        """The terms alpha, zeta, beta, f of (14)-(18) at (x, xdot)."""
        Mx, hx, _, _ = self._terms(x, xdot)
        return partial_linearization_terms(Mx, hx, self.n_joints)

    def joint_torques(self, x, xdot, vartheta) -> np.ndarray:
        """Torques psi = alpha vartheta + zeta (14) [N m] that give qddot = vartheta [rad/s^2]."""
        vartheta = check_vector(vartheta, self.n_joints, "vartheta")
        return self.partial_linearization(x, xdot).torques(vartheta)

    def straight_state(self, theta_n: float = 0.0, p=(0.0, 0.0)) -> np.ndarray:
        """x of the straight snake (q = 0) with head angle theta_n [rad] and CM p [m]."""
        if not np.isfinite(theta_n):
            raise StateError(f"theta_n must be finite, got {theta_n}")
        return self.layout.join(np.zeros(self.n_joints), theta_n, check_vector(p, 2, "p"))
