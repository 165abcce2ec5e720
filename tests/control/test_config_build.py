"""build_run and run of snake_control.config: the one builder of a run."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from snake_control import scenario
from snake_control.config import PAPER, RobotConfig, RunConfig, build_run, run
from snake_control.errors import ExperimentError
from snake_control.gaits import LateralUndulation
from snake_control.guidance import IntegralLOS, LOSGuidance
from snake_control.heading import HeadingController
from snake_control.joint_tracking import JointTracking
from snake_control.path_following import PathFollowingController
from snake_control.paths import Waypoints
from snake_pin import Trajectory

ROOT = Path(__file__).resolve().parents[2]


def _random_state(n_links: int, seed: int):
    rng = np.random.default_rng(seed)
    n = n_links + 2
    x = rng.normal(0.0, 0.4, n)
    x[-2:] = rng.normal(0.0, 2.0, 2)
    return float(rng.uniform(0.0, 50.0)), x, rng.normal(0.0, 0.5, n), rng.normal(0.0, 0.2, 2)


def test_build_run_of_paper_gives_the_papers_controller_bit_for_bit():
    built = build_run(PAPER)
    assert built.config is PAPER and built.model is built.plant
    assert built.plant.n_links == 4 and built.plant.design.name == "paper_snake"
    by_scenario = scenario.paper_controller(built.plant)
    by_hand = PathFollowingController(  # the paper's values written independently
        built.plant,
        gait=LateralUndulation(
            alpha=math.radians(30.0), omega=math.pi, delta=math.radians(120.0)
        ),  # fmt: skip
        tracking=JointTracking(k_p=5.0, k_d=5.0),
        heading=HeadingController(k_theta_p=500.0, k_theta_d=500.0),
        guidance=LOSGuidance(look_ahead=3.0),
    )
    for seed in range(5):
        t, x, xdot, z = _random_state(4, seed)
        tau = built.controller.control(t, x, xdot, z)
        for other in (by_scenario, by_hand):
            ref = other.control(t, x, xdot, z)
            assert np.array_equal(tau.tau, ref.tau) and np.array_equal(tau.z_dot, ref.z_dot)
    np.testing.assert_array_equal(built.x0, [0.0, 0.0, 0.0, math.pi / 2, 0.0, 1.0])
    np.testing.assert_array_equal(built.xdot0, np.zeros(6))


def test_snakes_are_built_once_per_process():
    a, b = build_run(PAPER), build_run(PAPER.replace({"controller.gait.alpha": 0.2}))
    assert a.plant is b.plant
    water = build_run(PAPER.replace({"environment.kind": "water", "environment.c_t": 0.3}))
    assert water.plant is not a.plant
    assert water.plant.chain is a.plant.chain  # one Pinocchio model per robot


def test_a_model_error_builds_another_model():
    c = PAPER.replace({"model.mass_scale": 1.5, "model.c_n_scale": 0.5})
    built = build_run(c)
    assert built.model is not built.plant
    assert built.controller.model is built.model
    np.testing.assert_allclose(built.model.total_mass, 1.5 * built.plant.total_mass, rtol=1e-12)
    np.testing.assert_allclose(built.model.c_n, 0.5 * built.plant.c_n, rtol=1e-12)
    same = build_run(c.replace({"model.environment": "viscous"}))  # the plant's kind
    assert same.model is built.model


def test_guidance_nodes_build_their_laws_and_paths():
    c = PAPER.replace({
        "controller.guidance.kind": "ilos",
        "controller.guidance.path": "waypoints:0,0;4,0;4,4",
        "controller.guidance.accept_radius": 0.3,
        "controller.guidance.loop": True,
    })  # fmt: skip
    g = build_run(c).controller.guidance
    assert isinstance(g, IntegralLOS) and g.integral_gain == IntegralLOS.integral_gain
    assert isinstance(g.path, Waypoints) and g.path.accept_radius == 0.3 and g.path.loop
    plain = build_run(PAPER.replace({"controller.guidance.path": "waypoints:0,0;4,0"}))
    assert plain.controller.guidance.path.accept_radius == Waypoints.accept_radius
    path_object = PAPER.replace({"controller.guidance.path": Waypoints(((0, 0), (2, 0)))})
    flat = path_object.to_json()["controller.guidance.path"]
    assert flat["type"] == "Waypoints"
    assert RunConfig.from_flat(path_object.to_flat()) == path_object
    recorded = json.loads(json.dumps(path_object.to_json()))  # as a trajectory keeps it
    assert RunConfig.from_flat(recorded) == path_object
    with pytest.raises(ExperimentError, match=r"controller\.guidance\.path"):
        PAPER.replace({"controller.guidance.path": {"type": "Ellipse"}})


def test_a_start_state_and_a_urdf_robot():
    urdf = str(ROOT / "urdf" / "paper.urdf")
    c = PAPER.replace({"robot.design": None, "robot.urdf": urdf,
                       "start.q0": (0.1, 0.0, -0.1)})  # fmt: skip
    assert c.robot.n_links is None
    built = build_run(c)
    assert built.plant.n_links == 4
    np.testing.assert_array_equal(built.x0[:3], [0.1, 0.0, -0.1])
    with pytest.raises(ExperimentError, match=r"start\.q0 must have N-1 = 3"):
        build_run(c.replace({"start.q0": (0.1,)}))
    with pytest.raises(ExperimentError, match=r"model\.mass_scale applies to a design"):
        c.replace({"model.mass_scale": 2.0})
    with pytest.raises(ExperimentError, match="expected a RunConfig"):
        build_run({"robot.design": "paper"})  # type: ignore[arg-type]
    assert RobotConfig(design="erd:double_pendulum", c_t=1.0, c_n=1.0).n_links is None


def test_run_simulates_with_the_solver_and_records_the_configuration(tmp_path):
    c = PAPER.replace({"solver.t_final": 1.0, "solver.dt_sample": 0.1})
    traj = run(c)
    np.testing.assert_allclose(traj.t[-1], 1.0, rtol=0, atol=1e-12)
    assert len(traj.t) == 11
    assert traj.meta.extra["config"] == c.to_json()
    assert RunConfig.from_flat(traj.meta.extra["config"]) == c
    again = Trajectory.load(traj.save(tmp_path / "t.npz"))
    assert RunConfig.from_flat(again.meta.extra["config"]) == c
    short = run(c, t_final=0.5, max_step=0.01)  # overrides of simulate's arguments
    np.testing.assert_allclose(short.t[-1], 0.5, rtol=0, atol=1e-12)
    assert short.meta.extra["config"]["solver.t_final"] == 0.5  # the record is the run
    assert short.meta.extra["simulate_options"] == {"max_step": 0.01}
    with pytest.raises(ExperimentError, match=r"solver\.rtol"):
        run(c, rtol=float("nan"))
