"""Stability analysis of the head-angle / compensator loop (Rezapour et al. 2014, Sec. V).

On the invariant manifold where the joint tracking errors of (25) are zero, the
closed loop of (24), (29) and (32) reduces to a linear system in
``x_hat = [theta_tilde, phi_o, theta_tilde_dot, phi_o_dot]`` driven by exogenous
signals (friction ``f_thetaN``, gait accelerations ``S_i''``, ``theta_ref''``).
This module builds two versions of that system and computes the quantities of
Theorems I and II for them:

* the paper's model ``A_hat`` of (42) (:func:`paper_a_hat`), whose third row
  uses the paper's perturbation ``f_Theta = -(k_p phi_o + k_d phi_o')`` of (34);
* the exact reduced model (:func:`exact_reduced_matrix`), which follows from
  substituting (24), (29) and (32) into (28); its perturbation is
  ``f_Theta = (sum beta)(k_p phi_o + k_d phi_o')`` and it has a double zero
  eigenvalue (a 2x2 Jordan block) for every choice of gains.

Findings (all computed here, nothing asserted): the paper's ``A_hat`` is
Hurwitz for all positive gains iff ``sum beta < -1``; at ``sum beta = -1`` it
equals the exact matrix (double zero eigenvalue) and for ``-1 < sum beta < 0``
it has a real positive eigenvalue. The exact reduced system is never Hurwitz:
``theta_tilde + (sum beta) phi_o`` is a double integrator of
``-f_thetaN - sum_i beta_i S_i'' + theta_ref''``. Boundedness of ``phi_o`` in
simulation therefore relies on friction, which the analysis treats as input.

Notes on the paper's text (what this module does instead):

* (29): brackets unbalanced; read with ``2 k_p phi_o + 2 k_d phi_o'`` inside the
  beta-weighted sum and ``sigma`` outside (this reproduces (30)-(31)).
* (32): ``k_theta_d`` multiplies ``theta_tilde_dot``, not ``theta_dot``.
* (47): the identity is 4x4, not 2x2.
* (51) vs (54): (54) holds for ``V = Theta^T P Theta``, not ``V = 1/2 Theta^T P
  Theta``; this module uses ``V = Theta^T P Theta``.
* (55): the nominal term has a ``+`` sign, not ``-``.
* (61): Young's inequality gives ``(gamma/2)[k_p*^2 + k_d*^2]``; the paper's
  coefficient ``gamma[...]`` is twice that. It is still a valid (looser) bound
  and :func:`ultimate_bound` uses it verbatim so that ``alpha*`` is (62).
* (62)-(63): ``alpha*`` as defined in (62) must be NEGATIVE; the first
  inequality of (63) then reads ``Vdot <= alpha* |Theta|^2 + zeta^2/(2 gamma)``
  (not ``-alpha*``), and ``lambda <= -alpha*/lambda_max(P)`` is required.
* (67): inserting (67) into (66) gives ``r = sqrt(zeta) eps``, not ``eps``; the
  choice that gives ``r = eps`` is ``gamma = zeta^2 / (2 lambda_min(P) lambda
  eps^2)``, but ``lambda`` itself depends on ``gamma`` through ``alpha*``.
* (58): ``k_p* = 2 lambda_max(P) k_p`` grows with the head gains because
  ``lambda_max(P)`` of (52)-(53) grows like ``k_theta``; with the physical gains
  ``k_p, k_d`` held fixed the bound (66) GROWS with ``k_theta`` (roughly like
  ``sqrt(k_theta)``). It shrinks only if ``k_p*, k_d*`` are held fixed, i.e. the
  compensator gains are scaled down like ``1/lambda_max(P)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real

import numpy as np
import scipy.linalg

from snake_pin.errors import ControllerError

__all__ = [
    "HURWITZ_RTOL",
    "StabilityReport",
    "UltimateBound",
    "analyze",
    "analyze_range",
    "exact_input_matrix",
    "exact_reduced_eigenvalues",
    "exact_reduced_matrix",
    "head_error_lyapunov",
    "head_error_matrix",
    "hinf_norm",
    "is_hurwitz",
    "l2_gain_bound",
    "lyapunov_p_hat",
    "paper_a_hat",
    "paper_b_hat",
    "paper_c_hat",
    "range_table",
    "theta_error_ultimate_bound",
    "ultimate_bound",
]

HURWITZ_RTOL = 1e-7
"""Relative tolerance of the Hurwitz test: max Re(eig) < -HURWITZ_RTOL * max(1, ||A||_2).

It is well above the round-off of a computed double zero eigenvalue of the exact
reduced matrix (about 2e-7 absolute for ``||A||_2 ~ 700``).
"""


# --------------------------------------------------------------------------- validation


def _finite_scalar(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ControllerError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ControllerError(f"{name} must be finite, got {value!r}")
    return value


def _positive(name: str, value) -> float:
    value = _finite_scalar(name, value)
    if value <= 0.0:
        raise ControllerError(f"{name} must be > 0, got {value!r}")
    return value


def _negative_sum_beta(value) -> float:
    value = _finite_scalar("sum_beta", value)
    if value >= 0.0:
        raise ControllerError(f"sum_beta must be < 0 (Assumption I), got {value!r}")
    return value


def _gains(k_p, k_d, k_theta_p, k_theta_d) -> tuple[float, float, float, float]:
    return (
        _positive("k_p", k_p),
        _positive("k_d", k_d),
        _positive("k_theta_p", k_theta_p),
        _positive("k_theta_d", k_theta_d),
    )


def _matrix(name: str, value, shape: tuple[int | None, int | None] = (None, None)) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ControllerError(f"{name} must be a real matrix, got {value!r}") from None
    if arr.ndim != 2 or any(
        s is not None and s != d for s, d in zip(shape, arr.shape, strict=True)
    ):
        raise ControllerError(f"{name} has shape {arr.shape}, expected {shape}")
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ControllerError(f"{name} must be non-empty with finite entries")
    return arr


def _square(name: str, value) -> np.ndarray:
    arr = _matrix(name, value)
    if arr.shape[0] != arr.shape[1]:
        raise ControllerError(f"{name} must be square, got shape {arr.shape}")
    return arr


def _as_2d(name: str, value, column: bool) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ControllerError(f"{name} must be a real matrix, got {value!r}") from None
    if arr.ndim == 1:
        arr = arr[:, None] if column else arr[None, :]
    return arr


def _system(a, b, c) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate (A, B, C); B may be 1-D (one input column), C 1-D (one output row)."""
    a = _square("a_hat", a)
    n = a.shape[0]
    b = _matrix("b_hat", _as_2d("b_hat", b, column=True), (n, None))
    c = _matrix("c_hat", _as_2d("c_hat", c, column=False), (None, n))
    return a, b, c


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr)
    arr.setflags(write=False)
    return arr


# --------------------------------------------------------------------------- the matrices


def paper_a_hat(k_p, k_d, k_theta_p, k_theta_d, sum_beta) -> np.ndarray:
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


def exact_reduced_matrix(k_p, k_d, k_theta_p, k_theta_d, sum_beta) -> np.ndarray:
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


def exact_input_matrix(sum_beta) -> np.ndarray:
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


def exact_reduced_eigenvalues(k_p, k_d, k_theta_p, k_theta_d, sum_beta) -> np.ndarray:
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


# --------------------------------------------------------------------------- Lyapunov / gains


def is_hurwitz(a, rtol: float = HURWITZ_RTOL) -> bool:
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


def lyapunov_p_hat(a_hat, q=None) -> np.ndarray:
    """Solution P of ``A^T P + P A = -Q`` (Q = I gives (47)).

    Uses ``scipy.linalg.solve_continuous_lyapunov``. A must be Hurwitz in the
    sense of :func:`is_hurwitz` (tolerance :data:`HURWITZ_RTOL`), which is when
    a positive definite solution exists.

    Args:
        a_hat: Square matrix A.
        q: Symmetric positive definite Q (default: identity).

    Returns:
        Symmetric positive definite P, same shape as A.

    Raises:
        ControllerError: A is not Hurwitz, Q is not symmetric positive definite,
            or the shapes or entries are bad.
    """
    a = _square("a_hat", a_hat)
    n = a.shape[0]
    qm = np.eye(n) if q is None else _matrix("q", q, (n, n))
    if not np.allclose(qm, qm.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(qm).max())):
        raise ControllerError("q must be symmetric")
    if np.min(np.linalg.eigvalsh(qm)) <= 0.0:
        raise ControllerError("q must be positive definite")
    if not is_hurwitz(a):
        eig = np.linalg.eigvals(a)
        raise ControllerError(
            f"matrix is not Hurwitz (max Re eig = {np.max(eig.real):.3e}); "
            "the Lyapunov equation has no positive definite solution"
        )
    p = scipy.linalg.solve_continuous_lyapunov(a.T, -qm)
    p = 0.5 * (p + p.T)
    if np.min(np.linalg.eigvalsh(p)) <= 0.0:  # only for numerically marginal A
        raise ControllerError("Lyapunov solution is not positive definite (A nearly marginal)")
    return p


def l2_gain_bound(a_hat, b_hat, c_hat) -> float:
    """Finite-gain L_p bound (46): ``gamma = 2 lambda_max(P)^2 ||B||_2 ||C||_2 / lambda_min(P)``.

    P solves (47). This is [Khalil, Cor. 5.2] for ``D = 0`` and bounds the L_p
    gain for every p in [1, inf]. Compare it with the true L_2 gain,
    :func:`hinf_norm`.

    Args:
        a_hat: Hurwitz matrix, shape (n, n).
        b_hat: Input matrix, shape (n, m) or (n,).
        c_hat: Output matrix, shape (p, n) or (n,).

    Returns:
        The bound gamma (dimension of output per input).

    Raises:
        ControllerError: A is not Hurwitz or the shapes are inconsistent.
    """
    a, b, c = _system(a_hat, b_hat, c_hat)
    eig_p = np.linalg.eigvalsh(lyapunov_p_hat(a))
    return float(2.0 * eig_p[-1] ** 2 * np.linalg.norm(b, 2) * np.linalg.norm(c, 2) / eig_p[0])


def _sigma_max(a: np.ndarray, b: np.ndarray, c: np.ndarray, omega: float) -> float:
    n = a.shape[0]
    g = c @ np.linalg.solve(1j * omega * np.eye(n) - a, b)
    return float(np.linalg.svd(g, compute_uv=False)[0])


def hinf_norm(a_hat, b_hat, c_hat, rtol: float = 1e-10) -> tuple[float, float]:
    """True L_2 gain: H-infinity norm of ``G(s) = C (sI - A)^-1 B``.

    Two-step algorithm of Bruinsma and Steinbuch (1990): given a lower bound
    ``g_lb`` attained at some frequency, the Hamiltonian
    ``H = [[A, B B^T / g], [-C^T C / g, -A^T]]`` at ``g = (1 + 2 rtol) g_lb`` has
    imaginary eigenvalues ``j w`` exactly where ``sigma_max(G(j w)) = g``; the
    midpoints of those frequency intervals raise ``g_lb``. It stops when H has
    no imaginary eigenvalues, so the result is within ``2 rtol`` (relative) of
    the norm.

    Args:
        a_hat: Hurwitz matrix, shape (n, n).
        b_hat: Input matrix, shape (n, m) or (n,).
        c_hat: Output matrix, shape (p, n) or (n,).
        rtol: Relative accuracy (> 0).

    Returns:
        ``(gain, omega_peak)``: the norm and a frequency [rad/s] at which it is
        attained.

    Raises:
        ControllerError: A is not Hurwitz (the L_2 gain is not finite) or bad shapes.
    """
    a, b, c = _system(a_hat, b_hat, c_hat)
    rtol = _positive("rtol", rtol)
    if not is_hurwitz(a):
        raise ControllerError("matrix is not Hurwitz: the L2 gain is not finite")
    poles = np.linalg.eigvals(a)
    candidates = [0.0] + [abs(p) for p in poles] + [abs(p.imag) for p in poles]
    gains = [_sigma_max(a, b, c, w) for w in candidates]
    k = int(np.argmax(gains))
    g_lb, w_peak = gains[k], candidates[k]
    if g_lb == 0.0:  # G vanishes at the candidates: try a coarse sweep before declaring G == 0
        sweep = np.logspace(-6, 6, 121) * max(1.0, float(np.max(np.abs(poles))))
        gains = [_sigma_max(a, b, c, w) for w in sweep]
        k = int(np.argmax(gains))
        if gains[k] == 0.0:
            return 0.0, 0.0
        g_lb, w_peak = gains[k], float(sweep[k])
    bbt, ctc = b @ b.T, c.T @ c
    for _ in range(200):
        g = (1.0 + 2.0 * rtol) * g_lb
        ham = np.block([[a, bbt / g], [-ctc / g, -a.T]])
        lam = np.linalg.eigvals(ham)
        scale = max(1.0, float(np.linalg.norm(ham, 2)))
        on_axis = np.abs(lam.real) < 1e-8 * scale
        freqs = np.unique(np.round(np.abs(lam[on_axis].imag), 12))
        if freqs.size == 0:
            break
        if freqs.size == 1:
            mids = freqs
        else:
            mids = 0.5 * (freqs[:-1] + freqs[1:])
        vals = [_sigma_max(a, b, c, w) for w in mids]
        j = int(np.argmax(vals))
        if vals[j] <= g_lb:
            break  # spurious near-axis eigenvalues: no improvement possible
        g_lb, w_peak = vals[j], float(mids[j])
    return float(g_lb), float(w_peak)


# --------------------------------------------------------------------------- Theorem II


def head_error_matrix(k_theta_p, k_theta_d) -> np.ndarray:
    """Nominal head-angle error matrix A of (50): ``[[0, 1], [-k_theta_p, -k_theta_d]]``."""
    k_tp = _positive("k_theta_p", k_theta_p)
    k_td = _positive("k_theta_d", k_theta_d)
    return np.array([[0.0, 1.0], [-k_tp, -k_td]])


def head_error_lyapunov(k_theta_p, k_theta_d) -> np.ndarray:
    """P of (52) with Q = diag(k_theta_p, k_theta_d) of (53).

    Closed form (used here; equal to the Lyapunov solve), with ``a = k_theta_p``,
    ``d = k_theta_d``: ``P = [[a (1 + d)/(2 d) + d/2, 1/2], [1/2, (1 + d)/(2 d)]]``.
    Note ``lambda_max(P) ~ k_theta`` for large equal gains, ``lambda_min(P) -> 1/2``.

    Raises:
        ControllerError: A gain is not finite and positive.
    """
    a = _positive("k_theta_p", k_theta_p)
    d = _positive("k_theta_d", k_theta_d)
    p22 = (1.0 + d) / (2.0 * d)
    return np.array([[a * p22 + 0.5 * d, 0.5], [0.5, p22]])


@dataclass(frozen=True)
class UltimateBound:
    """Result of :func:`ultimate_bound` (the chain (56)-(66) of Theorem II).

    Attributes:
        r: Ultimate bound (66) on ``||Theta_s||_2`` [rad, rad/s mixed norm];
            ``inf`` when ``alpha_star >= 0`` (the chain gives no bound).
        alpha_star: ``alpha* = -lambda_min(Q) + gamma sum_beta^2 (k_p*^2 + k_d*^2)``
            of (62) (sum_beta = -1 reproduces the paper).
        alpha_star_negative: Whether ``alpha* < 0`` (required by the proof).
        lam: The lambda of (63)-(65) used [1/s], or None if inadmissible.
        lam_max: Largest admissible lambda ``-alpha*/lambda_max(P)`` [1/s], or None.
        gamma_young: The Young constant gamma of (60).
        k_p_star: ``k_p* = 2 lambda_max(P) k_p`` of (58).
        k_d_star: ``k_d* = 2 lambda_max(P) k_d`` of (58).
        p_eig_min: ``lambda_min(P)``.
        p_eig_max: ``lambda_max(P)``.
        q_eig_min: ``lambda_min(Q) = min(k_theta_p, k_theta_d)``.
    """

    r: float
    alpha_star: float
    alpha_star_negative: bool
    lam: float | None
    lam_max: float | None
    gamma_young: float
    k_p_star: float
    k_d_star: float
    p_eig_min: float
    p_eig_max: float
    q_eig_min: float


def ultimate_bound(
    k_theta_p,
    k_theta_d,
    k_p,
    k_d,
    zeta,
    gamma_young=None,
    lam=None,
    *,
    sum_beta=-1.0,
    starred: bool = False,
) -> UltimateBound:
    """Ultimate bound r of (66) on the head-angle error, following (56)-(66).

    What is computed (``V = Theta^T P Theta``, P of (52)-(53), ``K = sum_beta^2
    (k_p*^2 + k_d*^2)``):

    * (57) with the exact perturbation: ``|f_Theta| <= |sum_beta| sqrt(k_p^2 +
      k_d^2) zeta``; sum_beta = -1 (default) is the paper's (57).
    * (58): ``k_p* = 2 lambda_max(P) k_p``, ``k_d* = 2 lambda_max(P) k_d``.
    * (62) verbatim: ``alpha* = -lambda_min(Q) + gamma K``; it must be negative.
      Then ``Vdot <= alpha* |Theta|^2 + zeta^2 / (2 gamma)`` (the sign in (63)
      is garbled in the paper) and (63)-(64) need ``0 < lambda <= lam_max =
      -alpha* / lambda_max(P)``.
    * (66): ``r = zeta / sqrt(2 lambda_min(P) gamma lambda)``.

    Automatic choices: with ``lam=None`` the largest admissible ``lam_max`` is
    used. With ``gamma_young=None`` gamma minimises r: ``gamma = lambda_min(Q) /
    (2 K)`` if lam is None (then ``alpha* = -lambda_min(Q)/2``), else the largest
    gamma admitting the given lam, ``(lambda_min(Q) - lam lambda_max(P)) / K``.

    Args:
        k_theta_p: Head-angle proportional gain [1/s^2] (> 0).
        k_theta_d: Head-angle derivative gain [1/s] (> 0).
        k_p: Compensator gain k_p [1/s^2] (> 0); k_p* of (58) if ``starred``.
        k_d: Compensator gain k_d [1/s] (> 0); k_d* of (58) if ``starred``.
        zeta: Bound (49) on ``||Phi_s||_2`` (> 0).
        gamma_young: Young constant gamma of (60) (> 0), or None (optimal).
        lam: lambda of (63) [1/s] (> 0), or None (largest admissible).
        sum_beta: ``sum_i beta_i`` (< 0) scaling the perturbation; -1 is the paper.
        starred: If True, ``k_p, k_d`` are the paper's ``k_p*, k_d*`` held fixed,
            i.e. the physical gains are ``k_p*/(2 lambda_max(P))``.

    Returns:
        An :class:`UltimateBound`.

    Raises:
        ControllerError: Bad inputs, or lam is given and exceeds ``lam_max`` (or no
            gamma admits it).
    """
    k_tp = _positive("k_theta_p", k_theta_p)
    k_td = _positive("k_theta_d", k_theta_d)
    k_p = _positive("k_p", k_p)
    k_d = _positive("k_d", k_d)
    zeta = _positive("zeta", zeta)
    b = _negative_sum_beta(sum_beta)
    eig_p = np.linalg.eigvalsh(head_error_lyapunov(k_tp, k_td))
    p_min, p_max = float(eig_p[0]), float(eig_p[-1])
    q_min = min(k_tp, k_td)
    if starred:
        kps, kds = k_p, k_d
    else:
        kps, kds = 2.0 * p_max * k_p, 2.0 * p_max * k_d
    big_k = b * b * (kps * kps + kds * kds)
    lam = None if lam is None else _positive("lam", lam)
    if gamma_young is None:
        if lam is None:
            gamma = q_min / (2.0 * big_k)
        else:
            gamma = (q_min - lam * p_max) / big_k
            if gamma <= 0.0:
                raise ControllerError(
                    f"lam={lam!r} is not admissible for any gamma (needs lam < "
                    f"lambda_min(Q)/lambda_max(P) = {q_min / p_max:.6g})"
                )
    else:
        gamma = _positive("gamma_young", gamma_young)
    alpha = -q_min + gamma * big_k
    negative = alpha < 0.0
    common = {
        "alpha_star": float(alpha),
        "alpha_star_negative": bool(negative),
        "gamma_young": float(gamma),
        "k_p_star": float(kps),
        "k_d_star": float(kds),
        "p_eig_min": p_min,
        "p_eig_max": p_max,
        "q_eig_min": float(q_min),
    }
    if not negative:
        return UltimateBound(r=math.inf, lam=None, lam_max=None, **common)
    lam_max = -alpha / p_max
    if lam is None:
        lam = lam_max
    elif lam > lam_max * (1.0 + 1e-12):
        raise ControllerError(f"lam={lam!r} exceeds the largest admissible {lam_max:.6g}")
    r = zeta / math.sqrt(2.0 * p_min * gamma * lam)
    return UltimateBound(r=float(r), lam=float(lam), lam_max=float(lam_max), **common)


def _expm_2x2(a: np.ndarray, t: np.ndarray) -> np.ndarray:
    """exp(A t) for a 2x2 matrix with real or complex eigenvalues, shape (len(t), 2, 2)."""
    mu = 0.5 * np.trace(a)
    disc = complex(mu * mu - np.linalg.det(a)) ** 0.5
    s1, s2 = mu + disc, mu - disc
    eye = np.eye(2)
    t = t[:, None, None]
    if abs(s1 - s2) < 1e-9 * max(1.0, abs(s1)):
        out = np.exp(mu * t) * (eye + t * (a - mu * eye))
    else:
        out = (np.exp(s1 * t) * (a - s2 * eye) - np.exp(s2 * t) * (a - s1 * eye)) / (s1 - s2)
    return out.real


def _l1_norms(a: np.ndarray) -> np.ndarray:
    """L1 norms of the two components of the impulse response h(t) = exp(A t) e_2.

    Sign changes of each component are bracketed on a grid (about 40 points per
    time constant of the fastest pole, up to 50 time constants of the slowest),
    located by vectorised bisection, and h is integrated exactly between them
    with ``int_t0^t1 h = A^-1 (h(t1) - h(t0))``.
    """
    poles = np.linalg.eigvals(a)
    slow = float(np.min(-poles.real))
    fast = float(np.max(np.abs(poles)))
    t_end = 50.0 / slow
    n_pts = int(min(2_000_000, max(20_000, 40.0 * fast * t_end)))
    t = np.linspace(0.0, t_end, n_pts)
    a_inv = np.linalg.inv(a)

    def h_at(tau: np.ndarray) -> np.ndarray:
        return _expm_2x2(a, tau)[:, :, 1]  # (len(tau), 2)

    h = h_at(t)
    out = np.zeros(2)
    for comp in range(2):
        sign = np.sign(h[:, comp])
        idx = np.nonzero(sign[:-1] * sign[1:] < 0)[0]
        lo, hi = t[idx], t[idx + 1]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            same = np.sign(h_at(mid)[:, comp]) == sign[idx]
            lo = np.where(same, mid, lo)
            hi = np.where(same, hi, mid)
        cuts = np.concatenate(([0.0], 0.5 * (lo + hi)))
        h_cuts = h_at(cuts) @ a_inv.T  # rows: A^-1 h(cut)
        pieces = np.diff(h_cuts[:, comp])  # finite segments
        out[comp] = np.sum(np.abs(pieces)) + abs(h_cuts[-1, comp])  # + tail to infinity
    return out


def theta_error_ultimate_bound(k_theta_p, k_theta_d, f_bound, *, method: str = "lyapunov") -> float:
    """Ultimate bound on ``||Theta_s||_2`` for (38) with ``|f_Theta| <= f_bound``.

    Direct bounds, not relying on the chain (58)-(66). With ``V = Theta^T P
    Theta``, P of (52)-(53), ``Vdot <= -lambda_min(Q) |Theta|^2 + 2 c |Theta| F``
    so ``Vdot < 0`` outside ``|Theta| = mu = 2 c F / lambda_min(Q)`` and every
    level set of V enclosing that ball is invariant [Khalil, Th. 4.18]: the
    ultimate bound is ``r = mu sqrt(lambda_max(P) / lambda_min(P))`` (any larger
    value is reached in finite time). Methods:

    * ``"lyapunov"``: ``c = lambda_max(P)`` (as in (54)-(56)). For equal large
      gains this GROWS like ``2 F sqrt(2 k_theta)``, because P is ill-conditioned.
    * ``"refined"``: ``c = ||P e_2||_2``, since f_Theta enters only the
      theta_tilde'' row. Decreases like ``2 F / sqrt(k_theta)``.
    * ``"l1"``: ``F sqrt(||h_1||_1^2 + ||h_2||_1^2)`` with ``h = exp(A t) e_2``;
      each component bound ``F ||h_i||_1`` is tight (attained by a bang-bang
      f_Theta). The least conservative of the three.

    Args:
        k_theta_p: Head-angle proportional gain [1/s^2] (> 0).
        k_theta_d: Head-angle derivative gain [1/s] (> 0).
        f_bound: Bound F on ``|f_Theta|`` [rad/s^2] (>= 0); for the exact model
            ``F = |sum_beta| sqrt(k_p^2 + k_d^2) sup ||Phi_s||``.
        method: ``"lyapunov"``, ``"refined"`` or ``"l1"``.

    Returns:
        The ultimate bound r.

    Raises:
        ControllerError: Bad gains, negative or non-finite f_bound, unknown method.
    """
    k_tp = _positive("k_theta_p", k_theta_p)
    k_td = _positive("k_theta_d", k_theta_d)
    f = _finite_scalar("f_bound", f_bound)
    if f < 0.0:
        raise ControllerError(f"f_bound must be >= 0, got {f!r}")
    if method not in ("lyapunov", "refined", "l1"):
        raise ControllerError(f"unknown method {method!r}; use 'lyapunov', 'refined' or 'l1'")
    if method == "l1":
        return float(f * np.linalg.norm(_l1_norms(head_error_matrix(k_tp, k_td))))
    p = head_error_lyapunov(k_tp, k_td)
    eig_p = np.linalg.eigvalsh(p)
    c = eig_p[-1] if method == "lyapunov" else np.linalg.norm(p[:, 1])
    mu = 2.0 * c * f / min(k_tp, k_td)
    return float(mu * math.sqrt(eig_p[-1] / eig_p[0]))


# --------------------------------------------------------------------------- report


def _fmt(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return f"{x:.6g}"


def _fmt_eig(z: complex) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


@dataclass(frozen=True, eq=False)
class StabilityReport:
    """Stability quantities of the paper's model (42) and of the exact reduced model.

    Arrays are read-only. Gains refer to ``u = f_Phi2`` (B = e_4) and
    ``y = C_hat x_hat`` with C_hat of (45) for both models.

    Attributes:
        k_p, k_d, k_theta_p, k_theta_d, sum_beta: The inputs.
        a_paper: A_hat of (42).
        a_exact: :func:`exact_reduced_matrix`.
        b_hat: e_4, (44); also the exact input matrix for u = f_Phi2.
        c_hat: (45).
        b_exact_w: :func:`exact_input_matrix` for w = [f_thetaN, sum beta_i S_i'', theta_ref''].
        eig_paper: Eigenvalues of a_paper [1/s], by decreasing real part.
        eig_exact: Closed-form eigenvalues of a_exact [1/s].
        paper_is_hurwitz, exact_is_hurwitz: Hurwitz tests (:func:`is_hurwitz`).
        p_hat_paper, p_hat_exact: P of (47), or None if not Hurwitz.
        gamma_bound_paper, gamma_bound_exact: Bound (46), or None.
        hinf_paper, hinf_exact: True L2 gain (:func:`hinf_norm`), or None.
        hinf_freq_paper: Frequency of the H-inf peak of the paper model [rad/s], or None.
    """

    k_p: float
    k_d: float
    k_theta_p: float
    k_theta_d: float
    sum_beta: float
    a_paper: np.ndarray
    a_exact: np.ndarray
    b_hat: np.ndarray
    c_hat: np.ndarray
    b_exact_w: np.ndarray
    eig_paper: np.ndarray
    eig_exact: np.ndarray
    paper_is_hurwitz: bool
    exact_is_hurwitz: bool
    p_hat_paper: np.ndarray | None
    p_hat_exact: np.ndarray | None
    gamma_bound_paper: float | None
    gamma_bound_exact: float | None
    hinf_paper: float | None
    hinf_exact: float | None
    hinf_freq_paper: float | None

    def summary(self) -> str:
        """A plain-text table comparing the two models."""
        head = (
            f"k_p={_fmt(self.k_p)} k_d={_fmt(self.k_d)} k_theta_p={_fmt(self.k_theta_p)} "
            f"k_theta_d={_fmt(self.k_theta_d)} sum_beta={_fmt(self.sum_beta)}"
        )
        rows = [("quantity", "paper A_hat (42)", "exact reduced")]
        for i in range(4):
            rows.append(
                (f"eigenvalue {i + 1}", _fmt_eig(self.eig_paper[i]), _fmt_eig(self.eig_exact[i]))
            )
        rows += [
            (
                "max Re eig",
                _fmt(float(self.eig_paper.real.max())),
                _fmt(float(self.eig_exact.real.max())),
            ),
            ("Hurwitz", _fmt(self.paper_is_hurwitz), _fmt(self.exact_is_hurwitz)),
            ("gamma bound (46)", _fmt(self.gamma_bound_paper), _fmt(self.gamma_bound_exact)),
            ("true L2 gain (H-inf)", _fmt(self.hinf_paper), _fmt(self.hinf_exact)),
            ("H-inf peak freq [rad/s]", _fmt(self.hinf_freq_paper), "-"),
        ]
        widths = [max(len(r[k]) for r in rows) for k in range(3)]
        lines = [head]
        for j, r in enumerate(rows):
            lines.append(
                "  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip()
            )
            if j == 0:
                lines.append("  ".join("-" * w for w in widths))
        return "\n".join(lines)


def _gains_of(a: np.ndarray, b: np.ndarray, c: np.ndarray):
    if not is_hurwitz(a):
        return None, None, None, None
    p = lyapunov_p_hat(a)
    gain, freq = hinf_norm(a, b, c)
    return p, l2_gain_bound(a, b, c), gain, freq


def analyze(k_p, k_d, k_theta_p, k_theta_d, sum_beta) -> StabilityReport:
    """Build both models for one sum_beta and compute their stability quantities.

    Args:
        k_p, k_d, k_theta_p, k_theta_d: Positive gains (see :func:`paper_a_hat`).
        sum_beta: ``sum_i beta_i`` (< 0).

    Returns:
        A :class:`StabilityReport`.

    Raises:
        ControllerError: Bad gains or sum_beta >= 0.
    """
    gains = _gains(k_p, k_d, k_theta_p, k_theta_d)
    b = _negative_sum_beta(sum_beta)
    a_p = paper_a_hat(*gains, b)
    a_e = exact_reduced_matrix(*gains, b)
    b_hat, c_hat = paper_b_hat(), paper_c_hat()
    eig_p = np.linalg.eigvals(a_p).astype(complex)
    eig_p = eig_p[np.argsort(-eig_p.real, kind="stable")]
    eig_e = exact_reduced_eigenvalues(*gains, b)
    p_p, gb_p, hi_p, fr_p = _gains_of(a_p, b_hat, c_hat)
    exact_hurwitz = bool(eig_e.real.max() < -HURWITZ_RTOL * max(1.0, np.linalg.norm(a_e, 2)))
    p_e, gb_e, hi_e, _ = _gains_of(a_e, b_hat, c_hat) if exact_hurwitz else (None,) * 4
    return StabilityReport(
        k_p=gains[0],
        k_d=gains[1],
        k_theta_p=gains[2],
        k_theta_d=gains[3],
        sum_beta=b,
        a_paper=_readonly(a_p),
        a_exact=_readonly(a_e),
        b_hat=_readonly(b_hat),
        c_hat=_readonly(c_hat),
        b_exact_w=_readonly(exact_input_matrix(b)),
        eig_paper=_readonly(eig_p),
        eig_exact=_readonly(eig_e),
        paper_is_hurwitz=p_p is not None,
        exact_is_hurwitz=exact_hurwitz,
        p_hat_paper=None if p_p is None else _readonly(p_p),
        p_hat_exact=None if p_e is None else _readonly(p_e),
        gamma_bound_paper=gb_p,
        gamma_bound_exact=gb_e,
        hinf_paper=hi_p,
        hinf_exact=hi_e,
        hinf_freq_paper=fr_p,
    )


def analyze_range(k_p, k_d, k_theta_p, k_theta_d, sum_betas) -> list[StabilityReport]:
    """:func:`analyze` for each value of a 1-D sequence of sum_beta values (all < 0).

    Raises:
        ControllerError: Bad gains, an empty or non-1-D sum_betas, or a value >= 0.
    """
    try:
        values = np.asarray(sum_betas, dtype=float)
    except (TypeError, ValueError):
        raise ControllerError(
            f"sum_betas must be a sequence of numbers, got {sum_betas!r}"
        ) from None
    if values.ndim != 1 or values.size == 0:
        raise ControllerError(
            f"sum_betas must be a non-empty 1-D sequence, got shape {values.shape}"
        )
    return [analyze(k_p, k_d, k_theta_p, k_theta_d, float(v)) for v in values]


def range_table(reports) -> str:
    """A plain-text table, one line per report of :func:`analyze_range`."""
    header = (
        "sum_beta",
        "maxRe paper",
        "Hurwitz",
        "gamma (46)",
        "H-inf",
        "maxRe exact",
        "Hurwitz exact",
    )
    rows = [header]
    for r in reports:
        rows.append(
            (
                _fmt(r.sum_beta),
                _fmt(float(r.eig_paper.real.max())),
                _fmt(r.paper_is_hurwitz),
                _fmt(r.gamma_bound_paper),
                _fmt(r.hinf_paper),
                _fmt(float(r.eig_exact.real.max())),
                _fmt(r.exact_is_hurwitz),
            )
        )
    widths = [max(len(row[k]) for row in rows) for k in range(len(header))]
    lines = []
    for j, row in enumerate(rows):
        lines.append("  ".join(cell.rjust(w) for cell, w in zip(row, widths, strict=True)))
        if j == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)
