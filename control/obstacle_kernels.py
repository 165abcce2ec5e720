"""The compiled law of the obstacle-aided controller at one instant (numba, via
:func:`snake_pin.compile.compiled`): the references of the active mode, (73)-(74) or (79),
and the saturated PD (80)-(81). :class:`snake_control.obstacle_aided.ObstacleAidedController`
validates its parameters and calls it; equation numbers are those of ``OBSTACLES.md``.
"""

from __future__ import annotations

import numpy as np

from snake_pin.compile import compiled

from .delay_line import read_history

__all__ = [
    "N_PARAMS",
    "head_offset",
    "jammed_count",
    "obstacle_aided_law",
    "pack_params",
    "supervisor_sets",
]

# indices into the parameter vector of obstacle_aided_law
P_N_LINKS, P_THETA_REF, P_F_JAM, P_MODE, P_HISTORY = 0, 1, 2, 3, 4
P_N_SAMPLES, P_DT, P_DELAY, P_K_THETA, P_K_P, P_K_D, P_PHI_MAX = 5, 6, 7, 8, 9, 10, 11
P_JAM, P_TIMER, P_HALF_LENGTH = 12, 13, 14
N_PARAMS = 15


def pack_params(n_links, theta_ref, f_jam, mode, history, n_samples, dt, delay, k_theta,
                k_p, k_d, phi_max, jam, timer, half_length) -> np.ndarray:  # fmt: skip
    """The parameter vector of the kernels (indices into z as floats, phi_max None ->
    inf), in the order of the P_* indices."""
    p = np.empty(N_PARAMS)
    p[:] = (n_links, theta_ref, f_jam, mode, history, n_samples, dt, delay, k_theta, k_p, k_d,
            np.inf if phi_max is None else phi_max, jam, timer, half_length)  # fmt: skip
    return p


@compiled
def obstacle_aided_law(t, x, xdot, z, params, ref, tau):
    """References ref (N-1,) [rad] (unsaturated) and torques tau (N-1,) [N m] at time t [s].

    x, xdot: the paper's state and rate (N+2,); z: the controller state (its layout by the
    indices in ``params``). Mode 0: phi_i,ref = phi_{n-1}(t - (n-i-1) Delta t) from the
    delay line (its pre-fill, or the current shape while it is unprimed), and
    phi_{n-1},ref = theta_{n-1} - theta_n,ref. Mode 1: (79) with f_jam from z. Then
    tau = k_P (clip(ref, +-phi_max) - phi) - k_D phidot.
    """
    n = int(params[P_N_LINKS])
    nj = n - 1
    theta = np.empty(n)  # theta_i = theta_N + sum_{j >= i} q_j
    theta[n - 1] = x[nj]
    for i in range(nj - 1, -1, -1):
        theta[i] = theta[i + 1] + x[i]
    if z[int(params[P_MODE])] > 0.5:
        k_theta = params[P_K_THETA]
        f0 = int(params[P_F_JAM])
        for i in range(nj):
            ref[i] = x[i]
        for i in range(nj - 1):
            ref[i] += k_theta * (-z[f0 + i] * np.cos(theta[i])
                                 + z[f0 + i + 1] * np.cos(theta[i + 1]))  # fmt: skip
    else:
        h0 = int(params[P_HISTORY])
        n_samples = int(params[P_N_SAMPLES])
        part = z[h0 : h0 + 1 + nj + 2 * n_samples]
        prefill = np.empty(nj)
        for k in range(nj):  # node k at -k Delta t: phi_{n-1-k}(0) (1-based)
            prefill[k] = part[1 + k] if part[0] >= 0 else x[nj - 1 - k]
        s = np.empty(nj - 1)
        for i in range(nj - 1):
            s[i] = t - (nj - 1 - i) * params[P_DELAY]
        read_history(part, s, prefill, n_samples, params[P_DT], params[P_DELAY], ref[: nj - 1])
        ref[nj - 1] = theta[nj - 1] - z[int(params[P_THETA_REF])]
    phi_max = params[P_PHI_MAX]
    for i in range(nj):
        r = min(max(ref[i], -phi_max), phi_max)
        tau[i] = params[P_K_P] * (r - x[i]) - params[P_K_D] * xdot[i]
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
def supervisor_sets(t, x, z, params, theta_left, delta_y_max, delta_phi_max, t_jam_max,
                    t_resolution_max):  # fmt: skip
    """Membership of (x, eta) in D_dir (83), D_jam (85) and D_res (86), and Delta y (71)
    [m]: (in_dir, in_jam, in_res, delta_y). Jam detection (84) compares phi with the
    SATURATED leader-follower reference (ambiguity 13)."""
    n = int(params[P_N_LINKS])
    nj = n - 1
    theta = np.empty(n)
    theta[n - 1] = x[nj]
    for i in range(nj - 1, -1, -1):
        theta[i] = theta[i + 1] + x[i]
    dy = head_offset(theta, params[P_HALF_LENGTH])
    mode = z[int(params[P_MODE])] > 0.5
    jam = z[int(params[P_JAM])] > 0.5
    timer = z[int(params[P_TIMER])]
    left = z[int(params[P_THETA_REF])] == theta_left
    in_dir = (not mode) and ((left and dy > delta_y_max) or ((not left) and dy < -delta_y_max))
    if mode:
        return in_dir, False, timer > t_resolution_max, dy
    ref, tau = np.empty(nj), np.empty(nj)
    obstacle_aided_law(t, x, x, z, params, ref, tau)
    count = jammed_count(x[:nj], ref, params[P_PHI_MAX], delta_phi_max)
    return in_dir, (count >= 2) != jam, jam and timer > t_jam_max, dy
