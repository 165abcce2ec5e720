"""Exact linear complementarity problems: find x with y = a + A x, x >= 0, y >= 0, x . y = 0.

* :func:`solve_lcp`: enumeration of the complementary bases for m <= :data:`ENUMERATION_MAX`
  (a caller's guess first, e.g. the last solve's support, then the supports in order of
  their Hamming distance from {i : a_i < 0}, so the usual few-contact cases cost one or two
  small solves; the loop is compiled, :mod:`.lcp_kernels`), Lemke's complementary pivoting
  (covering vector of ones) above that, or when no basis passes (not a P-matrix).
* :func:`is_p_matrix`: every principal minor > 0, by the recursive test of Tsatsomeros and
  Li (2000) (A is P iff a_11 > 0 and both A with row/column 1 deleted and the Schur
  complement A / a_11 are P), after the quick sufficient test A + A^T > 0.

For a P-matrix the LCP has exactly one solution for every a (Cottle, Pang, Stone,
Theorem 3.3.7), which both methods find.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import ContactError
from ..linalg import all_finite
from .lcp_kernels import (
    LCP_LEMKE,
    LCP_NONFINITE,
    mask_table,
    quick_p_matrix,
    solve_small_lcp,
)

__all__ = [
    "ENUMERATION_MAX",
    "MASKS",
    "LCPSolution",
    "finish_lcp",
    "is_p_matrix",
    "lemke",
    "solve_lcp",
]

#: Largest m solved by enumeration of the 2^m complementary bases.
ENUMERATION_MAX = 10
#: The enumeration's order of the supports, for every m <= ENUMERATION_MAX.
MASKS = mask_table(ENUMERATION_MAX)


class LCPSolution(NamedTuple):
    """A solution of y = a + A x, x >= 0, y >= 0, x . y = 0.

    Attributes:
        x: (m,) the complementary variable (e.g. lambda [N]).
        y: (m,) a + A x (e.g. the normal accelerations [m/s^2]); exactly 0 where x > 0
            (there a + A x = 0 is the basis equation, met to rounding).
        method: "trivial" (a >= 0), "enumeration" or "lemke".
    """

    x: np.ndarray
    y: np.ndarray
    method: str


def lemke(A: np.ndarray, a: np.ndarray, max_pivots: int | None = None):
    """Lemke's algorithm with covering vector e; returns (x, y) or None (ray termination)."""
    m = len(a)
    T = np.hstack([np.eye(m), -A, -np.ones((m, 1)), a[:, None]])
    basis = list(range(m))  # w_i = i, x_i = m + i, z0 = 2m
    z0 = 2 * m
    tol = 1e-14 * max(1.0, float(np.max(np.abs(T))))

    def pivot(r: int, e: int) -> int:
        T[r] /= T[r, e]
        others = np.arange(m) != r
        T[others] -= np.outer(T[others, e], T[r])
        leaving, basis[r] = basis[r], e
        return leaving

    leaving = pivot(int(np.argmin(a)), z0)
    for _ in range(max_pivots or 50 * (m + 1) ** 2):
        entering = leaving + m if leaving < m else leaving - m
        col = T[:, entering]
        rows = np.flatnonzero(col > tol)
        if rows.size == 0:
            return None
        ratios = T[rows, -1] / col[rows]
        best = ratios.min()
        ties = rows[ratios <= best + 1e-12 * max(1.0, abs(best))]
        r = int(next((i for i in ties if basis[i] == z0), ties[0]))
        leaving = pivot(r, entering)
        if leaving == z0:
            x = np.zeros(m)
            for i, b in enumerate(basis):
                if m <= b < 2 * m:
                    x[b - m] = max(T[i, -1], 0.0)
            y = a + A @ x
            y[x > 0] = 0.0  # basic: solved to rounding
            return x, y
    return None


def solve_lcp(A, a, guess=None) -> LCPSolution:
    """Solve y = a + A x, x >= 0, y >= 0, x . y = 0 exactly (see the module docstring).

    Args:
        A: (m, m) matrix.
        a: (m,) vector.
        guess: (m,) bools, a support {i : x_i > 0} to try first (e.g. the last solve's);
            if its basis fails the complementarity test, the enumeration runs as without
            it (for a P-matrix the solution is unique, so the guess changes no result).

    Raises:
        ContactError: Bad shapes, non-finite entries, or no solution found.
    """
    A = np.asarray(A, dtype=float)
    a = np.asarray(a, dtype=float).reshape(-1)
    m = len(a)
    if A.shape != (m, m):
        raise ContactError(f"LCP needs a finite (m, m) A and (m,) a, got {A.shape} and {a.shape}")
    bits = (
        -1 if guess is None else int(np.dot(np.asarray(guess, dtype=np.int64), 1 << np.arange(m)))
    )
    x, y, status = solve_small_lcp(np.ascontiguousarray(A), np.ascontiguousarray(a), bits, MASKS)
    return finish_lcp(A, a, x, y, status)


def finish_lcp(A, a, x, y, status, t: float | None = None) -> LCPSolution:
    """The solution after :func:`.lcp_kernels.solve_small_lcp` returned (x, y, status):
    (x, y) if it solved, Lemke's if it left the problem to Lemke.

    Raises:
        ContactError: A or a not finite, or no solution found (with t).
    """
    if status == LCP_NONFINITE:
        raise ContactError(
            f"LCP needs a finite (m, m) A and (m,) a, got {np.shape(A)} and {np.shape(a)}", t=t
        )
    if status != LCP_LEMKE:
        return LCPSolution(x, y, "trivial" if len(a) == 0 or np.all(a >= 0) else "enumeration")
    found = lemke(A, a)
    if found is None:
        raise ContactError(
            f"the LCP of size {len(a)} has no solution found (A not a P-matrix?)", t=t
        )
    return LCPSolution(found[0], found[1], "lemke")


def _ptest(A: np.ndarray) -> bool:
    if not (A[0, 0] > 0):
        return False
    if len(A) == 1:
        return True
    sub = A[1:, 1:]
    schur = sub - np.outer(A[1:, 0], A[0, 1:]) / A[0, 0]
    return _ptest(sub) and _ptest(schur)


def is_p_matrix(A) -> bool:
    """Whether every principal minor of the square matrix A is > 0.

    Quick sufficient test first (A + A^T positive definite, by Cholesky), then the exact
    recursive test of Tsatsomeros and Li (O(2^m) small Schur complements).
    """
    A = np.ascontiguousarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or not all_finite(A):
        return False
    return quick_p_matrix(A) or _ptest(A)
