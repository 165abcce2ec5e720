"""Every leaf of the configuration tree is a sweep's parameter, or refused with a named error:
the obstacles, the controller's kind and the serpenoid and obstacle-aided controllers in
RunSpec sweeps (TOML, grid axes, [[runs]]), each row the run of ``RunConfig.replace``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from snake_control.config import PAPER, RunConfig, build_run
from snake_control.errors import ExperimentError
from snake_control.experiments import RunSpec, grid, run_one
from snake_control.experiments import runner as runner_module
from snake_control.experiments.grid import read_sweep, sweep_specs
from snake_control.experiments.keys import (
    JSON_KEYS,
    LEAF_KEYS,
    PARAMETER_COLUMNS,
    REFUSED_KEYS,
    SPEC_KEYS,
)
from snake_control.experiments.runner import trajectory_for
from snake_pin import SnakeDesign, simulate

#: The context a leaf needs to be part of the run (its controller kind, or obstacles).
_CONTEXT = {
    "controller.obstacle_aided.": {"controller.kind": "obstacle_aided"},
    "controller.serpenoid.": {"controller.kind": "serpenoid"},
    "obstacles.": {"obstacles.field": "structured"},
}
#: The physical contact model's leaves need it chosen, too.
_PHYSICAL = ("obstacles.link_half_width", "obstacles.time_step", "obstacles.contact_solver")

#: A value other than the paper's for the leaves the generic rule (:func:`_sample`) cannot
#: guess (text, None defaults, tuples). A leaf added to the tree that the rule cannot cover
#: fails test_every_leaf_is_sweepable_or_refused, asking for its line here.
_SAMPLES = {
    "robot.c_t": 2.0,
    "robot.c_n": (3.0, 4.0, 5.0, 6.0),  # one per link of the paper robot
    "obstacles.field": "unstructured",
    "obstacles.pegs": ((5.0, 5.0, 0.1),),
    "obstacles.mu": 0.3,
    "obstacles.allow_narrow_gaps": True,
    "obstacles.detach_tolerance": 2e-4,
    "obstacles.model": "physical",
    "obstacles.contact_solver": "pgs",
    "controller.kind": "serpenoid",
    "controller.obstacle_aided.leader.start": "left",
    "controller.obstacle_aided.history_dt": 0.01,
    "controller.serpenoid.phi_max": 0.5,
    "controller.heading.wrap": False,
    "controller.tracking.torque_limit": 2.0,  # [N m]
}

#: Leaves a sweep takes whose only other value the paper's robot refuses, with that error.
_ONLY_DEFAULT = {"robot.head": ("root", "robot.head")}


def _sample(key: str, default):
    """A valid value other than ``default`` for ``key``."""
    if key in _SAMPLES:
        return _SAMPLES[key]
    if isinstance(default, bool):
        return not default
    if isinstance(default, float):
        return 0.25 if default == 0.0 else 0.8 * default  # same sign, same range
    raise AssertionError(f"no sample value for the new leaf {key!r}: add one to _SAMPLES")


def _context(key: str) -> dict:
    if key in _PHYSICAL:
        return {"obstacles.field": "structured", "obstacles.model": "physical"}
    return next((c for prefix, c in _CONTEXT.items() if key.startswith(prefix)), {})


def test_the_leaf_keys_are_every_leaf_but_the_flat_fields_and_the_refused():
    keys = RunConfig.keys()
    assert set(LEAF_KEYS) | set(SPEC_KEYS) | set(REFUSED_KEYS) >= set(keys)
    assert not set(LEAF_KEYS) & set(SPEC_KEYS) and not set(LEAF_KEYS) & set(REFUSED_KEYS)
    assert list(LEAF_KEYS) == [k for k in keys if k in LEAF_KEYS]  # tree order
    assert set(REFUSED_KEYS) == {"robot.urdf"}


@pytest.mark.parametrize("key", RunConfig.keys())
def test_every_leaf_is_sweepable_or_refused(key):
    """Walk the tree: a refused leaf raises a named error from every front end of a sweep;
    every other one, set by from_dict, a grid axis, [base] or [[runs]], is the run of
    ``RunConfig.replace`` with it, and its row column holds it and rebuilds the same spec."""
    if key in REFUSED_KEYS:
        for call in (
            lambda: RunSpec.from_dict({key: "x.urdf"}),
            lambda: grid(RunSpec(), {key: ["x.urdf"]}),
            lambda: sweep_specs({"base": {key: "x.urdf"}}),
            lambda: sweep_specs({"runs": [{key: "x.urdf"}]}),
        ):
            with pytest.raises(ExperimentError, match="cannot change: ") as info:
                call()
            assert info.value.parameter == key
        return
    if key in SPEC_KEYS:
        return  # a flat field: tests/control/test_experiments.py
    default = PAPER.to_flat()[key]
    if key in _ONLY_DEFAULT:
        value, named = _ONLY_DEFAULT[key]
        with pytest.raises(ExperimentError) as info:
            RunSpec.from_dict({key: value})
        assert info.value.parameter == named
        assert RunSpec.from_dict({key: default}) == RunSpec()  # the default is no change
        return
    value, context = _sample(key, default), _context(key)
    base = RunSpec.from_dict(context)
    spec = RunSpec.from_dict({**context, key: value})
    expected = RunSpec().to_config().replace({**context, key: value})
    assert spec.to_config() == expected
    assert spec.run_id != base.run_id
    for other in (
        grid(base, {key: [value]})[0],
        sweep_specs({"base": {**context, key: value}})[0],
        sweep_specs({"base": context, "runs": [{key: value}]})[0],
        RunSpec.from_dict(spec.row_parameters()),  # a table's row: the same run
    ):
        assert other == spec and other.run_id == spec.run_id
    column = spec.row_parameters()[key]
    canonical = expected.to_flat()[key]
    if key in JSON_KEYS:
        assert json.loads(column) == json.loads(json.dumps(canonical))
    else:
        assert column == canonical


def test_a_leaf_the_run_does_not_use_is_not_part_of_it():
    serpenoid = {"controller.kind": "serpenoid"}
    spec = RunSpec.from_dict({"controller.obstacle_aided.pd.k_p": 3.0, **serpenoid})
    assert spec == RunSpec.from_dict(serpenoid)  # the obstacle-aided gains: another kind's
    assert spec.row_parameters()["controller.obstacle_aided.pd.k_p"] is None
    assert spec.to_config().controller.obstacle_aided.pd.k_p == 20.0  # not applied
    switched = spec.replace(**{"controller.kind": "obstacle_aided"})  # kept as given
    assert switched.to_config().controller.obstacle_aided.pd.k_p == 3.0
    assert RunSpec.from_dict({"obstacles.mu": 0.3}) == RunSpec()  # no pegs: no obstacles
    assert RunSpec.from_dict({"controller.kind": "path_following"}) == RunSpec()
    assert RunSpec().run_id == RunSpec.from_dict({"obstacles.pegs": []}).run_id


def test_obstacles_field_nope_in_a_toml_fails_named_before_any_run(tmp_path, monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(runner_module, "simulate_spec", lambda spec: calls.append(spec))
    for text in (
        '[base]\nobstacles.field = "nope"\n',
        '[grid]\n"obstacles.field" = ["structured", "nope"]\n',
        '[base]\nsolver.t_final = 0.5\n[[runs]]\nobstacles = { field = "nope" }\n',
    ):
        path = tmp_path / "nope.toml"
        path.write_text(text)
        with pytest.raises(ExperimentError, match="obstacles.field must be one of") as info:
            read_sweep(path)
        assert info.value.parameter == "obstacles.field"
        from snake_control.cli import main as snake_pin_main  # `snake-pin sweep FILE`

        assert snake_pin_main(["sweep", str(path), "--out", str(tmp_path), "--quiet"]) == 1
        assert "obstacles.field must be one of" in capsys.readouterr().err
    assert calls == []  # no run started


def test_a_toml_sweeps_the_obstacles_and_the_controller_kind(tmp_path):
    path = tmp_path / "fields.toml"
    path.write_text(
        "[base]\n"
        'robot.design = "liljeback2010"\n'
        'controller.kind = "obstacle_aided"\n'
        "[base.controller.obstacle_aided.pd]\n"
        "k_p = 10.0\n"
        "[grid]\n"
        '"obstacles.field" = ["structured", "unstructured"]\n'
        "[[runs]]\n"
        'controller.kind = "serpenoid"\n'
        "controller.serpenoid.alpha = 0.5\n"
        "obstacles.pegs = [[3.0, 0.0, 0.05], [3.5, 0.2, 0.05]]\n"
    )
    _, specs = read_sweep(path)
    assert [s.to_config().obstacles.field for s in specs] == ["structured", "unstructured", None]
    assert [s.controller_kind for s in specs] == ["obstacle_aided"] * 2 + ["serpenoid"]
    assert specs[0].to_config().controller.obstacle_aided.pd.k_p == 10.0
    serpenoid = specs[2].to_config()
    assert serpenoid.controller.serpenoid.alpha == 0.5
    assert serpenoid.obstacles.pegs == ((3.0, 0.0, 0.05), (3.5, 0.2, 0.05))
    assert specs[2].row_parameters()["obstacles.pegs"] == "[[3.0,0.0,0.05],[3.5,0.2,0.05]]"


def test_the_parameter_columns_hold_every_sweepable_leaf():
    assert set(LEAF_KEYS) <= set(PARAMETER_COLUMNS)
    assert "robot.urdf" not in PARAMETER_COLUMNS


# --------------------------------------------------------------------------- runs

#: A 3-link Liljebäck robot (identical links, 0.14 m) beside one peg: an impact in 0.4 s.
_THREE = SnakeDesign(n_links=3, link_length=(0.14,) * 3, link_mass=(1.0,) * 3,
                     link_inertia=(0.0016,) * 3, c_t=(1.0,) * 3, c_n=(10.0,) * 3,
                     name="three", visual="box", link_width=0.042)  # fmt: skip
_HYBRID = {
    "robot.design": _THREE,
    "environment.kind": "isotropic",
    "environment.mu": 0.3,
    "environment.eps": 1e-3,  # [m/s] the default, which a RunSpec states
    "start.theta_n0": 0.0,
    "start.p0": (0.0, 0.0),
    "solver.t_final": 0.4,
    "solver.dt_sample": 0.01,
    "solver.method": "RK45",
    "solver.rtol": 1e-6,
    "solver.atol": 1e-8,
}
#: Each kind with its peg (x, y, R) [m]: 4 mm above the middle link, which the serpenoid
#: hits; 0.1 mm right of the head link, which the leader-follower turns into (3.4 N).
_KINDS = {
    "serpenoid": {"controller.kind": "serpenoid", "controller.serpenoid.alpha": 0.7,
                  "controller.serpenoid.omega": 3.0, "obstacles.pegs": ((0.0, 0.075, 0.05),)},
    "obstacle_aided": {"controller.kind": "obstacle_aided",
                       "obstacles.pegs": ((0.14, -0.0711, 0.05),)},
}  # fmt: skip


def _direct(config: RunConfig):
    """The run of ``config`` by snake_pin.simulate itself, on build_run's pieces."""
    built = build_run(config)
    return simulate(built.plant, built.controller, built.x0, built.xdot0,
                    **config.solver.kwargs(), obstacles=config.obstacles.build())  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("kind", _KINDS)
def test_a_sweep_row_among_obstacles_is_the_configured_run(kind):
    """The sweep row of a hybrid run (pegs, a controller kind) is simulate's run of
    ``RunConfig.replace`` of the same leaves: the same final CM, impacts and contact force."""
    changes = {**_HYBRID, **_KINDS[kind]}
    config = PAPER.replace(changes)
    direct = _direct(config)
    spec = grid(RunSpec(), {k: [v] for k, v in changes.items()})[0]
    assert spec.to_config() == config
    by_sweep = trajectory_for(spec)
    np.testing.assert_allclose(by_sweep.x[-1, -2:], direct.x[-1, -2:], rtol=0, atol=1e-12)
    assert by_sweep.contact.n_impacts == direct.contact.n_impacts >= 1
    row = run_one(spec)
    assert row["status"] == "ok", row["error"]
    assert row["controller.kind"] == kind and row["n_impacts"] == direct.contact.n_impacts
    pegs = [list(p) for p in changes["obstacles.pegs"]]
    assert row["obstacles.pegs"] == json.dumps(pegs, separators=(",", ":"))
    force = float(np.abs(direct.contact.contact_force).max())
    np.testing.assert_allclose(row["max_contact_force_N"], force, rtol=0, atol=1e-12)
    dx = float(direct.p[-1, 0] - direct.p[0, 0])
    np.testing.assert_allclose(row["distance_x_m"], dx, rtol=0, atol=1e-12)
    assert row["final_cross_track_error_m"] is None  # no path: not a path-following run
    tau = float(np.abs(direct.signals["tau"][direct.t >= spec.settle]).max())
    np.testing.assert_allclose(row["max_abs_joint_torque_after_settle_N_m"], tau, rtol=0,
                               atol=1e-12)  # fmt: skip
    if kind == "obstacle_aided":
        assert row["jams_detected"] is not None and row["jams_resolved"] is not None
    else:
        assert row["jams_detected"] is None


def test_the_shipped_obstacle_sweep_is_the_papers_presets():
    """examples/sweeps/obstacles.toml: Liljebäck 2010's presets (scenarios.py), 10 s, in
    both fields (the RunSpec states the ground's default eps that the preset leaves None)."""
    from pathlib import Path

    from snake_control.config.scenarios import _HYBRID_RHS_PER_SECOND, SCENARIOS

    path = Path(__file__).resolve().parents[2] / "examples" / "sweeps" / "obstacles.toml"
    name, specs = read_sweep(path)
    assert name == "obstacles" and len(specs) == 4
    same = {"solver.t_final": 10.0, "environment.eps": 1e-3,
            "solver.max_rhs": int(_HYBRID_RHS_PER_SECOND * 10.0)}  # fmt: skip
    for spec in specs:
        field = spec.to_config().obstacles.field
        preset = {"obstacle_aided": "liljeback2010-structured",
                  "serpenoid": "liljeback2010-serpenoid"}[spec.controller_kind]  # fmt: skip
        expected = SCENARIOS[preset].replace({**same, "obstacles.field": field})
        assert spec.to_config() == expected
    assert {s.to_config().obstacles.field for s in specs} == {"structured", "unstructured"}


def test_a_table_of_leaf_runs_resumes_to_the_same_runs(tmp_path, monkeypatch):
    """Rows with pegs (JSON text), a kind, a flag and another kind's gains go through the
    CSV and come back as the same specs: a resumed sweep runs none of them again."""
    from snake_control.experiments import from_list, run_experiments
    from snake_control.experiments.table import read_rows

    def failing(spec):  # a row in milliseconds: the run itself is not what is tested here
        raise ExperimentError("not run in this test", "solver")

    monkeypatch.setattr(runner_module, "simulate_spec", failing)
    specs = [
        RunSpec.from_dict({"obstacles.pegs": [[3.0, 1.0, 0.05]], "obstacles.mu": 0.1}),
        RunSpec.from_dict(
            {
                "controller.kind": "serpenoid",
                "controller.serpenoid.phase": 1.0,
                "obstacles.field": "structured",
            }
        ),
        RunSpec.from_dict({"controller.heading.wrap": False, "robot.c_t": 2.0}),
        RunSpec.from_dict(
            {
                "controller.kind": "obstacle_aided",
                "robot.design": "liljeback2010",
                "controller.obstacle_aided.leader.start": "left",
            }
        ),
    ]
    path = tmp_path / "leaves.csv"
    table = run_experiments(specs, out=path, progress=False)
    assert list(table["status"]) == ["error"] * 4
    assert list(table["controller.kind"]) == ["path_following", "serpenoid", "path_following",
                                              "obstacle_aided"]  # fmt: skip
    _, rows, dropped = read_rows(path)
    assert dropped == 0 and [r["run_id"] for r in rows] == [s.run_id for s in specs]
    again = from_list([{c: r[c] for c in PARAMETER_COLUMNS} for r in rows])
    assert again == specs
    resumed = run_experiments(specs, out=path, progress=False)
    assert resumed.attrs == {"n_run": 0, "n_resumed": 4}
