"""The paper's Section VI scenario (shortened): tracking, head angle, compensator,
reduced error dynamics, and agreement with the independent closed-form model."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from reference.closed_form import ReferenceSnake
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

import snake_pin
from snake_control import PathFollowingController
from snake_control.metrics import path_following_summary, reduced_dynamics_residual
from snake_control.scenario import (
    ALPHA,
    DELTA,
    JOINT_SETTLE,
    K_D,
    K_P,
    K_THETA_D,
    K_THETA_P,
    LOOK_AHEAD,
    OMEGA,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
import paper_section6 as ps6  # noqa: E402

T_RUN = 30.0  # [s] shortened reference run


@pytest.fixture(scope="module")
def reference_run():
    snake, controller, traj = ps6.run(T_RUN, progress=False)
    return snake, controller, traj, ps6.summarize(snake, controller, traj)


def _gait(t):
    """S_i(t) and S_i'(t) of the paper's gait, (len(t), 3)."""
    phases = np.arange(3) * DELTA
    arg = OMEGA * np.asarray(t)[:, None] + phases
    return ALPHA * np.sin(arg), ALPHA * OMEGA * np.cos(arg)


def test_joint_errors_are_the_solution_of_the_error_equation(reference_run):
    """(25): e'' + k_d e' + k_p e = 0 for e = S + phi_o - q, so from the straight snake at
    rest (e(0) = S(0), e'(0) = S'(0), phi_o = 0) e(t) = A exp(r1 t) + B exp(r2 t) with
    r1,2 the roots of s^2 + 5 s + 5. e is rebuilt from the integrated states (x, z), not
    from the controller's signals."""
    _, controller, traj, summary = reference_run
    t = traj.t
    S, dS = _gait(t)
    e = S + traj.z[:, [0]] - traj.x[:, :3]
    r1, r2 = (-K_D + math.sqrt(K_D**2 - 4 * K_P)) / 2, (-K_D - math.sqrt(K_D**2 - 4 * K_P)) / 2
    e0, de0 = S[0], dS[0]
    B = (de0 - r1 * e0) / (r2 - r1)
    expected = (e0 - B) * np.exp(r1 * t[:, None]) + B * np.exp(r2 * t[:, None])
    # solver rtol 1e-8, atol 1e-9: 1e-7 rad is ten times its error on |q| <= 1 rad
    # (measured 8e-9 rad, against errors of 0.45 rad at t = 0)
    np.testing.assert_allclose(e, expected, rtol=0, atol=1e-7)
    np.testing.assert_allclose(traj.signals["q_error"], e, rtol=0, atol=1e-12)
    # the summary's rate is the slowest root; the fitted one sees it (an envelope fit)
    assert summary["predicted_joint_error_decay_rate_per_s"] == pytest.approx(-r1, rel=1e-12)
    assert summary["joint_error_decay_rate_per_s"] == pytest.approx(-r1, rel=0.03)


def test_head_error_is_the_solution_of_the_reduced_dynamics(reference_run):
    """theta~'' + k_theta_d theta~' + k_theta_p theta~ = (sum beta)(k_p phi + k_d phi'),
    with theta~ = -atan(p_y / Delta) - theta_N from the states, sum beta from the
    closed-form reference model and phi from the integrated compensator state: integrate
    this linear equation from the run's state at t = 2 s and compare with the run.
    (From t = 0 the 0.05 s samples miss the first fast transient of phi.)"""
    snake, _, traj, _ = reference_run
    lay = snake.layout
    t, x, xdot, z = traj.t, traj.x, traj.xdot, traj.z
    py, vy = x[:, lay.p][:, 1], xdot[:, lay.p][:, 1]  # the CM's p_y [m], p_y' [m/s]
    e = -np.arctan(py / LOOK_AHEAD) - x[:, lay.theta_n]
    de = -LOOK_AHEAD * vy / (LOOK_AHEAD**2 + py**2) - xdot[:, lay.theta_n]
    ref = ReferenceSnake.uniform(4, 0.14, 0.3, 0.0016, c_t=1.0, c_n=10.0)
    sum_beta = np.array(
        [ref.partial_linearization(xi, vi)["beta"].sum() for xi, vi in zip(x, xdot)]
    )
    f = CubicSpline(t, sum_beta * (K_P * z[:, 0] + K_D * z[:, 1]))
    start = np.searchsorted(t, 2.0)
    sol = solve_ivp(
        lambda s, y: [y[1], f(s) - K_THETA_D * y[1] - K_THETA_P * y[0]],
        (t[start], t[-1]),
        [e[start], de[start]],
        t_eval=t[start:],
        method="Radau",
        rtol=1e-10,
        atol=1e-12,
    )
    assert sol.success
    # measured 1.4e-8 rad, against head errors up to 0.27 rad after t = 2 s
    np.testing.assert_allclose(sol.y[0], e[start:], rtol=0, atol=1e-6)
    np.testing.assert_allclose(traj.signals["sum_beta"], sum_beta, rtol=1e-12)


def test_reduced_dynamics_summary_and_the_paper_form_34(reference_run):
    """The summary's residual of the exact form is round-off; the paper's form (34),
    -(k_p phi + k_d phi') on the right, misses by exactly (sum beta + 1)(k_p phi + k_d phi'),
    since sum beta != -1 (sum beta from the reference model)."""
    _, _, traj, summary = reference_run
    assert summary["reduced_dynamics_residual_after_settle"] < 1e-8
    assert reduced_dynamics_residual(traj, 500.0, 500.0, t_start=0.0) < 1e-8
    ref = ReferenceSnake.uniform(4, 0.14, 0.3, 0.0016, c_t=1.0, c_n=10.0)
    sum_beta = np.array(
        [ref.partial_linearization(xi, vi)["beta"].sum() for xi, vi in zip(traj.x, traj.xdot)]
    )
    settled = traj.t >= JOINT_SETTLE
    miss = np.abs((sum_beta + 1) * (K_P * traj.z[:, 0] + K_D * traj.z[:, 1]))[settled].max()
    assert miss > 0.1
    assert summary["paper_form_34_residual_after_settle"] == pytest.approx(miss, rel=1e-9)
    assert summary["sum_beta_min"] == pytest.approx(sum_beta.min(), rel=1e-12)
    assert summary["sum_beta_max"] == pytest.approx(sum_beta.max(), rel=1e-12)
    # the initial head-angle error is large: theta_ref(0) - pi/2
    assert traj.signals["theta_error"][0] == pytest.approx(-math.atan(1 / 3) - math.pi / 2)


def test_after_the_head_locks_the_cm_closes_on_the_path_along_the_los_direction(
    reference_run,
):
    """Sampled once per gait period (2 s, which removes the undulation), after the head
    locks (t >= 10 s, |theta~| < 6e-3 rad) the CM moves forward and |p_y| strictly
    decreases every period; once the body has turned to the head's heading its
    displacement per period points along the LOS angle: dp_y / dp_x = tan(theta_ref) =
    -p_y / Delta (p_y at the period's midpoint)."""
    _, _, traj, summary = reference_run
    period = 2 * math.pi / OMEGA
    idx = [int(np.argmin(np.abs(traj.t - tk))) for tk in np.arange(10.0, T_RUN + 1e-9, period)]
    np.testing.assert_allclose(traj.t[idx], np.arange(10.0, T_RUN + 1e-9, period), atol=1e-9)
    px, py = traj.p[idx, 0], traj.p[idx, 1]
    assert np.all(np.diff(px) > 0) and np.all(np.diff(py) < 0) and np.all(py > 0)
    # the last two periods: the LOS direction within 5 % (measured 1.3 %; 70 % at 10-12 s,
    # while the body still lags the head, 3.5 % over 20-30 s)
    mid = int(np.argmin(np.abs(traj.t - (T_RUN - period))))
    ratio = (py[-1] - py[-3]) / (px[-1] - px[-3])
    los = -traj.p[mid, 1] / LOOK_AHEAD
    assert ratio == pytest.approx(los, rel=0.05)
    assert summary["initial_cross_track_error_m"] == pytest.approx(1.0, rel=1e-12)
    assert summary["final_cross_track_error_m"] == pytest.approx(traj.p[-1, 1], rel=1e-12)
    assert summary["forward_distance_m"] == pytest.approx(traj.p[-1, 0], rel=1e-12)


class _ReferenceAdapter:
    """The closed-form model as a plant for simulate() (n_links and forward_dynamics)."""

    def __init__(self, ref: ReferenceSnake):
        self.ref = ref
        self.n_links = ref.n_links

    def forward_dynamics(self, x, xdot, tau):
        return self.ref.forward_dynamics(x, xdot, tau)


def test_closed_loop_agrees_with_the_closed_form_model_over_20s():
    design = snake_pin.PAPER_DESIGN
    snake = snake_pin.Snake.from_design(design)
    ref = _ReferenceAdapter(ReferenceSnake.uniform(4, 0.14, 0.3, 0.0016, c_t=1.0, c_n=10.0))
    ctrl = PathFollowingController(snake)
    x0 = snake.straight_state(math.pi / 2, (0.0, 1.0))
    kw = dict(dt_sample=0.5, rtol=1e-10, atol=1e-11, record_signals=False)
    a = snake_pin.simulate(snake, ctrl, x0, np.zeros(6), 20.0, **kw)
    b = snake_pin.simulate(ref, ctrl, x0, np.zeros(6), 20.0, **kw)
    # two integrations of the same equations at rtol 1e-10, atol 1e-11 over 20 s: the
    # solver's error, ~100 x its tolerance, bounds the difference (measured 6e-11) in
    # every coordinate [rad, m]
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-8)


def test_summary_and_figures_of_the_example(tmp_path):
    code = ps6.main(["--t-final", "3", "--out", str(tmp_path), "--no-progress"])
    assert code == 0
    for name in (
        "fig3_compensator.png",
        "fig4_joints.png",
        "fig5_link_angles.png",
        "fig6_head_angle.png",
        "fig7_path.png",
    ):
        png = (tmp_path / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000, name
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written["t_final_s"] == pytest.approx(3.0, abs=1e-12)
    assert written["initial_cross_track_error_m"] == pytest.approx(1.0, rel=1e-12)
    data = np.load(tmp_path / "trajectory.npz")
    # what the file holds, checked by value: the initial state, the 0.05 s grid, the LOS
    # reference -atan(p_y / Delta) and q_error = S + phi_o - q rebuilt from x and z
    t, x, z = data["t"], data["x"], data["z"]
    np.testing.assert_allclose(t, np.linspace(0.0, 3.0, 61), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(x[0], [0.0, 0.0, 0.0, math.pi / 2, 0.0, 1.0])
    np.testing.assert_array_equal(z[0], [0.0, 0.0])
    assert list(data["state_names"]) == ["phi_o", "phi_o_dot"]
    np.testing.assert_allclose(data["theta_ref"], -np.arctan(x[:, 5] / LOOK_AHEAD), rtol=1e-14)
    np.testing.assert_allclose(data["q_error"], _gait(t)[0] + z[:, [0]] - x[:, :3], atol=1e-15)
    assert "signal__theta_ref" not in data.files  # each signal once (issue 12)
    traj = snake_pin.Trajectory.load(tmp_path / "trajectory.npz")
    np.testing.assert_array_equal(traj.x, x)
    summary = path_following_summary(traj)
    assert summary["initial_cross_track_error_m"] == pytest.approx(1.0, rel=1e-12)
    assert summary["final_cross_track_error_m"] == pytest.approx(x[-1, 5], rel=1e-12)
