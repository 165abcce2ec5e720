"""Pegs on the command line: ``snake-pin simulate --set obstacles.pegs=X,Y,R;...`` runs the
path-following controller among them, the same run as the configuration's in Python."""

from __future__ import annotations

import json

import numpy as np
import pytest

import snake_pin
from snake_control.cli import main
from snake_control.config import PAPER, build_run

#: A peg 2 mm beside joint 2 of the paper's start (the body along +y at x = 0), on the side
#: links 2 and 3 swing to in the first 0.5 s: (x, y, R) [m]
PEG = (-0.052, 1.0, 0.05)
T_FINAL = 1.5  # [s]


def test_pegs_on_the_command_line_are_the_configurations_run(tmp_path, capsys):
    peg = ",".join(str(v) for v in PEG)
    argv = ["simulate", "--design", "paper", "--t-final", str(T_FINAL), "--no-progress",
            "--set", f"obstacles.pegs={peg}", "--set", "obstacles.mu=0.2",
            "--out", str(tmp_path / "run")]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    traj = snake_pin.Trajectory.load(tmp_path / "run" / "trajectory.npz")
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert traj.contact is not None
    np.testing.assert_allclose(traj.contact.field["pegs"], [list(PEG)], rtol=0, atol=0)
    obstacles = summary["obstacles"]
    assert obstacles["n_impacts"] >= 1 and max(obstacles["max_contact_force_N"]) > 0
    assert (tmp_path / "run" / "obstacles_path.png").stat().st_size > 0

    config = PAPER.replace({"obstacles.pegs": [PEG], "obstacles.mu": 0.2,
                            "solver.t_final": T_FINAL})  # fmt: skip
    expected = build_run(config).simulate()
    np.testing.assert_allclose(traj.x, expected.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        traj.contact.contact_force, expected.contact.contact_force, rtol=0, atol=1e-9
    )


@pytest.mark.parametrize("value", ["1,2", "a,b,c", ""])
def test_a_malformed_peg_list_is_a_usage_error(value, tmp_path, capsys):
    argv = ["simulate", "--design", "paper", "--set", f"obstacles.pegs={value}",
            "--out", str(tmp_path / "run")]  # fmt: skip
    assert main(argv) == 2
    assert "obstacles.pegs takes X,Y,R" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_a_peg_parameter_without_pegs_is_a_usage_error(tmp_path, capsys):
    argv = ["simulate", "--design", "paper", "--set", "obstacles.mu=0.3",
            "--out", str(tmp_path / "run")]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "obstacles.mu" in err and "no pegs" in err
    assert not (tmp_path / "run").exists()
