"""Hostile values (issue 22, low items): one named error instead of a traceback or a
wrong message, in the command line, the Gymnasium environment and the Python API.

The command-line cases run ``main()`` in this process: each must exit with ONE line
``snake-pin: error: ...`` naming the real cause, before any simulation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import snake_pin
from snake_control.cli import main
from snake_control.errors import ActionError, GuidanceError, GymEnvError, PathError
from snake_control.guidance import IntegralLOS, LOSGuidance
from snake_control.paths import Circle, Line, Waypoints
from snake_pin.environments import CoulombGround, ViscousGround, Water
from snake_pin.errors import ControllerError, ForceModelError, SimulationError

SIM = ["simulate", "--design", "paper", "--no-progress", "--t-final", "0.5"]


def _cli(capsys, tmp_path, *argv):
    capsys.readouterr()
    status = main([*SIM, *map(str, argv), "--out", str(tmp_path / "never")])
    err = capsys.readouterr().err
    return status, err


# ----------------------------------------------------------------------------
# simulate
# ----------------------------------------------------------------------------
def test_look_ahead_has_a_documented_minimum(capsys, tmp_path):
    # Delta = 1e-100 made (e^2 + Delta^2)^2 underflow to 0 in the law: ZeroDivisionError
    from snake_control.guidance import MIN_LOOK_AHEAD

    for bad in (1e-100, 0.5 * MIN_LOOK_AHEAD):
        with pytest.raises(GuidanceError, match="look_ahead"):
            LOSGuidance(look_ahead=bad)
        with pytest.raises(GuidanceError, match="look_ahead"):
            IntegralLOS(look_ahead=bad)
    assert LOSGuidance(look_ahead=MIN_LOOK_AHEAD).look_ahead == MIN_LOOK_AHEAD
    status, err = _cli(capsys, tmp_path, "--look-ahead", "1e-100", "--p0=0,0")
    assert status == 2
    assert "--look-ahead" in err and "1e-06" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize(
    ("argv", "fragments"),
    [
        (["--environment", "coulomb", "--mu-n", "1e308"], ("--mu-n", "1e+09")),
        (["--omega", "1e300"], ("--omega", "1e+06")),
        (["--alpha", "1e300"], ("--alpha",)),
    ],
)
def test_overflowing_values_name_the_value_not_sum_beta(capsys, tmp_path, argv, fragments):
    status, err = _cli(capsys, tmp_path, *argv)
    assert status == 2, err
    assert "sum(beta)" not in err and len(err.splitlines()) == 1
    for fragment in fragments:
        assert fragment in err


def test_a_non_finite_law_names_its_stage_not_sum_beta():
    from snake_control import PathFollowingController

    snake = snake_pin.load("paper")
    controller = PathFollowingController(snake)
    x = snake.straight_state(theta_n=0.5, p=(0.0, 1.0))
    xdot = np.full(snake.layout.size, 1e300)  # the model's forces overflow
    with pytest.raises(ControllerError) as info:
        controller.control(0.0, x, xdot, controller.initial_state())
    assert "sum(beta)" not in str(info.value)
    assert "not finite" in str(info.value)


def test_path_coordinates_and_radii_are_bounded(capsys, tmp_path):
    from snake_control.paths import MAX_COORDINATE

    with pytest.raises(PathError, match="radius"):
        Circle(center=(0.0, 0.0), radius=1e300)
    with pytest.raises(PathError, match="center"):
        Circle(center=(1e300, 0.0), radius=1.0)
    with pytest.raises(PathError, match="point"):
        Line(point=(0.0, 2 * MAX_COORDINATE))
    with pytest.raises(PathError, match="points"):
        Waypoints(points=((0.0, 0.0), (1e300, 0.0)))
    assert Circle(radius=MAX_COORDINATE).radius == MAX_COORDINATE
    status, err = _cli(capsys, tmp_path, "--path", "circle:0,0,1e300")
    assert status == 2
    assert "radius" in err and "--p0" not in err


@pytest.mark.parametrize("scale", ["1e-300", "1e300"])
def test_model_mass_scale_out_of_range_is_the_same_usage_error(capsys, tmp_path, scale):
    status, err = _cli(capsys, tmp_path, "--model-mass-scale", scale)
    assert status == 2, err
    assert "--model-mass-scale" in err and "1e-06" in err and "1e+06" in err


# ----------------------------------------------------------------------------
# the Gymnasium environment
# ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def env():
    from snake_control.gym_env import PathFollowingEnv

    return PathFollowingEnv(episode_length=1.0)


@pytest.mark.parametrize("state", [5, "ab", (1, 2, 3), ([0.0] * 6, "x")])
def test_reset_initial_state_is_a_gym_env_error(env, state):
    with pytest.raises(GymEnvError, match="initial_state") as info:
        env.reset(options={"initial_state": state})
    assert info.value.parameter == "initial_state"


def test_constructor_initial_state_is_a_gym_env_error():
    from snake_control.gym_env import PathFollowingEnv

    with pytest.raises(GymEnvError) as info:
        PathFollowingEnv(initial_state=(np.zeros(6), np.full(6, np.nan)))
    assert info.value.parameter == "initial_state"


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"episode_length": 1e300, "control_period": 1e-300}, "episode_length"),
        ({"episode_length": 1e300, "control_period": 1e-6}, "episode_length"),
        ({"episode_length": math.inf}, "episode_length"),
        ({"torque_limit": 1e308}, "torque_limit"),
        ({"action_mode": "gait", "offset_max": 1e308}, "offset_max"),
        ({"rate_bound": 1e308}, "rate_bound"),
        ({"atol": True}, "atol"),
        ({"rtol": "1e-6"}, "rtol"),
    ],
)
def test_gym_env_arguments_are_bounded(kwargs, parameter):
    from snake_control.gym_env import PathFollowingEnv

    with pytest.raises(GymEnvError, match=parameter) as info:
        PathFollowingEnv(**kwargs)
    assert info.value.parameter == parameter


def test_gym_env_largest_torque_limit_samples_finite_actions():
    from snake_control.gym_env import MAX_BOUND, PathFollowingEnv

    env = PathFollowingEnv(torque_limit=MAX_BOUND)
    env.action_space.seed(0)
    a = env.action_space.sample()
    assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= MAX_BOUND)


@pytest.mark.parametrize(
    "action", [np.array([1 + 2j, 0, 0]), [1j, 0.0, 0.0], [True, False, True], ["1", "2", "3"]]
)
def test_non_real_actions_are_refused(env, action):
    env.reset(seed=0)
    with pytest.raises(ActionError, match="real"):
        env.step(action)


# ----------------------------------------------------------------------------
# the Python API: the environments' one validator, simulate's numbers
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("current", ["12", b"ab", bytearray(b"ab"), ("1", "2"), (1 + 0j, 0.0)])
def test_water_current_refuses_strings_and_bytes(current):
    with pytest.raises(ForceModelError, match="current"):
        Water(current=current)


@pytest.mark.parametrize(
    "make",
    [
        lambda: Water(c_t=True),
        lambda: Water(c_n=(1.0, np.True_)),
        lambda: Water(mu_n="0.4"),
        lambda: ViscousGround(c_t=b"1"),
        lambda: CoulombGround(eps=True),
        lambda: CoulombGround(mu_n=np.array([True, False])),
        lambda: Water(lambda_2=1e308),
        lambda: Water(current=(1e300, 0.0)),
    ],
)
def test_environment_parameters_refuse_bools_strings_and_huge_values(make):
    with pytest.raises(ForceModelError):
        make()


def test_environment_values_that_were_valid_stay_the_same():
    w = Water(c_t=(0.5, 1), c_n=np.array([2, 3]), current=[0, 0.05], mu_n=np.float32(0.25))
    np.testing.assert_allclose(w.c_t, (0.5, 1.0), rtol=0, atol=0)
    np.testing.assert_allclose(w.c_n, (2.0, 3.0), rtol=0, atol=0)
    np.testing.assert_allclose(w.current, (0.0, 0.05), rtol=0, atol=0)
    assert w.mu_n == 0.25


def test_from_fluid_bad_value_is_a_force_model_error():
    with pytest.raises(ForceModelError, match="rho"):
        Water.from_fluid("a", 0.03, 2.0, 1.0, 0.03, 0.02, 0.07)
    with pytest.raises(ForceModelError, match="C_d"):
        Water.from_fluid(1000.0, 0.03, True, 1.0, 0.03, 0.02, 0.07)
    w = Water.from_fluid(1000, 0.03, 2, 1, 0.03, 0.02, 0.07)
    np.testing.assert_allclose(w.c_n2, 0.5 * 1000 * 2 * 2 * 0.03 * 2 * 0.07, rtol=1e-15)
    np.testing.assert_allclose(w.mu_n, 1000 * math.pi * 0.03**2 * 2 * 0.07, rtol=1e-15)


@pytest.mark.parametrize("name", ["atol", "rtol", "dt_sample"])
def test_simulate_refuses_bools_for_floats(name):
    from snake_control import PathFollowingController

    snake = snake_pin.load("paper")
    x0 = snake.straight_state(theta_n=0.0, p=(0.0, 0.0))
    controller = PathFollowingController(snake)
    xdot0 = np.zeros(snake.layout.size)
    with pytest.raises(SimulationError, match=name):
        snake_pin.simulate(snake, controller, x0, xdot0, 1.0, **{name: True})
