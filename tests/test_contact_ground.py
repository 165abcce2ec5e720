"""The isotropic Coulomb ground (10)-(15) against an independent numpy computation, its
convergence as eps shrinks, and a sliding snake through plain simulate()."""

from __future__ import annotations

import numpy as np
import pytest

import snake_pin
from snake_pin.design import SnakeDesign
from snake_pin.environments import environment_from_dict
from snake_pin.errors import ForceModelError

N, MU, G = 5, 0.3, 9.81
DESIGN = SnakeDesign(
    n_links=N,
    link_length=[0.14, 0.1, 0.12, 0.14, 0.08],
    link_mass=[1.0, 0.5, 0.8, 1.2, 0.3],
    link_inertia=0.0016,
    c_t=1.0,
    c_n=10.0,
    name="ground",
)


def generalized(snake, x, f, tau):
    """sum_i J_i^T f_i + (d theta / d x)^T tau, J_i by central differences of the CMs."""
    h = 1e-7
    out = np.zeros(N + 2)
    for k, e in enumerate(np.eye(N + 2)):
        dc = (snake.link_positions(x + h * e) - snake.link_positions(x - h * e)) / (2 * h)
        dth = (snake.link_angles(x + h * e) - snake.link_angles(x - h * e)) / (2 * h)
        out[k] = np.sum(dc * f) + dth @ tau
    return out


def law(snake, x, xdot, eps):
    """(10)-(15) from Pinocchio's link velocities: raw (eps = 0) or smoothed."""
    v = snake.link_velocities(x, xdot)
    w = snake.link_angles(xdot)  # link rates: theta is linear in x
    m, half = np.asarray(DESIGN.link_mass), 0.5 * np.asarray(DESIGN.link_length)
    f = -MU * m[:, None] * G * v / np.sqrt(np.sum(v**2, axis=1) + eps**2)[:, None]
    s = np.sign(w) if eps == 0 else w / np.sqrt(w**2 + (eps / half) ** 2)
    return f, -0.5 * MU * m * G * half * s


def test_forces_match_the_independent_law():
    rng = np.random.default_rng(0)
    for eps in (1e-2, 1e-4):
        snake = snake_pin.Snake.from_design(DESIGN, snake_pin.IsotropicCoulombGround(MU, eps, G))
        for _ in range(3):
            x, xdot = rng.normal(size=N + 2), rng.normal(scale=0.3, size=N + 2)
            f, tau = law(snake, x, xdot, eps)
            np.testing.assert_allclose(
                snake.friction_force(x, xdot), generalized(snake, x, f, tau), atol=1e-7
            )


def test_converges_to_the_raw_law_as_eps_shrinks():
    rng = np.random.default_rng(1)
    x, xdot = rng.normal(size=N + 2), rng.normal(scale=0.3, size=N + 2)
    errors = []
    for eps in (1e-1, 1e-2, 1e-3, 1e-4):
        snake = snake_pin.Snake.from_design(DESIGN, snake_pin.IsotropicCoulombGround(MU, eps, G))
        f, tau = law(snake, x, xdot, 0.0)
        errors.append(np.max(np.abs(snake.friction_force(x, xdot) - generalized(snake, x, f, tau))))
    errors = np.array(errors)
    assert np.all(np.diff(errors) < 0)
    # O(eps^2) away from rest: each decade of eps gains about two decades
    assert errors[2] / errors[1] < 0.05 and errors[3] / errors[2] < 0.05


class Zero(snake_pin.Controller):
    def control(self, t, x, xdot, z):
        return np.zeros(N - 1), np.zeros(0)


def test_a_sliding_snake_decelerates_at_mu_g():
    eq = SnakeDesign(
        n_links=N,
        link_length=0.14,
        link_mass=1.0,
        link_inertia=0.0016,
        c_t=1.0,
        c_n=10.0,
        name="slide",
    )
    snake = snake_pin.Snake.from_design(eq, snake_pin.IsotropicCoulombGround(MU, 1e-4, G))
    v0 = 0.5
    x0 = snake.straight_state(0.3)
    xdot0 = np.zeros(N + 2)
    xdot0[N:] = v0 * np.array([np.cos(0.3), np.sin(0.3)])
    traj = snake_pin.simulate(snake, Zero(), x0, xdot0, 0.1, dt_sample=0.01)
    speed = np.hypot(*traj.p_dot.T)
    np.testing.assert_allclose(speed, v0 - MU * G * traj.t, atol=1e-6)
    np.testing.assert_allclose(traj.xdot[:, :N], 0.0, atol=1e-9)  # no rotation, no bending


def test_parameters_and_record():
    env = snake_pin.IsotropicCoulombGround(0.2, 1e-3)
    assert environment_from_dict(env.describe()) == env
    with pytest.raises(ForceModelError):
        snake_pin.IsotropicCoulombGround(eps=0.0)
    with pytest.raises(ForceModelError):
        snake_pin.IsotropicCoulombGround(mu=-1.0)
    with pytest.raises(ForceModelError):
        env.tables(N, np.ones(N))  # needs the lengths
