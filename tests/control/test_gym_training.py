"""The Gymnasium environment's training mode (fixed RK4 steps) against its default mode, and
snake_pin.simulation.advance against simulate at tight tolerance.

The default mode integrates each control period with simulate's adaptive LSODA (rtol 1e-8),
the yardstick here. Training mode's RK4 at h = TRAINING_STEP = 0.01 s is 4th order, so its
error is measured, not assumed: over ten control periods (0.5 s) from the same seeded
reset, with the same actions, the states and rewards agree to the tolerances below. Random
torques of +-1 N m on the paper's 0.3 kg links are the hardest case (joint rates up to
~7 rad/s): errors up to ~1e-3 rad and ~1e-2 rad/s were measured; the gait mode's tracked,
smooth motion agrees to ~2e-8.
"""

from __future__ import annotations

import numpy as np
import pytest

import snake_pin
from snake_control.gym_env import TRAINING_STEP, PathFollowingEnv
from snake_control.scenario import P0, THETA_N0, paper_controller
from snake_pin.simulation import advance

#: (mode, training step [s]): (|x| [rad, m], |xdot| [rad/s, m/s], |reward| [-]) over 10
#: steps of 0.05 s. One RK4 step per period (h = 0.05 s) is for the tracked gait only:
#: measured over 40 steps from 4 seeded resets, 3.6e-5 rad, 9.3e-4 rad/s, 6.9e-6 (random
#: torques: 14 rad).
TOLERANCE = {
    ("torque", TRAINING_STEP): (5e-3, 3e-2, 1e-3),
    ("gait", TRAINING_STEP): (1e-6, 1e-5, 1e-7),
    ("gait", 0.05): (1e-4, 3e-3, 2e-5),
}


@pytest.mark.parametrize(("mode", "step"), list(TOLERANCE))
@pytest.mark.parametrize("seed", [0, 1])
def test_training_mode_agrees_with_the_default_mode(mode, step, seed):
    default = PathFollowingEnv(action_mode=mode)
    training = PathFollowingEnv(action_mode=mode)
    training.training_step = step
    default.reset(seed=seed)
    training.reset(seed=seed)
    default.action_space.seed(seed)
    tol_x, tol_xdot, tol_reward = TOLERANCE[mode, step]
    for _ in range(10):
        action = default.action_space.sample()
        _, r_default, term_d, trunc_d, info_d = default.step(action)
        _, r_training, term_t, trunc_t, info_t = training.step(action)
        np.testing.assert_allclose(info_t["x"], info_d["x"], rtol=0, atol=tol_x)
        np.testing.assert_allclose(info_t["xdot"], info_d["xdot"], rtol=0, atol=tol_xdot)
        assert abs(r_training - r_default) <= tol_reward
        assert (term_t, trunc_t) == (term_d, trunc_d)
        assert info_t["n_rhs"] == 4 * round(0.05 / step)  # RK4 steps of four evaluations
        assert info_t["t"] == info_d["t"]


def test_advance_converges_at_fourth_order_to_simulate():
    """advance on the paper's closed loop (the two-call path) against LSODA at 1e-12: the
    error of RK4 falls by ~16 when the step halves."""
    snake = snake_pin.load("paper")
    controller = paper_controller(snake)
    x0 = snake.straight_state(theta_n=THETA_N0, p=P0)
    xdot0 = np.zeros(snake.layout.size)
    T = 0.4
    traj = snake_pin.simulate(snake, controller, x0, xdot0, T, dt_sample=T, rtol=1e-12,
                              atol=1e-13, record_signals=False)  # fmt: skip
    exact = np.concatenate([traj.x[-1], traj.xdot[-1], traj.z[-1]])
    errors = []
    for n_steps in (200, 400):  # h = 2 ms and 1 ms: inside RK4's stability for -500 1/s
        out = advance(snake, controller, x0, xdot0, T, n_steps)
        assert out.n_rhs == 4 * n_steps
        errors.append(np.abs(np.concatenate([out.x, out.xdot, out.z]) - exact).max())
    assert errors[1] < 1e-6
    assert 10.0 < errors[0] / errors[1] < 24.0, errors


def test_advance_refuses_bad_input():
    snake = snake_pin.load("paper")
    controller = paper_controller(snake)
    x0, xdot0 = snake.straight_state(), np.zeros(6)
    with pytest.raises(snake_pin.SimulationError, match="n_steps"):
        advance(snake, controller, x0, xdot0, 1.0, 0)
    with pytest.raises(snake_pin.SimulationError, match="duration"):
        advance(snake, controller, x0, xdot0, -1.0, 5)
    with pytest.raises(snake_pin.StateError, match="x0"):
        advance(snake, controller, x0[:-1], xdot0, 1.0, 5)


def test_an_advancer_gives_advances_results_segment_after_segment():
    """Advancer on one plant, segment by segment with a new controller each (as the
    environment's training mode): each segment is advance's, to the bit, with its own
    evaluation count."""
    from snake_control.gym_policies import HeldTorque
    from snake_pin.simulation import Advancer

    snake = snake_pin.load("paper")
    advancer = Advancer(snake)
    x, xdot = snake.straight_state(theta_n=0.2), np.zeros(6)
    paper = paper_controller(snake)
    for tau in ([0.2, -0.1, 0.3], [-0.4, 0.0, 0.1], None, [0.1, 0.1, -0.2]):
        controller = paper if tau is None else HeldTorque(tau)
        got = advancer(controller, x, xdot, 0.05, 50)  # h = 1 ms: the paper loop is stiff
        want = advance(snake, controller, x, xdot, 0.05, 50)
        for a, b in zip(got[:3], want[:3], strict=True):
            np.testing.assert_array_equal(a, b)
        assert got.n_rhs == want.n_rhs == 200
        x, xdot = got.x, got.xdot


@pytest.mark.parametrize("bad", [0.0, -0.01, float("nan"), float("inf"), "0.01", True, 1e-9])
def test_a_bad_training_step_is_refused_by_name(bad):
    """training_step must be None or a finite step > 0 making at most MAX_TRAINING_STEPS RK4
    steps per control period (1e-9 s would be 5e7 per 0.05 s: unbounded time)."""
    from snake_control.errors import GymEnvError

    env = PathFollowingEnv()
    with pytest.raises(GymEnvError, match="training_step") as info:
        env.training_step = bad
    assert info.value.parameter == "training_step"
    assert env.training_step is None
    env.training_step = 0.05
    assert env.training_step == 0.05
    env.training_step = None
    assert env.training_step is None
