"""Compiled laws of the path-following controller (numba ``njit(cache=True)``).

Each law exists once, here, on plain floats and arrays:

* :func:`lateral_undulation`: the gait (23), S_i, S_i', S_i'';
* :func:`control_law`: the whole controller at one instant (gait, guidance on the path of
  :mod:`snake_control.path_kernels`, heading law, compensator, tracking, torques);
* :func:`compensator`: the head-angle compensator (29) (the NOTES reading);
* :func:`path_following_law`: gait + joint tracking (24) + heading law (32) +
  compensator (29) + the torques (14), solved exactly when the controller's model has
  added mass (then p_ddot, and so theta_ref'', depend on vartheta).

The Python classes in :mod:`snake_control` (``LateralUndulation``, ``LOSGuidance``,
``HeadingController``, ``PathFollowingController``) validate parameters and call these.
"""

from __future__ import annotations

import math

import numpy as np

from snake_pin.compile import compiled
from snake_pin.kernels import unpack_terms

from .path_kernels import los_reference

__all__ = [
    "N_DIAG",
    "N_PARAMS",
    "compensator",
    "control_law",
    "lateral_undulation",
    "path_following_law",
    "wrap_angle",
]


@compiled
def wrap_angle(a):
    """An angle wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@compiled
def lateral_undulation(t, n_joints, amplitude, omega, delta):
    """S_i = a sin(omega t + i delta) (23) and its first two time derivatives, i = 0..n-1.

    Returns:
        S [rad], S' [rad/s], S'' [rad/s^2], each (n_joints,).
    """
    S = np.empty(n_joints)
    dS = np.empty(n_joints)
    ddS = np.empty(n_joints)
    for i in range(n_joints):
        phase = omega * t + i * delta
        s, c = math.sin(phase), math.cos(phase)
        S[i] = amplitude * s
        dS[i] = amplitude * omega * c
        ddS[i] = -amplitude * omega * omega * s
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


# Layout of the parameter vector of :func:`control_law` (built by PathFollowingController).
P_KP, P_KD, P_KTP, P_KTD, P_WRAP = 0, 1, 2, 3, 4
P_AMPLITUDE, P_OMEGA, P_DELTA = 5, 6, 7
P_LOOK_AHEAD, P_SIGMA, P_I_YINT, P_I_SEGMENT = 8, 9, 10, 11
N_PARAMS = 12
# Layout of its diagnostics buffer.
D_THETA_REF, D_THETA_REF_DOT, D_THETA_REF_DDOT, D_SIGMA, D_PHI_DDOT = 0, 1, 2, 3, 4
D_CROSS_TRACK, D_YINT_DOT = 5, 6
N_DIAG = 7


@compiled
def control_law(t, x, xdot, z, params, path_params, path_points, terms, diag):
    """The composed path-following controller at one instant (Sections IV-V of the paper).

    Gait (23) -> guidance on the path (26) (LOS, or integral LOS when sigma > 0) ->
    heading law (32) -> compensator (29) -> joint tracking (24) -> torques (14), with the
    model's partial linearisation (alpha, zeta, coupling, f). When the model has added
    mass, p_ddot (so theta_ref'') depends on vartheta: the one scalar unknown phi_o'' is
    solved exactly.

    Args:
        t: Time [s].
        x, xdot: The measured state and its rate (N+2,).
        z: The controller state [phi_o, phi_o', (y_int), (segment)].
        params: Gains, gait and guidance (the P_* layout).
        path_params, path_points: The path (see :mod:`snake_control.path_kernels`).
        terms: The model's dynamics terms, flat (``DynamicsTerms.flat``): its partial
            linearisation (14)-(18) alpha, zeta, coupling, f.
        diag: Output buffer (N_DIAG,): theta_ref, its two derivatives, sigma, phi_o'', the
            cross-track error and y_int'.

    Returns:
        tau (N-1,) [N m] and z_dot (like z). phi_o'' is nan where the compensator is
        undefined (sum(beta) = 0).
    """
    nj = x.shape[0] - 3
    n = nj + 1
    Mx, hx, alpha, zeta, coupling, f = unpack_terms(terms, n)
    S, dS, ddS = lateral_undulation(t, nj, params[P_AMPLITUDE], params[P_OMEGA], params[P_DELTA])
    i_yint = int(params[P_I_YINT])
    i_seg = int(params[P_I_SEGMENT])
    y_int = z[i_yint] if i_yint >= 0 else 0.0
    segment = z[i_seg] if i_seg >= 0 else 0.0
    p = x[n : n + 2]
    p_dot = xdot[n : n + 2]
    theta_ref, dtheta_ref, dd0, gx, gy, y_dot, cross = los_reference(
        path_params, path_points, p, p_dot, y_int, segment, params[P_LOOK_AHEAD], params[P_SIGMA]
    )
    guidance = (theta_ref, dtheta_ref, dd0, gx, gy)
    tau, vartheta, ddphi, sigma, ddref = path_following_law(
        x, xdot, z[0], z[1], S, dS, ddS, guidance, alpha, zeta, coupling, f,
        params[P_KP:P_KTD + 1], params[P_WRAP] != 0.0,
    )  # fmt: skip
    z_dot = np.zeros(z.shape[0])
    z_dot[0] = z[1]
    z_dot[1] = ddphi
    if i_yint >= 0:
        z_dot[i_yint] = y_dot
    diag[D_THETA_REF] = theta_ref
    diag[D_THETA_REF_DOT] = dtheta_ref
    diag[D_THETA_REF_DDOT] = ddref
    diag[D_SIGMA] = sigma
    diag[D_PHI_DDOT] = ddphi
    diag[D_CROSS_TRACK] = cross
    diag[D_YINT_DOT] = y_dot
    return tau, z_dot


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
    e = np.empty(nj)
    for i in range(nj):
        e[i] = ddS[i] + k_d * (dS[i] - xdot[i]) + k_p * (S[i] - x[i])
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
    tau = zeta.copy()  # (14): psi = alpha vartheta + zeta
    for i in range(nj):
        acc = 0.0
        for j in range(nj):
            acc += alpha[i, j] * vartheta[j]
        tau[i] += acc
    return tau, vartheta, ddphi, sigma0 + r1 * ddphi, r0 + r1 * ddphi
