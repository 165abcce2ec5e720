"""CompiledRK45 is scipy's RK45 to the last bit: steps, rejections, dense output."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import RK45

from snake_pin.rk45 import CompiledRK45

N_STATE = 116  # the size of the hybrid plant's y for the obstacle-aided preset


def _stiffish(t, y):
    """A nonlinear system with fast and slow parts (many rejected steps at loose tol)."""
    n = y.size
    k = np.linspace(1.0, 3000.0, n)
    return -k * np.tanh(y) + np.sin(3.0 * t + np.arange(n)) + 0.1 * np.roll(y, 1) ** 2


@pytest.mark.parametrize(("rtol", "atol", "max_step"), [(1e-6, 1e-8, np.inf), (1e-3, 1e-6, 0.01)])
def test_steps_and_dense_output_are_scipys_to_the_bit(rtol, atol, max_step):
    y0 = np.random.default_rng(5).uniform(-1.0, 1.0, N_STATE)
    ours = CompiledRK45(_stiffish, 0.0, y0, 0.2, rtol=rtol, atol=atol, max_step=max_step)
    ref = RK45(_stiffish, 0.0, y0, 0.2, rtol=rtol, atol=atol, max_step=max_step)
    steps = 0
    while ref.status == "running":
        ref.step()
        ours.step()
        steps += 1
        assert ours.status == ref.status and ours.t == ref.t and ours.nfev == ref.nfev
        np.testing.assert_array_equal(ours.y, ref.y)
        np.testing.assert_array_equal(ours.f, ref.f)
        assert ours.h_abs == ref.h_abs
        d_ours, d_ref = ours.dense_output(), ref.dense_output()
        for s in np.linspace(ref.t_old, ref.t, 5):
            np.testing.assert_array_equal(d_ours(s), d_ref(s))  # np.float64: the fast path
            np.testing.assert_array_equal(d_ours(float(s)), d_ref(s))  # and a Python float
        np.testing.assert_array_equal(d_ours(np.array([ref.t_old, ref.t])),
                                      d_ref(np.array([ref.t_old, ref.t])))  # fmt: skip
    assert steps > 50


def test_a_complex_state_takes_scipys_arithmetic():
    def fun(t, y):
        return 1j * y

    ours = CompiledRK45(fun, 0.0, np.array([1.0 + 0j]), 1.0)
    ref = RK45(fun, 0.0, np.array([1.0 + 0j]), 1.0)
    while ref.status == "running":
        ref.step()
        ours.step()
        np.testing.assert_array_equal(ours.y, ref.y)


def test_an_array_atol_takes_scipys_arithmetic():
    y0 = np.random.default_rng(6).uniform(-1.0, 1.0, 8)
    atol = np.full(8, 1e-8)
    ours = CompiledRK45(_stiffish, 0.0, y0, 0.05, rtol=1e-6, atol=atol)
    ref = RK45(_stiffish, 0.0, y0, 0.05, rtol=1e-6, atol=atol)
    while ref.status == "running":
        ref.step()
        ours.step()
        np.testing.assert_array_equal(ours.y, ref.y)
    assert ours.nfev == ref.nfev
