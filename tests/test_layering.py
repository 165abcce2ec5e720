"""The rooms and their arrows (issue 18 item 5): the library snake_pin imports neither the
controllers nor the command line; the command line is a room above both, and a command
loads only what it uses (``snake-pin urdf --list``: no controller, no pandas)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("pandas", "matplotlib", "dask", "meshcat")


def _modules_after(code: str) -> list[str]:
    probe = (f"{code}\nimport sys\n"
             "print('\\n'.join(sorted(m for m in sys.modules)))")  # fmt: skip
    run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=300, cwd=REPO)  # fmt: skip
    assert run.returncode == 0, run.stderr
    return run.stdout.split()


def test_import_snake_pin_loads_no_controller_and_no_pandas():
    loaded = _modules_after("import snake_pin")
    assert [m for m in loaded if m.startswith("snake_control")] == []
    assert [m for m in loaded if m.split(".")[0] in HEAVY] == []


def test_urdf_list_loads_no_controller_and_no_pandas():
    loaded = _modules_after("from snake_control.cli import main\nmain(['urdf', '--list'])")
    ours = [m for m in loaded if m.startswith("snake_control")]
    assert ours and all(m == "snake_control" or m.startswith("snake_control.cli") for m in ours)
    assert [m for m in loaded if m.split(".")[0] in HEAVY] == []


def test_no_module_of_snake_pin_imports_snake_control():
    offenders = []
    for path in sorted((REPO / "snake_pin").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            offenders += [f"{path.relative_to(REPO)}: {n}" for n in names
                          if n.split(".")[0] == "snake_control"]  # fmt: skip
    assert offenders == []
