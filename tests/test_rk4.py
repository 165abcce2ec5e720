"""Fixed-step RK4: the fused run (one compiled call per evaluation) is the general loop's,
to the bit, and hands its errors to it."""

from __future__ import annotations

import numpy as np
import pytest

import snake_pin
from snake_control.gym_policies import GaitController, HeldTorque
from snake_control.joint_tracking import JointTracking
from snake_control.scenario import P0, THETA_N0, paper_controller
from snake_pin.rk4 import integrate_fixed_step
from snake_pin.simulation import closed_loop_rhs


class _Plain:
    """The same right-hand side seen as any callable: integrate_fixed_step's general loop."""

    def __init__(self, rhs):
        self.rhs = rhs

    def __call__(self, t, y):
        return self.rhs(t, y)


def _controllers(snake):
    n_j = snake.n_joints
    return {
        "held torque": HeldTorque(np.linspace(-0.4, 0.6, n_j)),
        "gait": GaitController(snake, 0.5, 3.0, 0.1, 0.7, 0.6, JointTracking(), 5.0),
        "paper controller": paper_controller(snake),  # time-varying, with states z
    }


@pytest.mark.parametrize("name", ["held torque", "gait", "paper controller"])
def test_the_fused_run_is_the_general_loops_to_the_bit(name):
    snake = snake_pin.load("paper")
    controller = _controllers(snake)[name]
    x0 = snake.straight_state(theta_n=THETA_N0, p=P0)
    x0[: snake.n_joints] = [0.3, -0.2, 0.1]
    xdot0 = np.linspace(-0.5, 0.5, snake.layout.size)
    y0 = np.concatenate([x0, xdot0, controller.initial_state()])
    fused_rhs, plain_rhs = closed_loop_rhs(snake, controller), closed_loop_rhs(snake, controller)
    assert fused_rhs.fused_workspace() is not None
    # h <= 1 ms: RK4 is stable on the paper controller's head-angle loop (k_theta = 500)
    for t_final, n_steps in [(0.05, 50), (0.01, 1), (1.0, 1000)]:
        fused = integrate_fixed_step(fused_rhs, y0, t_final, n_steps)
        plain = integrate_fixed_step(_Plain(plain_rhs), y0, t_final, n_steps)
        np.testing.assert_array_equal(fused, plain)
        assert fused_rhs.n_calls == plain_rhs.n_calls
    assert fused_rhs.n_calls == 4 * (50 + 1 + 1000)


def test_progress_or_jumps_take_the_general_loop():
    snake = snake_pin.load("paper")
    controller = HeldTorque(np.zeros(snake.n_joints))
    rhs = closed_loop_rhs(snake, controller, progress=type("P", (), {"update": lambda s, t: 0})())
    assert rhs.fused_workspace() is None


def test_a_divergence_is_the_general_loops_error():
    """A held torque that spins the robot past the divergence limit: the fused run hands
    the step back, and the general loop raises its SimulationError at the same t."""
    snake = snake_pin.load("paper")
    controller = HeldTorque(np.full(snake.n_joints, 1e5))
    y0 = np.concatenate([snake.straight_state(), np.zeros(snake.layout.size)])
    errors = []
    for rhs in (closed_loop_rhs(snake, controller), _Plain(closed_loop_rhs(snake, controller))):
        with pytest.raises(snake_pin.SimulationError) as err:
            integrate_fixed_step(rhs, y0, 20.0, 2000)
        errors.append((str(err.value), err.value.t))
    assert errors[0] == errors[1]
    assert "diverged" in errors[0][0]
