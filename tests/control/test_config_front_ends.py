"""One run, built one way: the same configuration through run(config), a sweep row
(run_one / trajectory_for of a RunSpec) and `snake-pin simulate` gives the same run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from snake_control.config import PAPER, RunConfig, build_run, run
from snake_control.experiments import RunSpec, run_one
from snake_control.experiments.runner import trajectory_for
from snake_pin import Trajectory

REPO = Path(__file__).resolve().parents[2]
T_FINAL = 5.0  # [s]
#: A course whose first way-point is inside the circle of acceptance at the start: the
#: controller's segment jumps in the first step, so every front end must pass on jump().
COURSE = "waypoints:0,0;0.1,0;0.1,2"
#: An actuator limit that binds in the paper run's first seconds [N m].
TORQUE_LIMIT = 0.05

#: name -> (configuration, the same run as a RunSpec, the same run as options)
CASES = {
    "paper": (
        PAPER.replace({"solver.t_final": T_FINAL}),
        RunSpec(t_final=T_FINAL),
        ["--design", "paper", "--t-final", T_FINAL],
    ),
    "torque_limit": (
        PAPER.replace(
            {"controller.tracking.torque_limit": TORQUE_LIMIT, "solver.t_final": T_FINAL}
        ),
        RunSpec.from_dict({"controller.tracking.torque_limit": TORQUE_LIMIT, "t_final": T_FINAL}),
        ["--design", "paper", "--torque-limit", TORQUE_LIMIT, "--t-final", T_FINAL],
    ),
    "waypoints": (
        PAPER.replace(
            {
                "controller.guidance.path": COURSE,
                "controller.guidance.accept_radius": 0.3,
                "start.theta_n0": 0.0,
                "start.p0": (0.0, 0.0),
                "solver.t_final": T_FINAL,
            }
        ),  # fmt: skip
        RunSpec(path=COURSE, accept_radius=0.3, theta_n0=0.0, p0=(0.0, 0.0), t_final=T_FINAL),
        [
            "--design",
            "paper",
            "--path",
            COURSE,
            "--accept-radius",
            0.3,
            "--theta0",
            0,
            "--p0=0,0",
            "--t-final",
            T_FINAL,
        ],  # fmt: skip
    ),
}


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory):
    """`snake-pin simulate` of every case, in parallel subprocesses: {name: Trajectory}."""
    env = dict(os.environ, PYTHONPATH=str(REPO), MPLBACKEND="Agg")
    procs = {}
    for name, (_, _, options) in CASES.items():
        out = tmp_path_factory.mktemp(name)
        cmd = [sys.executable, "-m", "snake_control.cli", "simulate", *map(str, options),
               "--out", str(out / "run"), "--no-progress"]  # fmt: skip
        procs[name] = (out / "run", subprocess.Popen(
            cmd, cwd=REPO, env=env, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        ))  # fmt: skip
    trajs = {}
    for name, (out, proc) in procs.items():
        try:
            stdout, stderr = proc.communicate(timeout=600)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            raise
        assert proc.returncode == 0, f"{name}: {stdout[-2000:]}\n{stderr[-2000:]}"
        trajs[name] = Trajectory.load(out / "trajectory.npz")
    return trajs


def test_each_dotted_key_names_an_option_of_simulate():
    """A value the configuration refuses is reported by the option that set it."""
    from snake_control.cli import build_parser
    from snake_control.cli.run_config import flag_of
    from snake_control.config import RunConfig

    parser = build_parser("simulate")
    sub = next(a for a in parser._actions if a.dest == "command").choices["simulate"]
    flags = {s for a in sub._actions for s in a.option_strings}
    named = {k: flag_of(k) for k in RunConfig.keys()}
    assert {f for f in named.values() if f is not None} <= flags
    assert named["model.mass_scale"] == "--model-mass-scale"
    assert named["environment.current_y"] == "--current" and named["start.q0"] is None


@pytest.mark.parametrize("name", CASES)
def test_the_runspec_is_the_configuration(name):
    config, spec, _ = CASES[name]
    assert spec.to_config() == config


@pytest.mark.slow
@pytest.mark.parametrize("name", CASES)
def test_every_front_end_runs_the_same_run(name, cli_runs):
    config, spec, _ = CASES[name]
    direct = run(config)
    cm = direct.x[-1, -2:]
    by_sweep = trajectory_for(spec)
    row = run_one(spec)
    by_cli = cli_runs[name]
    for other in (by_sweep, by_cli):
        np.testing.assert_allclose(other.x[-1, -2:], cm, rtol=0, atol=1e-9)
        assert other.meta.n_rhs == direct.meta.n_rhs
    assert row["status"] == "ok" and row["n_rhs"] == direct.meta.n_rhs
    recorded = RunConfig.from_flat(by_cli.meta.extra["config"])  # the CLI's own record
    key = "controller.guidance.path"  # the CLI parses --path: its record is the Path's
    assert recorded.controller.guidance.build() == config.controller.guidance.build()
    assert recorded.replace({key: config.controller.guidance.path}) == config
    assert by_sweep.meta.extra["config"] == direct.meta.extra["config"]
    if name == "paper":  # the row measures the same final state
        path = build_run(config).controller.guidance.path
        e = path.cross_track_error(cm)
        np.testing.assert_allclose(row["final_cross_track_error_m"], e, rtol=0, atol=1e-9)
    if name == "torque_limit":  # the limit binds, in every front end alike
        for traj in (direct, by_sweep, by_cli):
            assert np.max(np.abs(traj.tau)) == TORQUE_LIMIT
    if name == "waypoints":  # the segment jumped, in every front end alike
        segment = int(direct.z[-1, -1])
        assert segment >= 1
        assert int(by_sweep.z[-1, -1]) == segment and int(by_cli.z[-1, -1]) == segment


def test_a_default_runspec_is_the_paper_preset_but_for_its_duration():
    """RunSpec's defaults are the paper's (PAPER), except the 20 s duration the README
    states (issue 21 item 10)."""
    from snake_control.config import PAPER
    from snake_control.experiments import RunSpec

    assert RunSpec().to_config().to_flat() == PAPER.replace({"solver.t_final": 20.0}).to_flat()


def test_a_sweep_trajectory_records_the_model_error_as_the_cli_does():
    """trajectory_for(spec).meta.extra has the model_error record (issue 21 item 10): a
    model 25 % heavier than the plant in every link."""
    from snake_control.experiments import RunSpec, trajectory_for

    traj = trajectory_for(RunSpec(t_final=0.5, model_mass_scale=1.25))
    record = traj.meta.extra["model_error"]
    assert record["exact"] is False and record["model_mass_scale"] == 1.25
    np.testing.assert_allclose(record["model_total_mass_kg"], 1.25 * 4 * 0.3, rtol=1e-12)
    np.testing.assert_allclose(record["plant_total_mass_kg"], 4 * 0.3, rtol=1e-12)


#: Configurations the Gymnasium front end must build as build_run does: the cases above,
#: water with a heavier model, Coulomb ground.
GYM_CASES = {
    **{name: case[0] for name, case in CASES.items()},
    "water_heavy_model": PAPER.replace(
        {"environment.kind": "water", "model.mass_scale": 1.5, "solver.t_final": T_FINAL}
    ),
    "coulomb": PAPER.replace({"environment.kind": "coulomb", "solver.t_final": T_FINAL}),
}


@pytest.mark.parametrize("name", GYM_CASES)
def test_the_gym_env_runs_the_configured_plant_model_and_path(name):
    """PathFollowingEnv(config=...) steps the plant build_run makes, gives the model to its
    controllers, starts at the configured x0 and switches way-points as the controller."""
    from snake_control.gym_env import HeldTorque, PathFollowingEnv
    from snake_pin import simulate

    config = GYM_CASES[name]
    direct = build_run(config)
    env = PathFollowingEnv(config=config, init_angle_noise=0.0, init_position_noise=0.0)
    assert env.config == config
    assert env.plant.environment.describe() == direct.plant.environment.describe()
    assert env.run.model.environment.describe() == direct.model.environment.describe()
    x0, xdot0 = direct.x0, direct.xdot0
    for mine, theirs in ((env.plant, direct.plant), (env.run.model, direct.model)):
        np.testing.assert_allclose(mine.mass_matrix(x0), theirs.mass_matrix(x0), rtol=0, atol=0)
    _, info = env.reset(seed=0)
    np.testing.assert_array_equal(info["x"], x0)
    tau = np.linspace(-0.2, 0.3, env.plant.n_joints)  # [N m]
    T = env.control_period
    _, _, _, _, info = env.step(tau)
    solver = config.solver
    alone = simulate(direct.plant, HeldTorque(tau), x0, xdot0, T, dt_sample=T,
                     method=solver.method, rtol=solver.rtol, atol=solver.atol)  # fmt: skip
    np.testing.assert_allclose(info["x"], alone.x[-1], rtol=0, atol=1e-15)
    z0 = direct.controller.initial_state()
    switched = direct.controller.jump(T, info["x"], info["xdot"], z0)
    expected = 0 if switched is None else int(switched[-1])
    assert env.segment == expected
    if name == "waypoints":
        assert expected == 1  # the first way-point is inside the circle of acceptance
    lay = env.plant.layout
    theta_ref = direct.controller.guidance.terms(
        info["x"][lay.p], info["xdot"][lay.p], segment=expected
    )[0]
    np.testing.assert_allclose(env.head_angle_reference(info["x"], info["xdot"]), theta_ref,
                               rtol=0, atol=1e-15)  # fmt: skip


def test_the_gym_water_is_the_configuration_water():
    """The defect of issue 18: the Gymnasium "water" was its own Water(c_t=0.5, ...);
    now it is the configuration's, as a RunSpec's."""
    from snake_control.experiments.runner import snake_for
    from snake_control.gym_env import PathFollowingEnv

    env = PathFollowingEnv(environment="water")
    spec_plant = snake_for(RunSpec(environment="water"))
    assert env.plant.environment.describe() == spec_plant.environment.describe()
