"""Partial feedback linearisation (12)-(18) and the paper's Remark I on beta.

Remark I claims each beta_i < 0 and sum_i beta_i nearly constant and below -1 for any
N. Measured here along the Section VI gait (alpha = 30 deg, omega = pi rad/s,
delta = 120 deg) for uniform paper links; run with ``pytest -s`` to see the numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

import snake_pin
from snake_pin import PartialLinearization, Snake, SnakeDesign

DESIGNS = {
    "uniform2": SnakeDesign(2, 0.2, 0.5, 0.002, c_t=1.0, c_n=5.0),
    "uniform4": snake_pin.PAPER_DESIGN,
    "uniform10": snake_pin.get_design("uniform10"),
    "tapered6": snake_pin.get_design("tapered6"),
}


@pytest.fixture(scope="module")
def snakes():
    return {name: Snake.from_design(d) for name, d in DESIGNS.items()}


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_linearizing_torques_give_the_commanded_joint_accelerations(
    name, snakes, rng, random_state
):
    snake = snakes[name]
    k = snake.n_joints
    for _ in range(10):
        x, xdot = random_state(rng, snake.n_links)
        vartheta = rng.normal(0.0, 5.0, k)
        pl = snake.partial_linearization(x, xdot)
        assert isinstance(pl, PartialLinearization)
        tau = snake.joint_torques(x, xdot, vartheta)
        np.testing.assert_allclose(tau, pl.torques(vartheta), rtol=1e-14, atol=1e-15)
        xddot = snake.forward_dynamics(x, xdot, tau)
        scale = np.abs(xddot).max()
        np.testing.assert_allclose(xddot[:k], vartheta, rtol=1e-9, atol=1e-9 * scale)  # (15)
        np.testing.assert_allclose(
            xddot[k], pl.f[0] + pl.beta @ vartheta, rtol=1e-9, atol=1e-9 * scale
        )  # (16)
        np.testing.assert_allclose(
            xddot[k + 1 :], pl.f[1:], rtol=1e-9, atol=1e-9 * scale
        )  # (17)-(18)
        np.testing.assert_allclose(
            pl.unactuated_acceleration(vartheta), xddot[k:], rtol=1e-9, atol=1e-9 * scale
        )


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_terms_match_the_reference(name, snakes, rng, random_state, reference_of, assert_matches):
    snake, ref = snakes[name], reference_of(DESIGNS[name])
    for _ in range(10):
        x, xdot = random_state(rng, snake.n_links)
        pl = snake.partial_linearization(x, xdot)
        expected = ref.partial_linearization(x, xdot)
        for key in ("alpha", "zeta", "beta", "f"):
            assert_matches(getattr(pl, key), expected[key], err_msg=key)
        vartheta = rng.normal(0.0, 5.0, snake.n_joints)
        assert_matches(snake.joint_torques(x, xdot, vartheta), ref.joint_torques(x, xdot, vartheta))
        assert pl.sum_beta == pytest.approx(float(np.sum(expected["beta"])), rel=1e-9)
        # alpha is a Schur complement of the SPD mass matrix: SPD itself
        np.testing.assert_allclose(
            pl.alpha, pl.alpha.T, rtol=0, atol=1e-13 * np.abs(pl.alpha).max()
        )
        assert np.linalg.eigvalsh(pl.alpha).min() > 0


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_beta_depends_on_the_joint_angles_only(name, snakes, rng, random_state):
    snake = snakes[name]
    k = snake.n_joints
    x, xdot = random_state(rng, snake.n_links)
    beta = snake.partial_linearization(x, xdot).beta
    for _ in range(5):
        y, ydot = random_state(rng, snake.n_links)
        y[:k] = x[:k]  # same shape, other heading, position and velocities
        pl = snake.partial_linearization(y, ydot)
        np.testing.assert_allclose(pl.beta, beta, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(pl.coupling[0], pl.beta, rtol=0, atol=0)
        # CM coordinates: the p rows of -m22^-1 m21 vanish, (17)-(18) have no vartheta
        np.testing.assert_allclose(pl.coupling[1:], 0.0, atol=1e-13)
    if k > 1:  # and it does change with the shape
        y = x.copy()
        y[0] += 0.5
        assert np.abs(snake.partial_linearization(y, xdot).beta - beta).max() > 1e-4


def test_without_friction_the_cm_does_not_accelerate(rng, random_state):
    snake = Snake.from_design(snake_pin.PAPER_DESIGN.replace(c_t=0.0, c_n=0.0))
    for _ in range(5):
        x, xdot = random_state(rng, 4)
        pl = snake.partial_linearization(x, xdot)
        np.testing.assert_allclose(pl.f[1:], 0.0, atol=1e-13)
        assert abs(pl.f[0]) > 1e-6  # theta_N still has its Coriolis drift


@pytest.mark.parametrize("n", [2, 3, 4, 7, 10])
def test_straight_uniform_snake_has_symmetric_beta(n):
    """By the tail-head symmetry, beta_i + beta_{N-i} = -1 at q = 0: sum beta = -(N-1)/2."""
    snake = Snake.from_design(SnakeDesign(n, 0.14, 0.3, 0.0016))
    beta = snake.partial_linearization(snake.straight_state(0.4), np.zeros(n + 2)).beta
    np.testing.assert_allclose(beta + beta[::-1], -1.0, rtol=1e-12)
    np.testing.assert_allclose(beta.sum(), -(n - 1) / 2, rtol=1e-12)
    assert np.all(beta < 0) and np.all(np.diff(beta) < 0)


def test_two_links_beta_is_minus_one_half_for_any_shape(rng):
    snake = Snake.from_design(SnakeDesign(2, 0.14, 0.3, 0.0016))
    for q in rng.uniform(-np.pi, np.pi, 20):
        x = snake.layout.join([q], rng.uniform(-np.pi, np.pi), rng.normal(size=2))
        beta = snake.partial_linearization(x, rng.normal(size=4)).beta
        np.testing.assert_allclose(beta, [-0.5], rtol=1e-12)


# -- Remark I along the Section VI gait ------------------------------------------------

GAIT_ALPHA = np.deg2rad(30.0)  # [rad]
GAIT_OMEGA = np.pi  # [rad/s]
GAIT_DELTA = np.deg2rad(120.0)  # [rad]
N_SAMPLES = 200

# What was measured (uniform paper links), with the tolerances asserted below:
# N: (min sum beta, max sum beta, mean sum beta, relative variation, max_i max_t beta_i)
MEASURED = {
    2: (-0.5, -0.5, -0.5, 0.0, -0.5),
    3: (-1.01059, -0.98941, -1.0, 0.021184, -0.26838),
    4: (-1.50864, -1.49137, -1.5, 0.011513, -0.16483),
    10: (-4.50320, -4.49680, -4.5, 0.0014224, -0.029048),
}


def gait_betas(n_links: int) -> np.ndarray:
    """beta along one period of q_i(t) = alpha sin(omega t + (i-1) delta), (N_SAMPLES, N-1)."""
    snake = Snake.from_design(SnakeDesign(n_links, 0.14, 0.3, 0.0016, c_t=1.0, c_n=10.0))
    t = np.linspace(0.0, 2 * np.pi / GAIT_OMEGA, N_SAMPLES, endpoint=False)
    phases = np.arange(n_links - 1) * GAIT_DELTA
    betas = []
    for tk in t:
        q = GAIT_ALPHA * np.sin(GAIT_OMEGA * tk + phases)
        x = snake.layout.join(q, 0.0, [0.0, 0.0])
        betas.append(snake.partial_linearization(x, np.zeros(n_links + 2)).beta)
    return np.array(betas)


@pytest.mark.parametrize("n_links", sorted(MEASURED))
def test_remark_1_along_the_section_vi_gait(n_links):
    betas = gait_betas(n_links)
    sums = betas.sum(axis=1)
    lo, hi, mean = sums.min(), sums.max(), sums.mean()
    variation = (hi - lo) / abs(mean)
    print(
        f"\nRemark I, N={n_links}: all beta_i < 0: {bool(np.all(betas < 0))} "
        f"(max beta_i = {betas.max():.5f}); sum beta min {lo:.5f} max {hi:.5f} "
        f"mean {mean:.5f}; relative variation (max-min)/|mean| = {variation:.3e}; "
        f"sum beta < -1 always: {bool(np.all(sums < -1))}"
    )
    m_lo, m_hi, m_mean, m_var, m_max_beta = MEASURED[n_links]
    # TRUE: every beta_i is negative along the gait
    assert np.all(betas < 0)
    np.testing.assert_allclose(betas.max(), m_max_beta, rtol=1e-4)
    np.testing.assert_allclose([lo, hi], [m_lo, m_hi], rtol=1e-5)
    np.testing.assert_allclose(mean, m_mean, rtol=1e-9)  # mean is -(N-1)/2
    np.testing.assert_allclose(variation, m_var, rtol=1e-3, atol=1e-12)
    if n_links == 2:
        # sum beta = -0.5 exactly (NOTES.md): NOT below -1, Remark I fails for N = 2
        np.testing.assert_allclose(sums, -0.5, rtol=1e-12)
        assert np.all(sums > -1)
    elif n_links == 3:
        # sum beta oscillates about -1: above -1 for half the period, Remark I fails
        np.testing.assert_allclose(np.mean(sums > -1), 0.5, atol=0.02)
    else:
        # nearly constant along this gait (< 1.2 % for N = 4) and below -1
        assert variation < 0.012
        assert np.all(sums < -1)
