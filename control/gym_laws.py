"""The compiled laws of the Gymnasium environment's two controllers, on typed records.

:class:`HeldTorqueLaw` is the torque mode's zero-order hold, :class:`GaitLaw` the gait
mode's tracked lateral undulation (``snake_control.gym_policies``). Each record type has
its law registered for :func:`snake_pin.closed_loop.controller_law`, so ``simulate`` and
``snake_pin.simulation.advance`` evaluate the closed loop in two compiled calls; the
controllers' ``control`` methods call the same compiled functions (on the model's
dynamics terms), so both paths give the same torques to the bit.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload

from snake_pin.closed_loop import controller_law
from snake_pin.compile import compiled

from .kernels import clip_torques, linearised_torques, tracking_input

__all__ = ["GaitLaw", "HeldTorqueLaw", "gait_law", "held_torque_law"]


class HeldTorqueLaw(NamedTuple):
    """The held joint torques tau (N - 1,) [N m] (the array itself, not a copy)."""

    tau: np.ndarray


class GaitLaw(NamedTuple):
    """The parameters of :func:`gait_law`.

    Attributes:
        amplitude: alpha [rad].
        omega: Angular frequency [rad/s].
        offset: Joint offset [rad].
        phase: phase0 + (i - 1) delta per joint (N - 1,) [rad] at t = 0.
        k_p: Tracking gain [1/s^2]; k_d: tracking gain [1/s] of (24).
        torque_limit: Actuator limit [N m] (the torques are clipped to +- it).
    """

    amplitude: float
    omega: float
    offset: float
    phase: np.ndarray
    k_p: float
    k_d: float
    torque_limit: float


@compiled
def held_torque_law(law):
    """(tau, z_dot): a copy of the held torques [N m] and no controller state."""
    return law.tau.copy(), np.zeros(0)


@compiled
def gait_law(t, x, xdot, law, alpha, zeta):
    """(tau (N-1,) [N m], z_dot = (sum_i tau_i qdot_i,) [W]) of the gait mode at time t [s].

    q_ref_i = A sin(phase_i + omega t) + offset; vartheta of (24),
    vartheta = q_ref'' + k_d (q_ref' - qdot) + k_p (q_ref - q) [rad/s^2]; tau = alpha
    vartheta + zeta (14) from the model's partial linearisation (alpha (N-1, N-1), zeta
    (N-1,)) at (x, xdot), each entry clipped to +- torque_limit (NaN stays NaN). z_dot is
    the rate of the joints' work, the controller's one state.
    """
    n_joints = law.phase.shape[0]
    a = law.amplitude
    w = law.omega
    q_ref = np.empty(n_joints)
    qdot_ref = np.empty(n_joints)
    qddot_ref = np.empty(n_joints)
    for i in range(n_joints):
        arg = law.phase[i] + w * t
        s = np.sin(arg)
        q_ref[i] = a * s + law.offset
        qdot_ref[i] = a * w * np.cos(arg)
        qddot_ref[i] = -a * w * w * s
    vartheta = tracking_input(q_ref, qdot_ref, qddot_ref, x, xdot, law.k_p, law.k_d)
    tau = linearised_torques(alpha, zeta, vartheta)
    clip_torques(tau, law.torque_limit)
    power = 0.0
    for i in range(n_joints):
        power += tau[i] * xdot[i]
    z_dot = np.empty(1)
    z_dot[0] = power
    return tau, z_dot


@overload(controller_law)
def _gym_closed_loop(law, t, x, xdot, z, terms):
    """:func:`held_torque_law` and :func:`gait_law` as the compiled laws of their records."""
    if not isinstance(law, types.BaseNamedTuple):
        return None
    if law.instance_class is HeldTorqueLaw:

        def held(law, t, x, xdot, z, terms):
            return held_torque_law(law)

        return held
    if law.instance_class is GaitLaw:

        def gait(law, t, x, xdot, z, terms):
            return gait_law(t, x, xdot, law, terms.alpha, terms.zeta)

        return gait
    return None
