"""scipy's RK45 with its arithmetic between right-hand sides in compiled calls.

scipy's :class:`~scipy.integrate.RK45` spends about 40 us of NumPy calls per step (the
stage combinations, the error norm, the dense output) around its six evaluations; the
hybrid plant takes about 120,000 steps in a 30 s preset. :class:`CompiledRK45` is the
same method, the same step-size control (its ``_step_impl`` is scipy's, line for line)
and the same floating-point operations: each NumPy call is replaced by the compiled call
of the same BLAS routine (gemv for the stage combinations ``np.dot(K[:s].T, a)``, ddot
for the norm) or the same element-wise arithmetic in the same order, so a run is the
same to the last bit (tests/test_rk45.py compares whole solutions with scipy's, step by
step, and the 30 s structured preset's record was compared when it was introduced).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import RK45
from scipy.integrate._ivp.rk import MAX_FACTOR, MIN_FACTOR, SAFETY, RkDenseOutput

from .compile import compiled

__all__ = ["CompiledRK45"]


@compiled
def _stage(K, a, s, h, y):
    """y + np.dot(K[:s].T, a[:s]) * h (the state of stage s)."""
    return y + np.dot(K[:s].T, a[:s]) * h


@compiled
def _error_norm(K, E, h, y, y_new, atol, rtol):
    """scipy's RMS norm of np.dot(K.T, E) * h / (atol + max(|y|, |y_new|) rtol)."""
    scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
    error = np.dot(K.T, E) * h / scale
    return np.sqrt(np.dot(error, error)) / error.size**0.5


@compiled
def _dense_value(x, h, Q, y_old):
    """RkDenseOutput at the scalar x = (t - t_old) / h: h (Q [x, x^2, ...]) + y_old."""
    order = Q.shape[1] - 1
    p = np.empty(order + 1)
    acc = x
    p[0] = acc
    for k in range(1, order + 1):
        acc = acc * x
        p[k] = acc
    y = h * (Q @ p.reshape(-1, 1))[:, 0]
    return y + y_old


class _DenseOutput(RkDenseOutput):
    """scipy's RK dense output, compiled at scalar times."""

    def __call__(self, t):
        if t.__class__ is float or t.__class__ is np.float64:  # scipy's checks skipped
            return self._at(t)
        return super().__call__(t)

    def _call_impl(self, t):
        if t.ndim == 0:
            return self._at(t)
        return super()._call_impl(t)

    def _at(self, t):
        """y at the scalar time t [s] (one compiled call)."""
        x = (t - self.t_old) / self.h
        return _dense_value(float(x), float(self.h), self.Q, self.y_old)


def _as_float(f):
    """np.asarray(f, dtype=float), as scipy's solvers take a right-hand side's value."""
    if f.__class__ is np.ndarray and f.dtype == _F64:
        return f
    return np.asarray(f, dtype=float)


_F64 = np.dtype(np.float64)


class CompiledRK45(RK45):
    """:class:`scipy.integrate.RK45` (Dormand-Prince 5(4)), same steps and numbers, with the
    NumPy arithmetic of a step in compiled calls (see the module docstring), for real
    states and a scalar atol; a complex y0 or an array atol takes scipy's own arithmetic."""

    t: float
    y: np.ndarray
    f: np.ndarray
    h_abs: float

    def __init__(self, fun, t0, y0, t_bound, **options):
        super().__init__(fun, t0, y0, t_bound, **options)
        # compiled for real states and a scalar atol (an array atol, or a complex y, takes
        # scipy's own arithmetic)
        self._compiled = bool(self.y.dtype == np.float64 and np.ndim(self.atol) == 0)
        self._atol = float(self.atol) if self._compiled else 0.0
        self._rtol = float(self.rtol)
        self._user_fun = fun  # called directly in compiled steps (scipy's wrappers: +2 frames)

    def _step_impl(self):
        if not self._compiled:
            return super()._step_impl()
        t = self.t
        y = self.y
        max_step = self.max_step
        min_step = 10 * abs(math.nextafter(t, self.direction * math.inf) - t)  # as NumPy's
        if self.h_abs > max_step:
            h_abs = max_step
        elif self.h_abs < min_step:
            h_abs = min_step
        else:
            h_abs = self.h_abs
        step_accepted = False
        step_rejected = False
        A, B, C, E, K, fun = self.A, self.B, self.C, self.E, self.K, self._user_fun
        while not step_accepted:
            if h_abs < min_step:
                return False, self.TOO_SMALL_STEP
            h = h_abs * self.direction
            t_new = t + h
            if self.direction * (t_new - self.t_bound) > 0:
                t_new = self.t_bound
            h = t_new - t
            h_abs = np.abs(h)
            # rk_step
            K[0] = self.f
            for s in range(1, self.n_stages):
                self.nfev += 1
                K[s] = _as_float(fun(t + C[s] * h, _stage(K, A[s], s, h, y)))
            y_new = _stage(K, B, self.n_stages, h, y)
            self.nfev += 1
            f_new = _as_float(fun(t + h, y_new))
            K[-1] = f_new
            error_norm = _error_norm(K, E, h, y, y_new, self._atol, self._rtol)
            if error_norm < 1:
                if error_norm == 0:
                    factor = MAX_FACTOR
                else:
                    factor = min(MAX_FACTOR, SAFETY * error_norm**self.error_exponent)
                if step_rejected:
                    factor = min(1, factor)
                h_abs *= factor
                step_accepted = True
            else:
                h_abs *= max(MIN_FACTOR, SAFETY * error_norm**self.error_exponent)
                step_rejected = True
        self.h_previous = h
        self.y_old = y
        self.t = t_new
        self.y = y_new
        self.h_abs = h_abs
        self.f = f_new
        return True, None

    def _dense_output_impl(self):
        Q = self.K.T.dot(self.P)
        if not self._compiled:
            return RkDenseOutput(self.t_old, self.t, self.y_old, Q)
        return _DenseOutput(self.t_old, self.t, self.y_old, Q)
