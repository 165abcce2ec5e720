"""Small dense linear algebra for the kernels: the 3x3 inverse of the unactuated block and
the symmetric positive definite solve of the plant's forward dynamics."""

from __future__ import annotations

import math

import numpy as np

from .compile import compiled

__all__ = ["LAPACK_FROM", "all_finite", "inverse3", "solve_spd"]


@compiled
def all_finite(v):
    """Whether every entry of the real array ``v`` (any dimensions, any strides) is finite
    (one pass, no temporary)."""
    if v.ndim == 1:
        for value in v:
            if not math.isfinite(value):
                return False
        return True
    for value in v.flat:
        if not math.isfinite(value):
            return False
    return True


@compiled
def inverse3(A):
    """The inverse of a 3x3 matrix (the unactuated block, symmetric positive definite)."""
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co0 + b * co1 + c * co2
    out = np.empty((3, 3))
    out[0, 0], out[1, 0], out[2, 0] = co0 / det, co1 / det, co2 / det
    out[0, 1] = (c * h - b * i) / det
    out[1, 1] = (a * i - c * g) / det
    out[2, 1] = (b * g - a * h) / det
    out[0, 2] = (b * f - c * e) / det
    out[1, 2] = (c * d - a * f) / det
    out[2, 2] = (a * e - b * d) / det
    return out


#: From this size on, :func:`solve_spd` factors with LAPACK's dpotrf (blocked, vectorised:
#: 1.7x faster at n = 63, measured on this machine); below it, its own loop (no call
#: overhead: faster for small n).
LAPACK_FROM = 16


@compiled
def solve_spd(A, b):
    """x with A x = b for a symmetric positive definite A (Cholesky, A = L L^T), or nan."""
    n = b.shape[0]
    if n >= LAPACK_FROM:
        if not all_finite(A.ravel()):
            return np.full(n, np.nan)
        try:
            L = np.linalg.cholesky(np.ascontiguousarray(A))
        except Exception:  # numpy.linalg.LinAlgError: not positive definite
            return np.full(n, np.nan)
        return _cholesky_solve(L, b)
    L = np.zeros((n, n))
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not (d > 0.0):
            return np.full(n, np.nan)
        ljj = math.sqrt(d)
        L[j, j] = ljj
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / ljj
    return _cholesky_solve(L, b)


@compiled
def _cholesky_solve(L, b):
    """x with L L^T x = b (two triangular solves; L lower triangular)."""
    n = b.shape[0]
    y = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x
