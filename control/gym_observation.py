"""The Gymnasium environment's observation of one state, in one compiled call.

:class:`~snake_control.gym_env.PathFollowingEnv` observes every step (its table of entries
is in :mod:`snake_control.gym_env`): the wrapped joint angles and their rates, the wrapped
head-angle error, the cross-track error and its rate, the along-track speed, clipped to
the observation space, and whether the state is out of the episode's bounds. Done with
NumPy calls this took about 25 us a step on the paper robot (two angle wraps, two maxima,
a concatenation and a clip), more than a training step's own arithmetic; here it is one
call with the same numbers (the angles wrapped by
:func:`snake_pin.angles.wrap_angle`, as :func:`snake_control.heading.wrap_angles`
wraps them).
"""

from __future__ import annotations

import numpy as np

from snake_pin.angles import wrap_angle
from snake_pin.compile import compiled

__all__ = ["IN_BOUNDS", "OFF_PATH", "REASONS", "STATE_BOUND", "observation"]

#: The state is within the episode's bounds.
IN_BOUNDS = 0
#: |e| > max_cross_track.
OFF_PATH = 1
#: A joint or head rate beyond rate_bound, or a CM velocity entry beyond speed_bound.
STATE_BOUND = 2
#: The termination reason of each code (None: in bounds), as the environment's info says.
REASONS = (None, "off_path", "state_bound")


@compiled
def _largest_magnitude(values, start, stop):
    """max |values[start:stop]| (nan if one is nan, as ``np.max(np.abs(...))``)."""
    out = 0.0
    for i in range(start, stop):
        v = abs(values[i])
        if v != v:
            return v
        if v > out:
            out = v
    return out


@compiled
def _clip(v, low, high):
    """np.clip of one value (nan stays nan)."""
    if v < low:
        return low
    if v > high:
        return high
    return v


@compiled
def observation(x, xdot, theta_ref, e, e_dot, v_along, low, high, max_cross_track,
                rate_bound, speed_bound):  # fmt: skip
    """(observation (2 (N-1) + 4,), code) at the state x, xdot (N+2,) =
    [q_1..q_{N-1}, theta_N, p_x, p_y] and their rates, from the guidance's theta_ref [rad],
    the cross-track error e [m], its rate e_dot [m/s] and the along-track speed [m/s]:
    [wrap(q) [rad], qdot [rad/s], wrap(theta_ref - theta_N) [rad], e, e_dot, v_along],
    clipped to [low, high]; the code is :data:`OFF_PATH` if |e| > max_cross_track [m],
    else :data:`STATE_BOUND` if max |qdot, theta_N dot| > rate_bound [rad/s] or
    max |p dot| > speed_bound [m/s], else :data:`IN_BOUNDS`."""
    n_joints = x.shape[0] - 3
    size = 2 * n_joints + 4
    raw = np.empty(size)
    for i in range(n_joints):
        raw[i] = wrap_angle(x[i])
        raw[n_joints + i] = xdot[i]
    raw[2 * n_joints] = wrap_angle(theta_ref - x[n_joints])
    raw[2 * n_joints + 1] = e
    raw[2 * n_joints + 2] = e_dot
    raw[2 * n_joints + 3] = v_along
    code = IN_BOUNDS
    if abs(e) > max_cross_track:
        code = OFF_PATH
    elif (_largest_magnitude(xdot, 0, n_joints + 1) > rate_bound
          or _largest_magnitude(xdot, n_joints + 1, n_joints + 3) > speed_bound):  # fmt: skip
        code = STATE_BOUND
    obs = np.empty(size)
    for i in range(size):
        obs[i] = _clip(raw[i], low[i], high[i])
    return obs, code
