"""The two-call closed loop (snake_pin.closed_loop) against the general path.

The general path is the controller's Python ``control`` followed by the plant's own
``forward_dynamics``: an evaluation made of separately tested pieces (tests/test_kernels.py
checks them against Pinocchio's per-frame computation and the closed-form reference). The
fused path must give the same dy, for every path kind (way-points: the segment state;
integral LOS: y_int), with added mass, and fall back on the general path's errors.
"""

from __future__ import annotations

import numpy as np
import pytest

import snake_pin
from snake_control import IntegralLOS, LOSGuidance, PathFollowingController
from snake_control.paths import Circle, Waypoints
from snake_control.scenario import paper_controller
from snake_pin.environments import Water
from snake_pin.simulation import closed_loop_rhs

TOL = 1e-12  # relative to max(1, max |dy|): the same arithmetic in another order


def _controllers():
    paper = snake_pin.load("paper")
    water = paper.with_environment(Water(c_t=0.5, c_n=5.0, mu_n=0.1, lambda_1=1e-4,
                                         current=(0.1, -0.05)))  # fmt: skip
    waypoints = Waypoints(points=((0.0, 0.0), (1.0, 0.0), (1.0, 2.0)), accept_radius=0.3)
    return {
        "paper": (paper, paper_controller(paper)),
        "waypoints": (paper, PathFollowingController(paper, guidance=LOSGuidance(path=waypoints))),
        "integral_los_circle": (
            paper,
            PathFollowingController(paper, guidance=IntegralLOS(path=Circle((0.0, 3.0), 2.0))),
        ),
        "water_added_mass": (water, paper_controller(water)),
    }


CONTROLLERS = _controllers()


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_fused_rhs_equals_the_general_path(name, rng, random_state):
    plant, controller = CONTROLLERS[name]
    rhs = closed_loop_rhs(plant, controller)
    assert rhs.fused
    nz = len(controller.state_names)
    for _ in range(8):
        x, xdot = random_state(rng, plant.n_links)
        z = rng.normal(0.0, 0.3, nz)
        if "segment" in controller.state_names:
            z[controller.state_names.index("segment")] = rng.integers(0, 2)
        y = np.concatenate([x, xdot, z])
        t = float(rng.uniform(0.0, 10.0))
        fused = rhs(t, y)
        general = rhs.general(t, y)
        scale = max(1.0, float(np.abs(general).max()))
        np.testing.assert_allclose(fused, general, rtol=0, atol=TOL * scale)
        # a strided y (a view) takes the same path with the same result
        wide = np.zeros(2 * y.size)
        wide[::2] = y
        np.testing.assert_allclose(rhs(t, wide[::2]), general, rtol=0, atol=TOL * scale)
    assert rhs.n_calls == 16


def test_a_separate_model_takes_the_general_path():
    plant = snake_pin.load("paper")
    model = snake_pin.load("paper")  # equal, but another object: no shared terms
    assert not closed_loop_rhs(plant, paper_controller(model)).fused


def test_the_fused_path_raises_the_general_paths_errors():
    plant, controller = CONTROLLERS["paper"]
    rhs = closed_loop_rhs(plant, controller)
    y = np.concatenate([plant.straight_state(0.3), np.zeros(6), np.zeros(2)])
    y[1] = np.nan
    with pytest.raises(snake_pin.SimulationError, match="diverged"):
        rhs(0.0, y)
    # the centre of the circle: the guidance is undefined there (the controller's message)
    plant, controller = CONTROLLERS["integral_los_circle"]
    rhs = closed_loop_rhs(plant, controller)
    x = plant.straight_state(0.3, p=(0.0, 3.0))
    y = np.concatenate([x, np.zeros(6), np.zeros(3)])
    with pytest.raises(snake_pin.SnakePinError, match="centre of curvature"):
        rhs(0.0, y)


@pytest.mark.parametrize("method", ["RK45", "LSODA", "Radau"])
def test_every_solver_state_takes_the_fused_path(method, monkeypatch):
    """The solvers' stage states (RK45's are made by compiled code, snake_pin.rk45) pass
    the fused path's type test: no evaluation of a 2 s paper run falls back on the general
    path."""
    from snake_pin.closed_loop import ClosedLoopRHS

    plant, controller = CONTROLLERS["paper"]
    calls = []
    general = ClosedLoopRHS.general
    monkeypatch.setattr(ClosedLoopRHS, "general",
                        lambda self, t, y: calls.append(t) or general(self, t, y))  # fmt: skip
    x0 = plant.straight_state(np.pi / 2, (0.0, 1.0))
    traj = snake_pin.simulate(plant, controller, x0, np.zeros_like(x0), t_final=2.0,
                              method=method)  # fmt: skip
    assert traj.meta.n_rhs > 100 and calls == []


def test_a_law_on_no_model_is_fused_and_equals_the_general_path(rng, random_state):
    """Controllers whose compiled law reads no model (the serpenoid PD, the obstacle-aided
    controller) take the two-call path on any Snake plant, with the general path's dy."""
    from snake_control.joint_pd import SerpenoidPD
    from snake_control.obstacle_aided import ObstacleAidedController
    from snake_pin.designs import get_design

    plant = snake_pin.Snake.from_design(get_design("liljeback2010"))
    for controller in (SerpenoidPD(phi_max=0.5), ObstacleAidedController()):
        rhs = closed_loop_rhs(plant, controller)
        assert rhs.fused
        for _ in range(5):
            x, xdot = random_state(rng, plant.n_links)
            y = np.concatenate([x, xdot, controller.initial_state(x)
                                if controller.state_names else np.zeros(0)])  # fmt: skip
            t = float(rng.uniform(0.0, 5.0))
            np.testing.assert_array_equal(rhs(t, y), rhs.general(t, y))


def test_switch_gives_a_fresh_rhs_dy_and_keeps_one_record_types_workspace(rng, random_state):
    """ClosedLoopRHS.switch: each controller's dy is that of a right-hand side built for it
    (to the bit); between compiled laws of one record type, model and state size the fused
    path's workspace and entry points are kept; any other switch rebuilds or drops them."""
    from snake_control.gym_policies import GaitController, HeldTorque
    from snake_control.joint_tracking import JointTracking

    plant, paper = CONTROLLERS["paper"]
    gait = GaitController(plant, 0.5, 2.0, 0.1, 0.3, 0.7, JointTracking(), 1.0)

    class Plain(HeldTorque):  # no compiled law: the general path
        def compiled_law(self):
            return None

    rhs = closed_loop_rhs(plant, HeldTorque([0.1, 0.2, 0.3]))
    parts = rhs._fused
    sequence = [(HeldTorque([-0.3, 0.0, 0.5]), True), (gait, False), (paper, False),
                (Plain([0.2, 0.2, 0.2]), False), (HeldTorque([0.4, -0.1, 0.0]), False),
                (HeldTorque([0.0, 0.3, -0.2]), True)]  # fmt: skip
    for controller, kept in sequence:
        before = rhs._fused
        rhs.switch(controller)
        assert (rhs._fused is before) == kept
        assert rhs.fused == (controller.compiled_law() is not None)
        fresh = closed_loop_rhs(plant, controller)
        x, xdot = random_state(rng, plant.n_links)
        y = np.concatenate([x, xdot, rng.normal(0.0, 0.3, len(controller.state_names))])
        np.testing.assert_array_equal(rhs(0.7, y), fresh(0.7, y))
    assert parts is not None and rhs.n_calls == len(sequence)


def _shipped_controllers() -> dict:
    """One instance of every Controller class snake_control ships, on its natural plant."""
    from snake_control.gym_policies import GaitController, HeldTorque
    from snake_control.joint_pd import SerpenoidPD
    from snake_control.joint_tracking import JointTracking
    from snake_control.obstacle_aided import ObstacleAidedController
    from snake_pin.designs import get_design

    paper, _ = CONTROLLERS["paper"]
    lil = snake_pin.Snake.from_design(get_design("liljeback2010"))
    return {
        PathFollowingController: (paper, paper_controller(paper)),
        HeldTorque: (paper, HeldTorque([0.1, -0.2, 0.3])),
        GaitController: (
            paper,
            GaitController(paper, 0.5, 2.0, 0.1, 0.0, 0.7, JointTracking(), 1.0),
        ),
        SerpenoidPD: (lil, SerpenoidPD(phi_max=0.5)),
        ObstacleAidedController: (lil, ObstacleAidedController()),
    }


def test_every_shipped_controller_takes_the_two_call_path():
    """Every Controller subclass that snake_control defines offers a compiled law, so that
    simulate never falls back on the general Python path for it unnoticed (the Gymnasium
    environment's controllers did, until they had one). A new controller class must be
    added here, with a compiled law or a reason."""
    import importlib
    import pkgutil

    import snake_control

    defined = set()
    for info in pkgutil.walk_packages(snake_control.__path__, "snake_control."):
        if ".cli" in info.name:
            continue
        module = importlib.import_module(info.name)
        for value in vars(module).values():
            if (isinstance(value, type) and issubclass(value, snake_pin.Controller)
                    and value.__module__ == module.__name__):  # fmt: skip
                defined.add(value)
    shipped = _shipped_controllers()
    assert defined == set(shipped), defined ^ set(shipped)
    for cls, (plant, controller) in shipped.items():
        assert closed_loop_rhs(plant, controller).fused, cls.__name__
