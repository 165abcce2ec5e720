"""examples/obstacle_aided.py: the figures of one obstacle-aided run (Figs. 12-15's analogues)
and the spread table, whose statistics are the sweep table's rows' (recomputed here with
numpy from the CSV files the example wrote)."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np
import pytest

from snake_control.config import PAPER
from snake_pin import SnakeDesign
from snake_pin.run_folder import run_outputs

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
import obstacle_aided as example  # noqa: E402

#: A 3-link Liljebäck robot whose head link is 0.1 mm from a peg that the leader-follower
#: turns into (as in tests/control/test_sweep_leaves.py): contact within the first 0.1 s.
_THREE = SnakeDesign(n_links=3, link_length=(0.14,) * 3, link_mass=(1.0,) * 3,
                     link_inertia=(0.0016,) * 3, c_t=(1.0,) * 3, c_n=(10.0,) * 3,
                     name="three", visual="box", link_width=0.042)  # fmt: skip
_THREE_RUN = {
    "robot.design": _THREE,
    "environment.kind": "isotropic",
    "environment.mu": 0.3,
    "environment.eps": 1e-3,  # [m/s]
    "controller.kind": "obstacle_aided",
    "obstacles.pegs": ((0.14, -0.0711, 0.05),),  # (x, y, R) [m]
    "start.theta_n0": 0.0,
    "start.p0": (0.0, 0.0),
    "solver.t_final": 0.05,  # [s]
    "solver.dt_sample": 0.01,  # [s]
    "solver.method": "RK45",
    "solver.rtol": 1e-6,
    "solver.atol": 1e-8,
}
#: The spread of the slow test: 2 x 2 (tolerances, nudges k of theta_N0 + k NUDGE) ...
_RTOLS, _NUDGES = (1e-6, 1e-7), (0, 1)
#: ... and of the fast one: 1 x 2.
_FAST_RTOLS = (1e-6,)


def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _check_spread(out: Path, n_runs: int) -> None:
    """spread_stats.csv and spread.md state numpy's statistics of spread.csv's ok rows."""
    rows = _read_csv(out / "spread.csv")
    assert len(rows) == n_runs and all(r["status"] == "ok" for r in rows)
    assert len({r["run_id"] for r in rows}) == n_runs
    stats = {r["figure"]: r for r in _read_csv(out / "spread_stats.csv")}
    assert tuple(stats) == example.SPREAD_COLUMNS
    md = (out / "spread.md").read_text(encoding="utf-8")
    for column in example.SPREAD_COLUMNS:
        v = np.array([float(r[column]) for r in rows])
        expected = {"n": v.size, "mean": np.mean(v), "min": np.min(v), "max": np.max(v),
                    "std": np.sqrt(np.mean((v - np.mean(v)) ** 2))}  # fmt: skip
        for name, value in expected.items():
            np.testing.assert_allclose(float(stats[column][name]), value, rtol=1e-12,
                                       atol=1e-15, err_msg=f"{column} {name}")  # fmt: skip
        assert f"| {column} | {v.size} | {np.mean(v):.6g} |" in md


def _check_figures(out: Path) -> None:
    for name in example.OBSTACLE_FIGURES:
        path = out / name
        assert path.stat().st_size > 1000, name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert name in run_outputs(out)


def test_the_figures_of_a_three_link_run(tmp_path):
    """The example's first step on a 3-link snake by a peg: the four figures, listed in the
    run folder's manifest, and the summary (one contact force per link)."""
    config = PAPER.replace(_THREE_RUN)
    summary = example.run_preset("three", config, tmp_path, progress=False)
    _check_figures(tmp_path)
    assert summary["max_contact_force_N"] is not None and len(summary["max_contact_force_N"]) == 3
    assert (tmp_path / "trajectory.npz").is_file() and (tmp_path / "summary.json").is_file()


@pytest.mark.slow
def test_the_spread_of_a_three_link_run(tmp_path, monkeypatch):
    """The example's second step on the 3-link snake: a 1 x 2 spread whose statistics are
    its table's; the rows are the tolerances and nudges; a second call resumes."""
    monkeypatch.setattr(example, "SPREAD_RTOLS", _FAST_RTOLS)
    monkeypatch.setattr(example, "SPREAD_NUDGES", _NUDGES)
    config = PAPER.replace(_THREE_RUN)
    example.run_spread("three", config, tmp_path, workers=1, progress=False)
    _check_spread(tmp_path, len(_FAST_RTOLS) * len(_NUDGES))
    rows = _read_csv(tmp_path / "spread.csv")
    got = sorted((float(r["solver.rtol"]), float(r["start.theta_n0"])) for r in rows)
    want = sorted((r, k * example.NUDGE) for r in _FAST_RTOLS for k in _NUDGES)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-18)
    before = (tmp_path / "spread.csv").read_text(encoding="utf-8")
    example.run_spread("three", config, tmp_path, workers=1, progress=False)
    assert (tmp_path / "spread.csv").read_text(encoding="utf-8") == before


def test_the_first_resolved_jam_is_a_rise_and_the_next_fall_of_mode():
    """first_resolved_jam: (the sample of mode's first rise with a later fall, that fall)."""
    from types import SimpleNamespace

    from snake_control.obstacle_figures import first_resolved_jam, jam_times

    t = np.arange(10) * 0.1
    mode = np.array([1, 0, 0, 1, 1, 0, 1, 1, 1, 1], dtype=float)  # at t = 0 does not count
    jam = np.array([0, 0, 1, 0, 0, 0, 1, 0, 0, 0], dtype=float)
    traj = SimpleNamespace(t=t, signals={"mode": mode, "jam": jam})
    detected, starts, ends = jam_times(traj)
    np.testing.assert_allclose(detected, [0.2, 0.6], rtol=0, atol=1e-15)
    np.testing.assert_allclose(starts, [0.3, 0.6], rtol=0, atol=1e-15)
    np.testing.assert_allclose(ends, [0.1, 0.5], rtol=0, atol=1e-15)
    assert first_resolved_jam(traj) == (3, 5)
    traj.signals = {"mode": np.array([0, 0, 1, 1], dtype=float)}
    traj.t = t[:4]
    assert first_resolved_jam(traj) is None
    assert jam_times(SimpleNamespace(t=t, signals=None))[0].size == 0


@pytest.mark.slow
def test_main_on_the_preset_writes_the_figures_and_the_spread(tmp_path, monkeypatch):
    """main() on liljeback2010-structured for 0.02 s with a 2 x 2 spread; then --overwrite
    and a non-empty --out refused (exit status 1)."""
    monkeypatch.setattr(example, "SPREAD_RTOLS", _RTOLS)
    monkeypatch.setattr(example, "SPREAD_NUDGES", _NUDGES)
    out = tmp_path / "run"
    argv = ["--t-final", "0.02", "--spread", "--out", str(out), "--no-progress"]
    assert example.main(argv) == 0
    _check_figures(out)
    _check_spread(out, len(_RTOLS) * len(_NUDGES))
    rows = _read_csv(out / "spread.csv")
    assert {float(r["solver.t_final"]) for r in rows} == {0.02}
    theta = example.scenario(example.PRESET).start.theta_n0
    got = sorted(float(r["start.theta_n0"]) - theta for r in rows)
    np.testing.assert_allclose(got, sorted([0.0, 0.0, 1e-6, 1e-6]), rtol=0, atol=1e-15)
    assert example.main(argv) == 1  # not empty, no --overwrite


def test_the_physical_models_spread_runs_over_time_steps(tmp_path, monkeypatch):
    """--contact physical: the preset with the physical model (its step budget scaled to
    1 / h), a spread over SPREAD_TIME_STEPS x nudges instead of the tolerances (each row's
    budget for its own step), and main() on 10 ms of it with a 2 x 1 spread."""
    config = example.preset_config(example.PRESET, 0.5, "physical")
    assert config.obstacles.model == "physical"
    assert config.solver.max_rhs == int(1.2 / config.obstacles.time_step * 0.5) + 10
    specs = example.spread_specs(config, nudges=(0, 1), time_steps=(1e-4, 5e-5))
    flats = [s.to_config().to_flat() for s in specs]
    got = sorted((f["obstacles.time_step"], f["solver.max_rhs"], f["solver.rtol"],
                  f["start.theta_n0"] - config.start.theta_n0) for f in flats)  # fmt: skip
    rtol = config.solver.rtol  # the paper model's tolerance is not an axis here
    want = sorted((h, int(1.2 / h * 0.5) + 10, rtol, k * example.NUDGE)
                  for h in (1e-4, 5e-5) for k in (0, 1))  # fmt: skip
    assert [g[:3] for g in got] == [w[:3] for w in want]
    np.testing.assert_allclose([g[3] for g in got], [w[3] for w in want], rtol=0, atol=1e-15)
    assert {f["obstacles.model"] for f in flats} == {"physical"}

    monkeypatch.setattr(example, "SPREAD_TIME_STEPS", (1e-4, 5e-5))
    monkeypatch.setattr(example, "SPREAD_NUDGES", (0,))
    out = tmp_path / "run"
    argv = ["--contact", "physical", "--t-final", "0.01", "--spread", "--no-figures",
            "--out", str(out), "--no-progress"]  # fmt: skip
    assert example.main(argv) == 0
    _check_spread(out, 2)
    rows = _read_csv(out / "spread.csv")
    assert sorted(float(r["obstacles.time_step"]) for r in rows) == [5e-5, 1e-4]
    assert "(time steps x nudged starts)" in (out / "spread.md").read_text(encoding="utf-8")
