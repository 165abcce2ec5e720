"""Hostile sweep descriptions (issue 22, items 4, 6, 9, 11 and the TOML Low items).

Each is refused before any run with one :class:`ExperimentError` that names the file
(for a file) and the field, in a short message: no unbounded read, no hang, no grid
materialised before it is counted, no value that ``simulate`` would refuse (recorded
as "diverged") and no integer that a table cannot hold.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest

from snake_control.errors import ExperimentError
from snake_control.experiments import RunSpec, grid, read_sweep, sweep_specs
from snake_control.experiments.values import (
    MAX_ATOL,
    MAX_RHS,
    MAX_SHOWN_CHARS,
    MAX_T_FINAL,
    MIN_ATOL,
    MIN_RTOL,
    shown,
)

grid_module = importlib.import_module("snake_control.experiments.grid")  # not the function

REPO = Path(__file__).resolve().parents[2]
#: Longest message accepted from a hostile value (the valid-name lists are ~700 characters).
MESSAGE_LIMIT = 1200

# Reads a sweep file in a child process with 2.5 GB of address space (the import needs
# about 0.8 GB) and prints the outcome as JSON: an unbounded read fails there, not here.
_CHILD = textwrap.dedent(
    """
    import json, resource, sys
    limit = 2_500_000_000
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    from snake_control.experiments import read_sweep
    try:
        read_sweep(sys.argv[1])
        print(json.dumps({"type": None}))
    except Exception as exc:
        print(json.dumps({"type": type(exc).__name__, "message": str(exc)}))
    """
)


def _read_in_child(path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _CHILD, str(path)],
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
            cwd=REPO,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"read_sweep({path}) did not return within 60 s")
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _toml(tmp_path, text: str, name: str = "hostile.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def _refused(path, field: str | None, *fragments: str) -> ExperimentError:
    with pytest.raises(ExperimentError) as info:
        read_sweep(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") or str(path) in message, message
    assert info.value.parameter == field, message
    assert len(message) < MESSAGE_LIMIT and "\n" not in message, message[:500]
    for fragment in fragments:
        assert fragment in message, message
    return info.value


# -- item 4: unbounded reads ------------------------------------------------------------------


@pytest.mark.slow  # a child process: 5-7 s on a loaded machine
@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
@pytest.mark.parametrize("via_link", [False, True])
def test_dev_zero_is_refused_before_reading(tmp_path, via_link):
    path = Path("/dev/zero")
    if via_link:
        path = tmp_path / "zero.toml"
        path.symlink_to("/dev/zero")
    outcome = _read_in_child(path)
    assert outcome["type"] == "ExperimentError", outcome
    assert str(path) in outcome["message"] and "device" in outcome["message"], outcome


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    outcome: list = []

    def read():
        try:
            read_sweep(fifo)
        except Exception as exc:  # noqa: BLE001 - reported below
            outcome.append(exc)

    worker = threading.Thread(target=read, daemon=True)
    worker.start()
    worker.join(timeout=5.0)
    if worker.is_alive():  # unblock the reader before failing
        with open(fifo, "wb"):
            pass
        worker.join(timeout=5.0)
        pytest.fail("read_sweep blocked on a FIFO")
    assert len(outcome) == 1 and isinstance(outcome[0], ExperimentError), outcome
    assert "FIFO" in str(outcome[0]) and str(fifo) in str(outcome[0])


def test_a_file_above_the_size_limit_is_refused_before_reading(tmp_path):
    path = tmp_path / "huge.toml"
    with open(path, "wb") as f:  # sparse: no disk, no memory
        f.truncate(grid_module.MAX_SWEEP_BYTES + 1)
    _refused(path, None, str(grid_module.MAX_SWEEP_BYTES + 1), "limit")


def test_a_directory_is_refused(tmp_path):
    _refused(tmp_path, None, "directory")


def test_invalid_utf8_names_the_file(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes('[sweep]\nname = "h\xf4stile"\n'.encode("latin-1"))
    _refused(path, None, "UTF-8", "0xf4")


def test_a_valid_file_still_reads(tmp_path):
    path = _toml(
        tmp_path,
        """
        [sweep]
        name = "ok"
        [base]
        solver.t_final = 2.0
        solver.max_rhs = 9007199254740992
        [grid]
        controller.heading.k_theta_p = [10, 20]
        """,
    )
    name, specs = read_sweep(path)
    assert name == "ok" and len(specs) == 2 and specs[0].max_rhs == MAX_RHS


# -- item 6: grid explosion -----------------------------------------------------------------


def _no_product(*axes):
    raise AssertionError("itertools.product was called before the grid was counted")


#: Seven axes of a grid (dotted keys).
_SEVEN = (
    "controller.tracking.k_p",
    "controller.tracking.k_d",
    "controller.heading.k_theta_p",
    "controller.heading.k_theta_d",
    "controller.gait.omega",
    "controller.guidance.look_ahead",
    "controller.gait.alpha",
)


def test_a_huge_grid_is_refused_from_its_axis_lengths(tmp_path, monkeypatch):
    monkeypatch.setattr(grid_module.itertools, "product", _no_product)
    names = _SEVEN
    lines = ["[grid]"] + [f"{n} = [{', '.join(str(i + 1) for i in range(100))}]" for n in names]
    path = _toml(tmp_path, "\n".join(lines) + "\n")
    assert path.stat().st_size < 5000
    _refused(path, "grid", "100,000,000,000,000 runs", f"{grid_module.MAX_GRID_RUNS:,}")


def test_a_grid_at_the_cap_is_counted_not_refused(monkeypatch):
    monkeypatch.setattr(grid_module, "MAX_GRID_RUNS", 4)
    k_p, k_d = "controller.tracking.k_p", "controller.tracking.k_d"
    assert len(grid(None, {k_p: [1.0, 2.0], k_d: [1.0, 2.0]})) == 4
    with pytest.raises(ExperimentError, match="6 runs"):
        grid(None, {k_p: [1.0, 2.0], k_d: [1.0, 2.0, 3.0]})


def test_grid_and_runs_together_are_capped(monkeypatch):
    monkeypatch.setattr(grid_module, "MAX_GRID_RUNS", 4)
    k_p, k_d = "controller.tracking.k_p", "controller.tracking.k_d"
    config = {"grid": {k_p: [1.0, 2.0], k_d: [1.0, 2.0]}, "runs": [{k_p: 3.0}]}
    with pytest.raises(ExperimentError) as info:
        sweep_specs(config)
    assert info.value.parameter == "runs" and "4 grid runs and 1 [[runs]]" in str(info.value)


def test_one_axis_is_bounded(monkeypatch):
    monkeypatch.setattr(grid_module.itertools, "product", _no_product)
    values = [1.0 + i for i in range(grid_module.MAX_AXIS_VALUES + 1)]
    with pytest.raises(ExperimentError) as info:
        grid(None, {"controller.tracking.k_p": values})
    assert info.value.parameter == "controller.tracking.k_p"
    assert "10,001 values" in str(info.value)


def test_a_path_of_a_million_waypoints_is_one_short_line():
    path = "waypoints:" + ";".join(f"{i},{i % 2}" for i in range(1_000_000))
    with pytest.raises(ExperimentError) as info:
        sweep_specs({"base": {"controller.guidance.path": path}})
    message = str(info.value)
    assert info.value.parameter == "controller.guidance.path" and "MAX_PATH_CHARS" in message
    assert len(message) < MESSAGE_LIMIT, len(message)


def test_a_path_of_many_short_waypoints_is_refused_by_count():
    path = "waypoints:" + ";".join(["0,0", "1,0"] * 5001)
    with pytest.raises(ExperimentError) as info:
        RunSpec(path=path)
    assert info.value.parameter == "path" and "10,002 points" in str(info.value)
    assert len(str(info.value)) < MESSAGE_LIMIT


def test_values_in_messages_are_cut():
    long = "x" * 1_000_000
    for config in (
        {"base": {"environment.kind": long}},
        {"base": {long: 1}},
        {"base": {"controller.tracking.k_p": long}},
        {"base": {"controller": {long: 1}}},
        {"grid": {long: [1]}},
    ):
        with pytest.raises(ExperimentError) as info:
            sweep_specs(config)
        assert len(str(info.value)) < MESSAGE_LIMIT, len(str(info.value))
    assert len(shown(long)) <= MAX_SHOWN_CHARS
    assert len(shown(10**5000)) <= MAX_SHOWN_CHARS  # its decimal text would raise
    assert shown([1, 2.5, "a"]) == "[1, 2.5, 'a']"


# -- item 9: integer ranges -------------------------------------------------------------------


@pytest.mark.parametrize("value", ["9" * 400, str(2**63), str(MAX_RHS + 1), "0", "-1"])
def test_max_rhs_outside_its_range_is_refused(tmp_path, value):
    path = _toml(tmp_path, f"[base]\nsolver.max_rhs = {value}\n")
    _refused(path, "solver.max_rhs", "max_rhs", str(MAX_RHS))


def test_max_rhs_accepts_its_range():
    assert RunSpec(max_rhs=1).max_rhs == 1
    assert RunSpec(max_rhs=float(MAX_RHS)).max_rhs == MAX_RHS  # a table's float column


# -- item 11: values that simulate refuses are refused by the spec ------------------------


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"rtol": 1e-300}, "rtol"),
        ({"rtol": MIN_RTOL / 2}, "rtol"),
        ({"rtol": 2.0}, "rtol"),
        ({"atol": 1e-300}, "atol"),
        ({"atol": MIN_ATOL / 2}, "atol"),
        ({"atol": MAX_ATOL * 2}, "atol"),
        ({"dt_sample": 1e-300}, "dt_sample"),
        ({"t_final": 1e300}, "t_final"),
        ({"t_final": 1e300, "dt_sample": 1e295}, "t_final"),
        ({"t_final": MAX_T_FINAL * 1.5, "dt_sample": 1.0}, "t_final"),
        ({"t_final": 20.0, "dt_sample": 1e-6}, "dt_sample"),  # 2e7 samples
    ],
)
def test_out_of_range_run_values_fail_validation(tmp_path, changes, field):
    with pytest.raises(ExperimentError) as info:
        RunSpec.from_dict(changes)
    assert info.value.parameter == field, str(info.value)
    body = "\n".join(f"solver.{k} = {v!r}" for k, v in changes.items())  # all solver leaves
    _refused(_toml(tmp_path, f"[base]\n{body}\n"), f"solver.{field}", field)


def test_the_bounds_themselves_are_accepted():
    spec = RunSpec(rtol=MIN_RTOL, atol=MIN_ATOL, t_final=MAX_T_FINAL, dt_sample=1.0)
    assert (spec.rtol, spec.atol, spec.t_final) == (MIN_RTOL, MIN_ATOL, MAX_T_FINAL)
    assert RunSpec(rtol=1.0, atol=MAX_ATOL, t_final=1.0, dt_sample=2e-7).dt_sample == 2e-7


# -- TOML Low items ---------------------------------------------------------------------------


def test_a_400_digit_float_is_refused_as_not_finite(tmp_path):
    path = _toml(tmp_path, f"[base]\ncontroller.tracking.k_p = {'9' * 400}.0\n")
    _refused(path, "controller.tracking.k_p", "k_p", "finite")


def test_a_400_digit_integer_for_a_float_field_is_refused(tmp_path):
    path = _toml(tmp_path, f"[base]\ncontroller.tracking.k_p = {'9' * 400}\n")
    _refused(path, "controller.tracking.k_p", "k_p", "finite", "digits")


def test_a_5000_digit_integer_is_invalid_toml(tmp_path):
    path = _toml(tmp_path, f"[base]\nsolver.max_rhs = {'9' * 5000}\n")
    _refused(path, None, "invalid TOML")


@pytest.mark.parametrize("depth", [30, 1000, 100_000])
def test_deep_nesting_is_a_named_error(tmp_path, depth):
    arrays = _toml(tmp_path, f"[base]\nstart.q0 = {'[' * depth}{']' * depth}\n", "arrays.toml")
    _refused(arrays, None, "nested")
    tables = _toml(tmp_path, f"[base]\nstart.q0 = {'{a=' * depth}1{'}' * depth}\n", "tables.toml")
    _refused(tables, None, "nested")


def test_a_deep_python_config_is_refused_without_recursion():
    value: list = []
    for _ in range(100_000):
        value = [value]
    with pytest.raises(ExperimentError, match="nested"):
        sweep_specs({"base": {"start.q0": value}})


def test_an_unknown_design_names_the_file_and_the_field(tmp_path):
    path = _toml(tmp_path, '[base]\nrobot.design = "nope"\n')
    _refused(path, "robot.design", "nope")


# -- the command line: one line, nothing written ----------------------------------------------


def _sweep_cli(tmp_path, sweep) -> subprocess.CompletedProcess:
    out = tmp_path / "out"
    out.mkdir(parents=True)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "snake_control.cli", "sweep", str(sweep), "--out", str(out)],
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
            cwd=REPO,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"snake-pin sweep {sweep} did not exit within 60 s")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith("snake-pin: error: "), proc.stderr[-2000:]
    assert str(sweep) in lines[0] and proc.stdout == ""
    assert list(out.iterdir()) == []
    return proc


@pytest.mark.slow  # three CLI processes: about 20 s
def test_cli_fifo_and_grid_and_rtol(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    assert "FIFO" in _sweep_cli(tmp_path / "a", fifo).stderr
    names = _SEVEN
    lines = ["[grid]"] + [f"{n} = [{', '.join(str(i + 1) for i in range(100))}]" for n in names]
    big = _toml(tmp_path, "\n".join(lines) + "\n", "grid7.toml")
    assert "100,000,000,000,000 runs" in _sweep_cli(tmp_path / "b", big).stderr
    rtol = _toml(tmp_path, "[base]\nsolver.rtol = 1e-300\n", "rtol.toml")
    assert "rtol" in _sweep_cli(tmp_path / "c", rtol).stderr
