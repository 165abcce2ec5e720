"""snake_pin.load("erd:NAME"): example-robot-data's URDFs by name."""

from __future__ import annotations

import pytest

import snake_pin
from snake_pin.designs import erd_names, erd_urdf_path

pytest.importorskip("example_robot_data")


def test_load_erd_double_pendulum_with_friction():
    snake = snake_pin.load("erd:double_pendulum", c_t=1.0, c_n=1.0)
    assert snake.n_links == 3
    assert snake.source.endswith("double_pendulum_description/urdf/double_pendulum.urdf")
    assert list(snake.c_t) == [1.0, 1.0, 1.0]
    same = snake_pin.Snake.from_urdf(erd_urdf_path("double_pendulum"), c_t=1.0, c_n=1.0)
    assert list(snake.link_names) == list(same.link_names)


def test_load_erd_without_friction_says_so():
    with pytest.raises(snake_pin.FrictionError):
        snake_pin.load("erd:double_pendulum")


def test_unknown_erd_name_lists_the_available_ones():
    with pytest.raises(snake_pin.DesignNotFoundError) as info:
        snake_pin.load("erd:nosuch")
    assert info.value.name == "erd:nosuch"
    assert "erd:double_pendulum" in info.value.available
    assert "erd:double_pendulum" in str(info.value)


def test_every_erd_name_resolves_to_an_installed_file():
    names = erd_names()
    assert "erd:ur5" in names
    for name in names:
        assert erd_urdf_path(name[len("erd:") :]).is_file(), name


def test_load_shipped_design_friction_override_and_head():
    assert list(snake_pin.load("paper", c_t=2.0).c_t) == [2.0] * 4
    with pytest.raises(snake_pin.DesignError):
        snake_pin.load("paper", head="root")
    with pytest.raises(snake_pin.DesignNotFoundError):
        snake_pin.load("nosuch")
