"""snake_pin.checks: one rule for scalar inputs, each caller's error class and field."""

from __future__ import annotations

import math

import numpy as np
import pytest

import snake_pin
from snake_pin.checks import nonnegative_number, positive_number, real_number
from snake_pin.contact import PhysicalContact
from snake_pin.errors import ContactModelError, SimulationError

NOT_NUMBERS = [True, np.bool_(False), "1.0", b"1", None, [1.0], 10**400, object()]


@pytest.mark.parametrize("value", NOT_NUMBERS)
def test_what_is_not_a_number_is_refused_by_every_check(value):
    for check in (real_number, positive_number, nonnegative_number):
        with pytest.raises(snake_pin.SnakePinError, match=r"x must be a number \[m\]"):
            check("x", value, "m")


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf, -math.inf, 2.5])
def test_positive_refuses_zero_negative_nan_inf_and_above_the_bound(value):
    with pytest.raises(SimulationError, match=r"h must be finite, > 0 and <= 2 \[s\]"):
        positive_number("h", value, "s", 2.0, error=SimulationError)


@pytest.mark.parametrize("value", [-1e-300, math.nan, math.inf])
def test_nonnegative_refuses_negative_nan_and_inf(value):
    with pytest.raises(snake_pin.SnakePinError, match=r"d must be finite and >= 0 \[m\]"):
        nonnegative_number("d", value, "m")


def test_valid_values_come_back_as_floats():
    assert positive_number("h", np.float32(0.5), "s", 1.0) == 0.5
    assert positive_number("h", 3, "s") == 3.0 and type(positive_number("h", 3, "s")) is float
    assert nonnegative_number("d", 0, "m") == 0.0
    assert real_number("v", -2, "m/s") == -2.0


def test_the_callers_raise_their_own_errors_with_the_same_rule():
    """simulate (SimulationError), PhysicalContact (ContactModelError with its field) and the
    Gymnasium environment (GymEnvError with its parameter) answer the same input alike."""
    from snake_control.errors import GymEnvError
    from snake_control.gym_env import PathFollowingEnv
    from snake_control.gym_policies import HeldTorque

    snake = snake_pin.load("paper")
    x0 = snake.straight_state()
    with pytest.raises(SimulationError, match=r"t_final must be finite, > 0 \[s\], got nan"):
        snake_pin.simulate(snake, HeldTorque(np.zeros(3)), x0, np.zeros(6), math.nan)
    message = r"time_step must be finite, > 0 and <= 0.1"
    with pytest.raises(ContactModelError, match=message) as info:
        PhysicalContact(time_step=math.nan)
    assert info.value.field == "time_step"
    with pytest.raises(GymEnvError, match=r"control_period must be finite, > 0 \[s\]") as gym:
        PathFollowingEnv(control_period=math.inf)
    assert gym.value.parameter == "control_period"
