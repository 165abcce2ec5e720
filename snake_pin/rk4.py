"""Fixed-step classical Runge-Kutta (RK4), its stage arithmetic compiled.

:func:`integrate_fixed_step` is what ``snake_pin.simulation.advance`` (and the Gymnasium
environment's training mode) integrates with: no error control, the step is the caller's
accuracy choice. The stage states and the step's combination are compiled (the same
floating-point operations in the same order as the NumPy expressions they replace, so the
same numbers to the bit).

For a closed loop on the two-call path (:class:`snake_pin.closed_loop.ClosedLoopRHS`,
without jumps or progress) a whole run is one Python loop over its evaluations, each
Pinocchio's ``crba`` and ``nonLinearEffects`` and one compiled call
(:func:`rk4_fused_stage`: the closed loop's dy, the stage or step arithmetic, and the q, v
of the next stage state): the same numbers as the general loop, which calls the right-hand
side (tests/test_rk4.py compares them to the bit), with about a fifth less per evaluation
(6.3 against 7.9 us for a held torque on the paper robot).
A non-finite evaluation or a divergence hands the step back to the general loop, which
raises its error.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import types

from .closed_loop import MATRIX, VECTOR, ClosedLoopRHS, closed_loop_derivative, closed_loop_state
from .compile import compiled, entry_point
from .errors import SimulationError
from .integration import _DIVERGENCE_LIMIT
from .pin_data import CRBA_CONVENTION

__all__ = ["integrate_fixed_step", "rk4_combine", "rk4_fused_stage", "rk4_stage"]

#: The numba types of rk4_fused_stage's W, index and steps (C-ordered, as _fused_steps
#: makes them).
_TABLE = types.Array(types.float64, 2, "C")
_INDEX = types.Array(types.int64, 1, "C")
_VECTOR_C = types.Array(types.float64, 1, "C")

#: rk4_fused_stage's statuses: go on; the run is done; hand the step back (a non-finite
#: evaluation or state, or a divergence: the general loop raises the error).
_GO_ON, _DONE, _HAND_BACK = 0, 1, 2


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


@compiled
def rk4_fused_stage(M, nle, ws, W, index, steps, limit):
    """One evaluation of a fused RK4 run (module docstring) from Pinocchio's M and nle at
    the q, v in ``ws`` of the current stage state, and its status (_GO_ON, _DONE,
    _HAND_BACK).

    Args:
        M, nle: Pinocchio's mass matrix and nonlinear effects there.
        ws: The closed loop's workspace (:func:`snake_pin.closed_loop.law_workspace`).
        W: (6, n): the step's start y, the stage state, then k1..k4 (dy/dt of the stages).
        index: [step k, stage s in 0..3, n_steps, evaluations so far] (int64).
        steps: [h, h / 2, h / 6] [s].
        limit: The divergence limit on |y| (as :func:`rk4_combine`'s).
    """
    step, stage = index[0], index[1]
    h, half = steps[0], steps[1]
    t = step * h  # as the general loop's t = (k + 1) h after each step
    if stage == 0:
        t_stage = t
    elif stage == 3:
        t_stage = t + h
    else:
        t_stage = t + half
    index[3] += 1
    dy, finite = closed_loop_derivative(t_stage, W[1], M, nle, ws)
    if not finite:
        return _HAND_BACK
    W[2 + stage, :] = dy
    if stage < 3:
        W[1, :] = rk4_stage(W[0], h if stage == 2 else half, dy)
        index[1] = stage + 1
    else:
        y_new, bounded = rk4_combine(W[0], steps[2], W[2], W[3], W[4], W[5], limit)
        if not bounded:
            return _HAND_BACK
        W[0, :] = y_new
        W[1, :] = y_new
        index[0] = step + 1
        index[1] = 0
        if step + 1 == index[2]:
            return _DONE
    if not closed_loop_state(W[1], ws):
        return _HAND_BACK
    return _GO_ON


def _fused_steps(rhs: ClosedLoopRHS, parts: tuple, y: np.ndarray, h: float, n_steps: int):
    """The fused run from y: (y at the start of the first step not done, that step's index:
    n_steps when all are done). Counts its evaluations in ``rhs.n_calls``."""
    model, data, q, v, ws, state, _ = parts
    W = np.empty((6, y.shape[0]))
    W[0] = y
    W[1] = y
    index = np.array([0, 0, n_steps, 0], dtype=np.int64)
    steps = np.array([h, 0.5 * h, h / 6.0])
    # the types spelled out (numba.typeof of an array costs ~6 us in Python, per run)
    kernel = entry_point(rk4_fused_stage, MATRIX, VECTOR, ws._numba_type_, _TABLE, _INDEX,
                         _VECTOR_C, types.float64)  # fmt: skip
    status = _GO_ON if state(W[1], ws) else _HAND_BACK
    while status == _GO_ON:
        M = pin.crba(model, data, q, CRBA_CONVENTION)
        nle = pin.nonLinearEffects(model, data, q, v)
        status = kernel(M, nle, ws, W, index, steps, _DIVERGENCE_LIMIT)
    rhs.n_calls += int(index[3])
    return W[0].copy(), int(index[0])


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
    y = np.array(y0, dtype=float)
    first = 0
    parts = rhs.fused_workspace() if isinstance(rhs, ClosedLoopRHS) and jump is None else None
    if parts is not None and y.shape == parts[-1]:
        y, first = _fused_steps(rhs, parts, y, h, n_steps)
        if first == n_steps:
            return y
    return _general_steps(rhs, y, h, n_steps, first, jump, size)


def _general_steps(rhs, y, h, n_steps, first, jump, size) -> np.ndarray:
    """integrate_fixed_step's loop from step ``first`` (y its start), rhs called from
    Python."""
    half = 0.5 * h
    h6 = h / 6.0
    t = first * h
    for k in range(first, n_steps):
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
            bad = np.flatnonzero(~(np.abs(y) < _DIVERGENCE_LIMIT))
            raise SimulationError(
                f"simulation diverged at t = {t:.6g} s: state entries {bad.tolist()} reached "
                f"{_DIVERGENCE_LIMIT:g} (layout [x, xdot, z])",
                t=float(t),
            )
        if jump is not None:
            z_new = jump(t, y[:size], y[size : 2 * size], y[2 * size :])
            if z_new is not None:
                y = np.concatenate([y[: 2 * size], np.asarray(z_new, dtype=float)])
    return y
