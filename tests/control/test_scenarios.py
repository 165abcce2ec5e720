"""The named runs (snake_control.config.scenarios): Liljebäck et al. 2010's Section VIII
as configurations, through build_run and `snake-pin simulate --scenario`."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from snake_control.config import PAPER, build_run
from snake_control.config.scenarios import SCENARIOS, THETA0_VIII_B, scenario
from snake_control.errors import ExperimentError

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", [n for n in SCENARIOS if n != "paper"])
def test_each_preset_builds_its_robot_field_and_controller_clear_of_the_pegs(name):
    run = build_run(SCENARIOS[name])
    field = run.config.obstacles.build()
    expected = {
        "liljeback2010-serpenoid": "structured",
        "liljeback2010-structured": "structured",
        "liljeback2010-unstructured": "unstructured",
        "transeth2008": "transeth2008",
    }
    assert field is not None and field.name == expected[name]
    assert run.plant.environment.describe()["type"] == "IsotropicCoulombGround"
    field.check(run.plant, run.x0)  # the initial snake does not touch a peg (named error if)
    kind = run.config.controller.kind
    assert kind == ("obstacle_aided" if name.endswith("structured") else "serpenoid")


def test_the_viii_b_start_is_the_papers_link_angles():
    """theta_0 of VIII-B (tail to head) from the preset's q0 and theta_N0, independently:
    theta_i = theta_N + sum_{j >= i} q_j."""
    start = SCENARIOS["liljeback2010-structured"].start
    q, theta_n = np.array(start.q0), start.theta_n0
    theta = theta_n + np.concatenate([np.cumsum(q[::-1])[::-1], [0.0]])
    np.testing.assert_allclose(np.degrees(theta), THETA0_VIII_B, rtol=0, atol=1e-12)
    assert start.p0 == (0.0, 0.0)


def test_the_paper_preset_is_the_paper_and_an_unknown_name_is_refused():
    assert SCENARIOS["paper"] == PAPER
    with pytest.raises(ExperimentError, match="liljeback2010-structured"):
        scenario("nope")


@pytest.mark.slow
def test_simulate_scenario_writes_the_obstacle_summary(tmp_path):
    """`snake-pin simulate --scenario` runs the hybrid plant (a very short run: a 30 s one
    takes over an hour, see the README) and writes the summary the issue lists."""
    env = dict(os.environ, PYTHONPATH=str(REPO), MPLBACKEND="Agg")
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "snake_control.cli",
        "simulate",
        "--scenario",
        "liljeback2010-structured",
        "--t-final",
        "0.03",
        "--out",
        str(out),
        "--no-progress",
    ]
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    for key in ("distance_x_m", "mean_velocity_x_m_per_s", "jams_detected", "jams_resolved",
                "max_contact_force_N", "max_abs_torque_N_m", "n_impacts",
                "max_complementarity_residual", "max_penetration_m"):  # fmt: skip
        assert key in summary
    assert len(summary["max_contact_force_N"]) == 10 and len(summary["max_abs_torque_N_m"]) == 9
    assert summary["max_complementarity_residual"] <= 1e-9
    assert math.isclose(summary["t_final_s"], 0.03)


def test_simulate_scenario_refuses_other_run_options(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    cmd = [
        sys.executable,
        "-m",
        "snake_control.cli",
        "simulate",
        "--scenario",
        "transeth2008",
        "--alpha",
        "0.2",
        "--out",
        str(tmp_path / "x"),
    ]
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "--alpha" in proc.stderr and "only the solver" in proc.stderr
    assert not (tmp_path / "x").exists()
