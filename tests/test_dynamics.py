"""Dynamics of snake_pin.Snake against the closed-form reference and against physics.

* every dynamic and kinematic quantity equals ReferenceSnake's (rtol 1e-9) on random
  states, for N = 2, 4, 10 uniform and the non-uniform "tapered6", with friction;
* M is symmetric positive definite and depends on q only;
* conservation of energy and momenta without friction (solve_ivp DOP853), dissipation
  with friction;
* finite differences: velocities, power balance, Lagrange's Coriolis term.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import snake_pin
from snake_pin import Snake, SnakeDesign

DESIGNS = {
    "uniform2": SnakeDesign(2, 0.2, 0.5, 0.002, c_t=1.0, c_n=5.0, name="uniform2"),
    "uniform4": snake_pin.PAPER_DESIGN,
    "uniform10": snake_pin.get_design("uniform10"),
    "tapered6": snake_pin.get_design("tapered6"),
}
N_STATES = 10
MAX_REL_ERROR: dict[str, float] = {}  # filled by the tests, printed at the end (pytest -s)


@pytest.fixture(scope="module")
def snakes():
    return {name: Snake.from_design(d) for name, d in DESIGNS.items()}


@pytest.fixture(scope="module", autouse=True)
def report_errors():
    yield
    if MAX_REL_ERROR:
        print("\nmax relative error vs the reference:")
        for key, value in sorted(MAX_REL_ERROR.items()):
            print(f"  {key:40s} {value:.2e}")


def _record(key: str, err: float) -> None:
    MAX_REL_ERROR[key] = max(MAX_REL_ERROR.get(key, 0.0), err)


# -- agreement with the reference --------------------------------------------------------


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_forward_dynamics_matches_reference(
    name, snakes, rng, random_state, reference_of, assert_matches
):
    snake, ref = snakes[name], reference_of(DESIGNS[name])
    assert np.all(ref.c_n > 0)  # with friction
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        tau = rng.normal(0.0, 1.0, snake.n_joints)
        err = assert_matches(
            snake.forward_dynamics(x, xdot, tau), ref.forward_dynamics(x, xdot, tau)
        )
        _record(f"{name} forward_dynamics", err)


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_dynamic_terms_match_reference(
    name, snakes, rng, random_state, reference_of, assert_matches
):
    snake, ref = snakes[name], reference_of(DESIGNS[name])
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        pairs = {
            "mass_matrix": (snake.mass_matrix(x), ref.mass_matrix(x)),
            "bias": (snake.bias(x, xdot), ref.bias(x, xdot)),
            "friction_force": (snake.friction_force(x, xdot), ref.friction_force(x, xdot)),
            "kinetic_energy": (snake.kinetic_energy(x, xdot), ref.kinetic_energy(x, xdot)),
            "link_positions": (snake.link_positions(x), ref.link_positions(x)),
            "link_velocities": (snake.link_velocities(x, xdot), ref.link_velocities(x, xdot)),
            "link_angles": (snake.link_angles(x), ref.link_angles(x)),
            "angular_momentum": (snake.angular_momentum(x, xdot), ref.angular_momentum(x, xdot)),
            "linear_momentum": (snake.linear_momentum(x, xdot), ref.linear_momentum(x, xdot)),
        }
        for what, (actual, expected) in pairs.items():
            _record(f"{name} {what}", assert_matches(actual, expected, err_msg=what))
        # Snake.coriolis is bias + friction: its round-off scales with the friction force,
        # which can be far larger than C xdot itself (N = 2: relative error ~1e-10)
        c_ref, f_ref = ref.coriolis(x, xdot), ref.friction_force(x, xdot)
        scale = max(np.abs(c_ref).max(), np.abs(f_ref).max())
        err = assert_matches(snake.coriolis(x, xdot), c_ref, err_msg="coriolis", scale=scale)
        _record(f"{name} coriolis (rel. to max(|C xdot|, |F|))", err)


def test_frictionless_coriolis_matches_reference(rng, random_state, reference_of, assert_matches):
    design = snake_pin.get_design("tapered6").replace(c_t=0.0, c_n=0.0)
    snake, ref = Snake.from_design(design), reference_of(design)
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        c = snake.coriolis(x, xdot)
        _record("tapered6 frictionless coriolis", assert_matches(c, ref.coriolis(x, xdot)))
        np.testing.assert_allclose(snake.friction_force(x, xdot), 0.0, atol=0)
        np.testing.assert_allclose(snake.bias(x, xdot), c, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_equations_of_motion_hold(name, snakes, rng, random_state):
    """ABA's accelerations satisfy M xddot + h = B tau with CRBA's M (two code paths)."""
    snake = snakes[name]
    k = snake.n_joints
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        tau = rng.normal(0.0, 1.0, k)
        xddot = snake.forward_dynamics(x, xdot, tau)
        lhs = snake.mass_matrix(x) @ xddot + snake.bias(x, xdot)
        rhs = np.concatenate([tau, np.zeros(3)])
        np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-9 * np.abs(lhs).max())
        np.testing.assert_allclose(
            snake.bias(x, xdot),
            snake.coriolis(x, xdot) - snake.friction_force(x, xdot),
            rtol=0,
            atol=1e-12 * np.abs(snake.bias(x, xdot)).max(),
        )


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_cm_acceleration_is_the_friction_force_over_the_mass(name, snakes, rng, random_state):
    """In CM coordinates pddot = sum of link friction forces / m_tot, whatever tau."""
    snake = snakes[name]
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        tau = rng.normal(0.0, 10.0, snake.n_joints)
        pddot = snake.forward_dynamics(x, xdot, tau)[-2:]
        expected = snake.friction_force(x, xdot)[-2:] / snake.total_mass
        np.testing.assert_allclose(pddot, expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_friction_dissipates(name, snakes, rng, random_state):
    snake = snakes[name]
    design = DESIGNS[name]
    for _ in range(N_STATES):
        x, xdot = random_state(rng, snake.n_links)
        vt, vn = snake.link_tangent_velocities(x, xdot).T
        power = snake.friction_force(x, xdot) @ xdot
        expected = -np.sum(np.asarray(design.c_t) * vt**2 + np.asarray(design.c_n) * vn**2)
        np.testing.assert_allclose(power, expected, rtol=1e-10)
        assert power < 0
        # linear in xdot
        f = snake.friction_force(x, xdot)
        np.testing.assert_allclose(
            snake.friction_force(x, -2.5 * xdot), -2.5 * f, rtol=1e-12, atol=1e-13 * np.abs(f).max()
        )


# -- mass matrix --------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_mass_matrix_is_symmetric_positive_definite(name, snakes, rng, random_state):
    snake = snakes[name]
    m_tot = DESIGNS[name].total_mass
    k = snake.n_joints
    for _ in range(N_STATES):
        x, _ = random_state(rng, snake.n_links)
        M = snake.mass_matrix(x)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-13 * np.abs(M).max())
        eig = np.linalg.eigvalsh(0.5 * (M + M.T))
        assert eig.min() > 0, eig
        assert eig.min() > 1e-8 * eig.max()  # well conditioned, not merely positive
        # CM coordinates: p decouples from the angles, with the total mass on its block
        np.testing.assert_allclose(M[-2:, -2:], m_tot * np.eye(2), rtol=1e-13, atol=1e-14 * m_tot)
        np.testing.assert_allclose(M[-2:, : k + 1], 0.0, atol=1e-13 * np.abs(M).max())


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_mass_matrix_depends_on_the_joint_angles_only(name, snakes, rng, random_state):
    snake = snakes[name]
    for _ in range(5):
        x, _ = random_state(rng, snake.n_links)
        y, _ = random_state(rng, snake.n_links)
        y[: snake.n_joints] = x[: snake.n_joints]
        np.testing.assert_allclose(snake.mass_matrix(y), snake.mass_matrix(x), rtol=0, atol=1e-13)
        z = x.copy()
        z[0] += 0.3
        assert np.abs(snake.mass_matrix(z) - snake.mass_matrix(x)).max() > 1e-5


def test_dynamics_are_invariant_under_rigid_motions_of_the_plane(snakes, rng, random_state):
    """Rotate the world by a and shift it: shape accelerations unchanged, pddot rotated."""
    snake = snakes["tapered6"]
    k = snake.n_joints
    for _ in range(5):
        x, xdot = random_state(rng, snake.n_links)
        tau = rng.normal(0.0, 1.0, k)
        a = rng.uniform(-np.pi, np.pi)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        y, ydot = x.copy(), xdot.copy()
        y[k] += a
        y[-2:] = R @ x[-2:] + rng.uniform(-3, 3, 2)
        ydot[-2:] = R @ xdot[-2:]
        xddot, yddot = snake.forward_dynamics(x, xdot, tau), snake.forward_dynamics(y, ydot, tau)
        scale = np.abs(xddot).max()
        np.testing.assert_allclose(yddot[: k + 1], xddot[: k + 1], rtol=1e-9, atol=1e-10 * scale)
        np.testing.assert_allclose(yddot[-2:], R @ xddot[-2:], rtol=1e-9, atol=1e-10 * scale)


# -- conservation and dissipation ---------------------------------------------------------


def _integrate(snake, x0, xdot0, t_end, tau=None, n_out=41):
    n = snake.layout.size
    tau = np.zeros(snake.n_joints) if tau is None else tau

    def rhs(_, y):
        return np.concatenate([y[n:], snake.forward_dynamics(y[:n], y[n:], tau)])

    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        np.concatenate([x0, xdot0]),
        method="DOP853",
        rtol=1e-10,
        atol=1e-10,
        t_eval=np.linspace(0.0, t_end, n_out),
    )
    assert sol.success, sol.message
    return sol.t, sol.y[:n].T, sol.y[n:].T


CONSERVATION_RTOL = 1e-7  # relative drift allowed over the 2 s run (rtol = atol = 1e-10)


def test_energy_and_momenta_are_conserved_without_friction(rng, random_state):
    snake = Snake.from_design(snake_pin.PAPER_DESIGN.replace(c_t=0, c_n=0))
    x0, xdot0 = random_state(rng, 4)
    t, xs, xdots = _integrate(snake, x0, xdot0, 2.0)
    energy = np.array([snake.kinetic_energy(x, v) for x, v in zip(xs, xdots)])
    lin = np.array([snake.linear_momentum(x, v) for x, v in zip(xs, xdots)])
    ang = np.array([snake.angular_momentum(x, v) for x, v in zip(xs, xdots)])
    drift_e = np.abs(energy / energy[0] - 1).max()
    drift_l = np.abs(lin - lin[0]).max() / np.abs(lin[0]).max()
    drift_a = np.abs(ang - ang[0]).max() / abs(ang[0])
    print(f"\nconservation drift over 2 s (N=4): energy {drift_e:.1e}, "
          f"linear momentum {drift_l:.1e}, angular momentum {drift_a:.1e}")  # fmt: skip
    assert np.ptp(xs[:, :3]) > 0.5  # the body really changed shape
    np.testing.assert_allclose(energy, energy[0], rtol=CONSERVATION_RTOL)
    np.testing.assert_allclose(lin, np.broadcast_to(lin[0], lin.shape), rtol=CONSERVATION_RTOL)
    np.testing.assert_allclose(ang, ang[0], rtol=CONSERVATION_RTOL)
    # with constant linear momentum the CM moves in a straight line at constant speed
    np.testing.assert_allclose(xs[:, -2:], x0[-2:] + np.outer(t, xdot0[-2:]), rtol=0, atol=1e-8)


def test_friction_without_torque_dissipates_energy(rng, random_state):
    """KE(t) - KE(0) = integral of xdot . F_fric dt (the work integrated with the state),
    and the friction power -sum(c_t v_t^2 + c_n v_n^2) <= 0 keeps KE decreasing."""
    snake = Snake.from_design(snake_pin.PAPER_DESIGN)
    n = snake.layout.size
    x0, xdot0 = random_state(rng, 4)
    zeros = np.zeros(snake.n_joints)

    def rhs(_, y):
        x, xdot = y[:n], y[n : 2 * n]
        work = xdot @ snake.friction_force(x, xdot)
        return np.concatenate([xdot, snake.forward_dynamics(x, xdot, zeros), [work]])

    sol = solve_ivp(rhs, (0.0, 2.0), np.concatenate([x0, xdot0, [0.0]]), method="DOP853",
                    rtol=1e-11, atol=1e-12, t_eval=np.linspace(0.0, 2.0, 41))  # fmt: skip
    assert sol.success, sol.message
    xs, xdots, work = sol.y[:n].T, sol.y[n : 2 * n].T, sol.y[-1]
    energy = np.array([snake.kinetic_energy(x, v) for x, v in zip(xs, xdots)])
    print(f"\nwith friction, N=4: E(2 s)/E(0) = {energy[-1] / energy[0]:.3e}")
    assert np.all(np.diff(energy) <= 1e-12 * energy[0])
    # E falls to 8e-5 E(0): the balance to 1e-9 E(0) (measured 7e-13) is a real check
    np.testing.assert_allclose(energy - energy[0], work, rtol=0, atol=1e-9 * energy[0])


def test_energy_balance_along_a_driven_run(rng, random_state):
    """KE(T) - KE(0) = integral of (tau . qdot + xdot . F_fric) dt, with constant torques."""
    snake = Snake.from_design(snake_pin.get_design("tapered6"))
    n = snake.layout.size
    k = snake.n_joints
    x0, xdot0 = random_state(rng, snake.n_links)
    tau = rng.normal(0.0, 0.5, k)

    def rhs(_, y):
        x, xdot = y[:n], y[n : 2 * n]
        power = tau @ xdot[:k] + xdot @ snake.friction_force(x, xdot)
        return np.concatenate([xdot, snake.forward_dynamics(x, xdot, tau), [power]])

    sol = solve_ivp(
        rhs, (0.0, 0.5), np.concatenate([x0, xdot0, [0.0]]), method="DOP853",
        rtol=1e-11, atol=1e-11,
    )  # fmt: skip
    assert sol.success
    y = sol.y[:, -1]
    gain = snake.kinetic_energy(y[:n], y[n : 2 * n]) - snake.kinetic_energy(x0, xdot0)
    np.testing.assert_allclose(gain, y[-1], rtol=1e-7, atol=1e-9)
    assert abs(gain) > 1e-2


# -- finite differences ---------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_link_velocities_are_the_derivative_of_link_positions(name, snakes, rng, random_state):
    snake = snakes[name]
    h = 1e-6
    for _ in range(5):
        x, xdot = random_state(rng, snake.n_links)
        fd = (snake.link_positions(x + h * xdot) - snake.link_positions(x - h * xdot)) / (2 * h)
        v = snake.link_velocities(x, xdot)
        np.testing.assert_allclose(v, fd, rtol=1e-7, atol=1e-8 * np.abs(v).max())
        fd_com = (snake.center_of_mass(x + h * xdot) - snake.center_of_mass(x - h * xdot)) / (2 * h)
        np.testing.assert_allclose(fd_com, xdot[-2:], rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_power_balance(name, snakes, rng, random_state):
    """dKE/dt = tau . qdot + xdot . F_fric at an instant (central difference along the flow)."""
    snake = snakes[name]
    k = snake.n_joints
    h = 1e-5
    for _ in range(5):
        x, xdot = random_state(rng, snake.n_links)
        tau = rng.normal(0.0, 1.0, k)
        xddot = snake.forward_dynamics(x, xdot, tau)
        dke = (
            snake.kinetic_energy(x + h * xdot, xdot + h * xddot)
            - snake.kinetic_energy(x - h * xdot, xdot - h * xddot)
        ) / (2 * h)
        power = tau @ xdot[:k] + xdot @ snake.friction_force(x, xdot)
        np.testing.assert_allclose(dke, power, rtol=1e-6, atol=1e-7 * abs(power))


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_coriolis_is_lagrange(name, snakes, rng, random_state):
    """C xdot = Mdot xdot - 1/2 d/dx (xdot^T M xdot), by finite differences of M alone.

    The p rows and columns of M are constant (m_tot I), so the angular block (q, theta_N)
    carries all of it; C's p rows vanish.
    """
    snake = snakes[name]
    a = slice(0, snake.n_joints + 1)
    n = snake.layout.size
    h = 1e-5
    for _ in range(3):
        x, xdot = random_state(rng, snake.n_links)
        w = xdot[a]

        def energy2(y):
            return w @ snake.mass_matrix(y)[a, a] @ w

        m_dot = (snake.mass_matrix(x + h * xdot) - snake.mass_matrix(x - h * xdot))[a, a] / (2 * h)
        grad = np.empty(n)
        for i in range(n):
            e = np.zeros(n)
            e[i] = h
            grad[i] = (energy2(x + e) - energy2(x - e)) / (2 * h)
        expected = np.concatenate([m_dot @ w, [0.0, 0.0]]) - 0.5 * grad
        c = snake.coriolis(x, xdot)
        scale = np.abs(snake.mass_matrix(x)[a, a]).max() * (w @ w)  # round-off ~ eps scale / h
        np.testing.assert_allclose(c, expected, rtol=1e-6, atol=1e-8 * scale)
        assert np.abs(c).max() > 1e-3 * scale  # not trivially zero
        # and the kinetic energy is 1/2 xdot^T M xdot
        np.testing.assert_allclose(
            snake.kinetic_energy(x, xdot), 0.5 * xdot @ snake.mass_matrix(x) @ xdot, rtol=1e-12
        )
