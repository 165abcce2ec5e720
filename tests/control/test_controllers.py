"""Gait, LOS guidance, joint tracking and the compensator, checked against
finite differences and direct substitution into the paper's equations."""

import math

import numpy as np
import pytest
from reference.pinocchio_frames import aba_per_frame

import snake_pin
from snake_control import (
    HeadingController,
    JointTracking,
    LateralUndulation,
    LOSGuidance,
    PathFollowingController,
    compensator_acceleration,
)
from snake_pin import ControllerError


def test_gait_values_and_derivatives_match_finite_differences():
    gait = LateralUndulation(alpha=0.4, omega=2.0, delta=1.1)
    S, dS, ddS = gait.evaluate(0.7, n_joints=5)
    expected = 0.4 * np.sin(2.0 * 0.7 + np.arange(5) * 1.1)
    np.testing.assert_allclose(S, expected, rtol=1e-14)
    h = 1e-5
    Sp, dSp, _ = gait.evaluate(0.7 + h, 5)
    Sm, dSm, _ = gait.evaluate(0.7 - h, 5)
    np.testing.assert_allclose(dS, (Sp - Sm) / (2 * h), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(ddS, (dSp - dSm) / (2 * h), rtol=1e-7, atol=1e-9)


def test_los_reference_on_x_axis_is_minus_atan():
    los = LOSGuidance(look_ahead=3.0)
    theta, _, _ = los.reference(np.array([5.0, 1.2]), np.zeros(2), np.zeros(2))
    assert theta == pytest.approx(-math.atan(1.2 / 3.0), rel=1e-14)


@pytest.mark.parametrize("point,direction", [((0.0, 0.0), (1.0, 0.0)), ((1.0, -2.0), (1.0, 2.0))])
def test_los_derivatives_match_finite_differences_along_a_curve(point, direction):
    los = LOSGuidance(look_ahead=2.0, point=point, direction=direction)

    def p(t):
        return np.array([0.3 * t + np.sin(t), 1.5 * np.cos(0.7 * t) - 0.2 * t])

    def dp(t):
        return np.array([0.3 + np.cos(t), -1.05 * np.sin(0.7 * t) - 0.2])

    def ddp(t):
        return np.array([-np.sin(t), -0.735 * np.cos(0.7 * t)])

    t, h = 1.3, 1e-5
    th, dth, ddth = los.reference(p(t), dp(t), ddp(t))
    thp, dthp, _ = los.reference(p(t + h), dp(t + h), ddp(t + h))
    thm, dthm, _ = los.reference(p(t - h), dp(t - h), ddp(t - h))
    np.testing.assert_allclose(dth, (thp - thm) / (2 * h), rtol=1e-7)
    np.testing.assert_allclose(ddth, (dthp - dthm) / (2 * h), rtol=1e-6)


def test_los_general_line_points_at_the_look_ahead_point():
    d = np.array([1.0, 2.0]) / math.sqrt(5.0)
    los = LOSGuidance(look_ahead=2.0, point=(1.0, -2.0), direction=(1.0, 2.0))
    normal = np.array([-d[1], d[0]])
    p = np.array([1.0, -2.0]) + 4.0 * d + 0.5 * normal  # 0.5 m left of the path
    assert los.cross_track_error(p) == pytest.approx(0.5, rel=1e-12)
    theta, _, _ = los.reference(p, np.zeros(2), np.zeros(2))
    # heading towards the point Delta ahead on the path
    target = np.array([1.0, -2.0]) + 6.0 * d
    aim = target - p
    assert theta == pytest.approx(math.atan2(aim[1], aim[0]), rel=1e-12)


def test_compensator_substituted_into_28_gives_the_exact_head_error_dynamics():
    """(29) and (32) in (28): theta'' = sigma - (sum beta)(k_p phi + k_d phi'), at any state."""
    rng = np.random.default_rng(3)
    k_p, k_d = 5.0, 4.0
    n = 5
    beta = -rng.uniform(0.1, 0.8, n)
    f_theta = rng.normal()
    S, dS, ddS, q, dq = (rng.normal(size=n) for _ in range(5))
    phi, dphi, sigma = rng.normal(size=3)
    ddphi = compensator_acceleration(beta, f_theta, S, dS, ddS, q, dq, phi, dphi, sigma, k_p, k_d)
    # (24) written out: vartheta = q_ref'' + k_d (q_ref' - q') + k_p (q_ref - q), q_ref = S + phi
    vartheta = (ddS + ddphi) + k_d * ((dS + dphi) - dq) + k_p * ((S + phi) - q)
    theta_ddot = f_theta + beta @ vartheta  # (16)
    expected = sigma - beta.sum() * (k_p * phi + k_d * dphi)
    np.testing.assert_allclose(theta_ddot, expected, rtol=1e-12)


def test_compensator_rejects_zero_sum_beta():
    z = np.zeros(2)
    with pytest.raises(ControllerError, match="sum\\(beta\\)"):
        compensator_acceleration(np.array([0.5, -0.5]), 0.0, z, z, z, z, z, 0, 0, 0, 1, 1)


def test_closed_loop_torques_make_the_model_follow_vartheta():
    snake = snake_pin.load("paper")
    ctrl = PathFollowingController(snake)
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.uniform(-0.5, 0.5, 3), [0.4, 0.2, 0.7]])
    xdot = rng.normal(size=6) * 0.3
    z = np.array([0.1, -0.2])
    out = ctrl.control(1.3, x, xdot, z)
    sig = ctrl.signals_batch([1.3], [x], [xdot], [z])
    # the plant (here the same robot, through an independent path: Pinocchio's ABA with
    # per-frame friction) follows vartheta: qddot = vartheta (15)
    q, v = snake.to_pinocchio(x, xdot)
    vdot = aba_per_frame(snake, q, v, out.tau)
    xddot = snake.map.velocity_matrix(q) @ vdot  # joint rows: d xdot / dt = T vdot there
    np.testing.assert_allclose(xddot[:3], sig["vartheta"][0], rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize(
    "make",
    [
        lambda: JointTracking(k_p=0.0, k_d=5.0),
        lambda: JointTracking(k_p=5.0, k_d=-1.0),
        lambda: JointTracking(k_p=float("nan")),
        lambda: HeadingController(k_theta_p=-500.0),
        lambda: HeadingController(k_theta_d=0),
        lambda: LOSGuidance(look_ahead=0.0),
        lambda: LOSGuidance(look_ahead=-3.0),
        lambda: LOSGuidance(direction=(0.0, 0.0)),
        lambda: LateralUndulation(alpha=-0.1),
        lambda: PathFollowingController(4),
        lambda: PathFollowingController(snake_pin.load("paper"), tracking="fast"),
    ],
)
def test_bad_parameters_raise_controller_error(make):
    with pytest.raises(ControllerError):
        make()


def test_controller_for_another_number_of_links_is_rejected():
    snake = snake_pin.load("paper")
    ctrl = PathFollowingController(snake_pin.load("uniform10"))
    x0 = snake.straight_state(0.0)
    with pytest.raises(ControllerError, match="10 links.*4"):
        snake_pin.simulate(snake, ctrl, x0, np.zeros(6), 1.0)
    with pytest.raises(snake_pin.StateError):
        ctrl.control(0.0, x0, np.zeros(6), np.zeros(2))


def test_recorded_sigma_is_law_32_of_the_recorded_signals():
    """sigma = theta_ref'' + k_theta_d (theta_ref' - theta_N') + k_theta_p wrap(theta_ref -
    theta_N), written out here from the recorded signals (the law itself lives once, in the
    compiled controller)."""
    snake = snake_pin.load("paper")
    heading = HeadingController(k_theta_p=40.0, k_theta_d=7.0)
    ctrl = PathFollowingController(snake, heading=heading)
    x0 = snake.straight_state(theta_n=0.3, p=(0.0, 0.5))
    traj = snake_pin.simulate(snake, ctrl, x0, np.zeros(6), 2.0, dt_sample=0.1)
    s = traj.signals
    err = np.angle(np.exp(1j * (s["theta_ref"] - traj.theta_n)))
    expected = s["theta_ref_ddot"] + 7.0 * (s["theta_ref_dot"] - traj.xdot[:, 3]) + 40.0 * err
    np.testing.assert_allclose(s["sigma"], expected, rtol=1e-12, atol=1e-12)


def test_the_recorded_signals_satisfy_the_models_14_and_the_gait_23():
    """signals_batch takes vartheta and S, S' from the law itself: they must be the model's
    qddot under the recorded torques, solve(alpha, tau - zeta), and the gait's (23)."""
    from snake_control.config import PAPER, build_run

    run = build_run(PAPER)
    traj = run.simulate(t_final=3.0, dt_sample=0.25)
    ctrl, model = run.controller, run.model
    nj = model.n_joints
    for i in range(len(traj.t)):
        terms = model.dynamics_terms(traj.x[i], traj.xdot[i])
        expected = np.linalg.solve(terms.alpha, traj.tau[i] - terms.zeta)
        np.testing.assert_allclose(traj.vartheta[i], expected, rtol=1e-10, atol=1e-9)
        S, dS, _ = ctrl.gait.evaluate(traj.t[i], nj)
        np.testing.assert_allclose(traj.q_ref[i], S + traj.z[i, 0], rtol=0, atol=1e-14)
        np.testing.assert_allclose(traj.q_ref_dot[i], dS + traj.z[i, 1], rtol=0, atol=1e-14)


def test_the_record_is_the_control_law_sample_by_sample():
    """signals_batch records at each sample exactly what the public per-sample path gives:
    the torques of control(), the model's beta and f from dynamics_terms; on a way-point
    path, with a controller model that is not the plant. A non-finite sample raises
    StateError."""
    from snake_control.config import PAPER, build_run

    config = PAPER.replace({"controller.guidance.path": "waypoints:0,0;2,0;2,2",
                            "model.mass_scale": 1.2})  # fmt: skip
    run = build_run(config)
    assert run.model is not run.plant
    traj = run.simulate(t_final=4.0, dt_sample=0.2)
    ctrl, model = run.controller, run.model
    for i in range(len(traj.t)):
        tau, _ = ctrl.control(traj.t[i], traj.x[i], traj.xdot[i], traj.z[i])
        np.testing.assert_array_equal(traj.tau[i], tau)
        terms = model.dynamics_terms(traj.x[i], traj.xdot[i])
        np.testing.assert_array_equal(traj.beta[i], terms.coupling[0])
        np.testing.assert_array_equal(traj.f[i], terms.f)
    x = traj.x.copy()
    x[3, 0] = np.nan
    with pytest.raises(snake_pin.StateError):
        ctrl.signals_batch(traj.t, x, traj.xdot, traj.z)


def test_a_torque_limit_clips_the_laws_torques_and_nothing_else():
    """JointTracking(torque_limit=L): tau is the unlimited law's, clipped to +-L entry by
    entry; z_dot and the signals other than tau are the unlimited law's; a run's recorded
    torques are within the limit, and its record is control() sample by sample."""
    from snake_control import JointTracking

    snake = snake_pin.load("paper")
    limit = 0.05  # [N m]: below the gait's torques at the start
    free = PathFollowingController(snake)
    clipped = PathFollowingController(snake, tracking=JointTracking(torque_limit=limit))
    rng = np.random.default_rng(3)
    n_clipped = 0
    for _ in range(50):
        q = rng.uniform(-0.5, 0.5, snake.n_joints)
        x = snake.layout.join(q, rng.uniform(-1, 1), rng.normal(size=2))
        xdot = rng.normal(0.0, 0.5, snake.layout.size)
        z = rng.normal(0.0, 0.2, 2)
        t = float(rng.uniform(0, 10))
        tau_free, zdot_free = free.control(t, x, xdot, z)
        tau, zdot = clipped.control(t, x, xdot, z)
        np.testing.assert_array_equal(tau, np.clip(tau_free, -limit, limit))
        np.testing.assert_array_equal(zdot, zdot_free)
        n_clipped += int(np.any(np.abs(tau_free) > limit))
    assert n_clipped > 10  # the premise: the limit binds
    x0 = snake.straight_state(theta_n=0.3, p=(0.0, 0.5))
    traj = snake_pin.simulate(snake, clipped, x0, np.zeros(snake.layout.size), 2.0, dt_sample=0.1)
    assert np.max(np.abs(traj.tau)) <= limit and np.any(np.abs(traj.tau) == limit)
    for i in range(len(traj.t)):
        tau, _ = clipped.control(traj.t[i], traj.x[i], traj.xdot[i], traj.z[i])
        np.testing.assert_array_equal(traj.tau[i], tau)
    with pytest.raises(ControllerError, match="torque_limit"):
        JointTracking(torque_limit=0.0)
