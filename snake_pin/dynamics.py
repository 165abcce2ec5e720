"""The Snake: exact planar dynamics from Pinocchio plus the forces of its environment.

Equations of motion in the paper's coordinates (7)::

    M(x) xddot + C(x, xdot) xdot = B tau - tau_ext,   B = [I_{N-1}; 0_{3 x (N-1)}]

Pinocchio supplies the mass matrix (CRBA) and the nonlinear effects in its own
coordinates (q, v); the environment's force on each link acts at its CM through the
link's CM frame (x-axis along the link), eqs. (9)-(11) for the paper's viscous ground:

    (v_t, v_n) = J_i^LOCAL[:2] v,   f_i = -(c_t v_t, c_n v_n),   F_env = sum_i J_i^T f_i

How it is computed: one evaluation is two Pinocchio calls (``crba``,
``nonLinearEffects``) at the configuration with the root at the origin (the dynamics
are invariant under translations of the plane) and three compiled kernels of
:mod:`snake_pin.kernels` (configuration, velocity, then the reduction to the paper's
coordinates, the environment's forces through the planar CM Jacobians and the partial
linearisation), with one code path for every N. The per-frame Pinocchio computation
(``getFrameJacobian`` in LOCAL, ``aba``) is :meth:`Snake.cm_jacobians` and the test
oracle ``tests/reference/pinocchio_frames.py``; the tests check the kernels against it and
against the independent closed-form model to 1e-12.
"""

from __future__ import annotations

import os
import warnings
from typing import Any, NamedTuple, overload

import numpy as np
import pinocchio as pin
from numba import typeof, types
from numpy.typing import ArrayLike

from . import workspace
from .compile import entry_point
from .design import SnakeDesign
from .environments import Environment, EnvironmentTables, ViscousGround
from .environments.forces import VISCOUS
from .errors import ForceModelError, StateError
from .linearization import DynamicsTerms, PartialLinearization
from .model import SnakeChain, build_snake_chain
from .pin_data import CRBA_CONVENTION, make_data
from .state import StateLayout, StateMap, check_vector, kernel_geometry
from .urdf import read_urdf_text, urdf_string, viscous_ground_of_urdf

__all__ = ["Snake"]

_F64 = np.dtype(np.float64)


class _Kernels(NamedTuple):
    """The entry points of the kernels a Snake calls, for the type of its workspace (see
    :mod:`snake_pin.workspace` and :func:`snake_pin.compile.entry_point`): x, xdot and tau
    of any strides."""

    state: Any
    terms: Any
    forward: Any
    force: Any


def _kernel_entry_points(ws) -> _Kernels:
    vector = types.Array(types.float64, 1, "A")
    # Pinocchio's M: a dense copy, C-ordered (and symmetric: read the same either way)
    matrix = types.Array(types.float64, 2, "C")
    ws_t = typeof(ws)
    return _Kernels(
        entry_point(workspace.workspace_state, vector, vector, ws_t),
        entry_point(workspace.workspace_terms, matrix, vector, vector, vector, ws_t),
        entry_point(workspace.workspace_forward, ws_t, vector),
        entry_point(workspace.workspace_force, vector, vector, ws_t),
    )


def _readonly(value) -> np.ndarray:
    arr = np.array(value, dtype=float)
    arr.setflags(write=False)
    return arr


class Snake:
    """A planar snake robot in its environment: Pinocchio model, state maps, dynamics.

    Build one with :meth:`from_design` or :meth:`from_urdf`. All methods take the paper's
    state ``x = [q_1..q_{N-1}, theta_N, p_x, p_y]`` and ``xdot`` (see
    :class:`snake_pin.StateLayout`). The physical parameters are read-only; a snake with
    other parameters is another Snake (:meth:`with_environment`). The Pinocchio ``data``
    is scratch space owned by this object: do not share one Snake between threads.

    Attributes:
        model: The ``pin.Model`` (planar root joint, gravity zero).
        chain: The :class:`snake_pin.model.SnakeChain` (chain description) it was built on.
        data: Its ``pin.Data`` scratch space.
        layout: Named slices of x.
        link_names: URDF names of the links, tail (1) to head (N).
        joint_names: URDF names of the joints, joint i between links i and i+1.
        environment: The :class:`snake_pin.environments.Environment` acting on the links.
        design: The :class:`SnakeDesign` it was built from, or None for a URDF.
        source: Path of the URDF, or ``"<design NAME>"``.
    """

    def __init__(
        self,
        chain: SnakeChain,
        environment: Environment,
        design: SnakeDesign | None = None,
        source: str = "<string>",
    ):
        if not isinstance(environment, Environment):
            raise ForceModelError(
                f"environment must be a snake_pin.environments.Environment, got "
                f"{type(environment).__name__}"
            )
        self.chain = chain
        self.model = chain.model
        self.data = make_data(self.model, chain.n_links)
        self.layout = StateLayout(chain.n_links)
        self.map = StateMap(chain, self.data)
        self.link_names = chain.link_names
        self.joint_names = chain.joint_names
        self.design = design
        self.source = source
        #: The URDF text it was loaded from (None for a design).
        self.urdf_text: str | None = None
        self._geometry = kernel_geometry(chain, self.data)
        self._size = self.layout.size
        self._tau_shape = (self.n_joints,)
        self._set_environment(environment)
        self._frames = chain.cm_frame_ids
        self._no_environment = EnvironmentTables.empty(self.n_links)
        # scratch buffers of the compiled path (like Pinocchio's data): q, v and the terms
        self._q = np.array(self._geometry.q_template)
        self._v = np.zeros(self.model.nv)
        self._terms = DynamicsTerms.empty(self.n_links)
        self._memo_key: bytes | None = None
        self._workspace = workspace.make_workspace(
            self._geometry, self._tables, self._terms, self._q, self._v
        )
        self._vacuum = workspace.make_workspace(
            self._geometry, self._no_environment, self._terms, self._q, self._v
        )
        self._kernels = _kernel_entry_points(self._workspace)

    @property
    def snake_model(self) -> SnakeChain:
        """Deprecated name of :attr:`chain`."""
        warnings.warn(
            "Snake.snake_model is deprecated; use Snake.chain", DeprecationWarning, stacklevel=2
        )
        return self.chain

    def _set_environment(self, environment: Environment) -> None:
        self._environment = environment
        sm = self.chain
        self._tables = environment.link_tables(self.n_links, sm.masses, sm.lengths)

    @property
    def environment(self) -> Environment:
        """The environment acting on the links (read-only; see :meth:`with_environment`)."""
        return self._environment

    def with_environment(self, environment: Environment) -> Snake:
        """The same robot in another environment (a new Snake; this one is unchanged)."""
        other = Snake(self.chain, environment, design=self.design, source=self.source)
        other.urdf_text = self.urdf_text
        return other

    @property
    def c_t(self) -> np.ndarray:
        """Tangential viscous coefficients per link [N s/m] (read-only): the sum over the
        environment's viscous components, current-relative drag included."""
        return self._viscous_column(0)

    @property
    def c_n(self) -> np.ndarray:
        """Normal viscous coefficients per link [N s/m] (read-only), as :attr:`c_t`."""
        return self._viscous_column(1)

    def _viscous_column(self, column: int) -> np.ndarray:
        lp = self._tables.link_params
        return _readonly(lp[self._tables.kind == VISCOUS, :, column].sum(axis=0))

    # -- construction ---------------------------------------------------
    @classmethod
    def from_design(cls, design: SnakeDesign, environment: Environment | None = None) -> Snake:
        """Build the snake of a :class:`SnakeDesign` (through its generated URDF).

        Args:
            design: The design.
            environment: The forces on the links; default the design's viscous ground
                ``ViscousGround(design.c_t, design.c_n)``.
        """
        if not isinstance(design, SnakeDesign):
            raise TypeError(f"expected a SnakeDesign, got {type(design).__name__}")
        text = urdf_string(design)
        sm = build_snake_chain(text, source=f"<design {design.name}>")
        if environment is None:
            environment = ViscousGround(c_t=tuple(design.c_t), c_n=tuple(design.c_n))
        return cls(sm, environment, design=design, source=f"<design {design.name}>")

    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike[str],
        *,
        c_t: ArrayLike | None = None,
        c_n: ArrayLike | None = None,
        head: str = "tip",
        environment: Environment | None = None,
    ) -> Snake:
        """Load a snake from a URDF file.

        Args:
            path: The URDF file.
            c_t: Tangential friction coefficient(s) [N s/m], one or one per link
                (tail first). ``None`` reads them from the URDF's
                ``<viscous_friction>`` elements (see :mod:`snake_pin.urdf`).
            c_n: Normal friction coefficient(s) [N s/m], likewise.
            head: ``"tip"`` (the link farthest from the URDF root, default) or
                ``"root"`` (the URDF root link is the head).
            environment: The forces on the links; when given, c_t, c_n and the URDF's
                ``<viscous_friction>`` are not used.

        Raises:
            URDFError: The file is missing or not a planar snake (subclasses
                name the offending link or joint).
            FrictionError: Friction is neither given nor in the URDF, or invalid.
        """
        text = read_urdf_text(path)  # bounded size, regular files only, UTF-8
        return cls.from_urdf_text(
            text, source=str(path), c_t=c_t, c_n=c_n, head=head, environment=environment
        )

    @classmethod
    def from_urdf_text(
        cls,
        text: str,
        *,
        source: str = "<string>",
        c_t: ArrayLike | None = None,
        c_n: ArrayLike | None = None,
        head: str = "tip",
        environment: Environment | None = None,
    ) -> Snake:
        """Load a snake from URDF text (as :meth:`from_urdf`; ``source`` names it)."""
        sm = build_snake_chain(text, source=source, head=head)
        if environment is None:
            environment = viscous_ground_of_urdf(text, sm.link_names, sm.masses, source, c_t, c_n)
        snake = cls(sm, environment, source=source)
        snake.urdf_text = text
        return snake

    # -- sizes and parameters ------------------------------------------
    @property
    def n_links(self) -> int:
        """Number of links N."""
        return self.layout.n_links

    @property
    def n_joints(self) -> int:
        """Number of joints N - 1."""
        return self.chain.n_joints

    @property
    def link_lengths(self) -> np.ndarray:
        """Link lengths [m], tail first (read-only)."""
        return _readonly(self.chain.lengths)

    @property
    def link_masses(self) -> np.ndarray:
        """Link masses [kg], tail first (read-only)."""
        return _readonly(self.chain.masses)

    @property
    def link_inertias(self) -> np.ndarray:
        """Link moments of inertia about their CM, normal to the plane [kg m^2] (read-only)."""
        return _readonly(self.chain.inertias)

    @property
    def total_mass(self) -> float:
        """Total mass [kg]."""
        return self._geometry.total_mass

    @property
    def head_link(self) -> str:
        """URDF name of the head link (link N)."""
        return self.link_names[-1]

    def __repr__(self) -> str:
        return (
            f"Snake(n_links={self.n_links}, total_mass={self.total_mass:.4g} kg, "
            f"head={self.head_link!r}, environment={type(self.environment).__name__}, "
            f"source={self.source!r})"
        )

    # -- input checks ----------------------------------------------------
    @overload
    def check_state(self, x: ArrayLike, xdot: None = None) -> tuple[np.ndarray, None]: ...
    @overload
    def check_state(self, x: ArrayLike, xdot: ArrayLike) -> tuple[np.ndarray, np.ndarray]: ...
    def check_state(
        self, x: ArrayLike, xdot: ArrayLike | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Validate x (and xdot) as finite vectors of length N + 2; return arrays."""
        x = check_vector(x, self.layout.size, "x")
        if xdot is None:
            return x, None
        return x, check_vector(xdot, self.layout.size, "xdot")

    # -- coordinates ------------------------------------------------------
    @overload
    def to_pinocchio(self, x: ArrayLike, xdot: None = None) -> tuple[np.ndarray, None]: ...
    @overload
    def to_pinocchio(self, x: ArrayLike, xdot: ArrayLike) -> tuple[np.ndarray, np.ndarray]: ...
    def to_pinocchio(
        self, x: ArrayLike, xdot: ArrayLike | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Pinocchio's (q, v) of the paper's (x, xdot); v root part in LOCAL frame."""
        x, xdot = self.check_state(x, xdot)
        return self.map.to_pinocchio(x, xdot)

    @overload
    def from_pinocchio(self, q: ArrayLike, v: None = None) -> tuple[np.ndarray, None]: ...
    @overload
    def from_pinocchio(self, q: ArrayLike, v: ArrayLike) -> tuple[np.ndarray, np.ndarray]: ...
    def from_pinocchio(
        self, q: ArrayLike, v: ArrayLike | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The paper's (x, xdot) of Pinocchio's (q, v)."""
        q = check_vector(q, self.model.nq, "q")
        if v is not None:
            v = check_vector(v, self.model.nv, "v")
        return self.map.from_pinocchio(q, v)

    def link_angles(self, x: ArrayLike) -> np.ndarray:
        """Absolute link angles theta_1..theta_N [rad]: theta_i = theta_N + sum_{j>=i} q_j."""
        x, _ = self.check_state(x)
        return self.layout.link_angles(x)

    def _kinematics(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        if v is None:
            pin.forwardKinematics(self.model, self.data, q)
        else:
            pin.forwardKinematics(self.model, self.data, q, v)
        pin.updateFramePlacements(self.model, self.data)

    def link_positions(self, x: ArrayLike) -> np.ndarray:
        """Link CM positions in the world frame, (N, 2) [m], tail first."""
        q, _ = self.to_pinocchio(x)
        self._kinematics(q)
        return np.array([self.data.oMf[f].translation[:2] for f in self._frames])

    def link_velocities(self, x: ArrayLike, xdot: ArrayLike) -> np.ndarray:
        """Link CM velocities in the WORLD frame, (N, 2) [m/s], tail first."""
        q, v = self.to_pinocchio(x, xdot)
        self._kinematics(q, v)
        return np.array(
            [
                pin.getFrameVelocity(self.model, self.data, f, pin.LOCAL_WORLD_ALIGNED).linear[:2]
                for f in self._frames
            ]
        )

    def link_tangent_velocities(self, x: ArrayLike, xdot: ArrayLike) -> np.ndarray:
        """(v_t, v_n) of each link CM in its link frame (LOCAL), (N, 2) [m/s], eq. (9)."""
        q, v = self.to_pinocchio(x, xdot)
        self._kinematics(q, v)
        return np.array(
            [
                pin.getFrameVelocity(self.model, self.data, f, pin.LOCAL).linear[:2]
                for f in self._frames
            ]
        )

    def center_of_mass(self, x: ArrayLike) -> np.ndarray:
        """The robot's CM (p_x, p_y) [m], computed by Pinocchio from the configuration."""
        q, _ = self.to_pinocchio(x)
        return np.array(pin.centerOfMass(self.model, self.data, q)[:2])

    def kinetic_energy(self, x: ArrayLike, xdot: ArrayLike) -> float:
        """Kinetic energy (4)-(5) [J]."""
        q, v = self.to_pinocchio(x, xdot)
        return float(pin.computeKineticEnergy(self.model, self.data, q, v))

    def linear_momentum(self, x: ArrayLike, xdot: ArrayLike) -> np.ndarray:
        """Total linear momentum in the WORLD frame (2,) [kg m/s]."""
        x, xdot = self.check_state(x, xdot)
        return self.total_mass * xdot[self.layout.p]

    def angular_momentum(self, x: ArrayLike, xdot: ArrayLike) -> float:
        """Total angular momentum about the world origin, z component [kg m^2/s]."""
        q, v = self.to_pinocchio(x, xdot)
        pin.computeCentroidalMomentum(self.model, self.data, q, v)
        h_g = self.data.hg  # about the CM, world-aligned axes
        com = self.data.com[0]
        lin = np.array(h_g.linear)
        return float(h_g.angular[2] + com[0] * lin[1] - com[1] * lin[0])

    # -- dynamics in Pinocchio coordinates -------------------------------
    def cm_jacobians(self, q: np.ndarray) -> np.ndarray:
        """Stacked (2N, nv) LOCAL Jacobians of the link CM frames, rows (v_t, v_n) per link.

        Expressed in each link's CM frame (pin.LOCAL), x along the link.
        """
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return np.vstack(
            [pin.getFrameJacobian(self.model, self.data, f, pin.LOCAL)[:2] for f in self._frames]
        )

    def joint_torques_pin(self, tau: ArrayLike) -> np.ndarray:
        """Generalised force on Pinocchio's v (nv,) of the paper's joint torques tau [N m]."""
        out = np.zeros(self.model.nv)
        out[self.map.v_index] = self.map.d * tau
        return out

    # -- the compiled path: every method below goes through dynamics_terms ---
    def dynamics_terms(self, x: ArrayLike, xdot: ArrayLike) -> DynamicsTerms:
        """M_x, h_x and the partial linearisation at (x, xdot), in the paper's coordinates.

        Two Pinocchio calls (crba, nonLinearEffects) and three compiled kernels. Like
        Pinocchio's ``data``, the arrays returned are this Snake's scratch buffers, valid
        until its next evaluation at another state: copy them to keep them (the methods
        :meth:`mass_matrix`, :meth:`bias` and :meth:`partial_linearization` return copies).
        A second call at the same (x, xdot) (e.g. the plant's forward dynamics after a
        controller that uses this same Snake as its model) reuses the result.
        """
        size = self._size
        if not (
            type(x) is np.ndarray
            and type(xdot) is np.ndarray
            and x.dtype == _F64
            and xdot.dtype == _F64
            and x.shape == xdot.shape == (size,)
        ):
            x, xdot = self.check_state(x, xdot)
        key = x.tobytes() + xdot.tobytes()
        if key == self._memo_key:
            return self._terms
        ws, q, v, kern = self._workspace, self._q, self._v, self._kernels
        if not kern.state(x, xdot, ws):
            self.check_state(x, xdot)  # raises StateError naming the entries
        M = pin.crba(self.model, self.data, q, CRBA_CONVENTION)
        nle = pin.nonLinearEffects(self.model, self.data, q, v)
        kern.terms(M, nle, x, xdot, ws)
        self._memo_key = key
        return self._terms

    def mass_matrix(self, x: ArrayLike) -> np.ndarray:
        """M(x) of (7), (N+2, N+2), in the paper's coordinates [kg, kg m, kg m^2]."""
        x, _ = self.check_state(x)
        return self.dynamics_terms(x, np.zeros_like(x)).mass_matrix.copy()

    def coriolis(self, x: ArrayLike, xdot: ArrayLike) -> np.ndarray:
        """C(x, xdot) xdot of (7), (N+2,) in the paper's coordinates (no environment)."""
        x, xdot = self.check_state(x, xdot)
        self._memo_key = None  # the buffers are reused below
        q, v, kern = self._q, self._v, self._kernels
        kern.state(x, xdot, self._vacuum)
        M = pin.crba(self.model, self.data, q, CRBA_CONVENTION)
        nle = pin.nonLinearEffects(self.model, self.data, q, v)
        kern.terms(M, nle, x, xdot, self._vacuum)
        return self._terms.bias.copy()

    def friction_force(self, x: ArrayLike, xdot: ArrayLike) -> np.ndarray:
        """The environment's generalised force F_env = -tau_ext of (11), (N+2,), paper
        coordinates [N m, N]: sum_i J_i^T f_i (velocity-dependent part; with added mass,
        the part proportional to xddot is in :meth:`mass_matrix`)."""
        x, xdot = self.check_state(x, xdot)
        return self._kernels.force(x, xdot, self._workspace)

    def bias(self, x: ArrayLike, xdot: ArrayLike) -> np.ndarray:
        """h(x, xdot) = C xdot + tau_ext = C xdot - F_env, so that M xddot + h = B tau."""
        return self.dynamics_terms(x, xdot).bias.copy()

    def forward_dynamics(self, x: ArrayLike, xdot: ArrayLike, tau: ArrayLike) -> np.ndarray:
        """Accelerations xddot (N+2,) under joint torques tau (N-1,) [N m] and the environment.

        Args:
            x: State (N+2,), layout of :class:`StateLayout`.
            xdot: Its time derivative (N+2,).
            tau: Joint torques [N m], tau_i acting on q_i (+tau_i on link i,
                -tau_i on link i+1).

        Returns:
            xddot [rad/s^2, m/s^2].
        """
        self.dynamics_terms(x, xdot)
        if not (type(tau) is np.ndarray and tau.dtype == _F64 and tau.shape == self._tau_shape):
            tau = check_vector(tau, self.n_joints, "tau")
        out = self._kernels.forward(self._workspace, tau)
        if out[0] != out[0]:  # nan: a non-finite torque (or a mass matrix not positive definite)
            check_vector(tau, self.n_joints, "tau")
            if not np.all(np.isfinite(out)):
                raise StateError(f"the mass matrix at x = {np.asarray(x).tolist()} is singular")
        return out

    def partial_linearization(self, x: ArrayLike, xdot: ArrayLike) -> PartialLinearization:
        """The terms alpha, zeta, beta, f of (14)-(18) at (x, xdot)."""
        t = self.dynamics_terms(x, xdot)
        return PartialLinearization(
            alpha=t.alpha.copy(),
            zeta=t.zeta.copy(),
            beta=t.coupling[0].copy(),
            f=t.f.copy(),
            coupling=t.coupling.copy(),
        )

    def joint_torques(self, x: ArrayLike, xdot: ArrayLike, vartheta: ArrayLike) -> np.ndarray:
        """Torques psi = alpha vartheta + zeta (14) [N m] that give qddot = vartheta [rad/s^2]."""
        vartheta = check_vector(vartheta, self.n_joints, "vartheta")
        t = self.dynamics_terms(x, xdot)
        return t.alpha @ vartheta + t.zeta

    def straight_state(self, theta_n: float = 0.0, p: ArrayLike = (0.0, 0.0)) -> np.ndarray:
        """x of the straight snake (q = 0) with head angle theta_n [rad] and CM p [m]."""
        if not np.isfinite(theta_n):
            raise StateError(f"theta_n must be finite, got {theta_n}")
        return self.layout.join(np.zeros(self.n_joints), theta_n, check_vector(p, 2, "p"))
