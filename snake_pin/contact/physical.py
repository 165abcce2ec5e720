"""A physical obstacle-contact model: capsule links, the obstacle's normal, a Coulomb cone.

The second contact option of ``snake_pin.simulate(..., obstacles=field,
contact=PhysicalContact(...))`` (the paper's hybrid model, :mod:`.hybrid`, stays the
default). Unlike Liljebaeck et al. (2010), where the force acts at the link CM along the
LINK normal, here:

* link i is a capsule: the segment L_i = {c_i + s t_i, |s| <= l_i} of (31) swept by a disc
  of radius w (``link_half_width``) [m];
* for each (link, peg) pair the closest point a of L_i to the peg centre P gives the
  signed gap = |a - P| - R - w [m] (< 0: penetration), the OBSTACLE's normal
  n = (a - P) / |a - P| (WORLD, from the peg into the link), and the contact point
  p = a - w n on the link's surface (WORLD);
* the point's velocity is v_p = v_cm + omega x (p - c_i) from Pinocchio's frame Jacobian
  of the link's CM frame (``pin.getFrameJacobian``, LOCAL_WORLD_ALIGNED), mapped to the
  paper's xdot by ``StateMap.velocity_matrix_inverse``; its rows in the contact frame
  (t_c, e_z, n) with t_c = (-n_y, n_x) are the contact Jacobian J (3 rows per contact on
  xdot; the e_z row is zero in the plane);
* the contact impulses lambda (per contact (lambda_t, lambda_z, lambda_n) [N s]) solve
  Pinocchio 4's conic problem lambda in K_mu, sigma = G lambda + g in K_mu^* with De
  Saxce's correction (the Coulomb NCP, ``solve_ncp``), G = J M^-1 J^T (the Delassus
  matrix, computed here from the plant's M and handed to ``pin.DelassusOperatorDense``)
  and g = J v_free + (0, 0, b) the free contact velocities plus the gap offset
  b = gap / h (gap >= 0: the contact closes at most its gap in the step) or
  b = max(correction_rate x gap, -max_correction_speed) (gap < 0: the penetration is
  pushed out at a bounded speed, independent of h),
  by ``pin.ADMMConstraintSolver`` or ``pin.PGSConstraintSolver`` on
  ``pin.PointContactConstraintModel``s carrying ``pin.CoulombFrictionCone(mu_o)``.

Why the Delassus matrix is built here: ``pin.computeDelassusMatrix`` takes the legacy
``RigidConstraintModel``s, placed on a joint at a fixed placement, and Pinocchio's M of the
bare multibody; a contact point here moves along the capsule at every step and the plant's
M is the paper's (``Snake.dynamics_terms``, with an environment's added mass, e.g. Water).
J M^-1 J^T from the frame Jacobians is the same operator (tests/test_contact_physical.py
checks it against ``computeDelassusMatrix`` of CONTACT_3D models at the contact points to
1e-12) and is what Pinocchio's solvers take (``DelassusOperatorDense``). The
``PointContactConstraintModel``s are passed for their cones and sizes only (the generic
``ConstraintModel.set()`` is not reachable from Python: "Set method is not accessible").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..checks import positive_number
from ..compile import compiled
from ..errors import ContactModelError, StateError
from .geometry import Segments, check_pegs

__all__ = [
    "CONTACT_SOLVERS",
    "CapsuleContacts",
    "ImpulseSolution",
    "PhysicalContact",
    "PinocchioConeSolver",
    "capsule_contacts",
    "contact_point_jacobian",
    "delassus",
]

_PGS_MIN_MU = 1e-12  # [-] the cone PGS gets for mu_o = 0 (see PinocchioConeSolver)

#: The Pinocchio conic solvers a :class:`PhysicalContact` can use.
CONTACT_SOLVERS = ("admm", "pgs")


def _positive(name: str, value, unit: str, upper: float = math.inf) -> float:
    """:func:`snake_pin.checks.positive_number` raising ContactModelError (field, value)."""

    def error(message: str) -> ContactModelError:
        return ContactModelError(message, name, value)

    return positive_number(name, value, unit, upper, error=error)


@dataclass(frozen=True)
class PhysicalContact:
    """Parameters of the physical contact model and its time-stepping plant.

    Attributes:
        link_half_width: Capsule radius w of every link [m] (> 0, <= 1 m). The default,
            0.021 m, is half the visual width (0.3 x 0.14 m) of the shipped
            ``liljeback2010`` design.
        time_step: Step h of the semi-implicit Euler plant [s] (> 0, <= 0.1 s). The ground
            forces and the controller are explicit in the step: on the isotropic Coulomb
            ground smoothed at eps = 1e-3 m/s (slope mu g / eps ~ 3e3 1/s) 1e-3 s diverges
            (measured), 2e-4 s runs but is 20 % off in 0.1 s of CM motion, 1e-4 s agrees
            with RK45 at rtol 1e-8 to 1e-7 m (the default).
        solver: Pinocchio's conic solver, "admm" (``ADMMConstraintSolver``) or "pgs"
            (``PGSConstraintSolver``).
        tolerance: The solver's absolute feasibility and complementarity tolerances
            [m/s and N s] (> 0, <= 1e-2).
        max_iterations: The solver's iteration limit (whole number in [1, 1e6]).
        correction_rate: Rate at which a penetration is pushed out [1/s] (> 0, <= 1e4).
        max_correction_speed: Largest push-out speed [m/s] (> 0, <= 10): a start that
            overlaps a capsule (the paper's start is 1 mm from a peg for its width-0
            links) is resolved at this speed, not in one step.
        activation_distance: Pairs with a gap below this enter the solve [m] (> 0, <= 1 m):
            it must exceed the distance a link closes in one step.
    """

    link_half_width: float = 0.021  # [m]
    time_step: float = 1e-4  # [s]
    solver: str = "admm"
    tolerance: float = 1e-8
    max_iterations: int = 2000
    correction_rate: float = 20.0  # [1/s]
    max_correction_speed: float = 0.1  # [m/s]
    activation_distance: float = 0.01  # [m]

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "link_half_width", _positive("link_half_width", self.link_half_width, "m", 1.0))
        set_(self, "time_step", _positive("time_step", self.time_step, "s", 0.1))
        if self.solver not in CONTACT_SOLVERS:
            raise ContactModelError(
                f"solver must be one of {', '.join(CONTACT_SOLVERS)}, got {self.solver!r}",
                "solver",
                self.solver,
            )
        set_(self, "tolerance", _positive("tolerance", self.tolerance, "-", 1e-2))
        it = self.max_iterations
        if isinstance(it, (bool, np.bool_)) or not isinstance(it, (int, np.integer)):
            raise ContactModelError(
                f"max_iterations must be a whole number, got {it!r}", "max_iterations", it
            )
        if not 1 <= int(it) <= 1_000_000:
            raise ContactModelError(
                f"max_iterations must be in [1, 1e6], got {it}", "max_iterations", it
            )
        set_(self, "max_iterations", int(it))
        rate = _positive("correction_rate", self.correction_rate, "1/s", 1e4)
        set_(self, "correction_rate", rate)
        speed = _positive("max_correction_speed", self.max_correction_speed, "m/s", 10.0)
        set_(self, "max_correction_speed", speed)
        dist = _positive("activation_distance", self.activation_distance, "m", 1.0)
        set_(self, "activation_distance", dist)

    def describe(self) -> dict:
        """A JSON-friendly record (kept in ``traj.meta.extra["contact_model"]``)."""
        return {
            "type": "PhysicalContact",
            "link_half_width": self.link_half_width,
            "time_step": self.time_step,
            "solver": self.solver,
            "tolerance": self.tolerance,
            "max_iterations": self.max_iterations,
            "correction_rate": self.correction_rate,
            "max_correction_speed": self.max_correction_speed,
            "activation_distance": self.activation_distance,
        }


class CapsuleContacts(NamedTuple):
    """The (link, peg) pairs within the activation distance, WORLD.

    Attributes:
        link: Link of each pair (m,) (0-based, tail first).
        peg: Peg of each pair (m,) (index in the field).
        gap: Signed gap |a - P| - R - w (m,) [m] (< 0: penetration).
        normal: The obstacle's unit normal (m, 2), from the peg centre towards the link.
        point: The contact point on the link's surface (m, 2) [m].
        arm: point - c_i (m, 2) [m], from the link's CM.
    """

    link: np.ndarray
    peg: np.ndarray
    gap: np.ndarray
    normal: np.ndarray
    point: np.ndarray
    arm: np.ndarray


@compiled
def _capsule_pairs(cx, cy, tx, ty, half, centres, radii, half_width, within):
    """The arithmetic of :func:`capsule_contacts` on the segments' columns: (link, peg,
    gap, normal, point, arm, smallest gap of each link), pairs in row-major order."""
    n, n_pegs = cx.shape[0], centres.shape[0]
    dx = np.empty((n, n_pegs))
    dy = np.empty((n, n_pegs))
    gaps = np.empty((n, n_pegs))
    lowest = np.full(n, np.inf)
    count = 0
    for i in range(n):
        for j in range(n_pegs):
            rx = cx[i] - centres[j, 0]  # peg centre -> CM
            ry = cy[i] - centres[j, 1]
            along = -(rx * tx[i] + ry * ty[i])
            s = min(max(along, -half[i]), half[i])
            dx[i, j] = rx + s * tx[i]  # peg centre -> closest axis point a
            dy[i, j] = ry + s * ty[i]
            g = np.hypot(dx[i, j], dy[i, j]) - radii[j] - half_width
            gaps[i, j] = g
            if g < lowest[i] or g != g:
                lowest[i] = g
            if g < within:
                count += 1
    link = np.empty(count, dtype=np.int64)
    peg = np.empty(count, dtype=np.int64)
    gap = np.empty(count)
    normal = np.empty((count, 2))
    point = np.empty((count, 2))
    arm = np.empty((count, 2))
    k = 0
    for i in range(n):
        for j in range(n_pegs):
            if not (gaps[i, j] < within):
                continue
            link[k], peg[k], gap[k] = i, j, gaps[i, j]
            dd = np.hypot(dx[i, j], dy[i, j])
            if dd > 1e-12:
                normal[k, 0] = dx[i, j] / dd
                normal[k, 1] = dy[i, j] / dd
            else:  # the peg's centre on the axis: the link's local +y
                normal[k, 0] = -ty[i]
                normal[k, 1] = tx[i]
            for d in range(2):
                axis_point = centres[j, d] + (dx[i, j] if d == 0 else dy[i, j])
                point[k, d] = axis_point - half_width * normal[k, d]
            arm[k, 0] = point[k, 0] - cx[i]
            arm[k, 1] = point[k, 1] - cy[i]
            k += 1
    return link, peg, gap, normal, point, arm, lowest


def capsule_contacts(
    seg: Segments, centres: np.ndarray, radii: np.ndarray, half_width: float, within: float
) -> tuple[CapsuleContacts, np.ndarray]:
    """The capsule pairs with gap < ``within`` [m], and the smallest gap of each link (N,).

    A peg centre on a link's axis (|a - P| = 0, only deep inside the link) takes the
    link's local +y side as its normal. One compiled pass (:func:`_capsule_pairs`).

    Raises:
        ObstacleError: ``centres`` not (K, 2) or ``radii`` not (K,).
    """
    check_pegs("capsule_contacts", centres, radii)

    def column(a):
        return np.ascontiguousarray(a, dtype=float)

    link, peg, gap, normal, point, arm, lowest = _capsule_pairs(
        column(seg.centre[:, 0]), column(seg.centre[:, 1]), column(seg.tangent[:, 0]),
        column(seg.tangent[:, 1]), column(seg.half), column(centres).reshape(-1, 2),
        column(radii).reshape(-1), float(half_width), float(within),
    )  # fmt: skip
    return CapsuleContacts(link, peg, gap, normal, point, arm), lowest


def contact_point_jacobian(snake, x: np.ndarray, contacts: CapsuleContacts) -> np.ndarray:
    """J (3m, N+2): rows (t_c, e_z, n) of each contact point's WORLD velocity on xdot.

    From Pinocchio: ``computeJointJacobians`` at q(x), the CM frame's
    ``getFrameJacobian(..., LOCAL_WORLD_ALIGNED)`` (linear rows = v_cm, angular z row =
    omega, WORLD axes) times T^-1 (``StateMap.velocity_matrix_inverse``, v = T^-1 xdot),
    shifted to the point: v_p = v_cm + omega (-r_y, r_x), r = p - c_i. The e_z row is zero.
    """
    q, _ = snake.to_pinocchio(x)
    model, data = snake.model, snake.data
    Ti = snake.map.velocity_matrix_inverse(q)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    frames = snake.chain.cm_frame_ids
    m = len(contacts.link)
    J = np.zeros((3 * m, x.size))
    cache: dict[int, np.ndarray] = {}
    for k in range(m):
        i = int(contacts.link[k])
        if i not in cache:
            J6 = pin.getFrameJacobian(model, data, frames[i], pin.LOCAL_WORLD_ALIGNED)
            cache[i] = J6[[0, 1, 5]] @ Ti
        Jc = cache[i]
        rx, ry = contacts.arm[k]
        Jp = Jc[:2] + np.outer([-ry, rx], Jc[2])
        n = contacts.normal[k]
        J[3 * k] = -n[1] * Jp[0] + n[0] * Jp[1]
        J[3 * k + 2] = n[0] * Jp[0] + n[1] * Jp[1]
    return J


def delassus(M: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(G, M^-1 J^T): the Delassus matrix G = J M^-1 J^T [m/(N s^2) x s] of the contacts."""
    try:
        MinvJt = np.linalg.solve(M, J.T)
    except np.linalg.LinAlgError:
        raise StateError("the mass matrix is singular") from None
    G = J @ MinvJt
    return 0.5 * (G + G.T), MinvJt


class ImpulseSolution(NamedTuple):
    """One contact solve.

    Attributes:
        impulse: (m, 3) [N s], per contact (lambda_t, lambda_z, lambda_n) in its frame.
        velocity: (m, 3) [m/s], sigma = G lambda + g (the contact velocities, offset).
        iterations: The solver's iterations.
        converged: Whether it met its tolerances.
        residual: max(primal, dual feasibility, complementarity) as the solver reports.
    """

    impulse: np.ndarray
    velocity: np.ndarray
    iterations: int
    converged: bool
    residual: float


class PinocchioConeSolver:
    """Pinocchio's ADMM or PGS conic solver with a pool of point-contact cone models.

    Args:
        snake: The plant (its Pinocchio model builds the ``PointContactConstraintModel``s).
        mu: Obstacle friction mu_o [-] of every cone.
        params: The :class:`PhysicalContact`.
    """

    def __init__(self, snake, mu: float, params: PhysicalContact):
        self.model, self.mu, self.params = snake.model, float(mu), params
        if params.solver == "pgs" and self.mu == 0.0:
            # Pinocchio 4.1's PGS on CoulombFrictionCone(0) returns after 0 iterations as
            # converged with complementarity violated (4e-3 m/s, measured on 3 contacts);
            # with mu = 1e-12 it solves the same problem to 1e-12 (friction <= 1e-12 lambda_n)
            self.mu = _PGS_MIN_MU
        self.models: list = []
        self.datas: list = []
        if params.solver == "admm":
            self.solver = pin.ADMMConstraintSolver()
            self.settings = pin.ADMMSolverSettings()
            self.result = pin.ADMMSolverResult()
        else:
            self.solver = pin.PGSConstraintSolver()
            self.settings = pin.PGSSolverSettings()
            self.result = pin.PGSSolverResult()
        s = self.settings
        s.absolute_feasibility_tol = s.absolute_complementarity_tol = params.tolerance
        s.relative_feasibility_tol = s.relative_complementarity_tol = params.tolerance
        s.max_iterations = params.max_iterations
        s.solve_ncp = True

    def _constraints(self, m: int):
        while len(self.models) < m:
            c = pin.PointContactConstraintModel(self.model, 1)
            c.setFriction(self.mu)
            self.models.append(c)
            self.datas.append(c.createData())
        models, datas = pin.StdVec_ConstraintModel(), pin.StdVec_ConstraintData()
        for k in range(m):
            models.append(self.models[k])
            datas.append(self.datas[k])
        return models, datas

    def solve(self, G: np.ndarray, g: np.ndarray) -> ImpulseSolution:
        """lambda in the cones with sigma = G lambda + g in their duals (Coulomb NCP)."""
        m = len(g) // 3
        models, datas = self._constraints(m)
        self.result.clearConstraintImpulseGuess()
        converged = bool(
            self.solver.solve(
                pin.DelassusOperatorDense(G), g, models, datas, self.settings, self.result
            )
        )
        lam = np.asarray(self.result.retrieveConstraintImpulses(), dtype=float).copy()
        res = self.result
        residual = max(res.primal_feasibility, res.dual_feasibility, res.complementarity)
        return ImpulseSolution(
            lam.reshape(m, 3),
            (G @ lam + g).reshape(m, 3),
            int(res.iterations),
            converged,
            float(residual),
        )
