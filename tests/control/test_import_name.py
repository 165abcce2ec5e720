"""The controllers import as ``snake_control`` and coexist with python-control's ``control``."""

import subprocess
import sys

import pytest


def test_snake_control_and_python_control_share_an_environment(tmp_path):
    pytest.importorskip("control", reason="python-control is in the test extra")
    # run outside the repository, where the folder control/ is not on sys.path
    code = (
        "import control, snake_control, snake_pin, sys\n"
        "assert hasattr(control, 'tf'), control.__file__\n"
        "sys_ = control.tf([1.0], [1.0, 1.0])\n"
        "print(float(control.dcgain(sys_)))\n"
        "print(snake_control.PathFollowingController(snake_pin.load('paper')).n_links)\n"
        "print('snake_control' in sys.modules, 'control.figures' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1.0", "4", "True", "False"]


def test_snake_pin_does_not_import_the_controllers(tmp_path):
    code = "import sys, snake_pin; print(any(m.startswith('snake_control') for m in sys.modules))"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
