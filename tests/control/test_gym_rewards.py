"""The Gymnasium reward terms against values computed here, independently of the
environment, from the states it reports (issue 18: the reward tests compared the env's
terms with the env's own info, so a wrong sign or a constant energy passed)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import snake_pin  # noqa: E402
from snake_control.gym_env import REWARD_WEIGHTS, PathFollowingEnv  # noqa: E402
from snake_control.gym_policies import LOSGaitPolicy  # noqa: E402

WEIGHTS = {"progress": 1.5, "cross_track": 0.2, "energy": 2.0}
N_STEPS = 4
FINE_DT = 1e-4  # [s] sampling of the independent work integral


def _joint_work(env, controller, x0, xdot0, period) -> float:
    """int tau . qdot dt over one held action, by the trapezoid rule on a finely sampled
    re-run, with tau evaluated from the controller's law at each sample."""
    traj = snake_pin.simulate(env.plant, controller, x0, xdot0, period, dt_sample=FINE_DT,
                              rtol=1e-10, atol=1e-12, record_signals=False)  # fmt: skip
    nj = env.plant.n_joints
    power = [controller.control(t, x, xd, z).tau @ xd[:nj]
             for t, x, xd, z in zip(traj.t, traj.x, traj.xdot, traj.z, strict=True)]  # fmt: skip
    return float(np.trapezoid(power, traj.t))


def test_gait_mode_reward_terms_are_what_the_states_say():
    env = PathFollowingEnv(action_mode="gait", episode_length=N_STEPS * 0.05,
                           reward_weights=WEIGHTS, rtol=1e-10, atol=1e-12)  # fmt: skip
    assert set(WEIGHTS) == set(REWARD_WEIGHTS)
    obs, info = env.reset(seed=3)
    policy = LOSGaitPolicy(env)
    lay = env.plant.layout
    period = env.control_period
    for _ in range(N_STEPS):
        x0, xdot0 = info["x"], info["xdot"]
        action = policy(obs, info)
        controller = env.controller_for(action)
        obs, reward, term, trunc, info = env.step(action)
        x1 = info["x"]
        # the default path is the x-axis travelled in +x: progress is the CM's x advance,
        # the cross-track error its y (trapezoid of |y| over the period)
        progress = x1[lay.p][0] - x0[lay.p][0]
        cross = 0.5 * (abs(x0[lay.p][1]) + abs(x1[lay.p][1])) * period
        work = _joint_work(env, controller, x0, xdot0, period)
        terms = info["reward_terms"]
        np.testing.assert_allclose(terms["progress"], WEIGHTS["progress"] * progress,
                                   rtol=1e-9, atol=1e-15)  # fmt: skip
        np.testing.assert_allclose(terms["cross_track"], -WEIGHTS["cross_track"] * cross,
                                   rtol=1e-9, atol=1e-15)  # fmt: skip
        np.testing.assert_allclose(terms["energy"], -WEIGHTS["energy"] * work, rtol=1e-4)
        assert abs(work) > 1e-6  # the gait does work: a constant or zero energy would fail
        np.testing.assert_allclose(reward, sum(terms.values()), rtol=0, atol=1e-15)
