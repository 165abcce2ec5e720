"""Self-checks of the closed-form reference model (independent of Pinocchio)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from .closed_form import ReferenceSnake


def paper_robot(n_links: int = 4) -> ReferenceSnake:
    """The robot of the paper: L=0.14 m, m=0.3 kg, J=0.0016 kg m^2, c_t=1, c_n=10 N s/m."""
    return ReferenceSnake.uniform(n_links, 0.14, 0.3, 0.0016, c_t=1.0, c_n=10.0)


def nonuniform_robot(n_links: int, seed: int = 0) -> ReferenceSnake:
    """Random but physically sensible non-uniform design."""
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.08, 0.25, n_links)
    masses = rng.uniform(0.1, 0.8, n_links)
    inertias = masses * lengths**2 / 12.0 * rng.uniform(0.5, 2.0, n_links)
    return ReferenceSnake(
        lengths=lengths,
        masses=masses,
        inertias=inertias,
        c_t=rng.uniform(0.5, 2.0, n_links),
        c_n=rng.uniform(5.0, 20.0, n_links),
    )


def without_friction(robot: ReferenceSnake) -> ReferenceSnake:
    zeros = np.zeros(robot.n_links)
    return ReferenceSnake(robot.lengths, robot.masses, robot.inertias, zeros, zeros)


def random_state(robot: ReferenceSnake, rng: np.random.Generator):
    n = robot.n_links
    x = np.concatenate(
        (rng.uniform(-1.2, 1.2, n - 1), rng.uniform(-np.pi, np.pi, 1), rng.uniform(-1.0, 1.0, 2))
    )
    xdot = rng.normal(0.0, 1.0, n + 2)
    return x, xdot


ROBOTS = {
    "paper4": paper_robot(4),
    "uniform2": ReferenceSnake.uniform(2, 0.2, 0.5, 0.002, c_t=1.0, c_n=5.0),
    "uniform10": ReferenceSnake.uniform(10, 0.1, 0.2, 0.0002, c_t=1.0, c_n=10.0),
    "nonuniform2": nonuniform_robot(2, seed=1),
    "nonuniform4": nonuniform_robot(4, seed=2),
    "nonuniform10": nonuniform_robot(10, seed=3),
}


@pytest.fixture(params=sorted(ROBOTS), ids=sorted(ROBOTS))
def robot(request) -> ReferenceSnake:
    return ROBOTS[request.param]


# --------------------------------------------------------------------------- kinematics
def test_geometry(robot):
    """CM is the mass-weighted mean; consecutive links meet end to end; angles from q."""
    rng = np.random.default_rng(10)
    x, _ = random_state(robot, rng)
    n = robot.n_links
    r = robot.link_positions(x)
    theta = robot.link_angles(x)
    np.testing.assert_allclose(robot.masses @ r / robot.total_mass, x[n:], rtol=0, atol=1e-14)
    np.testing.assert_allclose(theta[-1], x[n - 1], rtol=0, atol=0)
    np.testing.assert_allclose(theta[:-1] - theta[1:], x[: n - 1], rtol=0, atol=1e-14)
    e = np.column_stack((np.cos(theta), np.sin(theta)))
    head_ends = r + 0.5 * robot.lengths[:, None] * e
    tail_ends = r - 0.5 * robot.lengths[:, None] * e
    np.testing.assert_allclose(head_ends[:-1], tail_ends[1:], rtol=0, atol=1e-14)


def test_link_velocities_finite_difference(robot):
    rng = np.random.default_rng(11)
    eps = 1e-6
    for _ in range(3):
        x, xdot = random_state(robot, rng)
        fd = (robot.link_positions(x + eps * xdot) - robot.link_positions(x - eps * xdot)) / (
            2 * eps
        )
        np.testing.assert_allclose(robot.link_velocities(x, xdot), fd, rtol=1e-7, atol=1e-8)


def test_link_jacobians(robot):
    rng = np.random.default_rng(12)
    x, xdot = random_state(robot, rng)
    v = np.einsum("ikj,j->ik", robot.link_jacobians(x), xdot)
    np.testing.assert_allclose(v, robot.link_velocities(x, xdot), rtol=1e-13, atol=1e-14)


# --------------------------------------------------------------------------- mass matrix
def test_mass_matrix_spd_and_energy(robot):
    rng = np.random.default_rng(13)
    for _ in range(5):
        x, xdot = random_state(robot, rng)
        M = robot.mass_matrix(x)
        assert M.shape == (robot.n_links + 2, robot.n_links + 2)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15)
        assert np.linalg.eigvalsh(M).min() > 0
        np.testing.assert_allclose(
            0.5 * xdot @ M @ xdot, robot.kinetic_energy(x, xdot), rtol=1e-12, atol=0
        )


def test_mass_matrix_from_jacobians(robot):
    """M = sum_i m_i J_i^T J_i + J_i (dtheta_i/dxdot)^T (dtheta_i/dxdot)."""
    rng = np.random.default_rng(14)
    x, _ = random_state(robot, rng)
    n = robot.n_links
    Jv = robot.link_jacobians(x)
    Jw = np.zeros((n, n + 2))
    Jw[:, :n] = np.triu(np.ones((n, n)))
    M = np.einsum("i,iak,ial->kl", robot.masses, Jv, Jv) + Jw.T @ (robot.inertias[:, None] * Jw)
    np.testing.assert_allclose(robot.mass_matrix(x), M, rtol=1e-13, atol=1e-15)


# --------------------------------------------------------------------------- Coriolis
@pytest.mark.parametrize(
    "name", ["uniform2", "paper4", "uniform10", "nonuniform2", "nonuniform4", "nonuniform10"]
)
def test_coriolis_matches_lagrangian_finite_differences(name):
    """C xdot = (dM/dt) xdot - dT/dx, with both derivatives by central differences."""
    robot = ROBOTS[name]
    rng = np.random.default_rng(15)
    eps = 1e-6
    nv = robot.n_links + 2
    for _ in range(3):
        x, xdot = random_state(robot, rng)
        dM_dt = (robot.mass_matrix(x + eps * xdot) - robot.mass_matrix(x - eps * xdot)) / (2 * eps)
        dT_dx = np.array(
            [
                (
                    robot.kinetic_energy(x + eps * ek, xdot)
                    - robot.kinetic_energy(x - eps * ek, xdot)
                )
                / (2 * eps)
                for ek in np.eye(nv)
            ]
        )
        expected = dM_dt @ xdot - dT_dx
        # finite-difference round-off scales with the kinetic energy, not with C xdot
        scale = max(np.abs(expected).max(), robot.kinetic_energy(x, xdot))
        np.testing.assert_allclose(robot.coriolis(x, xdot), expected, rtol=1e-6, atol=1e-9 * scale)


def test_coriolis_no_power(robot):
    """Power identity xdot^T C xdot = 1/2 xdot^T Mdot xdot (Mdot - 2C skew-symmetric)."""
    rng = np.random.default_rng(16)
    eps = 1e-6
    x, xdot = random_state(robot, rng)
    dM_dt = (robot.mass_matrix(x + eps * xdot) - robot.mass_matrix(x - eps * xdot)) / (2 * eps)
    np.testing.assert_allclose(
        xdot @ robot.coriolis(x, xdot), 0.5 * xdot @ dM_dt @ xdot, rtol=1e-6, atol=1e-9
    )


def test_coriolis_quadratic_and_zero_on_p(robot):
    rng = np.random.default_rng(17)
    x, xdot = random_state(robot, rng)
    n = robot.n_links
    c = robot.coriolis(x, xdot)
    np.testing.assert_allclose(c[n:], 0.0, atol=0)
    np.testing.assert_allclose(robot.coriolis(x, 2.5 * xdot), 6.25 * c, rtol=1e-13, atol=1e-14)
    # The CM velocity does not enter the Coriolis term.
    xdot2 = xdot.copy()
    xdot2[n:] = 0.0
    np.testing.assert_allclose(robot.coriolis(x, xdot2), c, rtol=1e-13, atol=1e-14)


# --------------------------------------------------------------------------- friction
def test_friction_force(robot):
    rng = np.random.default_rng(18)
    x, xdot = random_state(robot, rng)
    n = robot.n_links
    f = robot.friction_forces(x, xdot)
    v = robot.link_velocities(x, xdot)
    theta = robot.link_angles(x)
    # direct formula -R diag(ct, cn) R^T v per link
    for i in range(n):
        c, s = np.cos(theta[i]), np.sin(theta[i])
        R = np.array([[c, -s], [s, c]])
        fi = -R @ np.diag([robot.c_t[i], robot.c_n[i]]) @ R.T @ v[i]
        np.testing.assert_allclose(f[i], fi, rtol=1e-13, atol=1e-15)
    F = robot.friction_force(x, xdot)
    F_jac = np.einsum("iak,ia->k", robot.link_jacobians(x), f)
    np.testing.assert_allclose(F, F_jac, rtol=1e-12, atol=1e-14)
    # power of friction = xdot . F = sum f_i . v_i <= 0
    np.testing.assert_allclose(xdot @ F, np.sum(f * v), rtol=1e-12)
    assert xdot @ F < 0
    # CM acceleration equals total friction force over total mass
    xdd = robot.forward_dynamics(x, xdot, rng.normal(size=robot.n_joints))
    np.testing.assert_allclose(xdd[n:], f.sum(axis=0) / robot.total_mass, rtol=1e-12, atol=1e-14)


def test_isotropic_friction_rigid_translation():
    robot = ReferenceSnake.uniform(4, 0.14, 0.3, 0.0016, c_t=3.0, c_n=3.0)
    x = np.array([0.3, -0.2, 0.5, 0.7, 0.1, -0.4])
    xdot = np.array([0.0, 0.0, 0.0, 0.0, 0.5, -0.2])
    f = robot.friction_forces(x, xdot)
    np.testing.assert_allclose(f, -3.0 * np.tile(xdot[4:], (4, 1)), rtol=1e-14)


# --------------------------------------------------------------------------- integration
def _simulate(robot: ReferenceSnake, x0, xdot0, t_end):
    nv = robot.n_links + 2
    tau = np.zeros(robot.n_joints)

    def rhs(_t, y):
        return np.concatenate((y[nv:], robot.forward_dynamics(y[:nv], y[nv:], tau)))

    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        np.concatenate((x0, xdot0)),
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
        dense_output=False,
        t_eval=np.linspace(0.0, t_end, 21),
    )
    assert sol.success
    return sol.y[:nv].T, sol.y[nv:].T


@pytest.mark.parametrize("name", ["paper4", "nonuniform4"])
def test_conservation_without_friction(name):
    robot = without_friction(ROBOTS[name])
    rng = np.random.default_rng(19)
    x0, xdot0 = random_state(robot, rng)
    xs, xdots = _simulate(robot, x0, xdot0, 3.0)
    E = np.array([robot.kinetic_energy(x, xd) for x, xd in zip(xs, xdots)])
    P = np.array([robot.linear_momentum(x, xd) for x, xd in zip(xs, xdots)])
    L = np.array([robot.angular_momentum(x, xd) for x, xd in zip(xs, xdots)])
    np.testing.assert_allclose(E, E[0], rtol=0, atol=1e-8 * max(1.0, E[0]))
    np.testing.assert_allclose(P, np.tile(P[0], (len(P), 1)), rtol=0, atol=1e-8)
    np.testing.assert_allclose(L, L[0], rtol=0, atol=1e-8)
    # linear momentum is m_tot * p_dot, so the CM moves uniformly
    np.testing.assert_allclose(P[0], robot.total_mass * xdot0[robot.n_links :], rtol=1e-12)


def test_energy_decreases_with_friction():
    robot = paper_robot(4)
    rng = np.random.default_rng(20)
    x0, xdot0 = random_state(robot, rng)
    xs, xdots = _simulate(robot, x0, xdot0, 1.0)
    E = np.array([robot.kinetic_energy(x, xd) for x, xd in zip(xs, xdots)])
    assert np.all(np.diff(E) < 0)
    assert E[-1] < 0.5 * E[0]


def test_torque_power():
    """With torques and no friction dT/dt = tau . qdot."""
    robot = without_friction(paper_robot(4))
    rng = np.random.default_rng(21)
    x, xdot = random_state(robot, rng)
    tau = rng.normal(size=robot.n_joints)
    xdd = robot.forward_dynamics(x, xdot, tau)
    eps = 1e-6
    dT = (
        robot.kinetic_energy(x + eps * xdot, xdot + eps * xdd)
        - robot.kinetic_energy(x - eps * xdot, xdot - eps * xdd)
    ) / (2 * eps)
    np.testing.assert_allclose(dT, tau @ xdot[: robot.n_joints], rtol=1e-7, atol=1e-9)


def test_torque_sign_convention():
    """tau_i applies +tau_i to link i and -tau_i to link i+1 (N=2 at rest, straight)."""
    robot = without_friction(ReferenceSnake.uniform(2, 0.2, 0.5, 0.002))
    x = np.zeros(4)
    xdd = robot.forward_dynamics(x, np.zeros(4), np.array([1.0]))
    # theta_1 = theta_2 + q_1: link 1 spins +, link 2 spins -
    thetadd = robot.link_angles(xdd)
    assert thetadd[0] > 0 > thetadd[1]
    np.testing.assert_allclose(xdd[2:], 0.0, atol=1e-15)


# --------------------------------------------------------------------------- partial linearisation
def test_partial_linearization(robot):
    rng = np.random.default_rng(22)
    k = robot.n_joints
    for _ in range(3):
        x, xdot = random_state(robot, rng)
        pl = robot.partial_linearization(x, xdot)
        assert pl["alpha"].shape == (k, k)
        assert pl["zeta"].shape == (k,)
        assert pl["beta"].shape == (k,)
        assert pl["f"].shape == (3,)
        M = robot.mass_matrix(x)
        m21, m22 = M[k:, :k], M[k:, k:]
        Bbar = -np.linalg.solve(m22, m21)
        np.testing.assert_allclose(Bbar[1:], 0.0, atol=0)
        np.testing.assert_allclose(pl["alpha"], pl["alpha"].T, rtol=1e-12, atol=1e-15)
        assert np.linalg.eigvalsh(pl["alpha"]).min() > 0
        v = rng.normal(size=k)
        tau = robot.joint_torques(x, xdot, v)
        xdd = robot.forward_dynamics(x, xdot, tau)
        np.testing.assert_allclose(xdd[:k], v, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(xdd[k], pl["f"][0] + pl["beta"] @ v, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(xdd[k + 1 :], pl["f"][1:], rtol=1e-10, atol=1e-12)


def test_paper_robot_values():
    robot = paper_robot()
    assert robot.n_links == 4 and robot.n_joints == 3
    np.testing.assert_allclose(robot.total_mass, 1.2)
    # Uniform links: K = A - e m^T A / m_tot, with A_ij = L (j<i), l (j=i)
    K = robot.K
    np.testing.assert_allclose(robot.masses @ K, 0.0, atol=1e-15)
    # Straight snake along x at rest: mass matrix for theta_N equals the rod inertia
    M = robot.mass_matrix(np.zeros(6))
    total_len = 4 * 0.14
    rod_inertia = 4 * 0.0016 + sum(0.3 * (0.07 + 0.14 * i - total_len / 2) ** 2 for i in range(4))
    np.testing.assert_allclose(M[3, 3], rod_inertia, rtol=1e-13)
    np.testing.assert_allclose(M[4:, 4:], 1.2 * np.eye(2), rtol=1e-15)
