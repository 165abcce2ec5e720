"""Tests of snake_control.experiments: specs, run_id, grid, run_one, executors, CSV resume, TOML."""

from __future__ import annotations

import csv
import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import snake_control.errors
import snake_pin
from snake_control.experiments import (
    COLUMNS,
    NONDETERMINISTIC_COLUMNS,
    OUTCOME_COLUMNS,
    PARAMETER_COLUMNS,
    ExperimentError,
    RunSpec,
    deterministic,
    from_list,
    grid,
    read_csv,
    read_sweep,
    run_experiments,
    run_one,
    sweep_specs,
    write_csv,
)
from snake_control.experiments import report as ex_report
from snake_control.experiments import runner as runner_module
from snake_control.experiments.columns import OBSTACLE_COLUMNS
from snake_control.experiments.table import read_rows, rows_of

ROOT = Path(__file__).resolve().parents[2]
SMALL_TOML = ROOT / "examples" / "sweeps" / "small.toml"
T_SHORT = 2.0  # [s] duration of the test runs

# The simulator calls a run diverged when a state entry reaches this size [m].
_LIMIT = getattr(snake_pin.simulation, "_DIVERGENCE_LIMIT", 1e6)


def _specs() -> list[RunSpec]:
    """Four short, different runs (two designs, gains, an initial shape)."""
    base = RunSpec(t_final=T_SHORT, settle_time=1.0)
    return [
        base.replace(k_theta_p=50.0, k_theta_d=50.0),
        base,
        base.replace(design="tapered6", alpha_deg=20.0),
        base.replace(q0=(0.1, -0.1, 0.2), theta_n0=0.0),
    ]


def _strip(rows) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in NONDETERMINISTIC_COLUMNS} for r in rows]


def assert_same_runs(a: pd.DataFrame, b: pd.DataFrame) -> None:
    """Bit-identical deterministic columns (values, dtypes, order), wall time aside."""
    pd.testing.assert_frame_equal(deterministic(a), deterministic(b), check_exact=True)


def _count_runs(monkeypatch) -> list[str]:
    """Record the run_id of every run executed in this process."""
    calls: list[str] = []
    real = runner_module.run_one
    monkeypatch.setattr(runner_module, "run_one", lambda s: calls.append(s.run_id) or real(s))
    return calls


@pytest.fixture(scope="module")
def sequential_table() -> pd.DataFrame:
    return run_experiments(_specs(), progress=False)


@pytest.fixture(scope="module")
def sequential_rows(sequential_table) -> list[dict]:
    return rows_of(sequential_table)


# --------------------------------------------------------------------------- specs


def test_defaults_are_the_papers_scenario():
    s = RunSpec()
    assert s.design == "paper" and s.n_links == 4
    assert (s.k_p, s.k_d, s.k_theta_p, s.k_theta_d) == (5.0, 5.0, 500.0, 500.0)
    assert s.alpha == pytest.approx(math.radians(30)) and s.omega == pytest.approx(math.pi)
    assert s.delta == pytest.approx(math.radians(120)) and s.look_ahead == 3.0
    assert s.theta_n0 == pytest.approx(math.pi / 2) and s.p0 == (0.0, 1.0) and s.q0 is None
    assert s.settle == s.t_final / 2


def test_run_id_is_stable_and_parameter_sensitive():
    a, b = RunSpec(k_theta_p=100), RunSpec(k_theta_p=100.0)
    assert a.run_id == b.run_id and a == b
    assert len(a.run_id) == 16 and int(a.run_id, 16) >= 0
    ids = {
        RunSpec().run_id,
        a.run_id,
        RunSpec(alpha=0.6).run_id,
        RunSpec(p0=(0.0, 1.5)).run_id,
        RunSpec(q0=(0.0, 0.0, 0.0)).run_id,  # explicit zeros differ from None
        RunSpec(design="tapered6").run_id,
        RunSpec(design=snake_pin.PAPER_DESIGN).run_id,
        RunSpec(max_rhs=10).run_id,
        RunSpec(method="RK45").run_id,
    }
    assert len(ids) == 9
    # the same id in a fresh interpreter (hash of a canonical JSON, not Python's hash())
    code = (
        "from snake_control.experiments import RunSpec; import snake_pin; "
        "print(RunSpec(k_theta_p=100).run_id, RunSpec(design=snake_pin.PAPER_DESIGN).run_id)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == [a.run_id, RunSpec(design=snake_pin.PAPER_DESIGN).run_id]


def test_spec_roundtrips_through_its_row_parameters():
    design = snake_pin.PAPER_DESIGN.replace(c_n=8.0)
    for spec in (RunSpec(), RunSpec(design=design, q0=(0.1, 0.2, -0.3), p0=(1.0, 2.0))):
        params = spec.row_parameters()
        assert tuple(params) == PARAMETER_COLUMNS
        again = RunSpec.from_dict(params)
        assert again == spec and again.run_id == spec.run_id


def test_grid_is_the_cartesian_product():
    specs = grid(
        None,
        {"controller.gait.alpha_deg": [20.0, 30.0], "controller.gait.omega": [1.0, 2.0, 3.0],
         "solver.t_final": [5.0]},
    )  # fmt: skip
    assert len(specs) == 6
    got = [(round(math.degrees(s.alpha), 9), s.omega) for s in specs]
    assert got == [(a, w) for a in (20.0, 30.0) for w in (1.0, 2.0, 3.0)]
    assert all(s.t_final == 5.0 and s.k_theta_p == 500.0 for s in specs)
    assert len({s.run_id for s in specs}) == 6


def test_grid_base_and_linked_axes():
    base = RunSpec(t_final=7.0, design="tapered6")
    gains = "controller.heading.k_theta_p,controller.heading.k_theta_d"
    specs = grid(base, {gains: [10.0, (20.0, 30.0)], "controller.gait.delta_deg": [90.0]})
    assert [(s.k_theta_p, s.k_theta_d) for s in specs] == [(10.0, 10.0), (20.0, 30.0)]
    assert all(s.t_final == 7.0 and s.design == "tapered6" for s in specs)
    assert specs[0].delta == pytest.approx(math.pi / 2)
    assert grid(base) == [base]
    assert grid({"solver.t_final": 3.0}, {"controller.tracking.k_p": [1.0]})[0].t_final == 3.0


def test_from_list():
    specs = from_list(
        [{"controller.tracking.k_p": 2.0}, {"start.p0_y": -1.0}], base=RunSpec(t_final=4.0)
    )
    assert specs[0].k_p == 2.0 and specs[1].p0 == (0.0, -1.0)
    assert all(s.t_final == 4.0 for s in specs)


@pytest.mark.parametrize(
    "call",
    [
        lambda: grid(None, {"controller.heading.k_theta": [1.0]}),
        lambda: grid(None, {"controller.heading.k_theta_p,gain_x": [1.0]}),
        lambda: RunSpec.from_dict({"gain_x": 1.0}),
        lambda: from_list([{"controller.tracking.k_p": 1.0}, {"gain_x": 2.0}]),
        lambda: sweep_specs({"base": {"solver.t_final": 1.0}, "grid": {"gain_x": [1.0]}}),
        lambda: sweep_specs({"base": {"gain_x": 1.0}}),
    ],
)
def test_unknown_parameter_is_named(call):
    with pytest.raises(ExperimentError, match="gain_x|k_theta") as info:
        call()
    assert isinstance(info.value, snake_pin.SnakePinError)
    assert info.value.parameter in ("gain_x", "controller.heading.k_theta")


def test_a_mistyped_dotted_key_from_python_names_the_nearest_dotted_keys():
    with pytest.raises(ExperimentError, match="nearest: controller.gait.alpha") as info:
        RunSpec.from_dict({"controller.gait.alpah": 0.4})
    assert info.value.parameter == "controller.gait.alpah"
    assert RunSpec.from_dict({"controller.gait.alpha": 0.4}) == RunSpec(alpha=0.4)


def test_unknown_parameter_in_toml(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(
        '[base]\nsolver.t_final = 1.0\n[grid]\n"controller.heading.k_thetap" = [1.0, 2.0]\n'
    )
    with pytest.raises(
        ExperimentError, match="k_thetap.*nearest: controller.heading.k_theta_p"
    ) as info:
        read_sweep(path)
    assert info.value.parameter == "controller.heading.k_thetap"
    path.write_text("[bases]\nsolver.t_final = 1.0\n")
    with pytest.raises(ExperimentError, match="bases"):
        read_sweep(path)
    path.write_text("[base\n")
    with pytest.raises(ExperimentError, match="TOML"):
        read_sweep(path)


@pytest.mark.parametrize(
    ("table", "old", "dotted"),
    [
        ("[base]\nt_final = 1.0\n", "t_final", "solver.t_final"),
        ("[base]\nalpha_deg = 20.0\n", "alpha_deg", "controller.gait.alpha_deg"),
        ("[grid]\nk_p = [1.0, 2.0]\n", "k_p", "controller.tracking.k_p"),
        ('[grid]\n"k_theta_p,k_theta_d" = [1.0]\n', "k_theta_p", "controller.heading.k_theta_p"),
        ("[grid]\nmodel_mass_scale = [1.5]\n", "model_mass_scale", "model.mass_scale"),
        ("[[runs]]\nsettle_time = 1.0\n", "settle_time", "metrics.settle_time"),
        ("[[runs]]\np0_y = 2.0\n", "p0_y", "start.p0_y"),
        ("[[runs]]\nenvironment = 'water'\n", "environment", "environment.kind"),
    ],
)
def test_an_old_flat_key_in_a_sweep_file_names_its_dotted_key(tmp_path, table, old, dotted):
    path = tmp_path / "old.toml"
    path.write_text(table)
    with pytest.raises(ExperimentError, match="old flat name") as info:
        read_sweep(path)
    assert f"its dotted key is {dotted!r}" in str(info.value)
    assert info.value.parameter == old


def test_unquoted_nested_toml_keys_are_the_quoted_dotted_keys(tmp_path):
    quoted = tmp_path / "quoted.toml"
    quoted.write_text(
        '[base]\n"solver.t_final" = 3.0\n"controller.gait.alpha_deg" = 20.0\n'
        '"start.p0" = [0.5, 1.5]\n"robot.design" = "tapered6"\n'
        '[grid]\n"controller.heading.k_theta_p,controller.heading.k_theta_d" = [50.0, 80.0]\n'
        '"environment.kind" = ["viscous", "water"]\n'
        '[[runs]]\n"controller.tracking.k_p" = 2.0\n"start.p0_y" = -1.0\n'
    )
    unquoted = tmp_path / "unquoted.toml"  # dotted keys, sub-tables and inline tables
    unquoted.write_text(
        "[base]\nsolver.t_final = 3.0\nstart.p0 = [0.5, 1.5]\nrobot = { design = 'tapered6' }\n"
        "[base.controller.gait]\nalpha_deg = 20.0\n"
        "[grid]\n'controller.heading.k_theta_p,controller.heading.k_theta_d' = [50.0, 80.0]\n"
        "environment.kind = ['viscous', 'water']\n"
        "[[runs]]\ncontroller.tracking.k_p = 2.0\n[runs.start]\np0_y = -1.0\n"
    )
    specs = read_sweep(quoted)[1]
    assert read_sweep(unquoted)[1] == specs and len(specs) == 5
    assert all(s.t_final == 3.0 and s.design == "tapered6" for s in specs)
    assert all(s.alpha == pytest.approx(math.radians(20.0), abs=1e-15) for s in specs)
    assert [(s.k_theta_p, s.environment) for s in specs[:4]] == [
        (50.0, "viscous"), (50.0, "water"), (80.0, "viscous"), (80.0, "water")
    ]  # fmt: skip
    assert specs[4].k_p == 2.0 and specs[4].p0 == (0.5, -1.0)


def test_a_key_the_sweep_refuses_is_named_with_the_reason(tmp_path):
    path = tmp_path / "urdf.toml"
    path.write_text("[base]\nrobot.urdf = 'snake.urdf'\n")
    with pytest.raises(ExperimentError, match="cannot change: a sweep's robot is robot.design"):
        read_sweep(path)
    path.write_text("[base]\nrobot.head = 'link_0'\n")  # sweepable: its value is checked
    with pytest.raises(ExperimentError, match="robot.head must be one of") as info:
        read_sweep(path)
    assert info.value.parameter == "robot.head"


@pytest.mark.parametrize(
    ("config", "dotted"),
    [
        ({"base": {"solver.rtol": 1e-300}}, "solver.rtol"),
        ({"base": {"controller.gait.alpha_deg": -3.0}}, "controller.gait.alpha"),
        ({"grid": {"start.p0_y": ["x"]}}, "start.p0"),
        ({"runs": [{"start.q0": [1.0]}]}, "start.q0"),
        ({"base": {"environment": {"kind": "lava"}}}, "environment.kind"),
    ],
)
def test_a_bad_value_in_a_sweep_names_its_dotted_key(tmp_path, config, dotted):
    with pytest.raises(ExperimentError) as info:
        sweep_specs(config)
    assert info.value.parameter == dotted and str(info.value).startswith(f"{dotted}: ")


def test_parameter_columns_are_the_configuration_leaves_in_tree_order():
    from snake_control.config import RunConfig

    expected = []
    for key in RunConfig.keys():
        if key == "start.p0":  # a 2-vector: one column per coordinate
            expected += ["start.p0_x", "start.p0_y"]
        elif key != "robot.urdf":  # the one leaf a sweep refuses (test_sweep_leaves.py)
            expected.append(key)
    expected += ["metrics.settle_time", "metrics.path_tolerance"]  # measured, not run
    assert PARAMETER_COLUMNS == tuple(expected)


def test_each_parameter_column_holds_its_configuration_leaf():
    spec = RunSpec(environment="water", current_y=0.02, k_p=4.0, alpha=0.4, q0=(0.1, 0.2, 0.3),
                   p0=(1.5, -2.5), guidance="ilos", sigma=0.03, max_rhs=10**6)  # fmt: skip
    row = spec.row_parameters()
    leaves = spec.to_config().to_flat()
    assert (row["start.p0_x"], row["start.p0_y"]) == tuple(leaves["start.p0"])
    assert row["start.q0"] == "[0.1, 0.2, 0.3]" and tuple(leaves["start.q0"]) == (0.1, 0.2, 0.3)
    assert row["obstacles.pegs"] == "[]" and leaves["obstacles.pegs"] == ()  # JSON text
    checked = 0
    for column, value in row.items():
        if column in leaves and value is not None and column not in ("start.q0", "obstacles.pegs"):
            assert value == leaves[column], column
            checked += 1
    assert checked >= 20
    assert row["controller.gait.alpha"] == 0.4 and row["environment.current_y"] == 0.02
    assert row["controller.guidance.sigma"] == 0.03 and row["solver.max_rhs"] == 10**6


def test_a_resumed_table_round_trips_to_the_same_runs(tmp_path, sequential_table, monkeypatch):
    path = write_csv(sequential_table, tmp_path / "t.csv")
    header, rows, dropped = read_rows(path)
    assert header == list(COLUMNS) and dropped == 0 and len(rows) == 4
    params = [{c: r[c] for c in PARAMETER_COLUMNS} for r in rows]
    # a row's parameters are a valid [[runs]] entry (dotted keys, start.q0 as JSON text)
    again = from_list(params)
    assert [s.run_id for s in again] == [r["run_id"] for r in rows]
    assert again == _specs()
    calls = _count_runs(monkeypatch)
    resumed = run_experiments(again, out=path, progress=False)
    assert calls == [] and resumed.attrs == {"n_run": 0, "n_resumed": 4}


@pytest.mark.parametrize(
    ("changes", "name"),
    [
        ({"t_final": -1.0}, "t_final"),
        ({"k_p": 0.0}, "k_p"),
        ({"alpha": -0.1}, "alpha"),
        ({"omega": math.nan}, "omega"),
        ({"p0": (1.0,)}, "p0"),
        ({"q0": (0.0, 0.0)}, "q0"),
        ({"dt_sample": 5.0, "t_final": 1.0}, "dt_sample"),
        ({"method": "Euler"}, "method"),
        ({"settle_time": 30.0}, "settle_time"),
        ({"max_rhs": 0}, "max_rhs"),
        ({"k_d": True}, "k_d"),
        ({"design": 3}, "design"),
    ],
)
def test_invalid_values(changes, name):
    with pytest.raises(ExperimentError) as info:
        RunSpec.from_dict(changes)
    assert info.value.parameter == name


def test_unknown_design_name():
    with pytest.raises(snake_pin.DesignNotFoundError, match="uniform10"):
        RunSpec(design="nope")


def test_bad_executor_arguments():
    with pytest.raises(ExperimentError, match="executor"):
        run_experiments([RunSpec()], executor="threads")
    with pytest.raises(ExperimentError, match="n_workers"):
        run_experiments([RunSpec()], executor="processes", n_workers=0)


# --------------------------------------------------------------------------- runs


def test_run_one_row(sequential_rows):
    row = sequential_rows[1]
    spec = _specs()[1]
    assert _strip([run_one(spec)]) == _strip([row])  # run_one gives the table's row
    assert row["run_id"] == spec.run_id and row["status"] == "ok"
    assert row["error"] is None and row["diverged"] is False
    assert row["t_stop_s"] == T_SHORT and row["n_rhs"] > 0
    for name in OUTCOME_COLUMNS:  # all present; the metrics' names have not drifted
        if name not in (
            "path_convergence_time_s",
            "final_to_initial_cross_track_ratio",
            "path_laps",  # None on an open path
            "cost_of_transport_dimensionless",  # None until the CM progresses along the path
            "cost_of_transport_after_settle_dimensionless",  # likewise, after settle
            *OBSTACLE_COLUMNS,  # without obstacles: None but the x displacement
        ):
            assert isinstance(row[name], float), name
    assert row["n_impacts"] is None and row["jams_detected"] is None  # no pegs, no jams
    dx = row["distance_x_m"]
    assert isinstance(dx, float) and row["mean_velocity_x_m_per_s"] == dx / T_SHORT
    assert row["head_settle_s"] == 1.0
    assert row["initial_cross_track_error_m"] == 1.0
    # values, not only types: from the straight snake at rest the joint errors solve
    # e'' + 5 e' + 5 e = 0 with e(0) = S(0), e'(0) = S'(0), S the paper's gait, so the
    # largest after 1 s (0.05 s samples) is known in closed form
    t = np.arange(20, 41) * 0.05
    phases = np.arange(3) * math.radians(120.0)
    e0, de0 = math.radians(30.0) * np.sin(phases), math.radians(30.0) * math.pi * np.cos(phases)
    r1, r2 = (-5.0 + math.sqrt(5.0)) / 2, (-5.0 - math.sqrt(5.0)) / 2
    b = (de0 - r1 * e0) / (r2 - r1)
    e = (e0 - b) * np.exp(r1 * t[:, None]) + b * np.exp(r2 * t[:, None])
    assert row["max_joint_error_after_settle_rad"] == pytest.approx(np.abs(e).max(), abs=1e-7)
    assert row["wall_time_s"] > 0
    assert all(isinstance(v, (str, float, int, bool, type(None))) for v in row.values())


def test_table_is_a_typed_dataframe(sequential_table):
    t = sequential_table
    assert isinstance(t, pd.DataFrame) and tuple(t.columns) == COLUMNS
    assert list(t["run_id"]) == [s.run_id for s in _specs()]
    assert t["controller.heading.k_theta_p"].dtype == "float64" and t["n_rhs"].dtype == "Int64"
    assert t["diverged"].dtype == bool and isinstance(t["status"].dtype, pd.StringDtype)
    assert list(t["status"]) == ["ok"] * 4 and t["error"].isna().all()
    assert t.attrs == {"n_run": 4, "n_resumed": 0}
    assert t["max_head_error_after_settle_rad"].between(0.0, 2.0).all()


def test_processes_give_identical_rows(sequential_table):
    table = run_experiments(_specs(), executor="processes", n_workers=2, progress=False)
    assert table.attrs["n_run"] == 4
    assert_same_runs(table, sequential_table)


@pytest.mark.slow
def test_dask_gives_identical_rows(sequential_table):
    pytest.importorskip("dask")
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        table = run_experiments(_specs(), executor="dask", client=client, progress=False)
    assert_same_runs(table, sequential_table)


def test_missing_dask_is_reported(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(snake_pin.OptionalDependencyError, match="dask"):
        run_experiments([RunSpec(t_final=1.0)], executor="dask", progress=False)


def test_failing_runs_are_recorded_and_do_not_stop_the_others():
    ok = RunSpec(t_final=T_SHORT)
    # a CM placed just below the simulator's divergence limit, heading along the
    # path: it crosses the limit within the run -> SimulationError "diverged"
    diverging = ok.replace(theta_n0=0.0, p0=(_LIMIT - 1e-3, 0.0))
    # a very heavy head makes sum(beta) -> 0: the compensator (29) becomes so stiff
    # that the run would take minutes; its evaluation budget stops it
    heavy = snake_pin.PAPER_DESIGN.replace(
        link_mass=(0.3, 0.3, 0.3, 3e5), link_inertia=(0.0016, 0.0016, 0.0016, 1.6e3)
    )
    stiff = ok.replace(design=heavy, max_rhs=300)
    table = run_experiments([diverging, ok, stiff], progress=False)
    rows = rows_of(table)
    assert [r["status"] for r in rows] == ["diverged", "ok", "error"]
    assert rows[0]["diverged"] is True and "diverged at t" in rows[0]["error"]
    assert 0 < rows[0]["t_stop_s"] < T_SHORT
    # simulate checks the budget at accepted steps: the count stops within a step of it
    assert "RunBudgetError" in rows[2]["error"] and 300 < rows[2]["n_rhs"] <= 300 + 15 + 5
    assert all(rows[i][c] is None for i in (0, 2) for c in OUTCOME_COLUMNS)
    assert _strip([rows[1]]) == _strip([run_one(ok)])
    # also from worker processes
    again = run_experiments([diverging, stiff], executor="processes", n_workers=2, progress=False)
    assert_same_runs(again, table.iloc[[0, 2]].reset_index(drop=True))


def test_unexpected_exception_is_recorded(monkeypatch):
    def boom(*args, **kwargs):
        raise ZeroDivisionError("boom")

    from snake_control.config import tree  # the one caller of snake_pin.simulate

    monkeypatch.setattr(tree, "simulate", boom)
    row = run_one(RunSpec(t_final=1.0))
    assert row["status"] == "error" and row["error"] == "ZeroDivisionError: boom"


def test_rows_follow_spec_order_and_duplicates_run_once(monkeypatch):
    calls = _count_runs(monkeypatch)
    a, b = RunSpec(t_final=1.0), RunSpec(t_final=1.0, k_p=3.0)
    table = run_experiments([b, a, b], progress=False)
    assert list(table["run_id"]) == [b.run_id, a.run_id, b.run_id]
    assert sorted(calls) == sorted([a.run_id, b.run_id])


# --------------------------------------------------------------------------- CSV / resume


def test_resume_runs_only_new_specs(tmp_path, monkeypatch, capsys):
    out = tmp_path / "sub" / "table.csv"
    specs = [RunSpec(t_final=1.5, k_theta_p=k, k_theta_d=k) for k in (50.0, 200.0, 800.0, 3200.0)]
    first = run_experiments(specs[:3], out=out, progress=True)
    err = capsys.readouterr().err
    assert "3/3" in err and "nan" not in err  # tqdm's bar
    assert first.attrs["n_run"] == 3 and len(read_csv(out)) == 3

    calls = _count_runs(monkeypatch)
    second = run_experiments(specs, out=out, resume=True, progress=False)
    assert calls == [specs[3].run_id]
    assert second.attrs == {"n_run": 1, "n_resumed": 3}
    # read back exactly, wall time included
    pd.testing.assert_frame_equal(second.iloc[:3], first, check_exact=True)
    saved = read_csv(out)
    assert len(saved) == 4 and set(saved["run_id"]) == {s.run_id for s in specs}
    pd.testing.assert_frame_equal(saved.iloc[:3], first, check_exact=True)

    # a partly written last line (killed mid-write) is dropped and redone
    with open(out, "a", newline="") as fh:
        fh.write(specs[0].run_id[:5] + ",paper,5.0")
    calls.clear()
    third = run_experiments(specs, out=out, progress=False)
    assert calls == []
    pd.testing.assert_frame_equal(third, second, check_exact=True)
    with open(out, newline="") as fh:
        assert len(list(csv.reader(fh))) == 5  # header + 4 rows

    # resume=False starts afresh
    calls.clear()
    run_experiments(specs[:1], out=out, resume=False, progress=False)
    assert calls == [specs[0].run_id] and len(read_csv(out)) == 1


def test_csv_keeps_types_exactly(tmp_path, sequential_table):
    path = write_csv(sequential_table, tmp_path / "t.csv")
    back = read_csv(path)
    pd.testing.assert_frame_equal(back, sequential_table, check_exact=True)
    assert list(back["robot.design"]) == ["paper", "paper", "tapered6", "paper"]
    tapered = back[back["robot.design"] == "tapered6"]
    assert tapered["run_id"].item() == sequential_table["run_id"][2]
    assert back["start.q0"][3] == "[0.1, -0.1, 0.2]" and back["start.q0"].isna().sum() == 3


def test_resume_refuses_a_foreign_csv(tmp_path):
    out = tmp_path / "other.csv"
    out.write_text("run_id,foo\nabc,1\n")
    with pytest.raises(ExperimentError, match="other columns"):
        run_experiments([RunSpec(t_final=1.0)], out=out, progress=False)


# --------------------------------------------------------------------------- TOML driver


def _load_example(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_sweep_file_reading():
    name, specs = read_sweep(SMALL_TOML)
    assert name == "small" and len(specs) == 2
    assert [(s.k_theta_p, s.k_theta_d) for s in specs] == [(100.0, 100.0), (500.0, 500.0)]
    assert all(s.t_final == 2.0 for s in specs)
    _, gain_specs = read_sweep(ROOT / "examples" / "sweeps" / "head_gain.toml")
    assert len(gain_specs) == 7 and gain_specs[0].theta_n0 == pytest.approx(math.pi / 2)
    assert gain_specs[0].replace(k_theta_p=500.0, k_theta_d=500.0).alpha == RunSpec().alpha


def test_toml_driver_writes_the_table(tmp_path, capsys):
    sweep = _load_example("sweep")
    assert sweep.main([str(SMALL_TOML), "--out", str(tmp_path), "--workers", "1"]) == 0
    table = read_csv(tmp_path / "small.csv")
    assert len(table) == 2 and list(table["status"]) == ["ok", "ok"]
    assert "2 runs (2 new, 0 resumed)" in capsys.readouterr().out
    assert sweep.main([str(SMALL_TOML), "--out", str(tmp_path), "--quiet"]) == 0
    assert "(0 new, 2 resumed)" in capsys.readouterr().out
    one = tmp_path / "one.toml"
    one.write_text("[base]\nsolver.t_final = 0.5\n")  # [s]: a sweep of one run
    assert sweep.main([str(one), "--out", str(tmp_path), "--quiet"]) == 0
    assert "one: 1 run (1 new, 0 resumed), 1 ok" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid]\nfoo = [1]\n")
    assert sweep.main([str(bad), "--out", str(tmp_path)]) == 2
    assert "foo" in capsys.readouterr().err


# --------------------------------------------------------------------------- honest failures


class _DiesInWorker(RunSpec):
    """A spec whose unpickling kills the worker process (as a segfault or OOM kill would)."""

    def __reduce__(self):
        import os

        return (os._exit, (3,))


class _Unpicklable(RunSpec):
    """A spec that cannot be sent to a worker process."""

    def __reduce__(self):
        import pickle

        raise pickle.PicklingError("this spec refuses to be pickled")


@pytest.mark.slow
def test_a_dying_worker_raises_at_once_and_saves_no_error_row(tmp_path):
    out = tmp_path / "t.csv"
    ok = RunSpec(t_final=0.5)
    dying = _DiesInWorker(t_final=0.5, k_p=2.0)
    with pytest.raises(ExperimentError, match="worker process died") as info:
        run_experiments([ok, dying], executor="processes", n_workers=2, out=out, progress=False)
    assert info.value.parameter == "executor"
    assert 'if __name__ == "__main__":' in str(info.value)  # the message says how to fix it
    saved = read_csv(out)
    assert "error" not in set(saved["status"]) and dying.run_id not in set(saved["run_id"])


def test_a_pickling_error_raises(tmp_path):
    spec = _Unpicklable(t_final=0.5)
    with pytest.raises(ExperimentError, match="picklable") as info:
        run_experiments([spec], executor="processes", n_workers=1, progress=False)
    assert spec.run_id in str(info.value) and "refuses to be pickled" in str(info.value)


_UNGUARDED = """\
from snake_control.experiments import RunSpec, run_experiments

run_experiments(
    [RunSpec(t_final=0.5), RunSpec(t_final=0.5, k_p=2.0)],
    executor="processes", n_workers=2, out="t.csv", progress=False,
)
print("finished")
"""


@pytest.mark.slow
def test_a_script_without_main_guard_fails_and_says_so(tmp_path):
    script = tmp_path / "unguarded.py"
    script.write_text(_UNGUARDED)
    run = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=180
    )
    assert run.returncode != 0 and "finished" not in run.stdout
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith("snake_control.errors.ExperimentError: a worker process died"), last
    # the workers' own error names the fix
    assert "run_experiments was called while a worker process imported" in run.stderr
    assert 'if __name__ == "__main__":' in run.stderr
    assert "error" not in set(read_csv(tmp_path / "t.csv")["status"])


@pytest.mark.slow
def test_run_budget_and_divergence_are_rows_not_exceptions():
    ok = RunSpec(t_final=1.0)
    rows = rows_of(
        run_experiments(
            [ok.replace(max_rhs=5), ok.replace(theta_n0=0.0, p0=(_LIMIT - 1e-3, 0.0))],
            executor="processes",
            n_workers=2,
            progress=False,
        )
    )
    assert [r["status"] for r in rows] == ["error", "diverged"]
    # the budget is checked at accepted steps: past it by at most one step, which may
    # include a fresh finite-difference Jacobian (14 columns + 1 for y = [x, xdot, z])
    assert 5 < rows[0]["n_rhs"] <= 5 + 15 + 5 and rows[1]["diverged"] is True


# --------------------------------------------------------------------------- files


def _lock_holder(path: Path) -> subprocess.Popen:
    code = (
        "import sys, time\n"
        "from snake_control.experiments.files import TableLock\n"
        "lock = TableLock(sys.argv[1]).__enter__()\n"
        "print('locked', flush=True)\n"
        "time.sleep(120)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_one_writer_per_table(tmp_path, monkeypatch):
    out = tmp_path / "t.csv"
    holder = _lock_holder(out)
    try:
        calls = _count_runs(monkeypatch)
        with pytest.raises(snake_control.errors.TableLockedError, match=r"t\.csv") as info:
            run_experiments([RunSpec(t_final=0.5)], out=out, progress=False)
        # refused at once: a writer that waited would get the lock when the holder's
        # sleep ends, and run
        assert calls == []
        assert isinstance(info.value, ExperimentError) and "t.csv.lock" in str(info.value)
        assert not out.exists()  # nothing written by the refused writer
    finally:
        holder.kill()
        holder.wait()
    # the lock dies with its process; then this one writes, and releases it when done
    assert len(run_experiments([RunSpec(t_final=0.5)], out=out, progress=False)) == 1
    holder = _lock_holder(out)  # would hang on readline if the lock were still held here
    holder.kill()
    holder.wait()


def test_each_row_is_fsynced_as_it_finishes(tmp_path, monkeypatch):
    import os

    out = tmp_path / "t.csv"
    lines_at_fsync = []
    real_fsync = os.fsync

    def fsync(fd):
        real_fsync(fd)
        if out.exists() and os.fstat(fd).st_ino == out.stat().st_ino:
            lines_at_fsync.append(out.read_text().count("\n"))

    monkeypatch.setattr(os, "fsync", fsync)
    specs = [RunSpec(t_final=0.5), RunSpec(t_final=0.5, k_p=2.0)]
    run_experiments(specs, out=out, progress=False)
    assert lines_at_fsync == [2, 3]  # after row 1 (header + 1 line), after row 2


def test_atomic_write_leaves_no_temp_file(tmp_path, sequential_table, monkeypatch):
    from snake_control.experiments import table as table_module

    path = write_csv(sequential_table, tmp_path / "t.csv")
    before = path.read_bytes()
    calls = []

    def failing_encode(value):
        calls.append(value)
        if len(calls) > 60:  # in the middle of the second row
            raise OSError("disk full")
        return repr(value)

    monkeypatch.setattr(table_module, "_encode", failing_encode)
    with pytest.raises(OSError, match="disk full"):
        write_csv(sequential_table, path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]
    assert path.read_bytes() == before


def test_atomic_write_gives_the_permissions_of_open(tmp_path, sequential_table):
    import os

    (tmp_path / "plain").write_text("")
    expected = (tmp_path / "plain").stat().st_mode & 0o777  # what open() gives under the umask
    path = write_csv(sequential_table, tmp_path / "t.csv")
    assert path.stat().st_mode & 0o777 == expected
    os.chmod(path, 0o640)
    write_csv(sequential_table, path)  # replacing keeps the file's own permissions
    assert path.stat().st_mode & 0o777 == 0o640


def test_resume_drops_corrupt_and_duplicate_rows_and_reruns_them(tmp_path, monkeypatch):
    out = tmp_path / "t.csv"
    specs = [RunSpec(t_final=0.5, k_p=k) for k in (1.0, 2.0, 3.0, 4.0, 5.0)]
    first = run_experiments(specs, out=out, progress=False)
    header, *lines = out.read_bytes().split(b"\r\n")[:-1]
    r0, r1, r2, r3, r4 = lines
    k_p = header.decode().split(",").index("controller.tracking.k_p")
    cells = r2.decode().split(",")  # no quoted cells in these rows
    assert cells[0] == specs[2].run_id and cells[k_p] == "3.0"
    cells[k_p] = "3.5"
    tampered = ",".join(cells).encode()
    corrupt = [
        header,
        r0[:20] + b"\x00\x00" + r0[22:],  # NUL bytes
        r1.replace(b",ok,False,", b",ok,Maybe,"),  # unparsable value
        tampered,  # tampered k_p: run_id does not match
        r3,
        r3,  # duplicate run_id: which copy is right cannot be told (both dropped)
        b"x,y,z",  # wrong number of cells
        r4,
        r0[:37],  # torn last line
    ]
    out.write_bytes(b"\r\n".join(corrupt))
    with pytest.warns(UserWarning, match="dropped 7 "):
        assert list(read_csv(out)["run_id"]) == [specs[4].run_id]
    calls = _count_runs(monkeypatch)
    again = run_experiments(specs, out=out, progress=False)
    assert sorted(calls) == sorted(s.run_id for s in specs[:4])
    assert again.attrs == {"n_run": 4, "n_resumed": 1}
    assert_same_runs(again, first)
    pd.testing.assert_frame_equal(again.iloc[[4]], first.iloc[[4]], check_exact=True)
    # the file is clean again: every row once, nothing dropped
    _, rows, dropped = read_rows(out)
    assert dropped == 0 and sorted(r["run_id"] for r in rows) == sorted(s.run_id for s in specs)


def test_parquet_output(tmp_path, monkeypatch):
    pytest.importorskip("pyarrow")
    from snake_control.experiments import read_parquet

    out = tmp_path / "t.parquet"
    specs = [RunSpec(t_final=0.5), RunSpec(t_final=0.5, k_p=2.0, q0=(0.1, 0.0, 0.0))]
    table = run_experiments(specs, out=out, progress=False)
    pd.testing.assert_frame_equal(read_parquet(out), table, check_exact=True)
    pd.testing.assert_frame_equal(read_csv(tmp_path / "t.csv"), table, check_exact=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv", "t.parquet"]  # no lock file left
    calls = _count_runs(monkeypatch)
    again = run_experiments(specs, out=out, progress=False)  # resumes from t.csv
    assert calls == [] and again.attrs["n_resumed"] == 2


def test_parquet_without_pyarrow_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    calls = _count_runs(monkeypatch)
    with pytest.raises(snake_pin.OptionalDependencyError, match=r"pyarrow.*snake-pin\[parquet\]"):
        run_experiments([RunSpec(t_final=0.5)], out=tmp_path / "t.parquet", progress=False)
    assert calls == [] and list(tmp_path.iterdir()) == []


def test_progress_bar_counts_runs_and_failures(capsys):
    ok = RunSpec(t_final=0.5)
    run_experiments([ok, ok.replace(max_rhs=5)], progress=True)
    err = capsys.readouterr().err
    assert "2/2" in err and "1 failed" in err and "nan" not in err
    run_experiments([ok], progress=False)
    assert capsys.readouterr().err == ""


# --------------------------------------------------------------------------- sweep names


@pytest.mark.parametrize(
    "name", ["../evil", "/tmp/evil", "", " ", "a/b", "..", ".", "a\\b", "x..y"]
)
def test_sweep_name_must_be_a_plain_file_name(tmp_path, name):
    toml = tmp_path / "s.toml"
    toml.write_text(f"[sweep]\nname = '{name}'\n[base]\nsolver.t_final = 0.5\n")  # literal string
    with pytest.raises(ExperimentError, match="plain file name") as info:
        read_sweep(toml)
    assert info.value.parameter == "name" and repr(name) in str(info.value)
    out = tmp_path / "out"
    with pytest.raises(ExperimentError, match="plain file name"):
        ex_report.run_sweep_file(toml, out, quiet=True)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_sweep_name_is_used_for_the_table(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text('[sweep]\nname = "gain-study_1"\n[base]\nsolver.t_final = 0.5\n')
    assert read_sweep(toml)[0] == "gain-study_1"
    assert ex_report.run_sweep_file(toml, tmp_path / "out", quiet=True) == 0
    assert len(read_csv(tmp_path / "out" / "gain-study_1.csv")) == 1


def test_a_sweep_file_on_a_scheduler_refuses_local_workers_and_other_executors(tmp_path):
    """What both front-ends (snake-pin sweep, examples/sweep.py) rely on: refused before
    any connection is tried (port 1 would not answer)."""
    toml = tmp_path / "s.toml"
    toml.write_text("[base]\nsolver.t_final = 0.5\n")
    where = "tcp://127.0.0.1:1"
    with pytest.raises(ExperimentError, match="n_workers sizes a temporary LocalCluster"):
        ex_report.run_sweep_file(toml, tmp_path / "out", workers=2, scheduler=where, quiet=True)
    with pytest.raises(ExperimentError, match="scheduler is only used with executor='dask'"):
        ex_report.run_sweep_file(
            toml, tmp_path / "out", executor="processes", scheduler=where, quiet=True
        )
    assert not (tmp_path / "out" / "s.csv").exists()


# --------------------------------------------------------------------------- parent death


def _descendants_alive(pids) -> list[int]:
    psutil = pytest.importorskip("psutil")
    alive = []
    for pid in pids:
        try:
            if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                alive.append(pid)
        except psutil.NoSuchProcess:
            pass
    return alive


def _two_workers(parent: subprocess.Popen, busy_s: float, poll_s: float) -> list:
    """The pool workers of the sweep ``parent`` once it has two, each with more than
    ``busy_s`` [s] of CPU time or more (0: as soon as they exist); polled every ``poll_s`` [s]."""
    import time

    psutil = pytest.importorskip("psutil")
    deadline = time.monotonic() + 90
    workers: list = []
    while time.monotonic() < deadline and parent.poll() is None:
        kids = psutil.Process(parent.pid).children(recursive=True)
        workers = [k for k in kids if "spawn_main" in " ".join(k.cmdline())]
        if len(workers) >= 2 and all(k.cpu_times().user >= busy_s for k in workers):
            break
        time.sleep(poll_s)
    assert len(workers) >= 2, "the sweep did not start its two workers"
    return workers


@pytest.mark.slow
def test_workers_exit_when_the_sweep_process_is_killed(tmp_path):
    import os
    import signal
    import time

    psutil = pytest.importorskip("psutil")
    toml = tmp_path / "long.toml"
    # runs of minutes: without the parent watch the workers would outlive the test
    toml.write_text(
        "[base]\nsolver.t_final = 3000.0\nsolver.dt_sample = 1.0\n"
        "[grid]\ncontroller.tracking.k_p = [1.0, 2.0]\n"
    )
    parent = subprocess.Popen(
        [sys.executable, str(ROOT / "examples" / "sweep.py"), str(toml), "--out", str(tmp_path)]
        + ["--workers", "2", "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        _two_workers(parent, busy_s=1.0, poll_s=0.2)  # both are simulating
        family = [k.pid for k in psutil.Process(parent.pid).children(recursive=True)]
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        time.sleep(10.0)
        survivors = _descendants_alive(family)
        assert survivors == [], f"worker processes {survivors} outlived their parent"
    finally:
        if parent.poll() is None:
            parent.kill()
        for pid in _descendants_alive(locals().get("family", [])):
            os.kill(pid, signal.SIGKILL)


def test_ctrl_c_stops_a_sweep_and_its_workers_with_one_line(tmp_path):
    """A terminal's Ctrl-C goes to the whole process group: the workers ignore it, the
    parent stops them, writes nothing torn, prints one line and exits 130; the finished
    rows are kept for the resume."""
    import os
    import signal
    import time

    psutil = pytest.importorskip("psutil")
    toml = tmp_path / "long.toml"
    toml.write_text(
        "[base]\nsolver.t_final = 3000.0\nsolver.dt_sample = 1.0\n"
        "[grid]\ncontroller.tracking.k_p = [1.0, 2.0, 3.0]\n"
    )
    parent = subprocess.Popen(
        [sys.executable, "-m", "snake_control.cli", "sweep", str(toml), "--out", str(tmp_path)]
        + ["--workers", "2", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's foreground job
        # an empty kernel cache: the interrupt comes while the workers start and compile,
        # which used to print their tracebacks (and could hang the exit)
        env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba_cache")),
    )
    family: list[int] = []
    try:
        _two_workers(parent, busy_s=0.0, poll_s=0.05)  # starting: importing, compiling
        family = [k.pid for k in psutil.Process(parent.pid).children(recursive=True)]
        os.killpg(parent.pid, signal.SIGINT)
        out, err = parent.communicate(timeout=60)
        assert parent.returncode == 130, err
        assert err.strip().splitlines() == ["snake-pin: interrupted"], err
        time.sleep(1.0)
        assert _descendants_alive(family) == [], "worker processes outlived the interrupt"
        table = tmp_path / "long.csv"
        if table.exists():  # a header and whole rows only
            assert all(line.count(",") > 10 for line in table.read_text().splitlines())
    finally:
        if parent.poll() is None:
            parent.kill()
        for pid in _descendants_alive(family):
            os.kill(pid, signal.SIGKILL)


def test_a_sweep_compares_los_and_ilos_in_a_current():
    """Issue 11: a guidance axis in a sweep; in a cross current LOS keeps a steady offset
    (about Delta V_c / sqrt(U^2 - V_c^2) = 0.095 m at U = 0.033 m/s) and ILOS removes it."""
    from snake_control.experiments import grid

    base = RunSpec(environment="water", current_y=0.01, look_ahead=0.3, theta_n0=0.0,
                   p0=(0.0, 0.0), t_final=160.0, dt_sample=0.5, settle_time=120.0)  # fmt: skip
    specs = grid(
        base,
        {"controller.guidance.kind,controller.guidance.sigma": [("los", None), ("ilos", 0.01)]},
    )
    assert specs == read_sweep(ROOT / "examples" / "sweeps" / "guidance_current.toml")[1]
    table = run_experiments(specs, progress=False)
    los, ilos = (table[table["controller.guidance.kind"] == g].iloc[0] for g in ("los", "ilos"))
    assert los["status"] == ilos["status"] == "ok"
    assert 0.06 < los["ultimate_cross_track_error_m"] < 0.15  # the steady offset
    assert ilos["ultimate_cross_track_error_m"] < 0.01  # below 1 cm
    sigma = "controller.guidance.sigma"
    assert ilos[sigma] == 0.01 and math.isnan(los[sigma])
