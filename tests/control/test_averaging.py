"""The averaged speed of snake_control.averaging against the full model.

The oracle is the full planar dynamics of snake_pin.Snake (Pinocchio's M and h, the
environment's forces) integrated here with the joints prescribed EXACTLY: the gait gives
q, q', q'' and the unactuated rows of M xdd + h = B tau give (theta_N, p_x, p_y)'' =
-M_uu^-1 (h_u + M_ua q''). After the transients, the mean CM velocity along the mean
heading over whole periods is the simulated speed. The averaged model is exact to second
order, so simulated / predicted - 1 = O(alpha^2): the tests fit that slope.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from snake_control.averaging import (
    AveragingError,
    averaged_motion,
    linearized_environment,
    optimal_delta,
    predicted_speed,
)
from snake_control.gaits import LateralUndulation
from snake_pin import Snake
from snake_pin.designs import get_design
from snake_pin.environments import CoulombGround, ViscousGround, Water

OMEGA = math.pi  # [rad/s] the test gait's frequency (period 2 s)
DELTAS = {"paper": math.radians(120.0), "uniform10": math.radians(60.0),
          "tapered6": math.radians(60.0)}  # fmt: skip
SETTLE_PERIODS = 2  # transients (decay rate >= 3.3 1/s) are below 1e-5 after them
MEAN_PERIODS = 1


def prescribed_run(snake: Snake, gait: LateralUndulation, t_end: float, rtol: float = 1e-9):
    """Integrate the unactuated motion under exactly prescribed joints, from rest.

    Returns the dense solution of y = (theta_N, p_x, p_y, their rates).
    """
    lay = snake.layout
    phase = gait.delta * np.arange(snake.n_joints)
    a, w = gait.alpha, gait.omega
    u, qa = lay.unactuated, lay.q

    def rhs(t, y):
        arg = w * t + phase
        x = lay.join(a * np.sin(arg), y[0], y[1:3])
        xdot = lay.join(a * w * np.cos(arg), y[3], y[4:6])
        terms = snake.dynamics_terms(x, xdot)
        M, h = terms.mass_matrix, terms.bias
        qdd = -a * w * w * np.sin(arg)
        return np.concatenate([y[3:], np.linalg.solve(M[u, u], -(h[u] + M[u, qa] @ qdd))])

    return solve_ivp(rhs, (0.0, t_end), np.zeros(6), method="LSODA", rtol=rtol,
                     atol=1e-13, dense_output=True)  # fmt: skip


def simulated_velocity(snake: Snake, gait: LateralUndulation) -> tuple[float, float]:
    """Mean (forward, sideways) CM velocity [m/s] about the mean heading, after settling."""
    period = 2.0 * math.pi / abs(gait.omega)
    t0, t1 = SETTLE_PERIODS * period, (SETTLE_PERIODS + MEAN_PERIODS) * period
    sol = prescribed_run(snake, gait, t1)
    heading = sol.sol(np.linspace(t0, t1, 200 * MEAN_PERIODS, endpoint=False))[0].mean()
    dp = (sol.sol(t1)[1:3] - sol.sol(t0)[1:3]) / (t1 - t0)
    c, s = math.cos(heading), math.sin(heading)
    return float(dp @ (c, s)), float(dp @ (-s, c))


def error_slope(design: str, environment, alphas_deg, delta: float):
    """Relative errors sim / pred - 1 at each alpha, the log-log slope of |error|, and the
    simulated |sideways / forward| mean velocity at each alpha."""
    snake = Snake.from_design(get_design(design), environment)
    errors, sideways = [], []
    for a in alphas_deg:
        gait = LateralUndulation(alpha=math.radians(a), omega=OMEGA, delta=delta)
        forward, side = simulated_velocity(snake, gait)
        errors.append(forward / predicted_speed(design, environment, gait) - 1.0)
        sideways.append(abs(side / forward))
    slope = np.polyfit(np.log(np.radians(alphas_deg)), np.log(np.abs(errors)), 1)[0]
    return np.array(errors), slope, np.array(sideways)


@pytest.mark.parametrize("design", ["paper", "uniform10", "tapered6"])
def test_ratio_tends_to_one_with_error_of_order_alpha_squared(design):
    alphas = [2.0, 4.0, 8.0]  # [deg]
    errors, slope, sideways = error_slope(design, None, alphas, DELTAS[design])
    assert abs(errors[0]) < 0.01  # at 2 deg
    assert np.all(np.abs(errors) / np.radians(alphas) ** 2 < 6.0)  # |error| < 6 alpha^2
    np.testing.assert_allclose(slope, 2.0, atol=0.1)  # O(alpha^2)
    # no sideways mean velocity: the mirror image y -> -y of the motion is the same gait
    # half a period later, so none at any order (this guards the heading measurement)
    assert sideways[0] < 0.01 and sideways[0] <= max(sideways[-1], 1e-8)


def linearized_amplitudes(snake: Snake, gait: LateralUndulation) -> np.ndarray:
    """(Theta_N, P_y) amplitudes from snake_pin's own M and a finite-difference friction
    Jacobian at the straight snake: (s^2 M_uu + s D_uu) U = -(s^2 M_ua + s D_ua) A."""
    x = snake.straight_state()
    n, lay = x.size, snake.layout
    M = snake.mass_matrix(x)
    D = np.zeros((n, n))
    h = 1e-7
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        D[:, k] = -(snake.friction_force(x, e) - snake.friction_force(x, -e)) / (2 * h)
    s = 1j * gait.omega
    A = -1j * gait.alpha * np.exp(1j * gait.delta * np.arange(snake.n_joints))
    rows = [lay.theta_n, lay.p.start + 1]  # theta_N, p_y (p_x is second order)
    Z = s * s * M + s * D
    return np.linalg.solve(Z[np.ix_(rows, rows)], -Z[np.ix_(rows, range(snake.n_joints))] @ A)


WATER = Water(c_t=0.5, c_n=6.0, mu_n=0.2, lambda_1=2e-4, lambda_2=1e-3)


@pytest.mark.parametrize(
    "design, environment",
    [("tapered6", None), ("uniform10", None), ("paper", WATER),
     ("tapered6", CoulombGround(mu_t=0.1, mu_n=0.4, eps=0.05))],
)  # fmt: skip
def test_first_order_motion_matches_the_linearised_full_model(design, environment):
    d = get_design(design)
    snake = Snake.from_design(d, environment)
    gait = LateralUndulation(alpha=0.1, omega=2.0, delta=1.0)
    motion = averaged_motion(d, environment, gait)
    masses = np.asarray(d.link_mass)
    got = np.array([motion.theta[-1], masses @ motion.y / masses.sum()])
    np.testing.assert_allclose(got, linearized_amplitudes(snake, gait), rtol=1e-6, atol=1e-12)
    # the link angles follow the joints: q_j = theta_j - theta_{j+1}
    np.testing.assert_allclose(-np.diff(motion.theta), motion.joint, rtol=1e-12, atol=1e-15)


def test_inertia_free_limit_is_proportional_to_omega():
    """With negligible masses and inertias the problem is rate-independent: V ~ omega."""
    light = get_design("tapered6").replace(link_mass=1e-9, link_inertia=1e-12)
    v = [predicted_speed(light, None, LateralUndulation(0.1, w, 1.0)) for w in (1.0, 3.0)]
    np.testing.assert_allclose(v[1] / v[0], 3.0, rtol=1e-6)


def test_speed_is_alpha_squared_and_reverses_with_delta():
    g = LateralUndulation(alpha=0.1, omega=2.0, delta=1.0)
    v1 = predicted_speed("paper", None, g)
    v2 = predicted_speed("paper", None, LateralUndulation(0.3, 2.0, 1.0))
    np.testing.assert_allclose(v2 / v1, 9.0, rtol=1e-12)
    # reversing the wave (delta -> -delta, a mirror image in time) reverses a uniform snake
    np.testing.assert_allclose(predicted_speed("paper", None, LateralUndulation(0.1, 2.0, -1.0)),
                               -v1, rtol=1e-9)  # fmt: skip


def test_current_adds_to_the_velocity():
    current = Water(c_t=0.5, c_n=6.0, mu_n=0.2, current=(0.02, -0.01))
    still = Water(c_t=0.5, c_n=6.0, mu_n=0.2)
    g = LateralUndulation(0.2, 2.0, 1.0)
    moving, at_rest = averaged_motion("paper", current, g), averaged_motion("paper", still, g)
    np.testing.assert_allclose(moving.velocity, at_rest.velocity + (0.02, -0.01), rtol=1e-12)
    assert moving.forward_speed == pytest.approx(at_rest.forward_speed, rel=1e-12)


def test_linearized_environment_collects_slopes_and_names_dropped_terms():
    masses = np.full(4, 0.3)
    env = ViscousGround(c_t=1.0, c_n=10.0) + CoulombGround(mu_t=0.1, mu_n=0.5, eps=0.01)
    lin = linearized_environment(env, 4, masses)
    np.testing.assert_allclose(lin.c_t, 1.0 + 0.3 * 9.81 * 0.1 / 0.01)
    np.testing.assert_allclose(lin.c_n, 10.0 + 0.3 * 9.81 * 0.5 / 0.01)
    assert lin.dropped == ()
    lin = linearized_environment(Water(c_t=1.0, c_n2=3.0, lambda_3=1.0), 4, masses)
    assert len(lin.dropped) == 2


def test_optimal_delta_is_a_maximum():
    d = optimal_delta("uniform10", None, OMEGA)
    speed = [predicted_speed("uniform10", None, LateralUndulation(0.1, OMEGA, d + e))
             for e in (-1e-3, 0.0, 1e-3)]  # fmt: skip
    assert speed[1] > speed[0] and speed[1] > speed[2]
    grid = np.linspace(0.0, 2 * math.pi, 97)
    others = [predicted_speed("uniform10", None, LateralUndulation(0.1, OMEGA, g)) for g in grid]
    assert speed[1] >= max(others)


def test_bad_input_is_refused():
    g = LateralUndulation()
    with pytest.raises(AveragingError):
        predicted_speed(42, None, g)
    with pytest.raises(AveragingError):
        predicted_speed("paper", "mud", g)
    with pytest.raises(AveragingError):
        predicted_speed("paper", None, (0.1, 1.0, 1.0))
    with pytest.raises(AveragingError):
        predicted_speed("paper", ViscousGround(c_t=0.0, c_n=10.0), g)
    with pytest.raises(AveragingError):
        optimal_delta("paper", None, float("nan"))
    with pytest.raises(AveragingError):  # ground (still) + water in a current
        predicted_speed("paper", ViscousGround() + Water(c_t=1.0, current=(0.1, 0.0)), g)


@pytest.mark.slow
@pytest.mark.parametrize(
    "environment",
    [WATER, CoulombGround(mu_t=0.1, mu_n=0.4, eps=0.05)],
)
def test_other_environments_ratio_tends_to_one(environment):
    """Water (linear drag, added mass, torques) and Coulomb in its viscous range |v| << eps."""
    errors, slope, _ = error_slope("tapered6", environment, [1.0, 2.0, 4.0], 1.0)
    assert abs(errors[0]) < 0.01  # at 1 deg (Coulomb: tanh's cubic term is O(alpha^2) too)
    np.testing.assert_allclose(slope, 2.0, atol=0.2)


def test_simulate_with_exact_joint_tracking_is_the_prescribed_run():
    """snake_pin.simulate with the gait tracked through the exact partial linearisation,
    started on the reference, keeps the joints on the gait: same speed as the oracle."""
    from snake_control.gym_policies import GaitController
    from snake_control.joint_tracking import JointTracking
    from snake_pin import simulate

    snake = Snake.from_design(get_design("uniform10"))
    gait = LateralUndulation(alpha=math.radians(4.0), omega=OMEGA, delta=DELTAS["uniform10"])
    lay, period = snake.layout, 2.0 * math.pi / OMEGA
    ctl = GaitController(snake, gait.alpha, gait.omega, 0.0, 0.0, gait.delta, JointTracking(),
                         math.inf)  # fmt: skip
    phase = gait.delta * np.arange(snake.n_joints)
    x0 = lay.join(gait.alpha * np.sin(phase), 0.0, (0.0, 0.0))
    xdot0 = lay.join(gait.alpha * gait.omega * np.cos(phase), 0.0, (0.0, 0.0))
    t1 = (SETTLE_PERIODS + MEAN_PERIODS) * period
    traj = simulate(snake, ctl, x0, xdot0, t1, dt_sample=period / 20, rtol=1e-10, atol=1e-12,
                    record_signals=False)  # fmt: skip
    i0 = 20 * SETTLE_PERIODS
    heading = traj.theta_n[i0:-1].mean()
    speed = (traj.p[-1] - traj.p[i0]) @ (math.cos(heading), math.sin(heading)) / (t1 - traj.t[i0])
    np.testing.assert_allclose(speed, simulated_velocity(snake, gait)[0], rtol=1e-5)
    ref = gait.alpha * np.sin(gait.omega * traj.t[:, None] + phase)
    np.testing.assert_allclose(lay.joint_angles(traj.x), ref, atol=1e-8)


def test_link_angle_amplitude_is_that_of_the_body_wave():
    """Along a long uniform body the link angles are the sums of joint waves: amplitude
    alpha / (2 sin(delta / 2)) (the sum of e^{i j delta}), the true small parameter."""
    design = get_design("paper").replace(n_links=20)
    for delta_deg in (30.0, 60.0, 120.0):
        delta = math.radians(delta_deg)
        motion = averaged_motion(design, None, LateralUndulation(0.1, OMEGA, delta))
        np.testing.assert_allclose(motion.link_angle_amplitude,
                                   0.1 / (2 * math.sin(delta / 2)), rtol=0.08)  # fmt: skip
