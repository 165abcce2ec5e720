"""Compiled laws of the path-following controller (numba ``njit(cache=True)``).

Each law exists once, here, on plain floats and arrays:

* :func:`lateral_undulation`: the gait (23), S_i, S_i', S_i'' (joint amplitudes
  :func:`joint_amplitude`: the paper's constant one, or a profile linear along the body);
* :func:`law_stages`: the whole controller at one instant (gait, guidance on the path of
  :mod:`snake_control.path_kernels`, heading law, compensator, tracking, torques), and its
  two views: :func:`control_law` (torques, z_dot, diagnostics) and :func:`law_signals`
  (what a run records);
* :func:`compensator`: the head-angle compensator (29) (the NOTES reading);
* :func:`path_following_law`: gait + joint tracking (24) + heading law (32) +
  compensator (29) + the torques (14), solved exactly when the controller's model has
  added mass (then p_ddot, and so theta_ref'', depend on vartheta).

:func:`control_law` reads its parameters from one typed record, :class:`PathFollowingLaw`,
and the model's partial linearisation from snake_pin's public
:class:`snake_pin.linearization.DynamicsTerms` record, by name. It is also registered as
the compiled law of that record for :func:`snake_pin.closed_loop.controller_law`, so that
:func:`snake_pin.simulate` runs the whole closed loop in one compiled call after
Pinocchio's (see :mod:`snake_pin.closed_loop`).

The Python classes in :mod:`snake_control` (``LateralUndulation``, ``LOSGuidance``,
``HeadingController``, ``PathFollowingController``) validate parameters and call these.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload

from snake_pin.angles import wrap_angle
from snake_pin.closed_loop import controller_law
from snake_pin.compile import compiled

from .path_kernels import los_reference

__all__ = [
    "LawDiagnostics",
    "PathFollowingLaw",
    "clip_torques",
    "compensator",
    "control_law",
    "joint_amplitude",
    "lateral_undulation",
    "law_signals",
    "law_stages",
    "linearised_torques",
    "path_following_law",
    "tracking_input",
]


@compiled
def joint_amplitude(i, n_joints, amplitude, slope):
    """The amplitude of joint i = 0..n_joints-1 (tail first) [rad]: the profile linear in
    the joint index, alpha_i = alpha (1 + s (2 i / (n_joints - 1) - 1)); alpha for a single
    joint. s = 0 is the paper's constant amplitude (exactly: alpha * 1.0)."""
    if n_joints < 2:
        return amplitude
    return amplitude * (1.0 + slope * (2.0 * i / (n_joints - 1) - 1.0))


@compiled
def lateral_undulation(t, n_joints, amplitude, omega, delta, slope):
    """S_i = a_i sin(omega t + i delta) (23) and its first two time derivatives, i = 0..n-1,
    with a_i = :func:`joint_amplitude` (i, n, amplitude, slope).

    Returns:
        S [rad], S' [rad/s], S'' [rad/s^2], each (n_joints,).
    """
    S = np.empty(n_joints)
    dS = np.empty(n_joints)
    ddS = np.empty(n_joints)
    for i in range(n_joints):
        a = joint_amplitude(i, n_joints, amplitude, slope)
        phase = omega * t + i * delta
        s, c = math.sin(phase), math.cos(phase)
        S[i] = a * s
        dS[i] = a * omega * c
        ddS[i] = -a * omega * omega * s
    return S, dS, ddS


@compiled
def compensator(beta, f_theta, e, phi, dphi, sigma, k_p, k_d):
    """phi_o'' of (29) [rad/s^2], with e_i = S_i'' + k_d (S_i' - q_i') + k_p (S_i - q_i):

    phi_o'' = (-f_thetaN - sum_i beta_i (e_i + 2 k_p phi_o + 2 k_d phi_o') + sigma)
              / sum_i beta_i.

    Returns nan when sum(beta) = 0 (the compensator is undefined there).
    """
    sum_beta = 0.0
    beta_e = 0.0
    for i in range(beta.shape[0]):
        sum_beta += beta[i]
        beta_e += beta[i] * e[i]
    if abs(sum_beta) < 1e-12:
        return math.nan
    offset = k_p * phi + k_d * dphi
    return (-f_theta - beta_e - 2.0 * offset * sum_beta + sigma) / sum_beta


class PathFollowingLaw(NamedTuple):
    """The parameters of :func:`control_law` (built by ``PathFollowingController``).

    Attributes:
        k_p, k_d: Joint tracking gains (24) [1/s^2, 1/s].
        k_theta_p, k_theta_d: Head-angle gains (32) [1/s^2, 1/s].
        wrap: Wrap the head-angle error into [-pi, pi).
        amplitude, omega, delta: The gait (23) [rad, rad/s, rad].
        amplitude_slope: Its amplitude profile s [-] (:func:`joint_amplitude`; 0: constant).
        look_ahead: Delta [m]; sigma: the integral LOS gain [m/s] (0: plain LOS).
        y_int_index: Where y_int is in z, or -1 (plain LOS).
        segment_index: Where the active way-point segment is in z, or -1.
        path_params, path_points: The path (see :mod:`snake_control.path_kernels`).
        torque_limit: The actuator limit [N m] the torques are clipped to (inf: none;
            :attr:`snake_control.joint_tracking.JointTracking.torque_limit`).
    """

    k_p: float
    k_d: float
    k_theta_p: float
    k_theta_d: float
    wrap: bool
    amplitude: float
    omega: float
    delta: float
    amplitude_slope: float
    look_ahead: float
    sigma: float
    y_int_index: int
    segment_index: int
    path_params: np.ndarray
    path_points: np.ndarray
    torque_limit: float


class LawDiagnostics(NamedTuple):
    """What :func:`control_law` found on the way to its torques (all floats).

    Attributes:
        theta_ref, theta_ref_dot, theta_ref_ddot: The guidance's reference and its two
            derivatives [rad, rad/s, rad/s^2].
        sigma: The head-angle input (32) [rad/s^2].
        phi_o_ddot: The compensator (29) [rad/s^2] (nan where it is undefined).
        cross_track: The cross-track error e [m].
        y_int_dot: y_int' of integral LOS [-].
    """

    theta_ref: float
    theta_ref_dot: float
    theta_ref_ddot: float
    sigma: float
    phi_o_ddot: float
    cross_track: float
    y_int_dot: float


@compiled
def control_law(t, x, xdot, z, law, terms):
    """The composed path-following controller at one instant: :func:`law_stages`' torques,
    z_dot and diagnostics (what the closed loop and ``control`` need)."""
    tau, z_dot, diagnostics, _, _, _ = law_stages(t, x, xdot, z, law, terms)
    return tau, z_dot, diagnostics


@compiled
def law_signals(t, x, xdot, z, law, terms):
    """:func:`law_stages` for the record of a run: (tau, diagnostics, vartheta, S, S'), the
    torques [N m] (clipped to the law's torque limit), the diagnostics, the commanded joint
    accelerations vartheta (N-1,) [rad/s^2] (the model's qddot under the unclipped torques
    alpha vartheta + zeta, (14)) and the gait (23) S, S' (N-1,) [rad, rad/s] the joints
    tracked."""
    tau, _, diagnostics, vartheta, S, dS = law_stages(t, x, xdot, z, law, terms)
    return tau, diagnostics, vartheta, S, dS


@compiled
def law_stages(t, x, xdot, z, law, terms):
    """The composed path-following controller at one instant (Sections IV-V of the paper).

    Gait (23) -> guidance on the path (26) (LOS, or integral LOS when sigma > 0) ->
    heading law (32) -> compensator (29) -> joint tracking (24) -> torques (14), clipped to
    +- the law's torque limit, with the model's partial linearisation (alpha, zeta,
    coupling, f). When the model has added
    mass, p_ddot (so theta_ref'') depends on vartheta: the one scalar unknown phi_o'' is
    solved exactly.

    Args:
        t: Time [s].
        x, xdot: The measured state and its rate (N+2,).
        z: The controller state [phi_o, phi_o', (y_int), (segment)].
        law: The :class:`PathFollowingLaw` record (gains, gait, guidance, path).
        terms: The model's :class:`snake_pin.linearization.DynamicsTerms` at (x, xdot):
            its partial linearisation (14)-(18) alpha, zeta, coupling, f.

    Returns:
        tau (N-1,) [N m] (clipped), z_dot (like z), the diagnostics: a tuple of floats in
        the order of :class:`LawDiagnostics`' fields (``LawDiagnostics(*diagnostics)``
        names them), vartheta (N-1,) [rad/s^2] (the model's qddot under the unclipped
        torques) and the gait S, S' (N-1,) [rad, rad/s]. phi_o'' is nan where the
        compensator is undefined (sum(beta) = 0).
    """
    n_joints = x.shape[0] - 3
    n = n_joints + 1
    S, dS, ddS = lateral_undulation(
        t, n_joints, law.amplitude, law.omega, law.delta, law.amplitude_slope
    )
    y_int = z[law.y_int_index] if law.y_int_index >= 0 else 0.0
    segment = z[law.segment_index] if law.segment_index >= 0 else 0.0
    p = x[n : n + 2]
    p_dot = xdot[n : n + 2]
    theta_ref, dtheta_ref, dd0, gx, gy, y_dot, cross = los_reference(
        law.path_params, law.path_points, p, p_dot, y_int, segment, law.look_ahead, law.sigma
    )
    guidance = (theta_ref, dtheta_ref, dd0, gx, gy)
    gains = (law.k_p, law.k_d, law.k_theta_p, law.k_theta_d)
    tau, vartheta, ddphi, sigma, ddref = path_following_law(
        x, xdot, z[0], z[1], S, dS, ddS, guidance, terms.alpha, terms.zeta, terms.coupling,
        terms.f, gains, law.wrap,
    )  # fmt: skip
    clip_torques(tau, law.torque_limit)
    z_dot = np.zeros(z.shape[0])
    z_dot[0] = z[1]
    z_dot[1] = ddphi
    if law.y_int_index >= 0:
        z_dot[law.y_int_index] = y_dot
    # a plain tuple, not a LawDiagnostics: boxing a NamedTuple on the return to Python runs
    # its Python __new__ inside the compiled call, where a Ctrl-C crashed the interpreter
    # (a segfault instead of KeyboardInterrupt); a tuple of floats boxes in C
    diagnostics = (theta_ref, dtheta_ref, ddref, sigma, ddphi, cross, y_dot)
    return tau, z_dot, diagnostics, vartheta, S, dS


@overload(controller_law)
def _path_following_closed_loop(law, t, x, xdot, z, terms):
    """:func:`control_law` as the compiled law of a :class:`PathFollowingLaw` record."""
    if isinstance(law, types.BaseNamedTuple) and law.instance_class is PathFollowingLaw:

        def closed_loop_law(law, t, x, xdot, z, terms):
            tau, z_dot, _ = control_law(t, x, xdot, z, law, terms)
            return tau, z_dot

        return closed_loop_law
    return None


@compiled
def path_following_law(x, xdot, phi, dphi, S, dS, ddS, guidance, alpha, zeta, coupling, f,
                       gains, wrap):  # fmt: skip
    """The composed controller at one instant (Sections IV-V of the paper).

    Args:
        x, xdot: The measured state and its rate (N+2,).
        phi, dphi: The compensator state phi_o [rad], phi_o' [rad/s].
        S, dS, ddS: The gait (N-1,) [rad, rad/s, rad/s^2].
        guidance: (theta_ref, theta_ref', dd0, g_x, g_y): theta_ref'' = dd0 + g . p_ddot
            [rad, rad/s, rad/s^2, rad/m, rad/m].
        alpha, zeta, coupling, f: The model's partial linearisation (14)-(18).
        gains: (k_p, k_d, k_theta_p, k_theta_d).
        wrap: Wrap the head-angle error into [-pi, pi).

    Returns:
        tau (N-1,) [N m], vartheta (N-1,) [rad/s^2], phi_o'' [rad/s^2], sigma [rad/s^2] and
        theta_ref'' [rad/s^2]. vartheta is nan where sum(beta) - (the added-mass loop
        term) vanishes.
    """
    nj = S.shape[0]
    k_p, k_d, k_tp, k_td = gains[0], gains[1], gains[2], gains[3]
    e = tracking_input(S, dS, ddS, x, xdot, k_p, k_d)
    offset = k_p * phi + k_d * dphi
    theta_ref, dtheta_ref, dd0 = guidance[0], guidance[1], guidance[2]
    gx, gy = guidance[3], guidance[4]
    # p_ddot = f_p + C_p vartheta with vartheta = e + offset + phi_o'' (one scalar unknown):
    # theta_ref'' = dd0 + g . p_ddot = r0 + r1 phi_o''
    r0 = dd0 + gx * f[1] + gy * f[2]
    r1 = 0.0
    for i in range(nj):
        cp = gx * coupling[1, i] + gy * coupling[2, i]
        r0 += cp * (e[i] + offset)
        r1 += cp
    err = theta_ref - x[nj]
    if wrap:
        err = wrap_angle(err)
    sigma0 = r0 + k_td * (dtheta_ref - xdot[nj]) + k_tp * err
    # (29) with sigma = sigma0 + r1 phi_o'':  phi_o'' (sum beta - r1) = numerator(sigma0)
    beta = coupling[0]
    sum_beta = 0.0
    for i in range(nj):
        sum_beta += beta[i]
    ddphi = compensator(beta, f[0], e, phi, dphi, sigma0, k_p, k_d)
    if r1 != 0.0:
        ddphi = ddphi * sum_beta / (sum_beta - r1)
    shift = ddphi + offset
    vartheta = e + shift
    tau = linearised_torques(alpha, zeta, vartheta)
    return tau, vartheta, ddphi, sigma0 + r1 * ddphi, r0 + r1 * ddphi


@compiled
def clip_torques(tau, limit):
    """Clip each torque of ``tau`` (N-1,) [N m] to +- ``limit`` [N m] in place (inf: no
    limit, the torques unchanged to the bit; nan stays nan)."""
    for i in range(tau.shape[0]):
        if tau[i] > limit:
            tau[i] = limit
        elif tau[i] < -limit:
            tau[i] = -limit


@compiled
def tracking_input(q_ref, qdot_ref, qddot_ref, x, xdot, k_p, k_d):
    """vartheta (N-1,) [rad/s^2] of the joint tracking law (24) for the references q_ref,
    q_ref', q_ref'' (N-1,) [rad, rad/s, rad/s^2] at the joints x[:N-1], xdot[:N-1]:
    q_ref'' + k_d (q_ref' - qdot) + k_p (q_ref - q), gains k_p [1/s^2], k_d [1/s]."""
    n_joints = q_ref.shape[0]
    out = np.empty(n_joints)
    for i in range(n_joints):
        out[i] = qddot_ref[i] + k_d * (qdot_ref[i] - xdot[i]) + k_p * (q_ref[i] - x[i])
    return out


@compiled
def linearised_torques(alpha, zeta, vartheta):
    """The torques psi = alpha vartheta + zeta (14) [N m] that give the joints the
    accelerations vartheta [rad/s^2], from the partial linearisation alpha (N-1, N-1),
    zeta (N-1,) of the model at the state."""
    tau = zeta.copy()
    for i in range(zeta.shape[0]):
        acc = 0.0
        for j in range(zeta.shape[0]):
            acc += alpha[i, j] * vartheta[j]
        tau[i] += acc
    return tau
