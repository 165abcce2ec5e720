"""The plant's environment and the controller's model error: specs, runs, TOML, CLI, study."""

from __future__ import annotations

import csv
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import snake_pin
from snake_control.cli import main
from snake_control.experiments import (
    PARAMETER_COLUMNS,
    ExperimentError,
    RunSpec,
    read_sweep,
    rows_of,
    run_experiments,
    run_one,
)
from snake_control.experiments.runner import model_for, snake_for
from snake_pin.environments import CoulombGround, ViscousGround, Water

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "examples" / "study_model_error.py"
T_SHORT = 2.0  # [s]

WATER = dict(
    environment="water", c_t=0.26, c_n=8.4, c_t2=0.26, c_n2=8.4, mu_n_added=0.4,
    lambda_1=2.3e-7, lambda_2=4.3e-4, lambda_3=2.3e-5, current_x=0.0, current_y=0.05,
)  # fmt: skip


# --------------------------------------------------------------------------- specs


@pytest.mark.parametrize(
    ("changes", "name"),
    [
        ({"environment": "mud"}, "environment"),
        ({"environment": 3}, "environment"),
        ({"model_environment": "sand"}, "model_environment"),
        ({"environment": "coulomb", "mu_t": -0.1}, "mu_t"),
        ({"environment": "coulomb", "mu_n": float("nan")}, "mu_n"),
        ({"environment": "coulomb", "eps": 0.0}, "eps"),
        ({"environment": "coulomb", "mu_t": "0.1"}, "mu_t"),
        ({"environment": "water", "c_n2": -1.0}, "c_n2"),
        ({"environment": "water", "mu_n_added": -1.0}, "mu_n_added"),
        ({"environment": "water", "lambda_3": float("inf")}, "lambda_3"),
        ({"environment": "water", "current_y": float("nan")}, "current_y"),
        ({"c_t": -1.0}, "c_t"),
        ({"model_mass_scale": 0.0}, "model_mass_scale"),
        ({"model_c_t_scale": -1.0}, "model_c_t_scale"),
        ({"model_c_n_scale": True}, "model_c_n_scale"),
        ({"model_mass_scale": 1e9}, "model_mass_scale"),  # beyond the design's mass bound
    ],
)
def test_bad_environment_and_model_values_name_the_field(changes, name):
    with pytest.raises(ExperimentError) as info:
        RunSpec(**changes)
    assert info.value.parameter == name and name in str(info.value)


def test_defaults_and_the_parameters_a_run_uses():
    s = RunSpec()
    assert s.environment == "viscous" and s.model_environment is None and s.exact_model
    assert s.plant_environment() == ViscousGround(c_t=(1.0,) * 4, c_n=(10.0,) * 4)
    assert s.mu_t is None and s.current_y is None
    c = RunSpec(environment="coulomb")
    assert (c.mu_t, c.mu_n, c.eps) == (0.1, 0.5, 1e-3)  # the defaults, stored
    assert c.c_t is None and c.c_t2 is None and c.to_dict()["c_t"] is None
    assert c.plant_environment() == CoulombGround(mu_t=0.1, mu_n=0.5, eps=1e-3)
    w = RunSpec(**WATER)
    assert w.plant_environment().current == (0.0, 0.05) and w.mu_t is None
    # a parameter neither environment uses is kept (for a later replace) but is not
    # part of the run: not in its row, its id or its equality
    unused = RunSpec(mu_t=0.3, current_y=1.0)
    assert unused == RunSpec() and unused.run_id == RunSpec().run_id
    assert unused.mu_t == 0.3 and unused.row_parameters()["environment.mu_t"] is None
    assert unused.replace(environment="coulomb").mu_t == 0.3
    assert len({unused, RunSpec()}) == 1
    # the model's environment named as the plant's is the exact model
    assert RunSpec(environment="coulomb", model_environment="coulomb") == c


def test_run_id_is_stable_and_sensitive_to_environment_and_model_error():
    specs = [
        RunSpec(),
        RunSpec(environment="coulomb"),
        RunSpec(environment="coulomb", mu_t=0.08),
        RunSpec(environment="coulomb", eps=1e-2),
        RunSpec(**WATER),
        RunSpec(**{**WATER, "current_y": 0.0}),
        RunSpec(**WATER, model_environment="viscous"),
        RunSpec(c_n=8.0),
        RunSpec(model_mass_scale=1.5),
        RunSpec(model_c_t_scale=1.5),
        RunSpec(model_c_n_scale=1.5),
    ]
    assert len({s.run_id for s in specs}) == len(specs)
    assert RunSpec(model_mass_scale=1.5).run_id == RunSpec(model_mass_scale=1.5).run_id
    code = (
        "from snake_control.experiments import RunSpec; "
        "print(RunSpec(environment='water', current_y=0.05, model_mass_scale=1.5).run_id)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == RunSpec(environment="water", current_y=0.05, model_mass_scale=1.5).run_id


def test_environment_fields_are_row_columns_and_roundtrip():
    for name in ("environment.kind", "environment.mu_t", "environment.current_y",
                 "model.environment", "model.mass_scale"):  # fmt: skip
        assert name in PARAMETER_COLUMNS
    for spec in (RunSpec(**WATER, model_environment="viscous", model_c_n_scale=0.5),
                 RunSpec(environment="coulomb", mu_t=0.08, model_mass_scale=0.75)):  # fmt: skip
        params = spec.row_parameters()
        assert tuple(params) == PARAMETER_COLUMNS
        again = RunSpec.from_dict(params)
        assert again == spec and again.run_id == spec.run_id


# --------------------------------------------------------------------------- the model


def test_the_model_differs_from_the_plant_as_specified():
    exact = RunSpec()
    assert model_for(exact) is snake_for(exact)
    heavy = RunSpec(model_mass_scale=1.5)
    plant, model = snake_for(heavy), model_for(heavy)
    assert plant.total_mass == pytest.approx(snake_pin.PAPER_DESIGN.total_mass)
    assert model.total_mass == pytest.approx(1.5 * plant.total_mass, rel=1e-12)
    assert model.design.link_inertia == pytest.approx(
        [1.5 * j for j in snake_pin.PAPER_DESIGN.link_inertia]
    )
    x = plant.straight_state(theta_n=0.3)
    np.testing.assert_allclose(model.mass_matrix(x), 1.5 * plant.mass_matrix(x), rtol=1e-12)
    assert model_for(RunSpec(model_mass_scale=1.5)) is model  # cached per process

    viscous = RunSpec(model_c_t_scale=0.5, model_c_n_scale=1.5)
    np.testing.assert_allclose(model_for(viscous).c_t, 0.5 * snake_for(viscous).c_t)
    np.testing.assert_allclose(model_for(viscous).c_n, 1.5 * snake_for(viscous).c_n)
    assert model_for(viscous).total_mass == snake_for(viscous).total_mass

    coulomb = RunSpec(environment="coulomb", mu_t=0.08, model_c_t_scale=0.5, model_c_n_scale=2)
    env = model_for(coulomb).environment
    assert env == CoulombGround(mu_t=0.04, mu_n=1.0, eps=1e-3)
    assert snake_for(coulomb).environment == CoulombGround(mu_t=0.08, mu_n=0.5, eps=1e-3)

    water = RunSpec(**WATER, model_c_t_scale=2.0, model_c_n_scale=0.5)
    env = model_for(water).environment
    assert isinstance(env, Water)
    assert (env.c_t, env.c_t2, env.c_n, env.c_n2) == pytest.approx((0.52, 0.52, 4.2, 4.2))
    assert env.mu_n == 0.4 and env.current == (0.0, 0.05)  # added mass, current: as the plant
    dry = RunSpec(**WATER, model_environment="viscous")
    assert model_for(dry).environment == ViscousGround(c_t=0.26, c_n=8.4)
    assert isinstance(snake_for(dry).environment, Water)


def test_a_heavier_model_tracks_the_joints_worse():
    """A physical consequence, measured: with the model's masses 1.5x the plant's, the
    partial feedback linearisation no longer cancels the dynamics, and the joint
    tracking error after 2.5 s of a 5 s run is several times the exact model's."""
    base = RunSpec(t_final=5.0, settle_time=2.5)
    exact = run_one(base)
    heavy = run_one(base.replace(model_mass_scale=1.5))
    assert exact["status"] == heavy["status"] == "ok"
    assert heavy["model.mass_scale"] == 1.5 and exact["model.mass_scale"] == 1.0
    e0, e1 = exact["max_joint_error_after_settle_rad"], heavy["max_joint_error_after_settle_rad"]
    assert e1 > 2.0 * e0, (e0, e1)


# --------------------------------------------------------------------------- TOML


def test_a_toml_sweep_with_environment_axes(tmp_path):
    path = tmp_path / "envs.toml"
    path.write_text(
        f"""
[sweep]
name = "envs"

[base]
solver.t_final = {T_SHORT}
environment.mu_t = 0.08          # used by the Coulomb runs only
environment.mu_n = 0.5
environment.current_y = 0.05     # used by the water runs only
environment.c_t = 0.26
environment.c_n = 8.4

[grid]
environment.kind = ["viscous", "coulomb", "water"]
model.mass_scale = [1.0, 1.5]
""",
        encoding="utf-8",
    )
    name, specs = read_sweep(path)
    assert name == "envs"
    assert [(s.environment, s.model_mass_scale) for s in specs] == [
        (e, m) for e in ("viscous", "coulomb", "water") for m in (1.0, 1.5)
    ]
    table = run_experiments(specs, out=tmp_path / "envs.csv", progress=False)
    rows = rows_of(table)
    assert [r["status"] for r in rows] == ["ok"] * 6
    by = {(r["environment.kind"], r["model.mass_scale"]): r for r in rows}
    mu_t, current_y = "environment.mu_t", "environment.current_y"
    assert by["coulomb", 1.0][mu_t] == 0.08 and by["viscous", 1.0][mu_t] is None
    assert by["water", 1.0][current_y] == 0.05 and by["coulomb", 1.0][current_y] is None
    assert by["viscous", 1.0]["environment.c_t"] == 0.26  # c_t, c_n: viscous ground and water
    for env in ("viscous", "coulomb", "water"):
        assert (
            by[env, 1.5]["max_joint_error_after_settle_rad"]
            > by[env, 1.0]["max_joint_error_after_settle_rad"]
        )
    with open(tmp_path / "envs.csv", newline="", encoding="utf-8") as fh:
        saved = list(csv.DictReader(fh))
    assert [r["environment.kind"] for r in saved] == [r["environment.kind"] for r in rows]


def test_a_toml_sweep_refuses_an_unknown_environment(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[grid]\nenvironment.kind = ["viscous", "honey"]\n', encoding="utf-8")
    with pytest.raises(ExperimentError, match="honey") as info:
        read_sweep(path)
    assert info.value.parameter == "environment.kind"


# --------------------------------------------------------------------------- CLI


def _cli(capsys, *args):
    capsys.readouterr()
    status = main([str(a) for a in args])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--environment", "coulomb", "--mu-t", "-1"], "--mu-t"),
        (["--environment", "coulomb", "--eps", "0"], "--eps"),
        (["--environment", "coulomb", "--mu-n", "nan"], "--mu-n"),
        (["--environment", "water", "--current", "0.1"], "--current"),
        (["--environment", "water", "--c-n2", "-2"], "--c-n2"),
        (["--environment", "water", "--c-t", "1,2"], "--c-t"),
        (["--environment", "lava"], "--environment"),
        (["--mu-t", "0.1"], "--mu-t applies to --environment coulomb"),
        (["--environment", "coulomb", "--current", "0,1"], "--current"),
        (["--environment", "coulomb", "--c-n", "3"], "--c-n"),
        (["--model-mass-scale", "0"], "--model-mass-scale"),
        (["--model-c-t-scale", "-1"], "--model-c-t-scale"),
        (["--model-mass-scale", "1e9"], "--model-mass-scale"),
        (["--model-environment", "honey"], "--model-environment"),
    ],
)
def test_cli_bad_environment_options_exit_2_with_one_line(capsys, tmp_path, args, fragment):
    out = tmp_path / "never"
    status, _, err = _cli(capsys, "simulate", "--design", "paper", *args, "--out", out)
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("snake-pin: error: "), err
    assert fragment in lines[0], err
    assert not out.exists()


def test_cli_simulates_on_coulomb_ground_and_records_it(capsys, tmp_path):
    status, out, err = _cli(
        capsys, "simulate", "--design", "paper", "--environment", "coulomb",
        "--mu-t", 0.08, "--mu-n", 0.5, "--eps", 1e-3, "--model-mass-scale", 1.25,
        "--t-final", 1, "--no-progress", "--out", tmp_path,
    )  # fmt: skip
    assert status == 0, err
    traj = snake_pin.Trajectory.load(tmp_path / "trajectory.npz")
    assert traj.meta.environment == {
        "type": "CoulombGround", "mu_t": 0.08, "mu_n": 0.5, "eps": 1e-3, "g": 9.81
    }  # fmt: skip
    model = traj.meta.controller["model"]
    assert model["environment"]["type"] == "CoulombGround" and "mass_x1.25" in model["source"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["environment"]["type"] == "CoulombGround"
    err_record = summary["model_error"]
    assert err_record["model_mass_scale"] == 1.25 and not err_record["exact"]
    assert err_record["model_total_mass_kg"] == pytest.approx(1.25 * 1.2)


def test_cli_water_with_a_current_and_a_viscous_model(capsys, tmp_path):
    status, out, err = _cli(
        capsys, "simulate", "--design", "paper", "--environment", "water",
        "--c-t", 0.26, "--c-n", 8.4, "--c-t2", 0.26, "--c-n2", 8.4, "--mu-n-added", 0.4,
        "--current=0,0.05", "--model-environment", "viscous",
        "--t-final", 1, "--no-progress", "--out", tmp_path,
    )  # fmt: skip
    assert status == 0, err
    traj = snake_pin.Trajectory.load(tmp_path / "trajectory.npz")
    assert traj.meta.environment["type"] == "Water"
    assert traj.meta.environment["current"] == [0.0, 0.05]
    assert traj.meta.controller["model"]["environment"] == {
        "type": "ViscousGround", "c_t": 0.26, "c_n": 8.4
    }  # fmt: skip


# --------------------------------------------------------------------------- the study


@pytest.mark.slow
def test_the_study_quick_runs_end_to_end(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("study_model_error", STUDY)
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    status = study.main(
        ["--quick", "--t-final", "1.5", "--environments", "viscous,water", "--out", str(tmp_path)]
    )
    out = capsys.readouterr().out
    assert status == 0, out
    with open(tmp_path / "model_error.csv", newline="", encoding="utf-8") as fh:
        records = list(csv.DictReader(fh))
    # per environment: the exact model and 3 parameters x 2 wrong scales; water's 2 extras
    assert len(records) == 2 * 7 + 2
    assert {r["status"] for r in records} == {"ok"}
    for name in ("model_error.png", "path_viscous.png", "path_water.png", "model_error_runs.csv"):
        assert (tmp_path / name).stat().st_size > 0
