"""The wheel ships every package: pyproject.toml's explicit package list is the source tree's.

A non-editable ``pip install .`` installs only the packages listed under
``[tool.setuptools] packages``; one left out (``snake_pin.contact`` once was) imports
in an editable checkout and fails in a wheel.
"""

from __future__ import annotations

from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib", reason="Python >= 3.11 reads pyproject.toml")

REPO = Path(__file__).resolve().parents[1]


def _source_packages() -> set[str]:
    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    folders = {"snake_pin": "snake_pin", **config["tool"]["setuptools"]["package-dir"]}
    found = set()
    for name, folder in folders.items():
        for init in (REPO / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(REPO / folder)
            found.add(".".join((name, *rel.parts)))
    return found


def test_every_source_package_is_in_the_wheel_list():
    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    listed = set(config["tool"]["setuptools"]["packages"])
    assert listed == _source_packages()
