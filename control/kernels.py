"""Compiled laws of the path-following controller (numba ``njit(cache=True)``).

Each law exists once, here, on plain floats and arrays:

* :func:`lateral_undulation`: the gait (23), S_i, S_i', S_i'';
* :func:`los_terms`: LOS guidance (26) in a path's tangential frame;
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
from numba import njit

__all__ = ["compensator", "lateral_undulation", "los_terms", "path_following_law", "wrap_angle"]


@njit(cache=True)
def wrap_angle(a):
    """An angle wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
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


@njit(cache=True)
def los_terms(gamma, e, e_dot, look_ahead):
    """LOS guidance (26) in the frame of a path with tangent angle gamma [rad].

    theta_ref = gamma - atan(e / Delta) for the signed cross-track error e [m] (positive
    to the path's left), with u = e / Delta:
    theta_ref' = -u' / (1 + u^2) and theta_ref'' = -u'' / (1 + u^2) + 2 u u'^2 / (1 + u^2)^2.
    For a straight path u'' = n . p_ddot / Delta; so theta_ref'' = dd0 + k e_ddot.

    Returns:
        theta_ref [rad], theta_ref' [rad/s], dd0 [rad/s^2] (theta_ref'' at e_ddot = 0) and
        k = d theta_ref'' / d e_ddot [rad/m].
    """
    u = e / look_ahead
    du = e_dot / look_ahead
    w = 1.0 + u * u
    return gamma - math.atan(u), -du / w, 2.0 * u * du * du / (w * w), -1.0 / (look_ahead * w)


@njit(cache=True)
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


@njit(cache=True)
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
    tau = alpha @ vartheta + zeta
    return tau, vartheta, ddphi, sigma0 + r1 * ddphi, r0 + r1 * ddphi
