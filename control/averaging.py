"""The averaged forward speed of lateral undulation, to second order in alpha.

Setting: the snake is straight along the WORLD x-axis (head towards +x); its joints follow
the gait (23) exactly, q_j(t) = alpha sin(omega t + (j - 1) delta), j = 1..N-1. The
unactuated motion (the head angle theta_N and the CM position p) answers them:

* first order in alpha: the link angles theta_i and the lateral CM positions y_i solve a
  linear system with constant coefficients, forced at omega; harmonic balance solves it
  exactly (two complex unknowns, one 2 x 2 solve);
* second order: the mean forward velocity V. All links share it, and the x-momentum
  balance sum_i m_i xdd_i = sum_i f_x,i averaged over a period gives

      V = sum_i [(c_n,i - c_t,i) <theta_i y_i'> + mu_n,i <theta_i y_i''>] / sum_i c_t,i  [m/s]

  from the first-order motion (<.> the mean over a period).

The derivation, step by step, is ``docs/averaged_speed.md``. What "joints follow the gait
exactly" drops: the joint controller's own dynamics (tracking errors, their transient and
phase lag, torque limits, a controller model unlike the plant). With the paper's exact
partial linearisation (14) and joint tracking (24) started on the reference, the joints do
follow the gait exactly; with a plain PD servo they do not.

Environments: any sum of viscous ground, smooth Coulomb ground (its tanh law is viscous
for |v| << eps, slope F / eps) and water (linear drag, added mass mu_n, added inertia
lambda_1, torque damping lambda_2, a constant current). Terms of higher order in the
velocity (quadratic drag, lambda_3) do not enter at this order: they are reported in
:attr:`AveragedMotion.dropped` and make the error O(alpha) instead of O(alpha^2).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize_scalar

from snake_pin.design import SnakeDesign
from snake_pin.designs import get_design
from snake_pin.environments import Environment, ViscousGround
from snake_pin.environments.forces import ADDED_MASS, COULOMB, QUADRATIC_DRAG, VISCOUS

from .errors import AveragingError
from .gaits import LateralUndulation

__all__ = [
    "AveragedMotion",
    "AveragingError",
    "LinearizedEnvironment",
    "averaged_motion",
    "linearized_environment",
    "optimal_delta",
    "predicted_speed",
]

#: Grid of phase shifts searched by :func:`optimal_delta` before the local refinement.
DELTA_GRID_SIZE = 720
#: Tolerance of the refinement of the maximising delta [rad].
DELTA_XTOL = 1e-9


class LinearizedEnvironment(NamedTuple):
    """The environment's forces to first order in the velocity, per link (tail first).

    Attributes:
        c_t: Tangential viscous slope [N s/m] (viscous c_t + Coulomb F_t / eps + water c_t).
        c_n: Normal viscous slope [N s/m], likewise.
        mu_n: Added mass along the link normal [kg].
        lambda_1: Added moment of inertia [kg m^2].
        lambda_2: Linear torque damping [N m s].
        current: The current (x, y) [m/s], WORLD (shared by every component).
        dropped: Names of nonzero terms of higher order in the velocity (not in the model).
    """

    c_t: np.ndarray
    c_n: np.ndarray
    mu_n: np.ndarray
    lambda_1: np.ndarray
    lambda_2: np.ndarray
    current: np.ndarray
    dropped: tuple[str, ...]


class AveragedMotion(NamedTuple):
    """The periodic motion of the straight snake under the gait, to the averaged order.

    First-order quantities are complex amplitudes: theta_i(t) = Re(theta[i] e^{i omega t}).

    Attributes:
        forward_speed: Mean velocity along the mean heading (+x, head first), relative to
            the current [m/s]; second order in alpha (negative: the snake goes tail first).
        velocity: Mean CM velocity (x, y) [m/s], WORLD, current included.
        omega: Gait frequency [rad/s].
        joint: Joint angle amplitudes q_j (N-1,) [rad] (the gait).
        theta: Link angle amplitudes theta_i (N,) [rad], about the mean heading 0.
        y: Lateral CM position amplitudes y_i (N,) [m], WORLD, about their mean line y = 0.
        dropped: Terms of the environment not in the model (see :class:`LinearizedEnvironment`).
    """

    forward_speed: float
    velocity: np.ndarray
    omega: float
    joint: np.ndarray
    theta: np.ndarray
    y: np.ndarray
    dropped: tuple[str, ...]

    @property
    def link_angle_amplitude(self) -> float:
        """Largest link angle amplitude max_i |theta_i| [rad]: the expansion's real small
        parameter (about alpha / (2 sin(delta / 2)) along a long body, so it exceeds alpha
        when delta is small); the prediction needs it well below 1."""
        return float(np.max(np.abs(self.theta))) if self.theta.size else 0.0


def _design(design: SnakeDesign | str) -> SnakeDesign:
    if isinstance(design, str):
        return get_design(design)
    if not isinstance(design, SnakeDesign):
        raise AveragingError(
            f"design must be a SnakeDesign or a shipped design's name, got {type(design).__name__}"
        )
    return design


def _gait(gait: LateralUndulation) -> LateralUndulation:
    if not isinstance(gait, LateralUndulation):
        raise AveragingError(f"gait must be a LateralUndulation, got {type(gait).__name__}")
    return gait


def _environment(environment: Environment | None, design: SnakeDesign) -> Environment:
    if environment is None:
        return ViscousGround(c_t=tuple(design.c_t), c_n=tuple(design.c_n))
    if not isinstance(environment, Environment):
        raise AveragingError(
            f"environment must be a snake_pin Environment or None, got {type(environment).__name__}"
        )
    return environment


def linearized_environment(
    environment: Environment, n_links: int, masses: np.ndarray
) -> LinearizedEnvironment:
    """The first-order (in velocity) part of an environment's forces on N links.

    Args:
        environment: Viscous ground, Coulomb ground, water, or a sum of them.
        n_links: N.
        masses: Link masses (N,) [kg] (the Coulomb forces are m g mu).

    Raises:
        AveragingError: Components in different currents, or an unknown kind of force.
    """
    tables = environment.tables(n_links, np.asarray(masses, dtype=float))
    zero = np.zeros(n_links)
    out = {k: zero.copy() for k in ("c_t", "c_n", "mu_n", "lambda_1", "lambda_2")}
    dropped: list[str] = []
    currents = set()
    for comp in range(len(tables.kind)):
        kind, p, eps = int(tables.kind[comp]), tables.link_params[comp], tables.eps[comp]
        if not np.any(p):
            continue  # a component with no force
        v_c = complex(tables.current[comp])  # [m/s] WORLD
        currents.add((v_c.real, v_c.imag))
        if kind == VISCOUS:
            out["c_t"] += p[:, 0]
            out["c_n"] += p[:, 1]
        elif kind == COULOMB:  # tanh(v / eps) ~ v / eps for |v| << eps
            out["c_t"] += p[:, 0] / eps
            out["c_n"] += p[:, 1] / eps
        elif kind == QUADRATIC_DRAG:
            dropped.append("quadratic drag (c_t2, c_n2)")
        elif kind == ADDED_MASS:
            out["mu_n"] += p[:, 2]
            out["lambda_1"] += p[:, 3]
            out["lambda_2"] += p[:, 4]
            if np.any(p[:, 5]):
                dropped.append("quadratic torque damping (lambda_3)")
        else:
            raise AveragingError(f"unknown kind of force component {kind}")
    if len(currents) > 1:
        raise AveragingError(f"the components are in different currents {sorted(currents)}")
    current = np.array(currents.pop() if currents else (0.0, 0.0))
    return LinearizedEnvironment(current=current, dropped=tuple(dropped), **out)


def _straight_geometry(design: SnakeDesign) -> tuple[np.ndarray, np.ndarray]:
    """Half lengths l_i [m] and CM abscissae X_i [m] of the straight snake, about its CM."""
    half = 0.5 * np.asarray(design.link_length)
    masses = np.asarray(design.link_mass)
    x = np.concatenate([[0.0], np.cumsum(half[:-1] + half[1:])])
    return half, x - masses @ x / masses.sum()


def _first_order(
    design: SnakeDesign, env: LinearizedEnvironment, joint: np.ndarray, omega: float
) -> tuple[np.ndarray, np.ndarray]:
    """Link angle and lateral position amplitudes (N,) [rad], [m] by harmonic balance.

    Unknowns u = (Theta_N, Y_1); Theta = Theta_N 1 + S q, Y = Y_1 1 + G Theta. Equations:
    lateral momentum sum_i z_i Y_i = 0 and angular momentum about the CM
    sum_i w_i Theta_i + X_i z_i Y_i = 0, z_i = s^2 (m_i + mu_n,i) + s c_n,i,
    w_i = s^2 (J_i + lambda_1,i) + s lambda_2,i, s = i omega.
    """
    n = design.n_links
    half, x_cm = _straight_geometry(design)
    s = 1j * omega
    z = s * s * (np.asarray(design.link_mass) + env.mu_n) + s * env.c_n
    w = s * s * (np.asarray(design.link_inertia) + env.lambda_1) + s * env.lambda_2
    tail_sums = np.triu(np.ones((n, n - 1)))  # theta_i - theta_N = sum_{j >= i} q_j
    steps = np.zeros((n, n))  # Y_i - Y_1 = sum_{k < i} (l_k Theta_k + l_{k+1} Theta_{k+1})
    for i in range(1, n):
        steps[i] = steps[i - 1]
        steps[i, i - 1] += half[i - 1]
        steps[i, i] += half[i]
    ones = np.ones(n)
    theta_q = tail_sums @ joint  # the gait's part of Theta

    # rows: the two balances; columns: Theta_N, Y_1 (each balance is linear in Theta and Y)
    def balance(a_theta: np.ndarray, a_y: np.ndarray) -> tuple[np.ndarray, complex]:
        row = np.array([a_theta @ ones + a_y @ (steps @ ones), a_y @ ones])
        return row, -(a_theta @ theta_q + a_y @ (steps @ theta_q))

    rows = [balance(np.zeros(n), z), balance(w, x_cm * z)]
    u = np.linalg.solve(np.array([r for r, _ in rows]), np.array([b for _, b in rows]))
    theta = u[0] * ones + theta_q
    return theta, u[1] * ones + steps @ theta


def averaged_motion(
    design: SnakeDesign | str,
    environment: Environment | None,
    gait: LateralUndulation,
) -> AveragedMotion:
    """The first-order motion and the second-order mean speed of the gait.

    Args:
        design: A :class:`SnakeDesign` or a shipped design's name (``"paper"``, ...).
        environment: Its ground or water; None: the design's ViscousGround(c_t, c_n).
        gait: alpha [rad], omega [rad/s], delta [rad] of (23).

    Raises:
        AveragingError: Bad arguments, or no tangential drag (sum c_t = 0: the mean speed
            is not set at second order).
    """
    design, gait = _design(design), _gait(gait)
    env = linearized_environment(_environment(environment, design), design.n_links,
                                 np.asarray(design.link_mass))  # fmt: skip
    if not (env.c_t.sum() > 0):
        raise AveragingError("no tangential drag (sum of c_t is 0): V is not second order")
    n, omega = design.n_links, gait.omega
    # q_j = alpha_j sin(omega t + (j - 1) delta) = Re(-i alpha_j e^{i (j - 1) delta} e^{i omega t})
    # (alpha_j = alpha, or the gait's amplitude profile: LateralUndulation.amplitudes)
    joint = -1j * gait.amplitudes(n - 1) * np.exp(1j * gait.delta * np.arange(n - 1))
    if omega == 0.0 or gait.alpha == 0.0:
        zeros = np.zeros(n, dtype=complex)
        return AveragedMotion(0.0, env.current.copy(), omega, joint, zeros, zeros, env.dropped)
    theta, y = _first_order(design, env, joint, omega)
    # <a b> = Re(A conj(B)) / 2; y' = i omega Y, y'' = -omega^2 Y
    theta_ydot = 0.5 * np.real(theta * np.conj(1j * omega * y))
    theta_yddot = 0.5 * np.real(theta * np.conj(-omega * omega * y))
    thrust = (env.c_n - env.c_t) @ theta_ydot + env.mu_n @ theta_yddot
    speed = float(thrust / env.c_t.sum())
    velocity = np.array([speed, 0.0]) + env.current
    return AveragedMotion(speed, velocity, omega, joint, theta, y, env.dropped)


def predicted_speed(
    design: SnakeDesign | str,
    environment: Environment | None,
    gait: LateralUndulation,
) -> float:
    """Mean forward speed [m/s] of the gait, to second order in alpha.

    Positive: head first along the mean heading; relative to the current in water. See
    :func:`averaged_motion` for the arguments and the motion it comes from.

    Example:
        >>> gait = LateralUndulation(alpha=math.radians(10), omega=math.pi,
        ...                          delta=math.radians(60))
        >>> round(predicted_speed("paper", None, gait), 5)
        0.01046
    """
    return averaged_motion(design, environment, gait).forward_speed


def optimal_delta(
    design: SnakeDesign | str,
    environment: Environment | None,
    omega: float,
) -> float:
    """The phase shift delta in [0, 2 pi) [rad] that maximises the predicted speed.

    At second order V = alpha^2 f(delta, omega), so the maximiser does not depend on
    alpha. A grid of DELTA_GRID_SIZE points, then a bounded scalar search about the best.

    Args:
        design, environment: As :func:`averaged_motion`.
        omega: Gait frequency [rad/s] (nonzero).
    """
    if not (math.isfinite(omega) and omega != 0.0):
        raise AveragingError(f"omega must be finite and nonzero [rad/s], got {omega}")
    design = _design(design)
    environment = _environment(environment, design)

    def speed(delta: float) -> float:
        gait = LateralUndulation(alpha=1.0, omega=omega, delta=delta)
        return averaged_motion(design, environment, gait).forward_speed

    grid = np.linspace(0.0, 2.0 * math.pi, DELTA_GRID_SIZE, endpoint=False)
    best = int(np.argmax([speed(d) for d in grid]))
    step = grid[1] - grid[0]
    res = minimize_scalar(
        lambda d: -speed(d),
        bounds=(grid[best] - step, grid[best] + step),
        method="bounded",
        options={"xatol": DELTA_XTOL},
    )
    return float(res.x % (2.0 * math.pi))
