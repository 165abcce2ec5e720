"""C(q), its drift, the flow LCP (53) and the impulse LCP (58) against independent forms."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import snake_pin
from snake_pin.contact import (
    contact_jacobians,
    flow_lcp,
    impact_lcp,
    normal_drift,
    normal_jacobian,
    signed_contact_force,
)
from snake_pin.design import SnakeDesign
from snake_pin.environments import Water

N, HALF = 6, 0.07
DESIGN = SnakeDesign(
    n_links=N,
    link_length=2 * HALF,
    link_mass=1.0,
    link_inertia=0.0016,
    c_t=1.0,
    c_n=10.0,
    name="contact_test",
)


@pytest.fixture(scope="module")
def snake():
    return snake_pin.Snake.from_design(DESIGN, snake_pin.IsotropicCoulombGround(0.3, 1e-3))


def closed_form_C(theta):
    """(37) on (theta_dot, p_dot) (Liljebaeck's N = A^T (D D^T)^-1 D), equal links."""
    n = len(theta)
    A = np.zeros((n - 1, n))
    D = np.zeros((n - 1, n))
    for i in range(n - 1):
        A[i, i] = A[i, i + 1] = 1.0
        D[i, i], D[i, i + 1] = 1.0, -1.0
    Nm = A.T @ np.linalg.inv(D @ D.T) @ D
    S, C = np.diag(np.sin(theta)), np.diag(np.cos(theta))
    return np.hstack(
        [-HALF * (S @ Nm.T @ S + C @ Nm.T @ C), -np.sin(theta)[:, None], np.cos(theta)[:, None]]
    )


def to_project(Cl):
    """Chain rule theta = H [q; theta_N] (H upper-triangular ones), p unchanged."""
    n = Cl.shape[0]
    T = np.eye(n + 2)
    T[:n, :n] = np.triu(np.ones((n, n)))
    return Cl @ T


def random_state(rng):
    x = np.concatenate(
        [rng.uniform(-1, 1, N - 1), rng.uniform(-np.pi, np.pi, 1), rng.normal(size=2)]
    )
    return x, rng.normal(size=N + 2)


def test_compiled_rows_are_pinocchios_local_cm_jacobians(snake):
    """contact_jacobians (compiled kinematics) against Pinocchio's LOCAL CM Jacobians
    (rows v_t, v_n per link) times T^-1(x), which it replaced in the flow LCP."""
    rng = np.random.default_rng(7)
    for _ in range(10):
        x, _ = random_state(rng)
        q = snake.map.configuration(x)
        J = snake.cm_jacobians(q) @ snake.map.velocity_matrix_inverse(q)
        C, Ct = contact_jacobians(snake, x)
        np.testing.assert_allclose(C, J[1::2], rtol=0, atol=1e-12)
        np.testing.assert_allclose(Ct, J[0::2], rtol=0, atol=1e-12)


def test_normal_jacobian_is_the_closed_form_37(snake):
    rng = np.random.default_rng(1)
    for _ in range(5):
        x, xdot = random_state(rng)
        theta = snake.link_angles(x)
        np.testing.assert_allclose(
            normal_jacobian(snake, x), to_project(closed_form_C(theta)), atol=1e-12
        )
        # row i maps xdot to the CM velocity along link i's local +y (Pinocchio's frames)
        v = snake.link_velocities(x, xdot)
        n_i = np.column_stack([-np.sin(theta), np.cos(theta)])
        np.testing.assert_allclose(
            normal_jacobian(snake, x) @ xdot, np.sum(v * n_i, axis=1), atol=1e-12
        )


def test_drift_is_the_derivative_of_C_xdot(snake):
    rng = np.random.default_rng(2)
    x, xdot = random_state(rng)
    h = 1e-6  # d/dt (C(x) xdot) at xddot = 0, central differences along x(t) = x + t xdot
    fd = (normal_jacobian(snake, x + h * xdot) - normal_jacobian(snake, x - h * xdot)) @ xdot
    np.testing.assert_allclose(normal_drift(snake, x, xdot), fd / (2 * h), atol=1e-7)


def test_flow_lcp_solves_53(snake):
    rng = np.random.default_rng(3)
    for k in range(20):
        x, xdot = random_state(rng)
        tau = rng.normal(scale=3.0, size=N - 1)
        alpha = rng.choice([-1, 0, 1], size=N)
        sol = flow_lcp(snake, x, xdot, tau, alpha, mu=0.2)
        assert np.array_equal(sol.links, np.flatnonzero(alpha))
        # complementarity to 1e-9
        assert sol.lam.min() >= 0 and (sol.a_n.min() >= -1e-9 if sol.a_n.size else True)
        assert np.all(np.abs(sol.lam * sol.a_n) <= 1e-9) and sol.residual <= 1e-9
        # the equations of motion (52) with independent pieces: M, h, C (37), C_t
        M, h = snake.mass_matrix(x), snake.bias(x, xdot)
        theta = snake.link_angles(x)
        C = to_project(closed_form_C(theta))
        Cbar = alpha[sol.links, None] * C[sol.links]
        vel = snake.link_velocities(x, xdot)
        t_i = np.column_stack([np.cos(theta), np.sin(theta)])
        force = np.concatenate([tau, [0.0, 0.0, 0.0]]) - h
        for j, i in enumerate(sol.links):  # friction at the CM along the tangent (49)
            v_t = vel[i] @ t_i[i]
            f = -0.2 * np.sign(v_t) * sol.lam[j] * t_i[i]
            # generalised force of a WORLD force f at the CM of link i: J_i^T f
            eps = 1e-7
            J = np.column_stack(
                [
                    (snake.link_positions(x + eps * e)[i] - snake.link_positions(x - eps * e)[i])
                    / (2 * eps)
                    for e in np.eye(N + 2)
                ]
            )
            force += J.T @ f
        force += Cbar.T @ sol.lam
        np.testing.assert_allclose(M @ sol.xddot, force, atol=1e-6)
        np.testing.assert_allclose(
            Cbar @ sol.xddot + alpha[sol.links] * normal_drift(snake, x, xdot)[sol.links],
            sol.a_n,
            atol=1e-9,
        )
        if k >= 5:
            break


def test_a_link_pressed_on_pegs_by_a_known_force_is_held_by_that_lambda():
    # a straight snake at rest on pegs below every link (alpha = +1), pushed down by a
    # uniform current of speed V: every link feels c_n V along -y, held by lambda = c_n V
    c_n, V = 10.0, 0.3
    plant = snake_pin.Snake.from_design(DESIGN, Water(c_t=1.0, c_n=c_n, current=(0.0, -V)))
    x = plant.straight_state(0.0)
    sol = flow_lcp(plant, x, np.zeros(N + 2), np.zeros(N - 1), np.ones(N, dtype=int), mu=0.2)
    np.testing.assert_allclose(sol.lam, np.full(N, c_n * V), rtol=1e-12)
    np.testing.assert_allclose(sol.xddot, 0.0, atol=1e-12)
    np.testing.assert_allclose(
        signed_contact_force(np.ones(N), sol.links, sol.lam, N), c_n * V, rtol=1e-12
    )
    # with the pegs above (alpha = -1) nothing holds it: it accelerates along -y, lambda = 0
    sol = flow_lcp(plant, x, np.zeros(N + 2), np.zeros(N - 1), -np.ones(N, dtype=int), 0.2)
    np.testing.assert_allclose(sol.lam, 0.0, atol=1e-15)
    np.testing.assert_allclose(sol.xddot[-1], -c_n * V * N / plant.total_mass, rtol=1e-12)


def brute_impulse(A, a):
    for s in itertools.product((False, True), repeat=len(a)):
        s = np.array(s)
        lam = np.zeros(len(a))
        if s.any():
            lam[s] = np.linalg.solve(A[np.ix_(s, s)], -a[s])
        if lam.min() >= -1e-12 and (a + A @ lam).min() >= -1e-12:
            return lam
    raise AssertionError("no solution")


def test_impacts_are_inelastic_and_do_not_raise_the_kinetic_energy(snake):
    rng = np.random.default_rng(4)
    for _ in range(10):
        x, xdot = random_state(rng)
        alpha = rng.choice([-1, 0, 1], size=N)
        alpha[rng.integers(N)] = 1
        res = impact_lcp(snake, x, xdot, alpha)
        M = snake.mass_matrix(x)
        Cbar = alpha[res.links, None] * to_project(closed_form_C(snake.link_angles(x)))[res.links]
        lam = brute_impulse(Cbar @ np.linalg.solve(M, Cbar.T), Cbar @ xdot)
        np.testing.assert_allclose(res.impulse, lam, atol=1e-10)
        np.testing.assert_allclose(
            res.xdot_plus, xdot + np.linalg.solve(M, Cbar.T @ lam), atol=1e-10
        )
        assert res.v_n_plus.min() >= -1e-12
        np.testing.assert_allclose(res.v_n_plus[res.impulse > 0], 0.0, atol=1e-12)
        ke = 0.5 * xdot @ M @ xdot
        ke_plus = 0.5 * res.xdot_plus @ M @ res.xdot_plus
        assert ke_plus <= ke + 1e-12
        np.testing.assert_allclose(ke_plus, snake.kinetic_energy(x, res.xdot_plus), rtol=1e-10)


def test_a_non_p_matrix_is_a_named_error_with_t(snake, monkeypatch):
    # no state of the paper robot with mu_o <= 1 was found where A fails (Remark 19): the
    # error path, with the test forced
    import snake_pin.contact.model as model

    monkeypatch.setattr(model, "is_p_matrix", lambda A: False)
    x, xdot = random_state(np.random.default_rng(5))
    alpha = np.array([1, 0, -1, 0, 0, 0])
    with pytest.raises(snake_pin.ContactError) as err:
        flow_lcp(snake, x, xdot, np.zeros(N - 1), alpha, 0.2, t=1.25)
    assert err.value.t == 1.25 and err.value.links == (0, 2)
    flow_lcp(snake, x, xdot, np.zeros(N - 1), alpha, 0.2, t=1.25, check_p=False)


def test_signed_force_and_residual_refuse_bad_shapes():
    """Their compiled loops index by the links: out-of-range links or mismatched arrays are
    named errors, not reads or writes outside the arrays."""
    from snake_pin.contact.model import flow_residual, signed_contact_force
    from snake_pin.errors import StateError

    alpha = np.array([0, 1, -1, 0])
    np.testing.assert_array_equal(
        signed_contact_force(alpha, [1, 2], [3.0, 4.0], 4), [0.0, 3.0, -4.0, 0.0]
    )
    for links, lam, n in (([7], [1.0], 4), ([-1], [1.0], 4), ([1, 2], [1.0], 4), ([1], [1.0], 3)):
        with pytest.raises(StateError, match="signed_contact_force"):
            signed_contact_force(alpha, links, lam, n)
    assert flow_residual(np.array([1.0, 0.0]), np.array([0.0, 2.0])) == 0.0
    with pytest.raises(StateError, match="flow_residual"):
        flow_residual(np.ones(3), np.ones(2))
