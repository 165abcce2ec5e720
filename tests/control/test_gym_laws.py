"""The Gymnasium environment's controllers (HeldTorque, GaitController) and their compiled
laws (snake_control.gym_laws).

The gait law is checked against the formula written out here in NumPy from the model's
public partial linearisation (alpha, zeta of (14)); the closed loop's two-call path must
give the general path's dy to the bit (both call the same compiled law on the same terms),
and no evaluation of an environment step, in either mode, default or training, may fall
back on the general path.
"""

from __future__ import annotations

import numpy as np
import pytest

import snake_pin
from snake_control.gym_env import TRAINING_STEP, PathFollowingEnv
from snake_control.gym_policies import GaitController, HeldTorque
from snake_control.joint_tracking import JointTracking
from snake_pin.closed_loop import ClosedLoopRHS
from snake_pin.simulation import closed_loop_rhs

TRACKING = JointTracking(k_p=20.0, k_d=5.0)  # [1/s^2], [1/s]


def _gait(model, limit: float = 1e3) -> GaitController:
    return GaitController(model, alpha=0.5, omega=2.0, offset=0.1, phase0=0.3, delta=0.7,
                          tracking=TRACKING, torque_limit=limit)  # fmt: skip


@pytest.mark.parametrize("limit", [1e3, 0.05])  # [N m]: never and mostly saturated
def test_the_gait_law_is_tracking_through_the_partial_linearisation(limit, rng, random_state):
    model = snake_pin.load("paper")
    controller = _gait(model, limit)
    n_joints = model.n_joints
    phase = 0.3 + 0.7 * np.arange(n_joints)  # [rad]
    saturated = 0
    for _ in range(6):
        x, xdot = random_state(rng, model.n_links)
        t = float(rng.uniform(0.0, 10.0))  # [s]
        out = controller.control(t, x, xdot, np.zeros(1))
        arg = phase + 2.0 * t
        q_ref = 0.5 * np.sin(arg) + 0.1
        dq_ref = 0.5 * 2.0 * np.cos(arg)
        ddq_ref = -0.5 * 4.0 * np.sin(arg)
        vartheta = ddq_ref + 5.0 * (dq_ref - xdot[:n_joints]) + 20.0 * (q_ref - x[:n_joints])
        lin = model.partial_linearization(x, xdot)
        tau = np.clip(lin.alpha @ vartheta + lin.zeta, -limit, limit)
        saturated += int(np.sum(np.abs(tau) == limit))
        np.testing.assert_allclose(out.tau, tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out.z_dot, [tau @ xdot[:n_joints]], rtol=1e-12, atol=1e-12)
    assert (saturated > 0) == (limit < 1.0)


def test_the_tracking_torque_limit_reaches_the_gait_mode(rng, random_state):
    """The configuration's controller.tracking.torque_limit clips the gait mode's torques
    too: the smaller of it and the environment's own torque_limit applies."""
    from snake_control.config import PAPER

    model = snake_pin.load("paper")
    tight = JointTracking(k_p=20.0, k_d=5.0, torque_limit=0.05)  # [N m]
    by_tracking = GaitController(model, alpha=0.5, omega=2.0, offset=0.1, phase0=0.3,
                                 delta=0.7, tracking=tight, torque_limit=1e3)  # fmt: skip
    by_env = _gait(model, 0.05)
    for _ in range(6):
        x, xdot = random_state(rng, model.n_links)
        t = float(rng.uniform(0.0, 10.0))  # [s]
        tau = by_tracking.control(t, x, xdot, np.zeros(1)).tau
        np.testing.assert_array_equal(tau, by_env.control(t, x, xdot, np.zeros(1)).tau)
    config = PAPER.replace({"controller.tracking.torque_limit": 0.05})
    env = PathFollowingEnv(action_mode="gait", config=config)
    env.reset(seed=0)
    controller = env.unwrapped.controller_for(env.action_space.high)
    x, xdot = random_state(rng, model.n_links)
    assert np.max(np.abs(controller.control(1.0, x, xdot, np.zeros(1)).tau)) <= 0.05


def test_the_gym_controllers_are_fused_with_the_general_paths_dy(rng, random_state):
    plant = snake_pin.load("paper")
    for controller in (HeldTorque([0.3, -0.2, 0.1]), _gait(plant), _gait(plant, 0.05)):
        rhs = closed_loop_rhs(plant, controller)
        assert rhs.fused
        for _ in range(5):
            x, xdot = random_state(rng, plant.n_links)
            z = rng.normal(0.0, 1.0, len(controller.state_names))
            y = np.concatenate([x, xdot, z])
            t = float(rng.uniform(0.0, 5.0))
            np.testing.assert_array_equal(rhs(t, y), rhs.general(t, y))
    # the gait law reads its model's terms: another model object is not fused
    assert not closed_loop_rhs(plant, _gait(snake_pin.load("paper"))).fused


@pytest.mark.parametrize("mode", ["torque", "gait"])
@pytest.mark.parametrize("training", [False, True])
def test_no_environment_step_falls_back_on_the_general_path(mode, training, monkeypatch):
    calls = []
    general = ClosedLoopRHS.general
    monkeypatch.setattr(ClosedLoopRHS, "general",
                        lambda self, t, y: calls.append(t) or general(self, t, y))  # fmt: skip
    env = PathFollowingEnv(action_mode=mode)
    if training:
        env.training_step = TRAINING_STEP
    env.reset(seed=3)
    env.action_space.seed(3)
    n_rhs = 0
    for _ in range(4):
        *_, info = env.step(env.action_space.sample())
        n_rhs += info["n_rhs"]
    assert n_rhs >= 4 * 4 and calls == []
