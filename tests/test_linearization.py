"""Partial feedback linearisation (12)-(18) and the paper's Remark I on beta.

Remark I claims each beta_i < 0 and sum_i beta_i nearly constant and below -1 for any
N. Checked along the Section VI gait (alpha = 30 deg, omega = pi rad/s, delta = 120 deg)
for uniform paper links against the reference model and the tail-head reversal law;
run with ``pytest -s`` to see the numbers.
"""

from __future__ import annotations

import numpy as np
import pytest
from reference.closed_form import ReferenceSnake

import snake_pin
from snake_pin import Snake, SnakeDesign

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


def test_without_friction_the_cm_does_not_accelerate(rng, random_state, reference_of):
    design = snake_pin.PAPER_DESIGN.replace(c_t=0.0, c_n=0.0)
    snake, ref = Snake.from_design(design), reference_of(design)
    for _ in range(5):
        x, xdot = random_state(rng, 4)
        pl = snake.partial_linearization(x, xdot)
        np.testing.assert_allclose(pl.f[1:], 0.0, atol=1e-13)
        # theta_N keeps its Coriolis drift: the reference's frictionless f_thetaN
        f_theta = ref.partial_linearization(x, xdot)["f"][0]
        assert abs(f_theta) > 1e-3
        np.testing.assert_allclose(pl.f[0], f_theta, rtol=1e-9)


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
#
# Two laws of the uniform snake fix what Remark I is about, independently of the code:
# (a) tail-head reversal: read from the head, the same physical snake has its joint
# angles reversed (and negated, which beta ignores by mirror symmetry) and head angle
# theta_1 = theta_N - sum q, so the angular momentum row gives
# beta_i(q) + beta_{N-i}(reversed q) = -1 for ANY shape q; (b) the gait
# q_i = alpha sin(omega t + (i-1) delta), reversed, is the gait at
# t' = (pi - (N-2) delta) / omega - t. Hence sum beta(t) + sum beta(t') = -(N-1): the
# mean over a period is -(N-1)/2 exactly, and for N = 3, sum beta + 1 is odd under
# t -> t', so sum beta > -1 for exactly half the period. The values of beta are checked
# against the closed-form reference model.

GAIT_ALPHA = np.deg2rad(30.0)  # [rad]
GAIT_OMEGA = np.pi  # [rad/s]
GAIT_DELTA = np.deg2rad(120.0)  # [rad]
N_SAMPLES = 200
GAIT_DESIGN = dict(link_length=0.14, link_mass=0.3, link_inertia=0.0016, c_t=1.0, c_n=10.0)


def gait_shapes(n_links: int, t) -> np.ndarray:
    """q_i(t) = alpha sin(omega t + (i-1) delta), shape (len(t), N-1)."""
    phases = np.arange(n_links - 1) * GAIT_DELTA
    return GAIT_ALPHA * np.sin(GAIT_OMEGA * np.asarray(t, dtype=float)[:, None] + phases)


def betas_of(snake: Snake, shapes: np.ndarray) -> np.ndarray:
    """beta of snake_pin at each shape (heading 0, CM at the origin, at rest)."""
    zero = np.zeros(snake.layout.size)
    return np.array(
        [snake.partial_linearization(snake.layout.join(q, 0.0, [0.0, 0.0]), zero).beta
         for q in shapes]
    )  # fmt: skip


def reference_betas_of(ref: ReferenceSnake, shapes: np.ndarray) -> np.ndarray:
    """beta of the closed-form reference at each shape."""
    zero = np.zeros(ref.n_links + 2)
    return np.array(
        [ref.partial_linearization(np.concatenate([q, [0.0, 0.0, 0.0]]), zero)["beta"]
         for q in shapes]
    )  # fmt: skip


@pytest.mark.parametrize("n_links", [2, 3, 4, 7])
def test_beta_tail_head_reversal_law_at_random_shapes(n_links, rng):
    """beta_i(q) + beta_{N-i}(reversed q) = -1 and beta(-q) = beta(q), uniform snake."""
    snake = Snake.from_design(SnakeDesign(n_links, **GAIT_DESIGN))
    shapes = rng.uniform(-1.2, 1.2, (20, n_links - 1))
    beta = betas_of(snake, shapes)
    beta_rev = betas_of(snake, shapes[:, ::-1])
    np.testing.assert_allclose(beta + beta_rev[:, ::-1], -1.0, rtol=0, atol=1e-13)
    np.testing.assert_allclose(betas_of(snake, -shapes), beta, rtol=0, atol=1e-13)
    assert np.ptp(beta.sum(axis=1)) > 1e-3 or n_links == 2  # the shapes do move sum beta


@pytest.mark.parametrize("n_links", [2, 3, 4, 10])
def test_remark_1_along_the_section_vi_gait(n_links):
    snake = Snake.from_design(SnakeDesign(n_links, **GAIT_DESIGN))
    ref = ReferenceSnake.uniform(n_links, **GAIT_DESIGN)
    t = np.linspace(0.0, 2 * np.pi / GAIT_OMEGA, N_SAMPLES, endpoint=False)
    betas = betas_of(snake, gait_shapes(n_links, t))
    sums = betas.sum(axis=1)
    np.testing.assert_allclose(betas, reference_betas_of(ref, gait_shapes(n_links, t)),
                               rtol=1e-10, atol=1e-13)  # fmt: skip
    # (b): sum beta(t) + sum beta(t') = -(N-1), t' the reversed gait's time
    t_rev = (np.pi - (n_links - 2) * GAIT_DELTA) / GAIT_OMEGA - t
    sums_rev = betas_of(snake, gait_shapes(n_links, t_rev)).sum(axis=1)
    np.testing.assert_allclose(sums + sums_rev, -(n_links - 1), rtol=0, atol=1e-12)
    # so the mean over a period is -(N-1)/2 (200 samples of a smooth periodic function:
    # the sample mean is the integral mean to round-off)
    np.testing.assert_allclose(sums.mean(), -(n_links - 1) / 2, rtol=1e-12)
    variation = np.ptp(sums) / abs(sums.mean())
    print(
        f"\nRemark I, N={n_links}: max beta_i = {betas.max():.5f}; sum beta in "
        f"[{sums.min():.5f}, {sums.max():.5f}], relative variation {variation:.3e}"
    )
    # TRUE for every N: each beta_i < 0 along the gait
    assert np.all(betas < 0)
    if n_links == 2:
        # equal links, the joint at the CM: L = (I + m l^2/4)(2 thetadot_2 - qdot), so
        # beta = -1/2 for any shape. NOT below -1: Remark I fails for N = 2
        np.testing.assert_allclose(sums, -0.5, rtol=1e-13)
    elif n_links == 3:
        # sum beta + 1 is odd under t -> t': above -1 for half the period, Remark I fails
        assert np.ptp(sums) > 1e-3
        np.testing.assert_allclose(np.mean(sums > -1), 0.5, atol=1.0 / N_SAMPLES)
    else:
        # below -1 all along this gait (the mean -(N-1)/2 <= -1.5 and the variation
        # is small): Remark I holds for N >= 4 here
        assert np.all(sums < -1)
