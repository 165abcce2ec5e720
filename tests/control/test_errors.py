"""The controllers' errors live in snake_control.errors (issue 18, item 5: each package keeps
its errors in its own module, under the one base class); their old names in snake_pin keep
working for one release, with a DeprecationWarning that names the new home."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import snake_control
import snake_control.errors as control_errors
import snake_pin
import snake_pin.errors as pin_errors

REPO = Path(__file__).resolve().parents[2]

# written out here, not read from the modules under test
MOVED = {
    "ExperimentError": pin_errors.SnakePinError,
    "OptimizeError": control_errors.ExperimentError,
    "TableLockedError": control_errors.ExperimentError,
    "PathError": pin_errors.SnakePinError,
    "GuidanceError": pin_errors.ControllerError,
    "GymEnvError": pin_errors.SnakePinError,
    "ActionError": pin_errors.StateError,
}

# Errors of snake_control that were never in snake_pin (no old name to keep).
NEW = {"AveragingError": pin_errors.SnakePinError, "OldKeyError": control_errors.ExperimentError}


def test_the_module_exports_exactly_the_controllers_errors():
    assert sorted(control_errors.__all__) == sorted(MOVED | NEW)
    assert not set(MOVED) & set(pin_errors.__all__)
    assert not set(MOVED) & set(snake_pin.__all__)
    assert set(MOVED) <= set(snake_control.__all__)


@pytest.mark.parametrize("name", sorted(MOVED | NEW))
def test_each_is_under_the_one_base_class_and_re_exported(name):
    cls = getattr(control_errors, name)
    assert cls.__module__ == "snake_control.errors"
    assert issubclass(cls, (MOVED | NEW)[name])
    assert issubclass(cls, pin_errors.SnakePinError)
    assert getattr(snake_control, name) is cls


def test_the_errors_keep_their_fields():
    exc = control_errors.ExperimentError("invalid alpha=-1: must be > 0", "alpha", "must be > 0")
    assert (exc.parameter, exc.reason, str(exc)) == (
        "alpha",
        "must be > 0",
        "invalid alpha=-1: must be > 0",
    )
    assert control_errors.GymEnvError("bad", "dt").parameter == "dt"
    assert control_errors.GuidanceError("bad", "look_ahead").parameter == "look_ahead"
    with pytest.raises(snake_pin.SnakePinError):
        raise control_errors.TableLockedError("t.csv is locked", "out")


@pytest.mark.parametrize("name", sorted(MOVED))
def test_the_old_import_warns_and_gives_the_same_class(name):
    with pytest.warns(DeprecationWarning, match=rf"snake_control\.errors\.{name}") as record:
        exec(f"from snake_pin.errors import {name} as old", namespace := {})
    assert namespace["old"] is getattr(control_errors, name)
    assert record[0].filename == "<string>"  # the importing line, not snake_pin's
    with pytest.warns(DeprecationWarning, match=rf"snake_pin\.{name} has moved"):
        assert getattr(snake_pin, name) is getattr(control_errors, name)


def test_the_warning_points_at_the_caller():
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        pin_errors.PathError  # noqa: B018
    assert [Path(w.filename).name for w in record] == [Path(__file__).name]


def test_other_names_are_still_missing():
    with pytest.raises(AttributeError, match="no attribute 'NoSuchError'"):
        pin_errors.NoSuchError  # noqa: B018
    with pytest.raises(AttributeError, match="no attribute 'NoSuchError'"):
        snake_pin.NoSuchError  # noqa: B018
    with pytest.raises(ImportError):
        exec("from snake_pin.errors import NoSuchError", {})


def test_the_old_name_works_in_a_fresh_process_that_imported_only_snake_pin():
    code = ("import warnings; warnings.simplefilter('error')\n"
            "import snake_pin, sys\n"
            "assert not [m for m in sys.modules if m.startswith('snake_control')]\n"
            "try:\n"
            "    from snake_pin.errors import PathError\n"
            "except DeprecationWarning as w:\n"
            "    print(w)\n"
            "warnings.simplefilter('ignore')\n"
            "from snake_pin.errors import PathError\n"
            "print(PathError.__module__)\n")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, cwd=REPO)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == [
        "snake_pin.errors.PathError has moved to snake_control.errors.PathError (also "
        "importable from snake_control); the old name is removed in the next release",
        "snake_control.errors",
    ]


def _raised_names(folder: Path) -> set[str]:
    """The names in ``raise X(...)`` / ``raise X`` statements of a package's sources."""
    names = set()
    for path in folder.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Raise) and node.exc is not None:
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(exc, ast.Name):
                    names.add(exc.id)
                elif isinstance(exc, ast.Attribute):
                    names.add(exc.attr)
    return names


def test_snake_pin_keeps_only_errors_it_raises_or_refines():
    raised = _raised_names(REPO / "snake_pin")
    kept = {n: getattr(pin_errors, n) for n in pin_errors.__all__}
    for name, cls in kept.items():
        used = name in raised or any(
            issubclass(other, cls) and other_name in raised for other_name, other in kept.items()
        )
        assert used, f"snake_pin.errors.{name} is raised by no module of snake_pin"
    assert not set(MOVED) & raised  # and none of the moved ones


def test_no_other_module_of_snake_control_defines_a_public_error():
    defined = []
    for path in sorted((REPO / "control").rglob("*.py")):
        if path.name == "errors.py" and path.parent.name == "control":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.ClassDef) and not node.name.startswith("_")
                    and node.name.endswith("Error")):  # fmt: skip
                defined.append(f"{path.relative_to(REPO)}: {node.name}")
    assert defined == []


def test_no_module_imports_a_moved_error_from_its_old_home():
    offenders = []
    for folder in ("control", "tests", "examples", "tools", "benchmarks"):
        for path in sorted((REPO / folder).rglob("*.py")):
            rel = path.relative_to(REPO).as_posix()
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if (isinstance(node, ast.ImportFrom) and node.module == "snake_pin.errors"
                        and {a.name for a in node.names} & set(MOVED)):  # fmt: skip
                    offenders.append(f"{rel}:{node.lineno}")
                if (isinstance(node, ast.Attribute) and node.attr in MOVED
                        and isinstance(node.value, ast.Name)
                        and node.value.id in ("snake_pin", "sp")):  # fmt: skip
                    offenders.append(f"{rel}:{node.lineno}")
    assert offenders == []


def test_a_pickled_error_comes_back_from_its_new_module():
    import pickle

    exc = pickle.loads(pickle.dumps(control_errors.PathError("fewer than two way-points")))
    assert type(exc) is importlib.import_module("snake_control.errors").PathError
    assert str(exc) == "fewer than two way-points"


def test_the_front_ends_read_fields_not_messages():
    """Issue 18, item 5: the errors a front end rewords carry what it needs as fields."""
    from snake_control.experiments.grid import sweep_specs
    from snake_control.guidance import IntegralLOS, LOSGuidance
    from snake_pin.viz.contact import check_force_scale
    from snake_pin.viz.server import check_host

    with pytest.raises(control_errors.GuidanceError) as info:
        LOSGuidance(look_ahead=-1.0)
    assert info.value.parameter == "look_ahead"
    with pytest.raises(control_errors.GuidanceError) as info:
        IntegralLOS(integral_gain=-1.0)
    assert info.value.parameter == "integral_gain"
    for check, value, name in ((check_force_scale, -1.0, "force_scale"), (check_host, "x", "host")):
        with pytest.raises(pin_errors.ViewerError) as info:
            check(value)
        assert info.value.parameter == name and info.value.reason.startswith("must be ")
        assert str(info.value) == f"{name} {info.value.reason}"
    with pytest.raises(control_errors.OldKeyError) as info:
        sweep_specs({"base": {"alpha": 0.5}})
    assert (info.value.parameter, info.value.new_key) == ("alpha", "controller.gait.alpha")


def test_the_command_line_names_the_option_from_the_errors_parameter(tmp_path):
    """A look-ahead the guidance law refuses (beyond MAX_LOOK_AHEAD: the option's own type
    takes it) is reported by its option, chosen from the GuidanceError's .parameter."""
    args = ["simulate", "--design", "paper", "--look-ahead", "1e9", "--t-final", "1",
            "--out", str(tmp_path / "run")]  # fmt: skip
    proc = subprocess.run([sys.executable, "-m", "snake_control.cli", *args],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "--look-ahead: look_ahead Delta must be in" in proc.stderr, proc.stderr
