"""Ultimate bounds on the head-angle error: the chain (56)-(66) of Theorem II
(:func:`ultimate_bound`) and direct bounds (:func:`theta_error_ultimate_bound`).

Notes on the paper's text (what this module does instead):

* (51) vs (54): (54) holds for ``V = Theta^T P Theta``, not ``V = 1/2 Theta^T P
  Theta``; this module uses ``V = Theta^T P Theta``.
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

import functools
import math
from dataclasses import dataclass

import numpy as np

from snake_pin.errors import ControllerError

from ._checks import _finite_scalar, _negative_sum_beta, _positive
from .gains import head_error_lyapunov
from .matrices import head_error_matrix

__all__ = ["UltimateBound", "theta_error_ultimate_bound", "ultimate_bound"]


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
    k_theta_p: float,
    k_theta_d: float,
    k_p: float,
    k_d: float,
    zeta: float,
    gamma_young: float | None = None,
    lam: float | None = None,
    *,
    sum_beta: float = -1.0,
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
    bound = functools.partial(
        UltimateBound,
        alpha_star=float(alpha),
        alpha_star_negative=bool(negative),
        gamma_young=float(gamma),
        k_p_star=float(kps),
        k_d_star=float(kds),
        p_eig_min=p_min,
        p_eig_max=p_max,
        q_eig_min=float(q_min),
    )
    if not negative:
        return bound(r=math.inf, lam=None, lam_max=None)
    lam_max = -alpha / p_max
    if lam is None:
        lam = lam_max
    elif lam > lam_max * (1.0 + 1e-12):
        raise ControllerError(f"lam={lam!r} exceeds the largest admissible {lam_max:.6g}")
    r = zeta / math.sqrt(2.0 * p_min * gamma * lam)
    return bound(r=float(r), lam=float(lam), lam_max=float(lam_max))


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


def theta_error_ultimate_bound(
    k_theta_p: float, k_theta_d: float, f_bound: float, *, method: str = "lyapunov"
) -> float:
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
