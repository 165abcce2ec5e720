"""Every command and snippet of the README runs as written, as a new user would run it.

Each ```python block runs as a script, and each command line of the ```bash blocks (but the
quick start's install line and the test command, which CI runs itself) runs through the
shell, in a temporary folder that holds the repository's examples/ and urdf/ (what a new
user has after cloning), with the installed ``snake-pin`` and ``python`` of this
environment. A command that fails, or a snippet that raises, fails the test with its output.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text(encoding="utf-8")
SKIP = ("pip install", "python -m pytest")  # the quick start's install and CI's own test run


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.S)


def _commands() -> list[str]:
    lines = []
    for block in _blocks("bash"):
        block = block.replace("\\\n", " ")  # continued lines
        for line in block.splitlines():
            line = line.split("  #")[0].strip()  # the README's trailing comments
            if line and not line.startswith("#") and not any(s in line for s in SKIP):
                lines.append(line)
    return lines


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    """A folder like a fresh clone's root: examples/ and urdf/ (copied, so nothing writes
    into the repository)."""
    d = tmp_path_factory.mktemp("readme")
    for name in ("examples", "urdf"):
        shutil.copytree(REPO / name, d / name)
    return d


def _env() -> dict:
    env = dict(os.environ)
    bin_dir = str(Path(sys.executable).parent)
    env["PATH"] = bin_dir + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    return env


def test_the_readme_has_what_this_test_runs():
    assert len(_blocks("python")) >= 2
    assert any(c.startswith("snake-pin simulate") for c in _commands())


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(_blocks("python"))))
def test_python_snippet_runs_as_written(index, workdir):
    code = _blocks("python")[index]
    script = workdir / f"snippet_{index}.py"
    script.write_text(code, encoding="utf-8")
    run = subprocess.run(
        [sys.executable, script.name],
        cwd=workdir,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=600,
        stdin=subprocess.DEVNULL,
    )
    assert run.returncode == 0, f"snippet {index} failed:\n{code}\n--- stderr\n{run.stderr}"


@pytest.mark.slow
def test_command_lines_run_as_written_in_order(workdir):
    """In order: later lines use what earlier ones wrote (e.g. runs/tapered6)."""
    for command in _commands():
        run = subprocess.run(
            command,
            shell=True,
            cwd=workdir,
            env=_env(),
            capture_output=True,
            text=True,
            timeout=600,
            stdin=subprocess.DEVNULL,
        )
        assert run.returncode == 0, f"{command!r} exited {run.returncode}:\n{run.stderr}"


def test_toml_snippets_are_valid_sweeps():
    """Each ```toml block of the README is a sweep description (dotted keys) as written."""
    import tomllib

    from snake_control.experiments import sweep_specs

    blocks = _blocks("toml")
    assert len(blocks) >= 4
    for block in blocks:
        specs = sweep_specs(tomllib.loads(block))
        assert specs, block
