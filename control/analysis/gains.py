"""Gains of the reduced loop: the Lyapunov P_hat of (47), the finite-gain bound (46),
the true L2 gain (H-infinity norm), and P of (52)-(53) for the nominal head-error loop.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from snake_pin.errors import ControllerError

from ._checks import _matrix, _positive, _square, _system
from .matrices import is_hurwitz

__all__ = ["head_error_lyapunov", "hinf_norm", "l2_gain_bound", "lyapunov_p_hat"]


def lyapunov_p_hat(a_hat: ArrayLike, q: ArrayLike | None = None) -> np.ndarray:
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


def l2_gain_bound(a_hat: ArrayLike, b_hat: ArrayLike, c_hat: ArrayLike) -> float:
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


def hinf_norm(
    a_hat: ArrayLike, b_hat: ArrayLike, c_hat: ArrayLike, rtol: float = 1e-10
) -> tuple[float, float]:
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


def head_error_lyapunov(k_theta_p: float, k_theta_d: float) -> np.ndarray:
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
