"""Fixed-step classical Runge-Kutta (RK4), its stage arithmetic compiled.

:func:`integrate_fixed_step` is what ``snake_pin.simulation.advance`` (and the Gymnasium
environment's training mode) integrates with: no error control, the step is the caller's
accuracy choice. The stage states and the step's combination are one compiled call each
(the same floating-point operations in the same order as the NumPy expressions they
replace, so the same numbers to the bit); the right-hand side is called from Python.
"""

from __future__ import annotations

import numpy as np

from .compile import compiled
from .errors import SimulationError
from .integration import _DIVERGENCE_LIMIT, divergence_error

__all__ = ["integrate_fixed_step", "rk4_combine", "rk4_stage"]


@compiled
def rk4_stage(y, c, k):
    """The stage state y + c k (c the stage's step [s], k the previous stage's dy/dt)."""
    out = np.empty(y.shape[0])
    for i in range(y.shape[0]):
        out[i] = y[i] + c * k[i]
    return out


@compiled
def rk4_combine(y, h6, k1, k2, k3, k4, limit):
    """(y + h6 (k1 + 2 (k2 + k3) + k4), whether every entry of it is below ``limit`` in
    magnitude (False for a NaN)), h6 = h / 6 [s]."""
    out = np.empty(y.shape[0])
    bounded = True
    for i in range(y.shape[0]):
        value = y[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        out[i] = value
        if not (abs(value) < limit):
            bounded = False
    return out, bounded


def integrate_fixed_step(rhs, y0, t_final, n_steps, *, jump=None, size=0) -> np.ndarray:
    """y(t_final) after ``n_steps`` classical Runge-Kutta (RK4) steps of t_final / n_steps.

    No error control: the step is the caller's accuracy choice (e.g. the Gymnasium
    environment's training mode, whose error against the adaptive default is measured in
    ``tests/control/test_gym_training.py``). As in :func:`snake_pin.integration.integrate`,
    each step is checked for divergence (an entry of y at or beyond 1e6, or not finite:
    SimulationError), errors of the loop become SimulationError, and
    ``jump(t, x, xdot, z)`` may switch the controller state after each step (x, xdot: the
    first two blocks of ``size`` entries of y = [x, xdot, z]).
    """
    h = t_final / n_steps
    half = 0.5 * h
    h6 = h / 6.0
    y = np.array(y0, dtype=float)
    t = 0.0
    for k in range(n_steps):
        try:
            k1 = rhs(t, y)
            k2 = rhs(t + half, rk4_stage(y, half, k1))
            k3 = rhs(t + half, rk4_stage(y, half, k2))
            k4 = rhs(t + h, rk4_stage(y, h, k3))
        except ValueError as exc:  # e.g. a StateError or ControllerError from the loop
            raise SimulationError(f"RK4 failed at t = {t:.6g} s: {exc}", t=float(t)) from None
        y, bounded = rk4_combine(y, h6, k1, k2, k3, k4, _DIVERGENCE_LIMIT)
        t = (k + 1) * h
        if not bounded:
            raise divergence_error(t, np.flatnonzero(~(np.abs(y) < _DIVERGENCE_LIMIT)))
        if jump is not None:
            z_new = jump(t, y[:size], y[size : 2 * size], y[2 * size :])
            if z_new is not None:
                y = np.concatenate([y[: 2 * size], np.asarray(z_new, dtype=float)])
    return y
