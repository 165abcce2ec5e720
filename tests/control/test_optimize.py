"""The gait optimiser (snake_control.optimize): CMA-ES on analytic objectives through the
``evaluate`` hook (closed-form optima), one table row per evaluation, resume after an
interrupt, the named errors before any run, the CLI end to end."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("cma")

from snake_control import optimize as opt  # noqa: E402
from snake_control.errors import OptimizeError  # noqa: E402
from snake_control.experiments import NONDETERMINISTIC_COLUMNS, RunSpec  # noqa: E402
from snake_control.optimize_space import (  # noqa: E402
    FAILED,
    INFEASIBLE,
    MEASURES,
    VARIABLES,
    Bounds,
    Limits,
    Objective,
    SearchSpace,
    score,
)
from snake_pin.errors import OptionalDependencyError, SnakePinError  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]

# An analytic "simulation": speed peaks at alpha = 0.5, omega = 2, delta = 1.2; the cost of
# transport is 1 + (alpha - 0.3)^2 + (omega - 1)^2; the joint angle is alpha.
PEAK = {"alpha": 0.5, "omega": 2.0, "delta": 1.2}


def analytic_speed(a, w, d):
    return 0.1 - (a - 0.5) ** 2 - 0.01 * (w - 2.0) ** 2 - (d - 1.2) ** 2


def analytic_rows(specs):
    rows = []
    for s in specs:
        rows.append(
            {
                "run_id": s.run_id,
                VARIABLES["alpha"]: s.alpha,
                VARIABLES["omega"]: s.omega,
                VARIABLES["delta"]: s.delta,
                MEASURES["status"]: "ok",
                MEASURES["speed"]: analytic_speed(s.alpha, s.omega, s.delta),
                MEASURES["cot"]: 1.0 + (s.alpha - 0.3) ** 2 + (s.omega - 1.0) ** 2,
                MEASURES["joint_angle"]: s.alpha,
                MEASURES["torque"]: 0.1,
            }
        )
    return rows


SPACE = SearchSpace({"alpha": (0.05, 1.0), "omega": (0.5, 4.0), "delta": (0.2, 3.0)})


def test_finds_the_analytic_speed_optimum():
    res = opt.optimize(space=SPACE, budget=300, seed=3, evaluate=analytic_rows)
    got = res.best_gait
    np.testing.assert_allclose([got["alpha"], got["delta"]], [0.5, 1.2], atol=0.02)
    np.testing.assert_allclose(got["omega"], 2.0, atol=0.2)  # a 100 times flatter axis
    np.testing.assert_allclose(res.best_value, 0.1, atol=1e-3)
    assert res.feasible
    assert isinstance(res, opt.OptimizeResult)
    # the history's best-so-far never gets worse and ends at the best row's score
    best = res.history["best_so_far"].to_numpy()
    assert np.all(np.diff(best) <= 0)
    np.testing.assert_allclose(best[-1], -res.best_value, rtol=0, atol=1e-15)


def test_one_row_per_evaluation_with_the_optimiser_columns():
    res = opt.optimize(space=SPACE, budget=20, popsize=5, evaluate=analytic_rows)
    table = res.table
    assert len(table) == 20 == res.n_evaluations
    assert set(opt.OPTIMIZER_COLUMNS) <= set(table.columns)
    np.testing.assert_array_equal(table["generation"], np.repeat(np.arange(4), 5))
    np.testing.assert_array_equal(table["candidate"], np.tile(np.arange(5), 4))
    # the objective column is the score of each row, recomputed independently
    expected = -analytic_speed(
        table[VARIABLES["alpha"]], table[VARIABLES["omega"]], table[VARIABLES["delta"]]
    )
    np.testing.assert_allclose(table["objective"], expected, rtol=0, atol=1e-15)
    # every candidate within the bounds
    for name, b in SPACE.bounds:
        assert table[VARIABLES[name]].between(b.low, b.high).all()


def test_joint_angle_limit_is_respected():
    res = opt.optimize(
        space=SPACE,
        budget=300,
        seed=2,
        limits=Limits(max_joint_angle=0.3),
        evaluate=analytic_rows,
    )
    # constrained optimum: alpha on the limit, delta at the peak
    np.testing.assert_allclose(res.best_gait["alpha"], 0.3, atol=0.01)
    assert res.best_gait["alpha"] <= 0.3
    np.testing.assert_allclose(res.best_gait["delta"], 1.2, atol=0.03)
    assert res.feasible


def test_cheapest_gait_at_a_target_speed():
    # speed = 0.01 omega (the other variables do not change it): the band |v - 0.02| <=
    # 0.002 is omega in [1.8, 2.2]; the cost (omega - 1)^2 is least at its edge 1.8
    def rows(specs):
        out = analytic_rows(specs)
        for r, s in zip(out, specs, strict=True):
            r[MEASURES["speed"]] = 0.01 * s.omega
        return out

    objective = Objective("cot", target_speed=0.02, speed_tolerance=0.002)
    res = opt.optimize(space=SPACE, objective=objective, budget=300, seed=5, evaluate=rows)
    np.testing.assert_allclose(res.best_gait["alpha"], 0.3, atol=0.02)
    np.testing.assert_allclose(res.best_gait["omega"], 1.8, atol=0.02)
    np.testing.assert_allclose(res.best_value, 1.0 + 0.8**2, atol=0.01)
    assert res.feasible


def test_pareto_front_is_the_non_dominated_set():
    objective = Objective("pareto", n_front=2, speed_tolerance=0.005)
    res = opt.optimize(space=SPACE, objective=objective, budget=90, seed=1, evaluate=analytic_rows)
    assert sorted(res.table["stage"].unique()) == [0, 1, 2]
    front = res.front
    assert len(front) >= 2
    v = res.table[MEASURES["speed"]].to_numpy()
    c = res.table[MEASURES["cot"]].to_numpy()
    # brute force: a row is on the front iff no positive-speed row dominates it
    expected = [
        i
        for i in range(len(v))
        if v[i] > 0
        and not any(
            v[j] >= v[i] and c[j] <= c[i] and (v[j] > v[i] or c[j] < c[i])
            for j in range(len(v))
            if v[j] > 0
        )
    ]
    assert sorted(front.index) == sorted(expected)
    # the stage targets: v_max k / 3 of the fastest gait of stage 0
    v_max = res.best_value
    targets = res.table.groupby("stage")["target_speed_m_per_s"].first()
    np.testing.assert_allclose(targets.loc[[1, 2]], [v_max / 3, 2 * v_max / 3], rtol=1e-12)


def test_one_variable_and_a_start_point():
    space = SearchSpace({"delta": (0.2, 3.0)})  # alpha and omega stay the base's
    res = opt.optimize(
        {"alpha": 0.5, "omega": 2.0}, space, budget=60, start={"delta": 2.5}, evaluate=analytic_rows
    )
    np.testing.assert_allclose(res.best_gait["delta"], 1.2, atol=0.01)
    assert set(res.best_gait) == {"delta"}
    assert (res.table[VARIABLES["alpha"]] == 0.5).all()
    first = opt.optimize(space=space, budget=2, popsize=2, start={"delta": 2.5},
                         sigma0=1e-9, evaluate=analytic_rows)  # fmt: skip
    np.testing.assert_allclose(first.table[VARIABLES["delta"]], 2.5, atol=1e-6)  # starts where told


def test_search_does_not_depend_on_numpy_global_rng():
    def noisy(specs):
        np.random.seed(len(specs))  # noqa: NPY002 (someone else's use of the global one)
        np.random.rand(7)  # noqa: NPY002
        return analytic_rows(specs)

    a = opt.optimize(space=SPACE, budget=40, seed=4, evaluate=analytic_rows)
    b = opt.optimize(space=SPACE, budget=40, seed=4, evaluate=noisy)
    pd.testing.assert_frame_equal(a.table, b.table)


def test_scores_rank_infeasible_and_failed_runs_last():
    limits = Limits(max_torque=1.0)
    base = {
        MEASURES["status"]: "ok",
        MEASURES["speed"]: 0.05,
        MEASURES["cot"]: 3.0,
        MEASURES["joint_angle"]: 0.5,
        MEASURES["torque"]: 0.5,
    }
    assert score(base, limits).value == -0.05
    over = {**base, MEASURES["torque"]: 1.5}
    np.testing.assert_allclose(score(over, limits).value, INFEASIBLE + 0.5, rtol=1e-15)
    assert score({**base, MEASURES["status"]: "diverged"}, limits).value == FAILED
    band = score({**base, MEASURES["speed"]: 0.07}, limits, target=0.05, tolerance=0.01)
    np.testing.assert_allclose(band.value, INFEASIBLE + 0.01 / 0.05, rtol=1e-12)
    assert score(base, limits, target=0.05, tolerance=0.01).value == 3.0


# ---------------------------------------------------------------------------- errors


def never(specs):
    raise AssertionError("a run started")


@pytest.mark.parametrize(
    "bounds",
    [
        {"alpha": (0.5, 0.5)},
        {"alpha": (0.6, 0.5)},
        {"omega": (math.nan, 2.0)},
        {"omega": (1.0, math.inf)},
        {"delta": (-math.inf, 1.0)},
    ],
)
def test_bad_bounds_are_named_errors(bounds):
    with pytest.raises(OptimizeError, match="low < high|finite"):
        opt.optimize(space=bounds, evaluate=never)
    with pytest.raises(OptimizeError):
        SearchSpace(bounds)


def test_empty_search_space_and_unknown_variable():
    with pytest.raises(OptimizeError, match="empty"):
        SearchSpace({})
    with pytest.raises(OptimizeError, match="empty"):
        opt.optimize(space={}, evaluate=never)
    with pytest.raises(OptimizeError, match="unknown variable 'k_p'"):
        SearchSpace({"k_p": (1.0, 2.0)})
    with pytest.raises(OptimizeError, match="low < high"):
        Bounds(2.0, 1.0)


@pytest.mark.parametrize("budget", [0, 1, -3, 2.5, True])
def test_bad_budget(budget):
    with pytest.raises(OptimizeError, match="budget"):
        opt.optimize(space=SPACE, budget=budget, evaluate=never)


def test_budget_too_small_for_the_front():
    with pytest.raises(OptimizeError, match="too small"):
        opt.optimize(
            space=SPACE, objective=Objective("pareto", n_front=4), budget=9, evaluate=never
        )


@pytest.mark.parametrize("path", ["circle:0,0,2", "waypoints:0,0;1,0;1,1"])
@pytest.mark.parametrize("objective", ["speed", Objective("cot", target_speed=0.05), "pareto"])
def test_objective_on_a_path_it_cannot_measure(path, objective):
    with pytest.raises(OptimizeError, match="straight path"):
        opt.optimize({"path": path}, space=SPACE, objective=objective, evaluate=never)


def test_other_bad_options():
    with pytest.raises(OptimizeError, match="target_speed"):
        Objective("cot")
    with pytest.raises(OptimizeError, match="unknown objective"):
        Objective("fastest")
    with pytest.raises(OptimizeError, match="max_torque"):
        Limits(max_torque=0.0)
    with pytest.raises(OptimizeError, match="outside its bounds"):
        opt.optimize(space=SPACE, start={"alpha": 2.0, "omega": 1, "delta": 1}, evaluate=never)
    with pytest.raises(OptimizeError, match="not a variable"):
        opt.optimize(space={"alpha": (0.1, 1.0)}, start={"omega": 1.0}, evaluate=never)
    assert issubclass(OptimizeError, SnakePinError)


def test_missing_cma_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "cma", None)
    with pytest.raises(OptionalDependencyError, match=r"snake-pin\[optimize\]"):
        opt.optimize(space=SPACE, budget=4, evaluate=never)


def test_gaits_optimize_is_lazy():
    code = (
        "import sys, snake_control.gaits as g\n"
        "assert 'cma' not in sys.modules and 'snake_control.optimize' not in sys.modules\n"
        "from snake_control.optimize import optimize\n"
        "assert g.optimize is optimize\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# ---------------------------------------------------------------------------- the engine

BASE = {"t_final": 1.0, "dt_sample": 0.05}
SMALL = SearchSpace({"alpha": (0.2, 0.6), "delta": (0.5, 2.5)})


def test_resume_after_an_interrupt_gives_the_uninterrupted_result(tmp_path, monkeypatch):
    from snake_control.experiments import runner

    whole = opt.optimize(BASE, SMALL, budget=8, popsize=4, out=tmp_path / "a" / "o.csv")
    real = runner.run_one
    calls = []

    def interrupted(spec):
        calls.append(spec.run_id)
        if len(calls) == 6:
            raise KeyboardInterrupt
        return real(spec)

    monkeypatch.setattr(runner, "run_one", interrupted)
    with pytest.raises(KeyboardInterrupt):
        opt.optimize(BASE, SMALL, budget=8, popsize=4, out=tmp_path / "b" / "o.csv")
    saved = pd.read_csv(tmp_path / "b" / "o.csv")
    assert len(saved) == 4  # the first generation's table was written
    calls.clear()
    monkeypatch.setattr(runner, "run_one", lambda spec: (calls.append(1), real(spec))[1])
    again = opt.optimize(BASE, SMALL, budget=8, popsize=4, out=tmp_path / "b" / "o.csv")
    assert len(calls) == 3  # runs 6, 7, 8 only: the first five are in the journal
    drop = list(NONDETERMINISTIC_COLUMNS)
    pd.testing.assert_frame_equal(whole.table.drop(columns=drop), again.table.drop(columns=drop))
    assert whole.best_gait == again.best_gait
    assert len(pd.read_csv(tmp_path / "b" / "o.csv")) == 8
    # each row is the engine's run of its gait: alpha and delta set, the rest the base's
    row = again.table.iloc[0]
    assert row["solver.t_final"] == 1.0 and row[VARIABLES["omega"]] == RunSpec().omega


def test_any_environment_with_a_model_error():
    base = {"t_final": 1.0, "environment": "coulomb", "model_c_n_scale": 1.3}
    res = opt.optimize(base, SMALL, budget=2, popsize=2)
    assert list(res.table["status"]) == ["ok", "ok"]
    assert (res.table["environment.kind"] == "coulomb").all()
    assert (res.table["model.c_n_scale"] == 1.3).all()


def test_cli_end_to_end(tmp_path):
    from snake_control.cli import main

    out = tmp_path / "run"
    args = ["optimize", "--out", str(out), "--budget", "4", "--popsize", "2", "--t-final", "1"]
    args += ["--bounds", "alpha=0.2:0.6", "--bounds", "delta_deg=40:140", "--quiet"]
    assert main(args) == 0
    best = json.loads((out / "best_gait.json").read_text())
    table = pd.read_csv(out / "optimize.csv")
    assert len(table) == 4
    assert set(best["gait"]) == {"alpha", "delta"}
    row = table.loc[table["objective"].idxmin()]
    np.testing.assert_allclose(best["gait"]["alpha"], row[VARIABLES["alpha"]], rtol=1e-15)
    assert (out / "convergence.png").stat().st_size > 1000
    # a second run into the same folder resumes (same table, no new run)
    assert main(args) == 0
    pd.testing.assert_frame_equal(
        pd.read_csv(out / "optimize.csv").drop(columns=["wall_time_s"]),
        table.drop(columns=["wall_time_s"]),
    )


def test_overwrite_after_a_killed_search(tmp_path):
    """A killed search (SIGKILL, out of memory) leaves its journal's lock file (the OS
    releases the lock, the file stays): it is the search's own file, so --overwrite
    removes it with the others instead of refusing the folder as holding foreign files."""
    from snake_control.cli import main
    from snake_control.experiments.files import lock_path

    out = tmp_path / "run"
    args = ["optimize", "--out", str(out), "--budget", "2", "--popsize", "2", "--t-final", "1"]
    args += ["--bounds", "alpha=0.2:0.6", "--quiet"]
    assert main(args) == 0
    lock = lock_path(out / "optimize.runs.csv")
    assert not lock.exists()  # a search that ends removes it
    lock.touch()  # what a killed search leaves: an empty file
    assert main([*args, "--overwrite"]) == 0
    assert not lock.exists()
    assert len(pd.read_csv(out / "optimize.csv")) == 2


@pytest.mark.slow
def test_dask_search_equals_the_sequential_one(tmp_path):
    pytest.importorskip("distributed")
    a = opt.optimize(BASE, SMALL, budget=4, popsize=2)
    b = opt.optimize(BASE, SMALL, budget=4, popsize=2, executor="dask", n_workers=1)
    drop = list(NONDETERMINISTIC_COLUMNS)
    pd.testing.assert_frame_equal(a.table.drop(columns=drop), b.table.drop(columns=drop))


@pytest.mark.slow
def test_bench_quick_smoke(tmp_path):
    sys.path.insert(0, str(ROOT))
    from benchmarks import bench_optimize

    assert bench_optimize.main(["--quick", "--json", str(tmp_path / "b.json")]) == 0
    numbers = json.loads((tmp_path / "b.json").read_text())
    assert numbers["n_evaluations"] == 8 and numbers["plain_sweep"]["n_runs"] == 8
    assert numbers["evaluations_per_s"] > 0 and numbers["plain_sweep"]["runs_per_s"] > 0


@pytest.mark.parametrize(
    "bad",
    [
        ["--bounds", "alpha=1:0.5"],
        ["--bounds", "omega=nan:2"],
        ["--budget", "0"],
        ["--set", "path=circle:0,0,2"],
        ["--objective", "cot"],  # no --target-speed
    ],
)
def test_cli_errors_before_any_run(tmp_path, bad, capsys):
    from snake_control.cli import main

    out = tmp_path / "run"
    assert main(["optimize", "--out", str(out), *bad]) == 1
    assert "error" in capsys.readouterr().err
    assert not out.exists()  # refused before the run folder is made
