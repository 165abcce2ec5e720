"""The reduced (theta_tilde, phi_o) loop as matrices: the paper's (42), (44), (45),
the exact reduced model, the nominal head-error matrix (50), and the Hurwitz test.

State ordering ``x_hat = [theta_tilde, phi_o, theta_tilde_dot, phi_o_dot]``
[rad, rad, rad/s, rad/s] throughout.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from snake_pin.errors import ControllerError

from ._checks import _finite_scalar, _gains, _negative_sum_beta, _positive, _square

__all__ = [
    "HURWITZ_RTOL",
    "exact_input_matrix",
    "exact_reduced_eigenvalues",
    "exact_reduced_matrix",
    "head_error_matrix",
    "is_hurwitz",
    "paper_a_hat",
    "paper_b_hat",
    "paper_c_hat",
]

HURWITZ_RTOL = 1e-7
"""Relative tolerance of the Hurwitz test: max Re(eig) < -HURWITZ_RTOL * max(1, ||A||_2).

It is well above the round-off of a computed double zero eigenvalue of the exact
reduced matrix (about 2e-7 absolute for ``||A||_2 ~ 700``).
"""


def paper_a_hat(
    k_p: float, k_d: float, k_theta_p: float, k_theta_d: float, sum_beta: float
) -> np.ndarray:
    """The paper's augmented matrix A_hat of (42).

    State ordering ``x_hat = [theta_tilde, phi_o, theta_tilde_dot, phi_o_dot]``
    [rad, rad, rad/s, rad/s]. Row 3 is (33) with the paper's
    ``f_Theta = -(k_p phi_o + k_d phi_o')`` of (34); row 4 is (30) with
    ``f_Phi1`` of (36)::

        [[0,                   0,    1,                   0   ],
         [0,                   0,    0,                   1   ],
         [-k_theta_p,          -k_p, -k_theta_d,          -k_d],
         [k_theta_p/sum_beta,  -k_p, k_theta_d/sum_beta,  -k_d]]

    Args:
        k_p: Joint/compensator proportional gain [1/s^2] (> 0).
        k_d: Joint/compensator derivative gain [1/s] (> 0).
        k_theta_p: Head-angle proportional gain [1/s^2] (> 0).
        k_theta_d: Head-angle derivative gain [1/s] (> 0).
        sum_beta: ``sum_i beta_i`` of (16), assumed constant (< 0, Assumption I).

    Returns:
        A_hat, shape (4, 4).

    Raises:
        ControllerError: A gain is not a finite positive number or sum_beta >= 0.
    """
    k_p, k_d, k_tp, k_td = _gains(k_p, k_d, k_theta_p, k_theta_d)
    b = _negative_sum_beta(sum_beta)
    return np.array(
        [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [-k_tp, -k_p, -k_td, -k_d],
            [k_tp / b, -k_p, k_td / b, -k_d],
        ]
    )


def paper_b_hat() -> np.ndarray:
    """Input matrix B_hat = e_4 of (44), shape (4, 1), for the input u = f_Phi2 of (43)."""
    return np.array([[0.0], [0.0], [0.0], [1.0]])


def paper_c_hat() -> np.ndarray:
    """Output matrix C_hat = [1, 1, 1, 1] of (45), shape (1, 4)."""
    return np.ones((1, 4))


def exact_reduced_matrix(
    k_p: float, k_d: float, k_theta_p: float, k_theta_d: float, sum_beta: float
) -> np.ndarray:
    """Matrix of the exact reduced (theta_tilde, phi_o) closed loop.

    Same state ordering as (42). Derivation, with ``b = sum_i beta_i`` (constant,
    Assumption I), on the manifold ``q_i = S_i + phi_o``, ``q_i' = S_i' + phi_o'``:

    1. (24) with (27): ``vartheta_i = S_i'' + phi_o'' + k_d (S_i' + phi_o' - q_i')
       + k_p (S_i + phi_o - q_i) = S_i'' + phi_o''`` on the manifold, so (16)/(28)
       give ``theta_N'' = f_thetaN + sum_i beta_i S_i'' + b phi_o''``.
    2. (29) (NOTES.md reading): the summand is ``S_i'' + k_d S_i' + k_p S_i - k_p
       q_i - k_d q_i' + 2 k_p phi_o + 2 k_d phi_o' = S_i'' + k_p phi_o + k_d
       phi_o'``, so ``phi_o'' = -k_p phi_o - k_d phi_o' + (sigma - f_thetaN -
       sum_i beta_i S_i'') / b``, which is (30)-(31).
    3. Step 1 with step 2: ``theta_N'' = sigma - b (k_p phi_o + k_d phi_o')``.
    4. (32) with ``sigma = theta_ref'' + k_theta_d theta_tilde' + k_theta_p
       theta_tilde`` and (21): ``theta_tilde'' = theta_ref'' - theta_N'' =
       -k_theta_p theta_tilde - k_theta_d theta_tilde' + b (k_p phi_o + k_d
       phi_o')``; so ``f_Theta = b (k_p phi_o + k_d phi_o')`` (the paper's (34)
       only when b = -1) and ``theta_ref''`` cancels from this row.
    5. Step 2 with (32): ``phi_o'' = (k_theta_p theta_tilde + k_theta_d
       theta_tilde')/b - k_p phi_o - k_d phi_o' + f_Phi2`` with ``f_Phi2 =
       (-f_thetaN - sum_i beta_i S_i'' + theta_ref'')/b`` of (36).

    Result::

        [[0,             0,      1,             0     ],
         [0,             0,      0,             1     ],
         [-k_theta_p,    b k_p,  -k_theta_d,    b k_d ],
         [k_theta_p/b,   -k_p,   k_theta_d/b,   -k_d  ]]

    Row 3 = -b * row 4, so ``d^2/dt^2 (theta_tilde + b phi_o) = b f_Phi2``: the
    characteristic polynomial is ``s^2 (s^2 + (k_d + k_theta_d) s + k_p +
    k_theta_p)`` and 0 is a double eigenvalue with a 2x2 Jordan block. The input
    enters through :func:`exact_input_matrix`. It equals (42) iff b = -1.

    Args:
        k_p, k_d, k_theta_p, k_theta_d: Positive gains as in :func:`paper_a_hat`.
        sum_beta: ``sum_i beta_i`` (< 0).

    Returns:
        The exact reduced matrix, shape (4, 4).

    Raises:
        ControllerError: Bad gains or sum_beta >= 0.
    """
    k_p, k_d, k_tp, k_td = _gains(k_p, k_d, k_theta_p, k_theta_d)
    b = _negative_sum_beta(sum_beta)
    return np.array(
        [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [-k_tp, b * k_p, -k_td, b * k_d],
            [k_tp / b, -k_p, k_td / b, -k_d],
        ]
    )


def exact_input_matrix(sum_beta: float) -> np.ndarray:
    """Exogenous input matrix of the exact reduced model, shape (4, 3).

    For ``w = [f_thetaN, sum_i beta_i S_i'', theta_ref'']`` [rad/s^2] the exact
    reduced model is ``x_hat' = A x_hat + B_w w`` with ``B_w = e_4 [-1, -1, 1] /
    sum_beta``: the exogenous terms enter only the phi_o'' row (theta_ref''
    cancels in the theta_tilde'' row). Equivalently ``B_w w = e_4 f_Phi2``, so
    :func:`paper_b_hat` is also the exact input matrix for ``u = f_Phi2``.

    Args:
        sum_beta: ``sum_i beta_i`` (< 0).

    Raises:
        ControllerError: sum_beta is not finite or >= 0.
    """
    b = _negative_sum_beta(sum_beta)
    out = np.zeros((4, 3))
    out[3] = np.array([-1.0, -1.0, 1.0]) / b
    return out


def exact_reduced_eigenvalues(
    k_p: float, k_d: float, k_theta_p: float, k_theta_d: float, sum_beta: float
) -> np.ndarray:
    """Closed-form eigenvalues of :func:`exact_reduced_matrix`.

    ``0, 0`` and the roots of ``s^2 + (k_d + k_theta_d) s + (k_p + k_theta_p)``
    [1/s]; independent of sum_beta (which is still validated).

    Returns:
        Complex array of 4 eigenvalues, sorted by decreasing real part.
    """
    k_p, k_d, k_tp, k_td = _gains(k_p, k_d, k_theta_p, k_theta_d)
    _negative_sum_beta(sum_beta)
    half = 0.5 * (k_d + k_td)
    disc = complex(half * half - (k_p + k_tp)) ** 0.5
    roots = [0.0, 0.0, -half + disc, -half - disc]
    return np.array(sorted(roots, key=lambda z: -z.real), dtype=complex)


def is_hurwitz(a: ArrayLike, rtol: float = HURWITZ_RTOL) -> bool:
    """True if every eigenvalue of ``a`` has real part < -rtol * max(1, ||a||_2).

    Args:
        a: Square matrix.
        rtol: Relative tolerance (>= 0); see :data:`HURWITZ_RTOL`.

    Raises:
        ControllerError: a is not a finite square matrix or rtol < 0.
    """
    a = _square("a", a)
    rtol = _finite_scalar("rtol", rtol)
    if rtol < 0.0:
        raise ControllerError(f"rtol must be >= 0, got {rtol!r}")
    tol = rtol * max(1.0, float(np.linalg.norm(a, 2)))
    return bool(np.max(np.linalg.eigvals(a).real) < -tol)


def head_error_matrix(k_theta_p: float, k_theta_d: float) -> np.ndarray:
    """Nominal head-angle error matrix A of (50): ``[[0, 1], [-k_theta_p, -k_theta_d]]``."""
    k_tp = _positive("k_theta_p", k_theta_p)
    k_td = _positive("k_theta_d", k_theta_d)
    return np.array([[0.0, 1.0], [-k_tp, -k_td]])
