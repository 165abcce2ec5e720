"""Reproduce Section VI of Rezapour et al. (2014): LOS path following of a 4-link snake.

Runs the reference scenario (the paper's robot and gains; the initial state
of the project's notes: straight snake heading away from the path, CM at
(0, 1) m) and writes into --out: the paper's Figures 3-7 as PNG,
trajectory.npz and summary.json with the measured figures.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import snake_pin
from control import (
    HeadingController,
    JointTracking,
    LateralUndulation,
    LOSGuidance,
    PathFollowingController,
)
from control.analysis import analyze
from control.figures import plot_paper_figures
from control.metrics import path_following_summary, reduced_dynamics_residual

# The paper's Section VI parameters.
ALPHA = math.radians(30.0)  # [rad] gait amplitude
OMEGA = math.pi  # [rad/s] gait frequency
DELTA = math.radians(120.0)  # [rad] phase shift between joints
K_P, K_D = 5.0, 5.0  # [1/s^2], [1/s] joint tracking gains
K_THETA_P, K_THETA_D = 500.0, 500.0  # [1/s^2], [1/s] head-angle gains
LOOK_AHEAD = 3.0  # [m] LOS look-ahead distance Delta

# The project's reference initial state (the paper gives none).
THETA_N0 = math.pi / 2  # [rad] head angle: heading straight away from the x-axis
P0 = (0.0, 1.0)  # [m] CM position
T_FINAL = 400.0  # [s]
DT_SAMPLE = 0.05  # [s] sampling of the saved trajectory


def build(design: str = "paper"):
    """The snake and the paper's controller."""
    snake = snake_pin.load(design)
    controller = PathFollowingController(
        snake.n_links,
        gait=LateralUndulation(alpha=ALPHA, omega=OMEGA, delta=DELTA),
        tracking=JointTracking(k_p=K_P, k_d=K_D),
        heading=HeadingController(k_theta_p=K_THETA_P, k_theta_d=K_THETA_D),
        guidance=LOSGuidance(look_ahead=LOOK_AHEAD),
    )
    return snake, controller


def run(t_final: float = T_FINAL, design: str = "paper", progress: bool = True, **solver):
    """Simulate the reference scenario; return (snake, controller, trajectory)."""
    snake, controller = build(design)
    x0 = snake.straight_state(theta_n=THETA_N0, p=P0)
    xdot0 = np.zeros(snake.layout.size)
    traj = snake_pin.simulate(
        snake, controller, x0, xdot0, t_final, dt_sample=DT_SAMPLE, progress=progress, **solver
    )
    return snake, controller, traj


def summarize(snake, controller, traj) -> dict:
    """The measured figures of the run (written to summary.json)."""
    summary = path_following_summary(traj, joint_settle=10.0, head_settle=20.0)
    roots = controller.tracking.error_eigenvalues()
    summary["predicted_joint_error_decay_rate_per_s"] = float(-np.max(roots.real))
    settled = traj.t >= 10.0
    summary["reduced_dynamics_residual_after_10s"] = reduced_dynamics_residual(
        traj, K_THETA_P, K_THETA_D, t_start=10.0
    )
    summary["reduced_dynamics_form"] = (
        "theta_tilde'' + k_theta_d theta_tilde' + k_theta_p theta_tilde = "
        "(sum beta)(k_p phi_o + k_d phi_o')"
    )
    paper_form = -(K_P * traj.z[:, 0] + K_D * traj.z[:, 1])
    s = traj.signals
    lhs = s["theta_error_ddot"] + K_THETA_D * s["theta_error_dot"] + K_THETA_P * s["theta_error"]
    summary["paper_form_34_residual_after_10s"] = (
        float(np.max(np.abs(lhs - paper_form)[settled])) if settled.any() else None
    )
    report = analyze(K_P, K_D, K_THETA_P, K_THETA_D, summary["sum_beta_mean"])
    summary["paper_a_hat_eigenvalues"] = [[float(v.real), float(v.imag)] for v in report.eig_paper]
    summary["exact_reduced_eigenvalues"] = [
        [float(v.real), float(v.imag)] for v in report.eig_exact
    ]
    summary["paper_a_hat_is_hurwitz"] = bool(report.paper_is_hurwitz)
    summary["exact_reduced_is_hurwitz"] = bool(report.exact_is_hurwitz)
    summary["rhs_evaluations"] = traj.meta["n_rhs"]
    summary["wall_time_s"] = traj.meta["wall_time"]
    summary["solver"] = traj.meta["solver"]
    return summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/paper_section6"),
        help="output directory (default: results/paper_section6)",
    )
    parser.add_argument(
        "--t-final",
        type=float,
        default=T_FINAL,
        metavar="SECONDS",
        help=f"simulated duration [s] (default {T_FINAL:g})",
    )
    parser.add_argument("--design", default="paper", help="shipped design to run (default: paper)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if not math.isfinite(args.t_final) or args.t_final <= 0:
        parser.error(f"--t-final must be > 0, got {args.t_final}")

    start = time.perf_counter()
    try:
        snake, controller, traj = run(args.t_final, args.design, progress=not args.no_progress)
    except snake_pin.SnakePinError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    traj.save(out / "trajectory.npz")
    figures = plot_paper_figures(traj, out)
    summary = summarize(snake, controller, traj)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(
        f"simulated {args.t_final:g} s in {time.perf_counter() - start:.1f} s "
        f"({traj.meta['n_rhs']} RHS evaluations)"
    )
    for key in (
        "max_joint_error_after_settle_rad",
        "joint_error_decay_rate_per_s",
        "predicted_joint_error_decay_rate_per_s",
        "max_head_error_after_settle_rad",
        "max_abs_phi_o_rad",
        "initial_cross_track_error_m",
        "final_cross_track_error_m",
        "mean_forward_speed_m_per_s",
        "sum_beta_min",
        "sum_beta_max",
    ):
        value = summary[key]
        print(f"  {key:42s} {'n/a (run too short)' if value is None else format(value, '.6g')}")
    print(
        f"wrote {out / 'trajectory.npz'}, {out / 'summary.json'} and "
        f"{', '.join(p.name for p in figures)}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
