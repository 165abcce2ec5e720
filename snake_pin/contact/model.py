"""The contact model of Liljebaeck et al. (2010), Sec. V, in the project's coordinates.

With x = [q_1..q_{N-1}, theta_N, p_x, p_y] and M(x) xddot + h(x, xdot) = B tau (the Snake's
dynamics, its environment's forces in h):

* C(x) (37): row i maps xdot to the velocity of link i's CM along the link's local +y axis
  [m/s]; C_t, from the tangential rows, gives the CM velocities along the links. Both come
  from the compiled CM kinematics (:mod:`snake_pin.contact.kinematics`, one pass with the
  drift and v_t), not from Pinocchio's LOCAL CM Jacobians times T^-1(x): the same rows to
  rounding (tests/test_contact_model.py checks them against Pinocchio's ``cm_jacobians``
  and the closed form (37)) at a fraction of the cost. Pinocchio supplies M and the bias.
* (dC/dt) xdot: the normal CM accelerations at xddot = 0, from the exact formula
  d/dt (n_i . c_i') = n_i . c_i'' - theta_i' (t_i . c_i') with c_i'' at xddot = 0 from the
  Snake's compiled kinematics (tested against finite differences of C xdot).
* Cbar = S_c(alpha) C (38): the rows of the links with alpha_i != 0, times alpha_i.
* Lambda (51) with ambiguity 4's |S_c|: column j = C_t,i^T sgn(v_t,i) for the j-th contact
  link i, so -mu_o Lambda lambda is the generalised force of the obstacle friction
  -mu_o |f_c,i| sgn(v_t,i) t_i at the CMs (sgn(0) = 0, ambiguity 10).
* Flow LCP (53): a_n = Cbar xddot_free + (dCbar/dt) xdot + Cbar M^-1 (Cbar^T - mu_o Lambda)
  lambda, with xddot_free = M^-1 (B tau - h), the ground forces and torques included.
* Impulse LCP (58): v_n+ = Cbar xdot- + Cbar M^-1 Cbar^T lambda; xdot+ = xdot- +
  M^-1 Cbar^T lambda (59).

The flow is one compiled call after the Snake's Pinocchio evaluation
(:func:`.flow_kernels.flow_solve`, from :func:`solve_flow`; :func:`flow_lcp` checks the
inputs first); Lemke's fallback, for m > 10 or no passing basis, is Python's.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import ContactError, StateError
from ..state import check_vector
from .flow_kernels import complementarity_residual, flow_solve, signed_force
from .kinematics import contact_kinematics
from .lcp import MASKS, finish_lcp, is_p_matrix, solve_lcp
from .lcp_kernels import LCP_OK

__all__ = [
    "FlowSolution",
    "FlowTerms",
    "ImpactSolution",
    "check_p_matrix",
    "contact_jacobians",
    "flow_lcp",
    "flow_residual",
    "impact_lcp",
    "normal_drift",
    "normal_jacobian",
    "signed_contact_force",
    "solve_flow",
]


class FlowSolution(NamedTuple):
    """The flow LCP (53) at one instant.

    Attributes:
        xddot: Accelerations (N+2,) [rad/s^2, m/s^2].
        lam: Contact force magnitudes lambda (m,) [N].
        a_n: Normal accelerations alpha_i C_i xddot + drift (m,) [m/s^2], >= 0: the LCP's
            y, exactly 0 where lambda > 0.
        links: The contact links (m,) (alpha != 0, increasing, 0-based).
        residual: max(|lam * a_n|, -min(lam, 0), -min(a_n, 0)).
    """

    xddot: np.ndarray
    lam: np.ndarray
    a_n: np.ndarray
    links: np.ndarray
    residual: float


class ImpactSolution(NamedTuple):
    """The impulse LCP (58)-(59) at an impact.

    Attributes:
        xdot_plus: Post-impact velocities (N+2,).
        impulse: Impulses lambda (m,) [N s], >= 0.
        v_n_plus: Post-impact normal velocities alpha_i C_i xdot+ (m,) [m/s], >= 0.
        links: The contact links after the impact (m,) (alpha+ != 0, increasing).
    """

    xdot_plus: np.ndarray
    impulse: np.ndarray
    v_n_plus: np.ndarray
    links: np.ndarray


def contact_jacobians(snake, x) -> tuple[np.ndarray, np.ndarray]:
    """(C, C_t), each (N, N+2): the normal (37) and tangential CM-velocity rows on xdot."""
    x, _ = snake.check_state(x)
    C, Ct, _, _ = contact_kinematics(x, np.zeros_like(x), snake._geometry)
    return C, Ct


def normal_jacobian(snake, x) -> np.ndarray:
    """C(x) of (37) in the project's coordinates (N, N+2): row i maps xdot to the velocity
    of link i's CM along its local +y axis [m/s]."""
    return contact_jacobians(snake, x)[0]


def normal_drift(snake, x, xdot) -> np.ndarray:
    """(dC/dt) xdot (N,) [m/s^2]: the normal CM accelerations at xddot = 0."""
    x, xdot = snake.check_state(x, xdot)
    return contact_kinematics(x, xdot, snake._geometry)[2]


def signed_contact_force(alpha, links, lam, n_links: int) -> np.ndarray:
    """f_c (N,) [N]: alpha_i lambda_j(i) along link i's local +y, 0 without contact (amb. 6)."""
    links = np.ascontiguousarray(links, dtype=np.int64).reshape(-1)
    alpha = np.ascontiguousarray(alpha, dtype=np.float64).reshape(-1)
    lam = np.ascontiguousarray(lam, dtype=np.float64).reshape(-1)
    n_links = int(n_links)
    if (
        alpha.shape != (n_links,)
        or lam.shape != links.shape
        or (links.size and not (0 <= links.min() and links.max() < n_links))
    ):
        raise StateError(
            f"signed_contact_force needs alpha ({n_links},), links in [0, {n_links}) and one "
            f"lambda per link, got shapes {alpha.shape}, {links.shape}, {lam.shape}"
        )
    return signed_force(alpha, links, lam, n_links)


def _contact_links(alpha, n: int) -> tuple[np.ndarray, np.ndarray]:
    alpha = np.asarray(alpha)
    if (
        alpha.shape != (n,)
        or alpha.dtype.kind not in "iuf"
        or not np.abs(alpha).max() <= 1
        or not np.all(alpha == np.round(alpha))
    ):
        raise StateError(f"alpha must be N = {n} values in {{-1, 0, 1}}, got {alpha!r:.200}")
    links = np.flatnonzero(alpha)
    return links, alpha[links].astype(float)


def _solve_spd(M: np.ndarray, B: np.ndarray) -> np.ndarray:
    """M^-1 B for the symmetric positive definite M (a small dense solve)."""
    try:
        return np.linalg.solve(M, B)
    except np.linalg.LinAlgError:
        raise StateError("the mass matrix is singular") from None


class FlowTerms(NamedTuple):
    """What :func:`solve_flow` computes (the raw form of a :class:`FlowSolution`).

    Attributes:
        xddot: Accelerations (N+2,) [rad/s^2, m/s^2].
        lam: Contact force magnitudes lambda (m,) [N].
        a_n: Normal accelerations (m,) [m/s^2].
        lcp_matrix: The LCP's A (m, m) (for the P-matrix test).
        links: The contact links (m,) int64, increasing, 0-based.
    """

    xddot: np.ndarray
    lam: np.ndarray
    a_n: np.ndarray
    lcp_matrix: np.ndarray
    links: np.ndarray


def check_p_matrix(A: np.ndarray, links: np.ndarray, mu: float, t: float | None) -> None:
    """ContactError (with t and the links) unless the flow LCP's A is a P-matrix."""
    if not is_p_matrix(A):
        raise ContactError(
            f"the flow LCP matrix of links {(np.asarray(links) + 1).tolist()} (1-based) is not "
            f"a P-matrix (mu_o = {mu:g} is above the bound of Proposition 18)",
            t=t,
            links=links,
        )


def solve_flow(snake, x, xdot, tau, alpha, mu, friction_eps, pressed, *, has_guess=True,
               t=None, check_p=False) -> FlowTerms:  # fmt: skip
    """The flow LCP (53) without the input checks of :func:`flow_lcp` (the hybrid plant's
    right-hand side): x, xdot (N+2,) float64 arrays, alpha (N,) int64 in {-1, 0, 1},
    ``pressed`` (N,) bools (the last solve's support, tried first with ``has_guess``,
    and overwritten with this one's). One Pinocchio evaluation of the Snake
    (``dynamics_terms``) and one compiled call (:func:`.flow_kernels.flow_solve`); Lemke's
    fallback in Python.

    Raises:
        StateError: A non-finite torque, or a singular mass matrix.
        ContactError: A not a P-matrix (with ``check_p``), a non-finite LCP, or no
            solution found (with t).
    """
    snake.dynamics_terms(x, xdot)
    tau = check_vector(tau, snake.n_joints, "tau")
    try:
        xddot, lam, a_n, A, a, minv_g, links, status = flow_solve(
            snake._workspace, tau, x, xdot, alpha, float(mu), float(friction_eps), pressed,
            has_guess, MASKS,
        )  # fmt: skip
    except np.linalg.LinAlgError:
        raise StateError("the mass matrix is singular") from None
    if xddot[0] != xddot[0]:  # nan: a non-finite torque (or M not positive definite)
        check_vector(tau, snake.n_joints, "tau")
        raise StateError(f"the mass matrix at x = {np.asarray(x).tolist()} is singular")
    if check_p:
        check_p_matrix(A, links, mu, t)
    if status != LCP_OK:  # Lemke's turn (or a non-finite LCP: an error)
        lam, a_n, _ = finish_lcp(A, a, lam, a_n, status, t)
        pressed[:] = False
        pressed[links] = lam > 0
        xddot = xddot + minv_g @ lam
    return FlowTerms(xddot, lam, a_n, A, links)


def flow_residual(lam: np.ndarray, a_n: np.ndarray) -> float:
    """max(|lam * a_n|, -min(lam, 0), -min(a_n, 0)): 0 for an exact solution of the LCP."""
    lam = np.ascontiguousarray(lam, dtype=np.float64).reshape(-1)
    a_n = np.ascontiguousarray(a_n, dtype=np.float64).reshape(-1)
    if lam.shape != a_n.shape:
        raise StateError(
            f"flow_residual needs lam and a_n of one shape, got {lam.shape} and {a_n.shape}"
        )
    return float(complementarity_residual(lam, a_n))


def flow_lcp(
    snake,
    x,
    xdot,
    tau,
    alpha,
    mu: float,
    *,
    t: float | None = None,
    check_p: bool = True,
    friction_eps: float = 0.0,
    guess: np.ndarray | None = None,
) -> FlowSolution:
    """Solve the flow LCP (53) at (x, xdot) under joint torques tau [N m].

    Args:
        snake: The plant (its environment's forces enter f_u).
        x, xdot: State and velocity (N+2,).
        tau: Joint torques (N-1,) [N m].
        alpha: Side variables (N,) in {-1, 0, 1}.
        mu: Obstacle friction coefficient mu_o [-].
        t: Time [s], for the error message.
        check_p: Check that A is a P-matrix (raise ContactError if not).
        friction_eps: Smoothing speed of sgn(v_t) [m/s]: v_t / sqrt(v_t^2 + eps^2); 0 (the
            default) is the paper's raw sign (sgn(0) = 0).
        guess: (N,) bools, links whose lambda is thought > 0 (e.g. the last solve's), tried
            first by the enumeration (no effect on the result for a P-matrix).

    Raises:
        ContactError: A is not a P-matrix (check_p), with t.
        StateError: Bad x, xdot, tau or alpha, or a singular mass matrix.
    """
    n = snake.n_links
    links, _ = _contact_links(alpha, n)
    x, xdot = snake.check_state(x, xdot)
    tau = check_vector(tau, snake.n_joints, "tau")
    side = np.zeros(n, dtype=np.int64)
    side[links] = np.asarray(alpha)[links].astype(np.int64)
    pressed = np.zeros(n, dtype=bool)
    if guess is not None:
        pressed[:] = np.asarray(guess, dtype=bool).reshape(n)
    res = solve_flow(snake, x, xdot, tau, side, mu, friction_eps, pressed,
                     has_guess=guess is not None, t=t, check_p=check_p)  # fmt: skip
    residual = flow_residual(res.lam, res.a_n)
    return FlowSolution(res.xddot, res.lam, res.a_n, res.links, residual)


def impact_lcp(snake, x, xdot_minus, alpha_plus) -> ImpactSolution:
    """Solve the impulse LCP (58) and the jump (59) at x with the post-impact alpha+.

    Inelastic and frictionless (A7, A10): every contact with impulse > 0 ends with zero
    normal velocity; q (hence x) is unchanged (A9).
    """
    n = snake.n_links
    links, sides = _contact_links(alpha_plus, n)
    x, xdot_minus = snake.check_state(x, xdot_minus)
    if links.size == 0:
        empty = np.zeros(0)
        return ImpactSolution(xdot_minus.copy(), empty, empty, links)
    M = snake.mass_matrix(x)
    Cbar = sides[:, None] * normal_jacobian(snake, x)[links]
    MinvCt = _solve_spd(M, Cbar.T)
    sol = solve_lcp(Cbar @ MinvCt, Cbar @ xdot_minus)
    xdot_plus = xdot_minus + MinvCt @ sol.x
    return ImpactSolution(xdot_plus, sol.x, Cbar @ xdot_plus, links)
