"""Angle wrapping, the one law of both packages (snake_pin.angles), against its NumPy form."""

from __future__ import annotations

import math

import numpy as np

import snake_pin
from snake_control.heading import HeadingController, wrap_angle, wrap_angles
from snake_control.path_following import PathFollowingController
from snake_pin.angles import wrap_angle as compiled_wrap


def _numpy_wrap(a):
    """In [-pi, pi): unchanged; else (a + pi) mod 2 pi - pi (NumPy's float modulo)."""
    a = np.asarray(a, dtype=float)
    inside = (a >= -math.pi) & (a < math.pi)
    with np.errstate(invalid="ignore"):
        return np.where(inside, a, np.mod(a + math.pi, 2.0 * math.pi) - math.pi)


_EDGES = [
    math.pi, -math.pi, np.nextafter(math.pi, 0.0), np.nextafter(-math.pi, -4.0), 0.0, -0.0,
    0.1, 0.3, 3 * math.pi, -3 * math.pi, 1e300, -1e300, np.inf, -np.inf, np.nan,
]  # fmt: skip


def test_the_scalar_wrap_is_the_numpy_form_and_the_array_wrap_to_the_bit():
    rng = np.random.default_rng(7)
    values = np.concatenate(
        [rng.uniform(-40.0, 40.0, 3_000), rng.uniform(-4.0, 4.0, 3_000), _EDGES]
    )
    expected = _numpy_wrap(values)
    scalar = np.array([compiled_wrap(float(v)) for v in values])
    python = np.array([wrap_angle(float(v)) for v in values])
    for got in (scalar, python, wrap_angles(values)):
        np.testing.assert_array_equal(got, expected)
        np.testing.assert_array_equal(np.signbit(got), np.signbit(expected))


def test_an_angle_in_range_is_returned_unchanged():
    """(0.1 + pi) mod 2 pi - pi is 0.10000000000000009: the wrap must not round it."""
    assert wrap_angle(0.1) == 0.1 and wrap_angle(0.3) == 0.3
    assert HeadingController(wrap=True).error(0.1, 0.0) == 0.1
    np.testing.assert_allclose(wrap_angle(0.1 + 4 * math.pi), 0.1, rtol=0, atol=1e-14)


def test_the_path_following_law_wraps_an_error_in_range_to_itself():
    """With the heading error in [-pi, pi) throughout, the compiled law's wrap is the
    identity: wrap on and off give the same run, to the bit."""
    snake = snake_pin.load("paper")
    x0 = snake.straight_state(theta_n=0.3, p=(0.0, 0.5))
    runs = []
    for wrap in (True, False):
        ctrl = PathFollowingController(snake, heading=HeadingController(wrap=wrap))
        runs.append(snake_pin.simulate(snake, ctrl, x0, np.zeros(6), 2.0, dt_sample=0.1))
    err = runs[0].signals["theta_ref"] - runs[0].theta_n
    assert np.all(np.abs(err) < 3.0)  # in range: the premise
    np.testing.assert_array_equal(runs[0].x, runs[1].x)
    np.testing.assert_array_equal(runs[0].signals["sigma"], runs[1].signals["sigma"])
