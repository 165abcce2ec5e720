"""The Gymnasium environment on a way-point course switches segments as the path-following
controller does, and its observation aims at the active segment (issue 18: it aimed at
segment 0 forever)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from snake_control.gym_env import PathFollowingEnv  # noqa: E402
from snake_control.paths import Waypoints  # noqa: E402

LOOK_AHEAD = 1.0  # [m]
COURSE = Waypoints(points=((0.0, 0.0), (1.0, 0.0), (1.0, 2.0)), accept_radius=0.3)  # [m]


def _los_second_leg(p) -> float:
    """theta_ref of LOS (26) on the line x = 1 travelled in +y, written out here."""
    e = -(p[0] - 1.0)  # [m] left of travel (+y) is -x
    return math.pi / 2 - math.atan(e / LOOK_AHEAD)


def test_the_observation_aims_at_the_active_segment():
    env = PathFollowingEnv(path={"look_ahead": LOOK_AHEAD, "path": COURSE}, episode_length=1.0)
    x0 = env.plant.straight_state(theta_n=0.2, p=(0.85, 0.05))  # inside the circle at (1, 0)
    env.reset(options={"initial_state": (x0, np.zeros_like(x0))})
    assert env.segment == 0
    obs, *_ = env.step(np.zeros(env.action_space.shape))
    assert env.segment == 1  # switched at the end of the step
    x = env.state[0]
    lay = env.plant.layout
    expected = np.angle(np.exp(1j * (_los_second_leg(x[lay.p]) - x[lay.theta_n])))
    np.testing.assert_allclose(obs[2 * env.plant.n_joints], expected, rtol=0, atol=1e-12)
    env.reset(options={"initial_state": (x0, np.zeros_like(x0))})
    assert env.segment == 0  # a new episode starts on the first segment
