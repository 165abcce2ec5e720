"""The compiled laws of Liljebäck et al. (T-RO 2010) at one instant (numba, via
:func:`snake_pin.compile.compiled`): the obstacle-aided controller's references of the
active mode, (73)-(74) or (79), and the saturated PD (80)-(81)
(:class:`snake_control.obstacle_aided.ObstacleAidedController`), and the open-loop
serpenoid (99) through the same PD (:class:`snake_control.joint_pd.SerpenoidPD`). The
controllers validate their parameters into the typed records here; each record's law is
registered for :func:`snake_pin.closed_loop.controller_law`. Equation numbers are those of
``OBSTACLES.md``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload

from snake_pin.closed_loop import controller_law
from snake_pin.compile import compiled

from .delay_line import read_history

__all__ = [
    "ObstacleAidedLaw",
    "SerpenoidLaw",
    "head_offset",
    "jammed_count",
    "obstacle_aided_law",
    "serpenoid_law",
    "supervisor_sets",
]


class ObstacleAidedLaw(NamedTuple):
    """The parameters of the compiled law (built by ``ObstacleAidedController``), and the
    layout of its state z (82).

    Attributes:
        n_links: Number of links N.
        theta_ref: Index of theta_n,ref in z.
        f_jam: Index of f_jam's first entry (N entries) in z.
        mode: Index of the mode in z.
        history: Index of the delay line's first entry in z.
        n_samples: Slots K of the delay line's ring.
        dt: Grid interval h of the delay line [s].
        delay: Delay Delta t = 2l / v_ref per joint [s].
        k_theta: Jam-resolution gain [rad/N].
        k_p: PD gain k_P [N m/rad].
        k_d: PD gain k_D [N m s/rad].
        phi_max: Saturation of the references [rad] (inf: none).
        jam: Index of jam in z.
        timer: Index of the timer in z (the only flowing entry, zdot = 1 (91)).
        half_length: Half link length l [m].
    """

    n_links: int
    theta_ref: int
    f_jam: int
    mode: int
    history: int
    n_samples: int
    dt: float
    delay: float
    k_theta: float
    k_p: float
    k_d: float
    phi_max: float
    jam: int
    timer: int
    half_length: float


@compiled
def obstacle_aided_law(t, x, xdot, z, law, ref, tau):
    """References ref (N-1,) [rad] (unsaturated) and torques tau (N-1,) [N m] at time t [s].

    x, xdot: the paper's state and rate (N+2,); z: the controller state (its layout by the
    indices of the :class:`ObstacleAidedLaw` ``law``). Mode 0: phi_i,ref =
    phi_{n-1}(t - (n-i-1) Delta t) from the delay line (its pre-fill, or the current shape
    while it is unprimed), and phi_{n-1},ref = theta_{n-1} - theta_n,ref. Mode 1: (79) with
    f_jam from z. Then tau = k_P (clip(ref, +-phi_max) - phi) - k_D phidot.
    """
    n = law.n_links
    nj = n - 1
    theta = np.empty(n)  # theta_i = theta_N + sum_{j >= i} q_j
    theta[n - 1] = x[nj]
    for i in range(nj - 1, -1, -1):
        theta[i] = theta[i + 1] + x[i]
    if z[law.mode] > 0.5:
        k_theta = law.k_theta
        f0 = law.f_jam
        for i in range(nj):
            ref[i] = x[i]
        for i in range(nj - 1):
            ref[i] += k_theta * (-z[f0 + i] * np.cos(theta[i])
                                 + z[f0 + i + 1] * np.cos(theta[i + 1]))  # fmt: skip
    else:
        h0 = law.history
        n_samples = law.n_samples
        part = z[h0 : h0 + 1 + nj + 2 * n_samples]
        prefill = np.empty(nj)
        for k in range(nj):  # node k at -k Delta t: phi_{n-1-k}(0) (1-based)
            prefill[k] = part[1 + k] if part[0] >= 0 else x[nj - 1 - k]
        s = np.empty(nj - 1)
        for i in range(nj - 1):
            s[i] = t - (nj - 1 - i) * law.delay
        read_history(part, s, prefill, n_samples, law.dt, law.delay, ref[: nj - 1])
        ref[nj - 1] = theta[nj - 1] - z[law.theta_ref]
    phi_max = law.phi_max
    for i in range(nj):
        r = min(max(ref[i], -phi_max), phi_max)
        tau[i] = law.k_p * (r - x[i]) - law.k_d * xdot[i]
    return tau


@compiled
def jammed_count(phi, ref, phi_max, delta_phi_max):
    """How many joints are off their SATURATED reference (80) by more than Delta phi_max
    (84): |phi_i - clip(ref_i, +-phi_max)| > Delta phi_max [rad]; jammed iff >= 2."""
    count = 0
    for i in range(phi.shape[0]):
        if abs(phi[i] - min(max(ref[i], -phi_max), phi_max)) > delta_phi_max:
            count += 1
    return count


@compiled
def head_offset(theta, half_length):
    """Delta y = y_n - p_y (71) [m] = sum_{j=1}^{n-1} (l / n) j (sin theta_j + sin
    theta_{j+1}) of the link angles theta (n,) [rad] (tail first), links of half-length l."""
    n = theta.shape[0]
    dy = 0.0
    for j in range(1, n):  # j 1-based
        dy += j * (np.sin(theta[j - 1]) + np.sin(theta[j]))
    return dy * half_length / n


@compiled
def supervisor_sets(t, x, z, law, theta_left, delta_y_max, delta_phi_max, t_jam_max,
                    t_resolution_max):  # fmt: skip
    """Membership of (x, eta) in D_dir (83), D_jam (85) and D_res (86), and Delta y (71)
    [m]: (in_dir, in_jam, in_res, delta_y). Jam detection (84) compares phi with the
    SATURATED leader-follower reference (ambiguity 13)."""
    n = law.n_links
    nj = n - 1
    theta = np.empty(n)
    theta[n - 1] = x[nj]
    for i in range(nj - 1, -1, -1):
        theta[i] = theta[i + 1] + x[i]
    dy = head_offset(theta, law.half_length)
    mode = z[law.mode] > 0.5
    jam = z[law.jam] > 0.5
    timer = z[law.timer]
    left = z[law.theta_ref] == theta_left
    in_dir = (not mode) and ((left and dy > delta_y_max) or ((not left) and dy < -delta_y_max))
    if mode:
        return in_dir, False, timer > t_resolution_max, dy
    ref, tau = np.empty(nj), np.empty(nj)
    obstacle_aided_law(t, x, x, z, law, ref, tau)
    count = jammed_count(x[:nj], ref, law.phi_max, delta_phi_max)
    return in_dir, (count >= 2) != jam, jam and timer > t_jam_max, dy


@overload(controller_law)
def _obstacle_aided_closed_loop(law, t, x, xdot, z, terms):
    """:func:`obstacle_aided_law` as the compiled law of an :class:`ObstacleAidedLaw` record
    (the model's terms are not read): (tau, z_dot), z_dot = 1 at the timer, 0 elsewhere."""
    if isinstance(law, types.BaseNamedTuple) and law.instance_class is ObstacleAidedLaw:

        def closed_loop_law(law, t, x, xdot, z, terms):
            n_joints = law.n_links - 1
            ref = np.empty(n_joints)
            tau = np.empty(n_joints)
            obstacle_aided_law(t, x, xdot, z, law, ref, tau)
            z_dot = np.zeros(z.shape[0])
            z_dot[law.timer] = 1.0
            return tau, z_dot

        return closed_loop_law
    return None


class SerpenoidLaw(NamedTuple):
    """The parameters of :func:`serpenoid_law` (built by ``SerpenoidPD``): amplitude alpha
    [rad], angular frequency omega [rad/s], phase shift delta [rad] and phase [rad] of (99),
    PD gains k_p [N m/rad] and k_d [N m s/rad], saturation phi_max [rad] (inf: none)."""

    alpha: float
    omega: float
    delta: float
    phase: float
    k_p: float
    k_d: float
    phi_max: float


@compiled
def serpenoid_law(t, x, xdot, law):
    """tau (N-1,) [N m] of (99) through (80)-(81) at time t [s]: phi_i,ref = alpha sin(omega
    t + (i - 1) delta + phase) (joint 1 at the tail), clipped at +-phi_max, then
    tau_i = k_P (phi_bar_i,ref - phi_i) - k_D phidot_i."""
    n_joints = x.shape[0] - 3
    tau = np.empty(n_joints)
    wt = law.omega * t
    for i in range(n_joints):
        ref = law.alpha * np.sin(wt + i * law.delta + law.phase)
        ref = min(max(ref, -law.phi_max), law.phi_max)
        tau[i] = law.k_p * (ref - x[i]) - law.k_d * xdot[i]
    return tau


@overload(controller_law)
def _serpenoid_closed_loop(law, t, x, xdot, z, terms):
    """:func:`serpenoid_law` as the compiled law of a :class:`SerpenoidLaw` record (no
    controller state, no model)."""
    if isinstance(law, types.BaseNamedTuple) and law.instance_class is SerpenoidLaw:

        def closed_loop_law(law, t, x, xdot, z, terms):
            return serpenoid_law(t, x, xdot, law), np.zeros(0)

        return closed_loop_law
    return None
