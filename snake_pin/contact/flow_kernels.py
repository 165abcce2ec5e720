"""The flow LCP (53) in one compiled call after Pinocchio (the hybrid plant's hot path).

:func:`flow_solve` reads the Snake's workspace (its DynamicsTerms, filled by
``Snake.dynamics_terms`` from Pinocchio's crba and nonLinearEffects, and its Geometry) and
does in one pass what :mod:`snake_pin.contact.model` documents: xddot_free = M^-1 (B tau -
h), the contact rows (:func:`~snake_pin.contact.kinematics.contact_kinematics`), Cbar, the
friction columns Lambda, M^-1 (Cbar^T - mu_o Lambda) by LAPACK's gesv, A and a, the LCP by
the enumeration of :mod:`.lcp_kernels`, and xddot. The products go through BLAS (gemm,
also for the matrix-vector ones, as a column), and gesv is LAPACK's, as NumPy calls them:
the numbers are those of the NumPy form it replaced, to the last bit (checked on whole
runs when it was introduced). Lemke's fallback (m > ENUMERATION_MAX, or no basis passing)
stays in Python: the kernel says so with its status (:data:`.lcp_kernels.LCP_LEMKE`).
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.experimental import structref
from numba.extending import overload

from ..closed_loop import closed_loop_torques
from ..compile import compiled
from ..kernels import forward_from_terms, stack_derivative
from ..linalg import all_finite
from .kinematics import contact_kinematics
from .lcp_kernels import LCP_OK, quick_p_matrix, solve_small_lcp

__all__ = [
    "FlowScratch",
    "complementarity_residual",
    "flow_measurement",
    "flow_solve",
    "hybrid_derivative",
    "make_flow_scratch",
    "signed_force",
]


@compiled
def _column_product(A, x):
    """A @ x for a vector x, as BLAS gemm on the column x (NumPy's arithmetic for it)."""
    return (A @ np.ascontiguousarray(x).reshape(-1, 1))[:, 0]


@compiled
def signed_force(alpha, links, lam, n_links):
    """f_c (N,) [N]: alpha_i lambda_j along link i's local +y for the j-th contact link i,
    0 elsewhere (ambiguity 6)."""
    out = np.zeros(n_links)
    for r in range(links.shape[0]):
        out[links[r]] = alpha[links[r]] * lam[r]
    return out


@compiled
def complementarity_residual(lam, a_n):
    """max(|lam * a_n|, -min(lam, 0), -min(a_n, 0)) (0 for no contact)."""
    out = 0.0
    for r in range(lam.shape[0]):
        out = max(out, abs(lam[r] * a_n[r]), -min(lam[r], 0.0), -min(a_n[r], 0.0))
    return out


@compiled
def _contact_rows(x, xdot, geo, links, alpha, mu, friction_eps):
    """(Cbar (m, N+2), Cbar^T - mu_o Lambda (N+2, m), the drift (dCbar/dt) xdot (m,)) of
    the contact links (the rows of :func:`.kinematics.contact_kinematics`, signed by alpha;
    sgn(v_t) smoothed at ``friction_eps`` [m/s], raw at 0)."""
    C, Ct, drift_all, v_t_all = contact_kinematics(x, xdot, geo)
    m, size = links.shape[0], C.shape[1]
    cbar = np.empty((m, size))
    G = np.empty((size, m))
    drift = np.empty(m)
    eps2 = friction_eps * friction_eps
    for r in range(m):
        i = links[r]
        side = float(alpha[i])
        v_t = v_t_all[i]
        s_t = np.sign(v_t) if friction_eps == 0.0 else v_t / np.sqrt(v_t * v_t + eps2)
        for j in range(size):
            cbar[r, j] = side * C[i, j]
            G[j, r] = cbar[r, j] - mu * (Ct[i, j] * s_t)
        drift[r] = side * drift_all[i]
    return cbar, G, drift


@compiled
def flow_solve(ws, tau, x, xdot, alpha, mu, friction_eps, pressed, has_guess, masks):
    """The flow LCP (53) at (x, xdot) under tau [N m] on the workspace ``ws`` whose terms are
    those of (x, xdot) (``Snake.dynamics_terms`` just called).

    Args:
        ws: The Snake's workspace.
        tau: Joint torques (N-1,) [N m].
        x, xdot: State and velocity (N+2,).
        alpha: Side variables (N,) int64 in {-1, 0, 1}.
        mu: Obstacle friction coefficient mu_o [-].
        friction_eps: Smoothing speed of sgn(v_t) [m/s] (0: the raw sign).
        pressed: (N,) bools, the links with lambda > 0 at the last solve: with
            ``has_guess`` its support is tried first; overwritten with this solve's (not if
            the status is not FLOW_OK).
        has_guess: Whether to try ``pressed`` first (no effect on the result for a
            P-matrix A: the solution is unique).
        masks: :func:`.lcp_kernels.mask_table` (its size is the enumeration's largest m).

    Returns:
        (xddot (N+2,), lam (m,) [N], a_n (m,) [m/s^2], A (m, m), a (m,),
        M^-1 (Cbar^T - mu_o Lambda) (N+2, m), links (m,) int64, status): LCP_OK, or
        LCP_NONFINITE / LCP_LEMKE with lam and a_n not solved and xddot = xddot_free.
        xddot is all nan for a non-finite torque (or a mass matrix not positive definite).
    """
    n = alpha.shape[0]
    size = n + 2
    xddot = forward_from_terms(ws.terms, tau)
    links = np.flatnonzero(alpha).astype(np.int64)
    m = links.shape[0]
    if m == 0 or not all_finite(xddot):
        pressed[:] = False
        empty = np.zeros(0)
        return xddot, empty, empty, np.zeros((0, 0)), empty, np.zeros((size, 0)), links, LCP_OK
    cbar, G, drift = _contact_rows(x, xdot, ws.geo, links, alpha, mu, friction_eps)
    guess_bits = 0 if has_guess else -1
    for r in range(m):
        if has_guess and pressed[links[r]]:
            guess_bits |= 1 << r
    minv_g = np.ascontiguousarray(np.linalg.solve(ws.terms.mass_matrix, G))  # as NumPy's
    A = cbar @ minv_g
    a = _column_product(cbar, xddot) + drift
    lam, a_n, status = solve_small_lcp(A, a, guess_bits, masks)
    if status != LCP_OK:
        return xddot, lam, a_n, A, a, minv_g, links, status
    pressed[:] = False
    for r in range(m):
        pressed[links[r]] = lam[r] > 0
    xddot = xddot + _column_product(minv_g, lam)
    return xddot, lam, a_n, A, a, minv_g, links, status


# -- the fused right-hand side of the hybrid plant ----------------------------------------


@structref.register
class FlowScratchType(types.StructRef):
    """The numba type of a :class:`FlowScratch` (its fields' types)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class FlowScratch(structref.StructRefProxy):
    """The hybrid plant's mode and the last flow solve, for :func:`hybrid_derivative`:
    ``alpha`` (N,) int64 and ``pressed`` (N,) bools (shared with the Python loop, which
    changes alpha at jumps), ``masks`` (the enumeration's order), ``mu`` [-] and
    ``friction_eps`` [m/s]; written by each call: ``lam`` (N,) [N], ``a_n`` (N,) [m/s^2],
    ``lcp`` (N, N), ``links`` (N,), their first m entries valid, and ``count`` = [m,
    status]. Built by :func:`make_flow_scratch`; opaque to Python."""


structref.define_boxing(FlowScratchType, FlowScratch)


def _new_scratch(alpha, pressed, masks, mu, friction_eps, lam, a_n, lcp, links, count):
    raise NotImplementedError("compiled only")


@overload(_new_scratch)
def _new_scratch_overload(alpha, pressed, masks, mu, friction_eps, lam, a_n, lcp, links, count):
    fields = [("alpha", alpha), ("pressed", pressed), ("masks", masks), ("mu", mu),
              ("friction_eps", friction_eps), ("lam", lam), ("a_n", a_n), ("lcp", lcp),
              ("links", links), ("count", count)]  # fmt: skip
    scratch_type = FlowScratchType(fields)

    def new(alpha, pressed, masks, mu, friction_eps, lam, a_n, lcp, links, count):
        sc = structref.new(scratch_type)
        sc.alpha = alpha
        sc.pressed = pressed
        sc.masks = masks
        sc.mu = mu
        sc.friction_eps = friction_eps
        sc.lam = lam
        sc.a_n = a_n
        sc.lcp = lcp
        sc.links = links
        sc.count = count
        return sc

    return new


@compiled
def _make_scratch(alpha, pressed, masks, mu, friction_eps, lam, a_n, lcp, links, count):
    return _new_scratch(alpha, pressed, masks, mu, friction_eps, lam, a_n, lcp, links, count)


def make_flow_scratch(alpha, pressed, masks, mu: float, friction_eps: float, lam, a_n, lcp,
                      links, count) -> FlowScratch:  # fmt: skip
    """The :class:`FlowScratch` of these arrays (held by reference, not copied)."""
    return _make_scratch(alpha, pressed, masks, float(mu), float(friction_eps), lam, a_n, lcp,
                         links, count)  # fmt: skip


@compiled
def hybrid_derivative(t, y, M, nle, ws, scratch):
    """dy/dt of y = [x, xdot, z] in the flow of the current mode, and whether it is usable,
    from Pinocchio's M and nle at the q, v of ``closed_loop_state(y, ws)``: the plant's
    dynamics terms (into ``ws.terms``) and the controller's compiled law of record ``ws.law``
    (:func:`snake_pin.closed_loop.closed_loop_torques`), then :func:`flow_solve` (its lambda, a_n, A
    and links into ``scratch``). Not usable (False): a non-finite result, or an LCP left to
    Lemke or not finite (``scratch.count[1]``), for the caller's general path."""
    x, xdot, tau, z_dot = closed_loop_torques(t, y, M, nle, ws)
    xddot, lam, a_n, A, _, _, links, status = flow_solve(
        ws, tau, x, xdot, scratch.alpha, scratch.mu, scratch.friction_eps, scratch.pressed,
        True, scratch.masks,
    )  # fmt: skip
    m = links.shape[0]
    scratch.count[0] = m
    scratch.count[1] = status
    for r in range(m):
        scratch.lam[r] = lam[r]
        scratch.a_n[r] = a_n[r]
        scratch.links[r] = links[r]
        for c in range(m):
            scratch.lcp[r, c] = A[r, c]
    if status != LCP_OK:
        return np.zeros(y.shape[0]), False
    return stack_derivative(xdot, xddot, z_dot)


@compiled
def flow_measurement(scratch, n_links):
    """What the hybrid loop measures after an accepted step, from the last fused solve in
    ``scratch`` (:func:`hybrid_derivative`, at the step's end point): (its complementarity
    residual (:func:`complementarity_residual`), whether its LCP matrix passes the quick
    P-matrix test (finite, A + A^T positive definite: :func:`.lcp.is_p_matrix`'s first
    test; otherwise the caller runs the exact one), the signed contact force f_c (N,) [N]
    (:func:`signed_force`))."""
    m = scratch.count[0]
    lam, links = scratch.lam[:m], scratch.links[:m]
    A = np.ascontiguousarray(scratch.lcp[:m, :m])
    quick_p = quick_p_matrix(A)
    residual = complementarity_residual(lam, scratch.a_n[:m])
    return residual, quick_p, signed_force(scratch.alpha, links, lam, n_links)
