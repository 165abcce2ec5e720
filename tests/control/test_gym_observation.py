"""The Gymnasium observation's compiled call against its NumPy form, entry by entry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snake_control.gym_env import PathFollowingEnv
from snake_control.gym_observation import observation
from snake_control.heading import wrap_angles
from snake_pin import SnakeDesign


def _numpy_wrap(a):
    """The NumPy form the environment used (in range: unchanged; else (a + pi) mod 2 pi - pi)."""
    a = np.asarray(a, dtype=float)
    inside = (a >= -math.pi) & (a < math.pi)
    with np.errstate(invalid="ignore"):
        return np.where(inside, a, (a + math.pi) % (2.0 * math.pi) - math.pi)


def _numpy_observation(x, xdot, theta_ref, e, e_dot, v_along, env):
    nj = len(x) - 3
    raw = np.concatenate((_numpy_wrap(x[:nj]), xdot[:nj],
                          [float(_numpy_wrap(theta_ref - x[nj])), e, e_dot, v_along]))  # fmt: skip
    reason = None
    if abs(raw[2 * nj + 1]) > env.max_cross_track:
        reason = "off_path"
    elif (np.max(np.abs(xdot[: nj + 1])) > env.rate_bound
          or np.max(np.abs(xdot[nj + 1 :])) > env.speed_bound):  # fmt: skip
        reason = "state_bound"
    space = env.observation_space
    return np.clip(raw, space.low, space.high), reason


def test_wrap_angles_is_the_numpy_form_to_the_bit():
    rng = np.random.default_rng(1)
    values = np.concatenate([
        rng.uniform(-60.0, 60.0, 20_000), rng.uniform(-4.0, 4.0, 20_000),
        rng.normal(0.0, 1e6, 2_000),
        [math.pi, -math.pi, np.nextafter(math.pi, 0.0), np.nextafter(-math.pi, -4.0), 0.0, -0.0,
         3 * math.pi, -3 * math.pi, 1e300, -1e300, np.inf, -np.inf, np.nan],
    ])  # fmt: skip
    got, expected = wrap_angles(values), _numpy_wrap(values)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(expected))
    assert wrap_angles(7.0).shape == () and wrap_angles(np.full((2, 3), 7.0)).shape == (2, 3)
    # [-pi, pi): pi itself only by rounding, from an angle just below -pi
    finite = got[:-3]
    assert np.all((finite >= -math.pi) & (finite <= math.pi))
    assert wrap_angles(np.nextafter(-math.pi, -4.0)) == math.pi


@pytest.mark.parametrize("n_links", [4, 9])
def test_the_observation_is_the_numpy_form_to_the_bit(n_links):
    """Random states, in and out of the bounds (off the path, too fast), with angles beyond
    the wrap and entries beyond the clip: the same observation and the same reason."""
    design = SnakeDesign(n_links=n_links, link_length=0.14, link_mass=1.0, link_inertia=0.0016)
    env = PathFollowingEnv(design=design, action_mode="torque")
    rng = np.random.default_rng(n_links)
    size = n_links + 2
    reasons = set()
    for k in range(400):
        scale = (0.5, 5.0, 50.0, 500.0)[k % 4]
        x = rng.normal(0.0, scale / 5.0, size)
        xdot = rng.normal(0.0, scale, size)
        e = float(rng.normal(0.0, 6.0))
        theta_ref = float(rng.uniform(-10.0, 10.0))
        e_dot, v_along = (float(v) for v in rng.normal(0.0, scale / 10.0, 2))
        space = env.observation_space
        got, code = observation(x, xdot, theta_ref, e, e_dot, v_along, space.low, space.high,
                                env.max_cross_track, env.rate_bound, env.speed_bound)  # fmt: skip
        expected, reason = _numpy_observation(x, xdot, theta_ref, e, e_dot, v_along, env)
        np.testing.assert_array_equal(got, expected)
        assert (None, "off_path", "state_bound")[code] == reason
        reasons.add(reason)
    assert reasons == {None, "off_path", "state_bound"}
