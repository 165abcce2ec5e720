"""The paper's Section VI scenario (shortened): tracking, head angle, compensator,
reduced error dynamics, and agreement with the independent closed-form model."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from reference.closed_form import ReferenceSnake

import snake_pin
from snake_control import PathFollowingController
from snake_control.metrics import path_following_summary, reduced_dynamics_residual

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
import paper_section6 as ps6  # noqa: E402

T_RUN = 30.0  # [s] shortened reference run


@pytest.fixture(scope="module")
def reference_run():
    snake, controller, traj = ps6.run(T_RUN, progress=False)
    return snake, controller, traj, ps6.summarize(snake, controller, traj)


def test_joint_errors_vanish_at_the_rate_of_the_gains(reference_run):
    _, controller, traj, summary = reference_run
    assert summary["max_joint_error_after_settle_rad"] < 1e-4
    # slowest root of s^2 + k_d s + k_p = s^2 + 5 s + 5: (5 - sqrt 5)/2 = 1.382 1/s
    predicted = (5 - math.sqrt(5)) / 2
    assert summary["predicted_joint_error_decay_rate_per_s"] == pytest.approx(predicted, rel=1e-12)
    assert summary["joint_error_decay_rate_per_s"] == pytest.approx(predicted, rel=0.03)


def test_head_angle_locks_and_compensator_stays_bounded(reference_run):
    _, _, traj, summary = reference_run
    assert summary["max_head_error_after_settle_rad"] < 0.01
    assert summary["max_abs_phi_o_rad"] < 2.0
    assert summary["max_abs_phi_o_dot_rad_per_s"] < 5.0
    # the initial head-angle error is large: theta_ref(0) - pi/2
    assert traj.signals["theta_error"][0] == pytest.approx(-math.atan(1 / 3) - math.pi / 2)


def test_robot_moves_forward_and_towards_the_path(reference_run):
    _, _, traj, summary = reference_run
    assert summary["forward_distance_m"] > 0.3
    assert abs(summary["final_cross_track_error_m"]) < abs(summary["initial_cross_track_error_m"])
    # over the last 10 s the CM approaches the x-axis: p_y decreasing on average
    late = traj.t >= T_RUN - 10
    slope = np.polyfit(traj.t[late], traj.x[late, 5], 1)[0]
    assert slope < 0


def test_reduced_head_error_dynamics_hold_with_the_exact_perturbation(reference_run):
    """theta~'' + k_theta_d theta~' + k_theta_p theta~ = (sum beta)(k_p phi + k_d phi'),
    not the paper's -(k_p phi + k_d phi') of (34), since sum beta != -1."""
    _, _, traj, summary = reference_run
    assert summary["reduced_dynamics_residual_after_settle"] < 1e-8
    assert reduced_dynamics_residual(traj, 500.0, 500.0, t_start=0.0) < 1e-8
    assert summary["paper_form_34_residual_after_settle"] > 0.1
    assert -1.7 < summary["sum_beta_min"] < summary["sum_beta_max"] < -1.3


def test_reduced_dynamics_hold_independently_of_the_recorded_signal(reference_run):
    """Differentiate the recorded head-angle error numerically (not from the model)."""
    snake, _, traj, _ = reference_run
    lay = snake.layout
    t = traj.t
    e = traj.signals["theta_ref"] - traj.x[:, lay.theta_n]
    de = traj.signals["theta_ref_dot"] - traj.xdot[:, lay.theta_n]
    dde = np.gradient(de, t)
    lhs = dde + 500 * de + 500 * e
    rhs = traj.signals["f_theta"]
    mid = (t > 12) & (t < T_RUN - 1)
    # finite differences of a 0.05 s grid: error O(dt^2 * third derivative)
    np.testing.assert_allclose(lhs[mid], rhs[mid], atol=5e-3)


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
    np.testing.assert_allclose(a.x[:, 4:6], b.x[:, 4:6], atol=1e-4, rtol=0)
    # in fact they agree far better than the 1e-4 m asked for
    assert np.max(np.abs(a.x - b.x)) < 1e-6


def test_summary_and_figures_of_the_example(tmp_path):
    code = ps6.main(["--t-final", "3", "--out", str(tmp_path), "--no-progress"])
    assert code == 0
    for name in (
        "fig3_compensator.png",
        "fig4_joints.png",
        "fig5_link_angles.png",
        "fig6_head_angle.png",
        "fig7_path.png",
        "trajectory.npz",
        "summary.json",
    ):
        assert (tmp_path / name).stat().st_size > 1000, name
    data = np.load(tmp_path / "trajectory.npz")
    for key in ("t", "x", "xdot", "z", "state_names", "meta", "theta_ref", "q_error"):
        assert key in data.files
    assert list(data["state_names"]) == ["phi_o", "phi_o_dot"]
    assert "signal__theta_ref" not in data.files  # each signal once (issue 12)
    assert data["x"].shape == (61, 6)
    assert np.max(np.diff(data["t"])) <= 0.1 + 1e-12
    traj = snake_pin.Trajectory.load(tmp_path / "trajectory.npz")
    summary = path_following_summary(traj)
    assert summary["initial_cross_track_error_m"] == pytest.approx(1.0)
