"""Compiled enumeration of an LCP's complementary bases (the hot loop of :mod:`.lcp`).

For y = a + A x, x >= 0, y >= 0, x . y = 0 with m <= 10: try the support ``guess`` first,
then the supports start ^ delta for the masks delta in the given order (by popcount: the
nearest to ``start`` first). A support S passes when the basis equations A_SS x_S = -a_S
(Gaussian elimination with partial pivoting; a pivot below 1e-300 rejects S) give
x_S >= -tol and y = a + A x >= -tol off S; then x < 0 is clamped to 0 and y_S set to 0 (the
basis equations, met to rounding). The same arithmetic as the NumPy loop it replaces, at a
few microseconds for the few-contact cases instead of a few hundred.
"""

from __future__ import annotations

import numpy as np

from ..compile import compiled
from ..linalg import all_finite

__all__ = [
    "LCP_LEMKE",
    "LCP_NONFINITE",
    "LCP_OK",
    "enumerate_bases",
    "mask_table",
    "quick_p_matrix",
    "solve_small_lcp",
    "symmetric_part_positive_definite",
]

#: Status of :func:`solve_small_lcp`: solved.
LCP_OK = 0
#: Status: A or a not finite (the LCP is not solved).
LCP_NONFINITE = 1
#: Status: no complementary basis passed (or m > the table's size): solve A, a by Lemke.
LCP_LEMKE = 2


def mask_table(m_max: int) -> np.ndarray:
    """(m_max + 1, 2^m_max) int64: row m holds the supports 0 .. 2^m - 1 sorted by popcount
    (stably, so increasing within a popcount) in its first 2^m entries, the order in which
    :func:`~snake_pin.contact.lcp_kernels.enumerate_bases` tries them."""
    table = np.zeros((m_max + 1, 1 << m_max), dtype=np.int64)
    for m in range(m_max + 1):
        masks = np.arange(1 << m)
        pop = np.array([bin(k).count("1") for k in masks.tolist()])
        table[m, : 1 << m] = masks[np.argsort(pop, kind="stable")]
    return table


@compiled
def _solve_small(B, b):
    """B^-1 b by Gaussian elimination with partial pivoting (B, b copied); ok flag."""
    k = b.shape[0]
    B = B.copy()
    b = b.copy()
    for c in range(k):
        p = c
        for r in range(c + 1, k):
            if abs(B[r, c]) > abs(B[p, c]):
                p = r
        if not (abs(B[p, c]) > 1e-300):
            return b, False
        if p != c:
            for j in range(k):
                B[c, j], B[p, j] = B[p, j], B[c, j]
            b[c], b[p] = b[p], b[c]
        for r in range(c + 1, k):
            f = B[r, c] / B[c, c]
            for j in range(c, k):
                B[r, j] -= f * B[c, j]
            b[r] -= f * b[c]
    for c in range(k - 1, -1, -1):
        s = b[c]
        for j in range(c + 1, k):
            s -= B[c, j] * b[j]
        b[c] = s / B[c, c]
    return b, True


@compiled
def _support_solution(A, a, idx, k, tol, x):
    """Solve A[S, S] x_S = -a_S on the support S = idx[:k] into x (zero elsewhere); False if
    the block is singular or some x_i < -tol."""
    x[:] = 0.0
    if k == 0:
        return True
    B = np.empty((k, k))
    b = np.empty(k)
    for r in range(k):
        b[r] = -a[idx[r]]
        for c in range(k):
            B[r, c] = A[idx[r], idx[c]]
    sol, ok = _solve_small(B, b)
    if not ok:
        return False
    for r in range(k):
        if sol[r] < -tol:
            return False
        x[idx[r]] = max(sol[r], 0.0)
    return True


@compiled
def _try_basis(A, a, mask, tol, x, y):
    """Whether the support ``mask`` (bit i: x_i > 0) solves the LCP; x, y filled if so."""
    m = a.shape[0]
    idx = np.empty(m, dtype=np.int64)
    k = 0
    for i in range(m):
        if (mask >> i) & 1:
            idx[k] = i
            k += 1
    if not _support_solution(A, a, idx, k, tol, x):
        return False
    for i in range(m):
        s = a[i]
        for j in range(m):
            s += A[i, j] * x[j]
        y[i] = s
        if not ((mask >> i) & 1) and s < -tol:
            return False
    for r in range(k):
        y[idx[r]] = 0.0
    return True


@compiled
def enumerate_bases(A, a, guess, start, masks, tol):
    """(x, y, found): the first passing support of guess (if >= 0), then start ^ masks[k]."""
    m = a.shape[0]
    x = np.zeros(m)
    y = np.zeros(m)
    if guess >= 0 and _try_basis(A, a, guess, tol, x, y):
        return x, y, True
    for delta in masks:
        if _try_basis(A, a, start ^ delta, tol, x, y):
            return x, y, True
    return x, y, False


@compiled
def _max_abs(values):
    out = 0.0
    for v in values.ravel():
        out = max(out, abs(v))
    return out


@compiled
def solve_small_lcp(A, a, guess_bits, masks):
    """(x, y, status) of y = a + A x, x >= 0, y >= 0, x . y = 0: x = 0 if a >= 0, x = -a / A
    for m = 1, else the enumeration (the support ``guess_bits`` first if >= 0, then by
    Hamming distance from {i : a_i < 0}, tolerance 1e-11 max(1, |a|, |A|)), for m up to
    the size of the :func:`mask_table` ``masks``. Status LCP_OK, LCP_NONFINITE (A or a
    not finite) or LCP_LEMKE (m too large, or no basis passed: Lemke's turn)."""
    enumeration_max = masks.shape[0] - 1
    m = a.shape[0]
    x = np.zeros(m)
    if not (all_finite(A) and all_finite(a)):
        return x, a.copy(), LCP_NONFINITE
    trivial = True
    for i in range(m):
        if not (a[i] >= 0):
            trivial = False
    if m == 0 or trivial:
        return x, a.copy(), LCP_OK
    if m > enumeration_max:
        return x, a.copy(), LCP_LEMKE
    if m == 1:  # a < 0: x = -a / A
        if not (A[0, 0] > 0):
            return x, a.copy(), LCP_LEMKE
        x[0] = -a[0] / A[0, 0]
        return x, np.zeros(1), LCP_OK
    start = 0
    for i in range(m):
        if a[i] < 0:
            start |= 1 << i
    tol = 1e-11 * max(1.0, _max_abs(a), _max_abs(A))
    x, y, found = enumerate_bases(A, a, guess_bits, start, masks[m, : 1 << m], tol)
    return x, y, LCP_OK if found else LCP_LEMKE


@compiled
def quick_p_matrix(A):
    """The quick sufficient P-matrix test of a square matrix A: empty, or finite with
    A + A^T positive definite (:func:`.lcp.is_p_matrix` runs the exact test where it
    fails)."""
    return A.shape[0] == 0 or (all_finite(A) and symmetric_part_positive_definite(A))


@compiled
def symmetric_part_positive_definite(A):
    """Whether A + A^T is positive definite (LAPACK's Cholesky succeeds): then A is a
    P-matrix (the quick sufficient test of :func:`.lcp.is_p_matrix`)."""
    try:
        np.linalg.cholesky(A + A.T)
    except Exception:  # numba's LinAlgError: not positive definite
        return False
    return True
