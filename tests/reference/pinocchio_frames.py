"""The per-frame Pinocchio path: a second form of the viscous ground and of the forward
dynamics, kept only as a test oracle for the compiled kernels of :mod:`snake_pin.kernels`.

It uses Pinocchio's own frame Jacobians (``getFrameJacobian`` in LOCAL, through
:meth:`snake_pin.Snake.cm_jacobians`) and ``aba``, so it shares no arithmetic with the
kernels' planar CM Jacobians and their reduction to the paper's coordinates.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["aba_per_frame", "viscous_force_per_frame"]


def viscous_force_per_frame(snake, q, v, J=None) -> np.ndarray:
    """Viscous friction (10)-(11) on Pinocchio's velocity coordinates (nv,) [N, N m].

    -J^T diag(c_t, c_n) J v with J the stacked (2N, nv) LOCAL CM-frame Jacobians, rows
    (v_t, v_n) per link in the link's CM frame (x along the link).
    """
    if J is None:
        J = snake.cm_jacobians(q)
    diag = np.column_stack([snake.c_t, snake.c_n]).reshape(-1)
    return -J.T @ (diag * (J @ v))


def aba_per_frame(snake, q, v, tau) -> np.ndarray:
    """Pinocchio's dv/dt (nv,) under joint torques tau [N m] and the per-frame friction."""
    tau_v = snake.joint_torques_pin(tau) + viscous_force_per_frame(snake, q, v)
    return np.array(pin.aba(snake.model, pin.Data(snake.model), q, v, tau_v))
