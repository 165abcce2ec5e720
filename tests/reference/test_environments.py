"""Self-checks of the reference force laws (viscous, Coulomb, water, sums).

Every check is against an independent computation (numerical Jacobians of the CM
positions and link angles, finite differences of the Lagrangian, integrated
trajectories) or a law (power balance, steady state in a current, the set-valued
Coulomb law, a closed-form stopping distance). Tolerances are explicit.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from .closed_form import (
    STANDARD_GRAVITY,
    RefCoulomb,
    ReferenceSnake,
    RefSum,
    RefViscous,
    RefWater,
    water_coefficients,
)
from .test_closed_form import nonuniform_robot, paper_robot, random_state

# --------------------------------------------------------------------------- fixtures
N_NU = 5  # links of the non-uniform test robot


def _water(n: int | None = None, current=(0.0, 0.0), seed: int = 0) -> RefWater:
    """A water law with every term on (per-link coefficients when n is given)."""
    if n is None:
        return RefWater(
            c_t=0.6,
            c_n=4.0,
            c_t2=0.3,
            c_n2=6.0,
            mu_n=0.15,
            lambda_1=2e-4,
            lambda_2=3e-4,
            lambda_3=1e-4,
            current=current,
        )
    rng = np.random.default_rng(seed)
    return RefWater(
        c_t=rng.uniform(0.3, 1.0, n),
        c_n=rng.uniform(2.0, 8.0, n),
        c_t2=rng.uniform(0.1, 0.5, n),
        c_n2=rng.uniform(2.0, 8.0, n),
        mu_n=rng.uniform(0.05, 0.3, n),
        lambda_1=rng.uniform(1e-4, 5e-4, n),
        lambda_2=rng.uniform(1e-4, 5e-4, n),
        lambda_3=rng.uniform(1e-5, 2e-4, n),
        current=current,
    )


def _laws(n: int) -> dict:
    """Named force laws for an n-link robot (scalar and per-link coefficients)."""
    return {
        "viscous": RefViscous(c_t=1.0, c_n=10.0),
        "viscous_per_link": RefViscous(c_t=np.linspace(0.5, 1.5, n), c_n=np.linspace(5, 12, n)),
        "coulomb": RefCoulomb(mu_t=0.2, mu_n=0.6, eps=0.05),
        "coulomb_per_link": RefCoulomb(
            mu_t=np.linspace(0.1, 0.3, n), mu_n=np.linspace(0.4, 0.8, n), eps=0.02, g=3.7
        ),
        "water": _water(),
        "water_current": _water(n, current=(0.1, 0.05), seed=1),
        "sum": RefSum((RefViscous(0.5, 2.0), RefCoulomb(0.1, 0.3, 0.05), _water(n, seed=2))),
    }


CASES = [("paper4", name) for name in _laws(4)] + [("nonuniform", name) for name in _laws(N_NU)]
STILL_CASES = [case for case in CASES if case[1] != "water_current"]  # V_c = 0


def _robot(which: str) -> ReferenceSnake:
    return paper_robot(4) if which == "paper4" else nonuniform_robot(N_NU, seed=7)


# --------------------------------------------------------------------------- independent tools
def numerical_jacobians(robot: ReferenceSnake, x, h: float = 1e-6):
    """Central-difference Jacobians of the CM positions (N, 2, N+2) and link angles (N, N+2)."""
    nv = robot.nv
    Jv = np.zeros((robot.n_links, 2, nv))
    Jw = np.zeros((robot.n_links, nv))
    for k, ek in enumerate(np.eye(nv)):
        Jv[:, :, k] = (robot.link_positions(x + h * ek) - robot.link_positions(x - h * ek)) / (
            2 * h
        )
        Jw[:, k] = (robot.link_angles(x + h * ek) - robot.link_angles(x - h * ek)) / (2 * h)
    return Jv, Jw


def link_frame_components(robot: ReferenceSnake, x, v):
    """(t, n) of each link and the link-frame components of world vectors v (N, 2)."""
    th = robot.link_angles(x)
    t = np.column_stack((np.cos(th), np.sin(th)))
    n = np.column_stack((-np.sin(th), np.cos(th)))
    return t, n, np.sum(t * v, axis=1), np.sum(n * v, axis=1)


def per_link(value, n):
    return np.broadcast_to(np.asarray(value, dtype=float).reshape(-1), (n,)).copy()


def expected_link_forces(robot: ReferenceSnake, law, x, xdot):
    """The link-frame force laws written out directly, link by link, in WORLD (N, 2)."""
    n = robot.n_links
    if isinstance(law, RefSum):
        return sum(expected_link_forces(robot, sub, x, xdot) for sub in law.laws)
    v = robot.link_velocities(x, xdot)
    if isinstance(law, RefWater):
        v = v - np.asarray(law.current)[None, :]
    th = robot.link_angles(x)
    out = np.zeros((n, 2))
    for i in range(n):
        R = np.array([[np.cos(th[i]), -np.sin(th[i])], [np.sin(th[i]), np.cos(th[i])]])
        vt, vn = R.T @ v[i]
        if isinstance(law, RefViscous):
            f = -np.array([per_link(law.c_t, n)[i] * vt, per_link(law.c_n, n)[i] * vn])
        elif isinstance(law, RefCoulomb):
            w = robot.masses[i] * law.g
            f = -w * np.array(
                [
                    per_link(law.mu_t, n)[i] * np.tanh(vt / law.eps),
                    per_link(law.mu_n, n)[i] * np.tanh(vn / law.eps),
                ]
            )
        else:
            ct, cn = per_link(law.c_t, n)[i], per_link(law.c_n, n)[i]
            ct2, cn2 = per_link(law.c_t2, n)[i], per_link(law.c_n2, n)[i]
            f = -np.array([ct * vt + ct2 * abs(vt) * vt, cn * vn + cn2 * abs(vn) * vn])
        out[i] = R @ f
    return out


def expected_link_torques(robot: ReferenceSnake, law, xdot):
    n = robot.n_links
    if isinstance(law, RefSum):
        return sum(expected_link_torques(robot, sub, xdot) for sub in law.laws)
    if not isinstance(law, RefWater):
        return np.zeros(n)
    w = robot.link_angular_velocities(xdot)
    return -(per_link(law.lambda_2, n) * w + per_link(law.lambda_3, n) * np.abs(w) * w)


def water_parts(law):
    """The RefWater terms of a law (itself, or those inside a RefSum)."""
    if isinstance(law, RefWater):
        return [law]
    if isinstance(law, RefSum):
        return [p for sub in law.laws for p in water_parts(sub)]
    return []


# --------------------------------------------------------------------------- forces
@pytest.mark.parametrize("which,name", CASES)
def test_link_forces_match_the_link_frame_laws(which, name):
    """link_forces / link_torques equal the laws written out per link (rtol 1e-13)."""
    robot = _robot(which)
    law = _laws(robot.n_links)[name]
    rng = np.random.default_rng(30)
    for _ in range(3):
        x, xdot = random_state(robot, rng)
        np.testing.assert_allclose(
            law.link_forces(robot, x, xdot),
            expected_link_forces(robot, law, x, xdot),
            rtol=1e-13,
            atol=1e-14,
        )
        np.testing.assert_allclose(
            law.link_torques(robot, x, xdot),
            expected_link_torques(robot, law, xdot),
            rtol=1e-13,
            atol=1e-16,
        )


@pytest.mark.parametrize("which,name", CASES)
def test_generalized_force_equals_numerical_jacobian_transpose(which, name):
    """dissipative_force = sum_i J_i^T f_i + Jth_i^T tau_i with J by central differences.

    Measured agreement ~1e-10 relative; asserted rtol 1e-8, atol 1e-9 * max|F|.
    """
    robot = _robot(which)
    law = _laws(robot.n_links)[name]
    rng = np.random.default_rng(31)
    for _ in range(3):
        x, xdot = random_state(robot, rng)
        Jv, Jw = numerical_jacobians(robot, x)
        f = expected_link_forces(robot, law, x, xdot)
        tau = expected_link_torques(robot, law, xdot)
        F_num = np.einsum("iak,ia->k", Jv, f) + Jw.T @ tau
        F = law.dissipative_force(robot, x, xdot)
        np.testing.assert_allclose(F, F_num, rtol=1e-8, atol=1e-9 * np.abs(F_num).max())
        # Laws without added mass: the generalised force is the dissipative force.
        if not water_parts(law):
            np.testing.assert_array_equal(law.generalized_force(robot, x, xdot), F)
            np.testing.assert_array_equal(law.added_mass(robot, x), 0.0)
        # And the snake-level API uses it: h = C xdot - F_env.
        np.testing.assert_allclose(
            robot.bias(x, xdot, env=law),
            robot.coriolis(x, xdot) - law.generalized_force(robot, x, xdot),
            rtol=1e-14,
            atol=1e-14,
        )


def test_default_environment_is_the_snakes_viscous_friction():
    """env=None, RefViscous(c_t, c_n) and [RefViscous(...)] give the same dynamics."""
    rng = np.random.default_rng(32)
    for robot in (paper_robot(4), nonuniform_robot(N_NU, seed=7)):
        x, xdot = random_state(robot, rng)
        tau = rng.normal(size=robot.n_joints)
        own = RefViscous(robot.c_t, robot.c_n)
        for env in (own, [own], RefSum((own,))):
            np.testing.assert_allclose(
                robot.forward_dynamics(x, xdot, tau, env=env),
                robot.forward_dynamics(x, xdot, tau),
                rtol=1e-14,
                atol=1e-14,
            )
            np.testing.assert_allclose(
                robot.bias(x, xdot, env=env), robot.bias(x, xdot), rtol=1e-14, atol=1e-14
            )
        np.testing.assert_array_equal(robot.mass_matrix(x), robot.rigid_mass_matrix(x))
        np.testing.assert_allclose(
            robot.bias(x, xdot),
            robot.coriolis(x, xdot) - robot.friction_force(x, xdot),
            rtol=1e-14,
            atol=1e-14,
        )
        assert robot.energy(x, xdot) == robot.kinetic_energy(x, xdot)


def test_sum_adds_forces_masses_and_energies():
    robot = nonuniform_robot(N_NU, seed=7)
    laws = _laws(N_NU)
    parts = [laws["viscous_per_link"], laws["coulomb"], laws["water_current"], laws["water"]]
    total = RefSum(parts)
    rng = np.random.default_rng(33)
    x, xdot = random_state(robot, rng)
    for method, args in (
        ("link_forces", (x, xdot)),
        ("link_torques", (x, xdot)),
        ("dissipative_force", (x, xdot)),
        ("generalized_force", (x, xdot)),
        ("added_mass", (x,)),
        ("added_mass_bias", (x, xdot)),
        ("added_energy", (x, xdot)),
    ):
        expected = sum(getattr(p, method)(robot, *args) for p in parts)
        np.testing.assert_allclose(
            getattr(total, method)(robot, *args), expected, rtol=1e-13, atol=1e-15
        )
    tau = rng.normal(size=robot.n_joints)
    np.testing.assert_array_equal(
        robot.forward_dynamics(x, xdot, tau, env=parts),
        robot.forward_dynamics(x, xdot, tau, env=total),
    )
    # The empty sum is the frictionless snake.
    np.testing.assert_allclose(robot.bias(x, xdot, env=[]), robot.coriolis(x, xdot), rtol=0, atol=0)


# --------------------------------------------------------------------------- added mass
@pytest.mark.parametrize("which", ["paper4", "nonuniform"])
def test_closed_form_link_accelerations(which):
    """Jdot_i xdot (closed form) = d^2/ds^2 p_i(x + s xdot) at s = 0 (2nd central difference,
    h = 1e-4, measured <= 5e-8 m/s^2, asserted 1e-6); a_i with xddot = d/dt of link_velocities
    (measured <= 3e-10, asserted 1e-8)."""
    robot = _robot(which)
    rng = np.random.default_rng(34)
    for _ in range(3):
        x, xdot = random_state(robot, rng)
        xdd = rng.normal(size=robot.nv)
        h = 1e-4
        fd2 = (
            robot.link_positions(x + h * xdot)
            - 2 * robot.link_positions(x)
            + robot.link_positions(x - h * xdot)
        ) / h**2
        np.testing.assert_allclose(robot.link_accelerations(x, xdot), fd2, rtol=0, atol=1e-6)
        h = 1e-6
        fd1 = (
            robot.link_velocities(x + h * xdot, xdot + h * xdd)
            - robot.link_velocities(x - h * xdot, xdot - h * xdd)
        ) / (2 * h)
        np.testing.assert_allclose(robot.link_accelerations(x, xdot, xdd), fd1, rtol=0, atol=1e-8)


@pytest.mark.parametrize("which", ["paper4", "nonuniform"])
def test_added_mass_matrix(which):
    """M_A = sum mu_n J_n^T J_n + lambda_1 Jth^T Jth (numerical J; measured 6e-11 relative,
    asserted rtol 1e-8); M symmetric PD;
    1/2 xdot^T M xdot = energy with V_c = 0 (rtol 1e-12)."""
    robot = _robot(which)
    law = _water(robot.n_links, seed=3)
    n = robot.n_links
    rng = np.random.default_rng(35)
    for _ in range(3):
        x, xdot = random_state(robot, rng)
        Jv, Jw = numerical_jacobians(robot, x)
        _, nrm, _, _ = link_frame_components(robot, x, np.zeros((n, 2)))
        Jn = np.einsum("ia,iak->ik", nrm, Jv)
        MA = Jn.T @ (law.mu_n[:, None] * Jn) + Jw.T @ (law.lambda_1[:, None] * Jw)
        np.testing.assert_allclose(law.added_mass(robot, x), MA, rtol=1e-8, atol=1e-10)
        M = robot.mass_matrix(x, env=law)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15)
        assert np.linalg.eigvalsh(M).min() > 0
        np.testing.assert_allclose(
            0.5 * xdot @ M @ xdot, robot.energy(x, xdot, env=law), rtol=1e-12, atol=0
        )


@pytest.mark.parametrize("which", ["paper4", "nonuniform"])
def test_added_mass_force_along_a_trajectory(which):
    """-(M_A xddot + bias_A) = sum_i J_i^T (-mu_n n_i d/dt v_rn,i) + Jth_i^T (-lambda_1 thdd_i),
    with d/dt v_rn by central differences along x(t) = x + t xdot + t^2/2 xddot and a current
    (measured <= 4e-10 relative; asserted rtol 1e-7)."""
    robot = _robot(which)
    law = _water(robot.n_links, current=(0.1, 0.05), seed=4)
    rng = np.random.default_rng(36)
    Vc = np.asarray(law.current)
    for _ in range(3):
        x, xdot = random_state(robot, rng)
        xdd = rng.normal(size=robot.nv)

        def v_rn(t, x=x, xdot=xdot, xdd=xdd):
            xt, vt = x + t * xdot + 0.5 * t**2 * xdd, xdot + t * xdd
            v = robot.link_velocities(xt, vt) - Vc[None, :]
            return link_frame_components(robot, xt, v)[3]

        h = 1e-5
        dvrn = (v_rn(h) - v_rn(-h)) / (2 * h)
        Jv, Jw = numerical_jacobians(robot, x)
        _, nrm, _, _ = link_frame_components(robot, x, np.zeros((robot.n_links, 2)))
        f = -(law.mu_n * dvrn)[:, None] * nrm
        expected = np.einsum("iak,ia->k", Jv, f) + Jw.T @ (-law.lambda_1 * (Jw @ xdd))
        got = -(law.added_mass(robot, x) @ xdd + law.added_mass_bias(robot, x, xdot))
        np.testing.assert_allclose(got, expected, rtol=1e-7, atol=1e-8 * np.abs(expected).max())


# --------------------------------------------------------------------------- Lagrange
def _lagrangian(robot: ReferenceSnake, law: RefWater, x, xdot) -> float:
    """L = T_rigid + sum 1/2 mu_n v_n^2 + sum 1/2 lambda_1 thd^2 (V_c = 0), from kinematics."""
    v = robot.link_velocities(x, xdot)
    _, _, _, vn = link_frame_components(robot, x, v)
    w = robot.link_angular_velocities(xdot)
    return (
        robot.kinetic_energy(x, xdot)
        + 0.5 * np.sum(law.mu_n * vn**2)
        + 0.5 * np.sum(law.lambda_1 * w**2)
    )


def _euler_lagrange(robot, law, x, xdot, xdd):
    """d/dt(dL/dxdot) - dL/dx by central differences (the inner one exact: L is quadratic)."""
    nv = robot.nv
    E = np.eye(nv)

    def dL_dxdot(xx, vv, h=1e-3):
        return np.array(
            [
                (_lagrangian(robot, law, xx, vv + h * e) - _lagrangian(robot, law, xx, vv - h * e))
                / (2 * h)
                for e in E
            ]
        )

    h = 1e-5
    ddt = (dL_dxdot(x + h * xdot, xdot + h * xdd) - dL_dxdot(x - h * xdot, xdot - h * xdd)) / (
        2 * h
    )
    h = 1e-6
    dL_dx = np.array(
        [
            (_lagrangian(robot, law, x + h * e, xdot) - _lagrangian(robot, law, x - h * e, xdot))
            / (2 * h)
            for e in E
        ]
    )
    return ddt - dL_dx


@pytest.mark.parametrize("which", ["paper4", "nonuniform"])
def test_water_equations_of_motion_against_lagrange(which):
    """Lagrange's equations of L = T + sum 1/2 mu_n v_n^2 + sum 1/2 lambda_1 thd^2 (V_c = 0)
    versus the reference's (Kelasidi) equations of motion.

    Lagrange's equations of that L are Kirchhoff's: the fluid momentum mu_n v_n n_i also
    turns with the link. Kelasidi's simplification keeps only the normal component of
    its rate, so the two differ by exactly
        r = sum_i mu_n,i v_n,i (v_t,i Jth_i - thd_i J_t,i)      (J_t = t_i^T J_i),
    a tangential force mu_n v_n thd t_i and a Munk torque -mu_n v_t v_n per link, which
    do no work (xdot . r = 0). Checked: EL(xddot_ref) - Q_nc = r, where |r| is ~1% of the
    terms of the equations (measured |EL - Q_nc - r| <= 1.1e-7 |r| and <= 1e-9 of the terms;
    asserted rtol 1e-6, atol 1e-7 of the terms); with mu_n = 0 (lambda_1 only) it is zero.
    """
    robot = _robot(which)
    n = robot.n_links
    rng = np.random.default_rng(37)
    full = _water(n, seed=5)
    no_mu = RefWater(
        c_t=full.c_t,
        c_n=full.c_n,
        c_t2=full.c_t2,
        c_n2=full.c_n2,
        lambda_1=full.lambda_1,
        lambda_2=full.lambda_2,
        lambda_3=full.lambda_3,
    )
    for law in (full, no_mu):
        for _ in range(2):
            x, xdot = random_state(robot, rng)
            tau = rng.normal(size=robot.n_joints)
            xdd = robot.forward_dynamics(x, xdot, tau, env=law)
            Jv, Jw = numerical_jacobians(robot, x)
            f = expected_link_forces(robot, law, x, xdot)
            Q_nc = (
                robot.actuation_matrix @ tau
                + np.einsum("iak,ia->k", Jv, f)
                + Jw.T @ expected_link_torques(robot, law, xdot)
            )
            residual = _euler_lagrange(robot, law, x, xdot, xdd) - Q_nc
            v = robot.link_velocities(x, xdot)
            t, nrm, vt, vn = link_frame_components(robot, x, v)
            Jt = np.einsum("ia,iak->ik", t, Jv)
            w = Jw @ xdot
            mu = per_link(law.mu_n, n)
            r = ((mu * vn * vt)[:, None] * Jw - (mu * vn * w)[:, None] * Jt).sum(axis=0)
            scale = np.abs(Q_nc).max() + np.abs(robot.mass_matrix(x, law) @ xdd).max()
            np.testing.assert_allclose(residual, r, rtol=1e-6, atol=1e-7 * scale)
            np.testing.assert_allclose(xdot @ r, 0.0, atol=1e-12 * scale)


# --------------------------------------------------------------------------- power balance
@pytest.mark.parametrize("which,name", STILL_CASES)
def test_power_balance_pointwise(which, name):
    """dE/dt = tau . qdot + xdot . dissipative_force at random states, V_c = 0
    (dE/dt by central differences along (xdot, xddot); measured <= 4e-10 relative, asserted
    rtol 1e-7)."""
    robot = _robot(which)
    law = _laws(robot.n_links)[name]
    rng = np.random.default_rng(38)
    for _ in range(3):
        x, xdot = random_state(robot, rng)
        tau = rng.normal(size=robot.n_joints)
        xdd = robot.forward_dynamics(x, xdot, tau, env=law)
        h = 1e-6
        dE = (
            robot.energy(x + h * xdot, xdot + h * xdd, env=law)
            - robot.energy(x - h * xdot, xdot - h * xdd, env=law)
        ) / (2 * h)
        P_diss = xdot @ law.dissipative_force(robot, x, xdot)
        assert P_diss <= 0.0
        expected = tau @ xdot[: robot.n_joints] + P_diss
        np.testing.assert_allclose(dE, expected, rtol=1e-7, atol=1e-8 * abs(P_diss))


def _simulate(robot, env, x0, xdot0, t_end, n_eval=41, method="DOP853", tol=1e-11):
    nv = robot.nv
    tau = np.zeros(robot.n_joints)

    def rhs(_t, y):
        return np.concatenate((y[nv:], robot.forward_dynamics(y[:nv], y[nv:], tau, env=env)))

    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        np.concatenate((x0, xdot0)),
        method=method,
        rtol=tol,
        atol=tol,
        t_eval=np.linspace(0.0, t_end, n_eval),
    )
    assert sol.success, sol.message
    return sol.y[:nv].T, sol.y[nv:].T


@pytest.mark.parametrize("name", ["water", "coulomb", "sum"])
def test_energy_never_rises_along_a_trajectory(name):
    """tau = 0, V_c = 0: E(t_k+1) - E(t_k) <= 1e-10 along a DOP853 run (rtol = atol = 1e-11),
    and the energy lost equals the integrated dissipated power (trapezoid, 41 samples;
    measured within 1.2%, asserted 5%). Measured: E strictly decreasing in every case."""
    robot = nonuniform_robot(N_NU, seed=7)
    law = _laws(N_NU)[name]
    rng = np.random.default_rng(39)
    x0, xdot0 = random_state(robot, rng)
    xs, xds = _simulate(robot, law, x0, 0.5 * xdot0, 0.4)
    E = np.array([robot.energy(x, xd, env=law) for x, xd in zip(xs, xds)])
    assert np.diff(E).max() <= 1e-10
    assert E[-1] < 0.9 * E[0]
    P = np.array([xd @ law.dissipative_force(robot, x, xd) for x, xd in zip(xs, xds)])
    lost = np.sum(0.5 * (P[1:] + P[:-1]) * np.diff(np.linspace(0.0, 0.4, 41)))
    np.testing.assert_allclose(E[-1] - E[0], lost, rtol=5e-2)


# --------------------------------------------------------------------------- current
def test_free_snake_drifts_with_the_current():
    """tau = 0, linear drag + added mass + fluid torque, V_c = (0.1, 0.05) m/s, from rest: after
    30 s the CM velocity equals V_c within 1e-6 m/s (measured 1.6e-9 at 25 s) and the links
    stop turning (measured 4e-7 rad/s at 25 s: slowest mode ~2.3 s; asserted 1e-6 at 30 s)."""
    robot = paper_robot(4)
    Vc = np.array([0.1, 0.05])
    law = RefWater(c_t=0.5, c_n=5.0, mu_n=0.1, lambda_1=1e-4, lambda_2=1e-4, current=Vc)
    x0 = np.array([0.4, -0.3, 0.5, 1.0, 0.2, -0.1])
    t_end = 30.0
    xs, xds = _simulate(robot, law, x0, np.zeros(6), t_end, n_eval=6, tol=1e-10)
    np.testing.assert_allclose(xds[-1, 4:], Vc, rtol=0, atol=1e-6)
    np.testing.assert_allclose(
        robot.link_velocities(xs[-1], xds[-1]), np.tile(Vc, (4, 1)), atol=1e-6
    )
    np.testing.assert_allclose(xds[-1, :4], 0.0, atol=1e-6)
    # The CM is carried along: it moved by about V_c * t_end (less the start-up lag).
    lag = xs[-1, 4:] - x0[4:] - t_end * Vc
    assert np.linalg.norm(lag) < 0.1 * t_end * np.linalg.norm(Vc)


# --------------------------------------------------------------------------- Coulomb
def _fast_state(robot, v_min, rng):
    """A random state where every |v_t|, |v_n| of every link is >= v_min."""
    for _ in range(10000):
        x, xdot = random_state(robot, rng)
        v = robot.link_velocities(x, xdot)
        _, _, vt, vn = link_frame_components(robot, x, v)
        if min(np.abs(vt).min(), np.abs(vn).min()) >= v_min:
            return x, xdot, vt, vn
    raise RuntimeError("no fast state found")


@pytest.mark.parametrize("which", ["paper4", "nonuniform"])
def test_coulomb_converges_to_the_set_valued_law(which):
    """At a state with all |v| >= 0.05 m/s the force is -m g mu sgn(v) within tanh's error
    2 m g mu exp(-2 |v|/eps), for eps = 1e-2, 1e-3, 1e-4; the generalised force converges.
    Measured at the chosen states (min |v| = 0.13 and 0.23 m/s): |f - f_sgn| / max|f_sgn| =
    1.8e-12 at eps = 1e-2 and 0 below; the generalised force agrees to the numerical
    Jacobian's ~1e-10."""
    robot = _robot(which)
    n = robot.n_links
    rng = np.random.default_rng(40)
    x, xdot, vt, vn = _fast_state(robot, 0.05, rng)
    mu_t, mu_n = np.linspace(0.1, 0.3, n), np.linspace(0.4, 0.8, n)
    t, nrm, _, _ = link_frame_components(robot, x, np.zeros((n, 2)))
    w = robot.masses * STANDARD_GRAVITY
    f_sgn = -(w * mu_t * np.sign(vt))[:, None] * t - (w * mu_n * np.sign(vn))[:, None] * nrm
    Jv, _ = numerical_jacobians(robot, x)
    F_sgn = np.einsum("iak,ia->k", Jv, f_sgn)
    errors = []
    for eps in (1e-2, 1e-3, 1e-4):
        law = RefCoulomb(mu_t=mu_t, mu_n=mu_n, eps=eps)
        f = law.link_forces(robot, x, xdot)
        _, _, ft, fn = link_frame_components(robot, x, f)
        bound_t = 2 * w * mu_t * np.exp(-2 * np.abs(vt) / eps) + 1e-15
        bound_n = 2 * w * mu_n * np.exp(-2 * np.abs(vn) / eps) + 1e-15
        assert np.all(np.abs(ft + w * mu_t * np.sign(vt)) <= bound_t)
        assert np.all(np.abs(fn + w * mu_n * np.sign(vn)) <= bound_n)
        errors.append(np.abs(law.generalized_force(robot, x, xdot) - F_sgn).max())
    assert errors[0] < 1e-3 * np.abs(F_sgn).max()  # bound 2 exp(-2 * 0.05 / 1e-2) ~ 9e-5
    assert errors[1] < 1e-8 * np.abs(F_sgn).max()  # limited by the numerical Jacobian
    assert errors[2] < 1e-8 * np.abs(F_sgn).max()


def test_coulomb_stopping_distance_of_a_sliding_snake():
    """A straight snake sliding along its axis at v0 stops after
    D(eps) = v0^2 / (2 g mu_t) + pi^2 eps^2 / (12 g mu_t) + O(exp(-2 v0/eps))
    (integral of v dv / (g mu_t tanh(v/eps)); the eps^2 term is int_0^inf u (coth u - 1) du
    = pi^2/12), which converges to the set-valued law's v0^2 / (2 g mu_t) as eps -> 0.
    LSODA (stiff once |v| ~ eps) to 2x the stopping time; measured |D - D(eps)| <= 6e-11 m,
    asserted 1e-8 m (the eps^2 term itself is 2.8e-5 m at eps = 1e-2)."""
    robot = nonuniform_robot(4, seed=8)
    mu_t, v0, g = 0.3, 0.5, STANDARD_GRAVITY
    heading = 0.7
    x0 = np.array([0.0, 0.0, 0.0, heading, 0.1, 0.2])
    xdot0 = np.array([0.0, 0.0, 0.0, 0.0, v0 * np.cos(heading), v0 * np.sin(heading)])
    t_stop = v0 / (g * mu_t)
    distances = []
    for eps in (1e-2, 1e-3, 1e-4):
        law = RefCoulomb(mu_t=mu_t, mu_n=0.8, eps=eps)
        xs, _ = _simulate(robot, law, x0, xdot0, 2 * t_stop, n_eval=3, method="LSODA", tol=1e-10)
        d = xs[-1, 4:] - x0[4:]
        # it slid straight along its axis, without turning or bending
        np.testing.assert_allclose(d / np.linalg.norm(d), xdot0[4:] / v0, atol=1e-9)
        np.testing.assert_allclose(xs[-1, :4], x0[:4], atol=1e-9)
        D = np.linalg.norm(d)
        np.testing.assert_allclose(
            D, v0**2 / (2 * g * mu_t) + np.pi**2 * eps**2 / (12 * g * mu_t), rtol=0, atol=1e-8
        )
        distances.append(D)
    D0 = v0**2 / (2 * g * mu_t)
    err = np.abs(np.array(distances) - D0)
    assert err[0] > err[1] > err[2] and err[2] < 1e-8


def test_coulomb_displacement_of_a_generic_snake_converges():
    """A bent snake launched with a random velocity (tau = 0) until it stops (1 s): its final
    displacement x(1) - x(0) converges as eps = 1e-2, 1e-3, 1e-4 (measured successive
    differences 2.6e-2, 3.1e-3: first order in eps, from the sticking phases), asserted to
    shrink by >= 5x per decade; the snake has stopped (all |xdot| < 1e-9)."""
    robot = nonuniform_robot(4, seed=8)
    rng = np.random.default_rng(42)
    x0, xdot0 = random_state(robot, rng)
    finals = []
    for eps in (1e-2, 1e-3, 1e-4):
        law = RefCoulomb(mu_t=0.3, mu_n=0.8, eps=eps)
        xs, xds = _simulate(robot, law, x0, 0.5 * xdot0, 1.0, n_eval=2, method="LSODA", tol=1e-10)
        assert np.abs(xds[-1]).max() < 1e-9
        finals.append(xs[-1] - x0)
    d1 = np.abs(finals[1] - finals[0]).max()
    d2 = np.abs(finals[2] - finals[1]).max()
    assert d2 < d1 / 5 and d2 < 1e-2


def test_invalid_coefficients_raise():
    for kwargs in ({"eps": 0.0}, {"eps": -1e-3}, {"eps": np.nan}, {"mu_t": -0.1}, {"g": -1.0}):
        with pytest.raises(ValueError):
            RefCoulomb(**{"mu_t": 0.1, "mu_n": 0.2, **kwargs})
    with pytest.raises(ValueError):
        RefCoulomb(mu_n=[0.2, -0.1])
    with pytest.raises(ValueError):
        RefViscous(c_t=-1.0, c_n=1.0)
    for name in RefWater._COEFFICIENTS:
        with pytest.raises(ValueError):
            RefWater(**{name: -1e-3})
    with pytest.raises(ValueError):
        RefWater(current=(0.1, 0.2, 0.3))
    with pytest.raises(ValueError):
        water_coefficients(1000.0, 0.03, 2.0, 1.0, -0.02, 0.01, 0.07)
    with pytest.raises(ValueError):
        water_coefficients(1000.0, 0.03, 2.0, 1.0, 0.02, 0.01, 0.07, drag="cubic")
    # a per-link coefficient of the wrong length is refused when used
    robot = paper_robot(4)
    with pytest.raises(ValueError):
        RefViscous(c_t=[1.0, 2.0, 3.0], c_n=1.0).link_forces(robot, np.zeros(6), np.ones(6))


# --------------------------------------------------------------------------- water helper
def test_water_coefficients_hand_computed():
    """rho = 1000, C_f = 0.03, C_d = 2, C_m = 1, a = 0.02, b = 0.01, l = 0.07 (link 0.14 m)."""
    got = water_coefficients(1000.0, 0.03, 2.0, 1.0, 0.02, 0.01, 0.07)
    pi = np.pi
    expected = {
        # 0.5 * 1000 * pi * 0.03 * (0.03 / 2) * 0.14 = 0.0315 pi
        "c_t2": 0.0315 * pi,
        # 0.5 * 1000 * 2 * (2 * 0.02) * 0.14 = 5.6
        "c_n2": 5.6,
        # 1000 * pi * 1 * 0.02^2 * 0.14 = 0.056 pi
        "mu_n": 0.056 * pi,
        # 1000 * pi * 1 * (4e-4 - 1e-4)^2 * 0.07^3 / 12 = pi * 9e-5 * 3.43e-4 / 12 = 2.5725e-9 pi
        "lambda_1": 2.5725e-9 * pi,
        # 1000 * pi * 0.03 * 0.03 * 0.07^3 / 6 = pi * 0.9 * 3.43e-4 / 6 = 5.145e-5 pi
        "lambda_2": 5.145e-5 * pi,
        # 1000 * pi * 0.03 * 0.03 * 0.07^4 / 8 = pi * 0.9 * 2.401e-5 / 8 = 2.701125e-6 pi
        "lambda_3": 2.701125e-6 * pi,
        "c_t": 0.0,
        "c_n": 0.0,
    }
    assert set(got) == set(expected)
    for key, value in expected.items():
        np.testing.assert_allclose(got[key], value, rtol=1e-13, atol=0, err_msg=key)
    lin = water_coefficients(1000.0, 0.03, 2.0, 1.0, 0.02, 0.01, 0.07, drag="linear")
    np.testing.assert_allclose([lin["c_t"], lin["c_n"]], [0.0315 * pi, 5.6], rtol=1e-13)
    np.testing.assert_array_equal([lin["c_t2"], lin["c_n2"]], 0.0)
    # per-link half-lengths broadcast; from_fluid builds the same law
    per = water_coefficients(1000.0, 0.03, 2.0, 1.0, 0.02, 0.01, [0.07, 0.035])
    np.testing.assert_allclose(per["c_n2"], [5.6, 2.8], rtol=1e-13)
    law = RefWater.from_fluid(1000.0, 0.03, 2.0, 1.0, 0.02, 0.01, 0.07, current=(0.1, 0.0))
    np.testing.assert_allclose(law.mu_n, [0.056 * pi], rtol=1e-13)
    np.testing.assert_array_equal(law.current, [0.1, 0.0])


def test_water_coefficients_scaling_shows_their_dimensions():
    """Scaling every length (a, b, l) by k at fixed rho: a coefficient of dimension
    kg m^p / s^q must scale as k^(p + 3). Measured exponents: c_t2, c_n2 -> 2 (kg/m, quadratic
    drag), mu_n -> 3 (kg), lambda_3 -> 5 (kg m^2): consistent. lambda_1 -> 7 (kg m^4, not the
    kg m^2 of an inertia) and lambda_2 -> 4 (kg m, not kg m^2/s): the formulas as written in
    NOTES.md are dimensionally inconsistent for lambda_1 and lambda_2."""
    k = 2.0
    base = water_coefficients(1000.0, 0.03, 2.0, 1.0, 0.02, 0.01, 0.07)
    scaled = water_coefficients(1000.0, 0.03, 2.0, 1.0, 0.02 * k, 0.01 * k, 0.07 * k)
    exponents = {key: np.log(scaled[key] / base[key]) / np.log(k) for key in base if base[key]}
    expected = {"c_t2": 2, "c_n2": 2, "mu_n": 3, "lambda_1": 7, "lambda_2": 4, "lambda_3": 5}
    for key, p in expected.items():
        np.testing.assert_allclose(exponents[key], p, rtol=0, atol=1e-12, err_msg=key)


# --------------------------------------------------------------------------- partial linearisation
@pytest.mark.parametrize("which", ["paper4", "nonuniform"])
def test_partial_linearization_in_water(which):
    """With added mass, tau = alpha v + zeta still gives qddot = v, and
    [thetaN_ddot, pddot] = f + coupling v, where the p rows of coupling are NOT zero: in water
    the CM acceleration depends on the joint accelerations (unlike (17)-(18))."""
    robot = _robot(which)
    law = _water(robot.n_links, current=(0.1, 0.05), seed=6)
    k = robot.n_joints
    rng = np.random.default_rng(41)
    for _ in range(3):
        x, xdot = random_state(robot, rng)
        pl = robot.partial_linearization(x, xdot, env=law)
        assert pl["coupling"].shape == (3, k)
        np.testing.assert_array_equal(pl["beta"], pl["coupling"][0])
        np.testing.assert_allclose(pl["alpha"], pl["alpha"].T, rtol=1e-12, atol=1e-15)
        assert np.linalg.eigvalsh(pl["alpha"]).min() > 0
        assert np.abs(pl["coupling"][1:]).max() > 1e-3
        v = rng.normal(size=k)
        tau = robot.joint_torques(x, xdot, v, env=law)
        xdd = robot.forward_dynamics(x, xdot, tau, env=law)
        np.testing.assert_allclose(xdd[:k], v, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(xdd[k:], pl["f"] + pl["coupling"] @ v, rtol=1e-10, atol=1e-10)
