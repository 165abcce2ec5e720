"""Tests of snake_control.figures: Fig. 4 draws coinciding joints once."""

from __future__ import annotations

import math

import numpy as np
import pytest

import snake_pin
from snake_control.figures import coinciding_joint_groups, plot_paper_figures
from snake_control.scenario import paper_controller

ALPHA, OMEGA = math.radians(30.0), math.pi


def closed_form_groups(delta_deg: int, n_joints: int) -> list[tuple[int, ...]]:
    """Joints i < j coincide iff (j - i) delta is a multiple of 360 deg (exact integers)."""
    groups: list[list[int]] = []
    for j in range(n_joints):
        for g in groups:
            if ((j - g[0]) * delta_deg) % 360 == 0:
                g.append(j)
                break
        else:
            groups.append([j])
    return [tuple(g) for g in groups]


def gait_run(delta_deg: float, n_joints: int, q0=None):
    """References of (23) with a common phi_o, and joints converging to them from q0."""
    t = np.linspace(0.0, 20.0, 2001)[:, None]
    phase = OMEGA * t + np.arange(n_joints) * math.radians(delta_deg)
    phi_o = 0.2 * np.sin(0.7 * t) * (1.0 - np.exp(-t))
    q_ref = ALPHA * np.sin(phase) + phi_o
    q0 = np.zeros(n_joints) if q0 is None else np.asarray(q0, dtype=float)
    q = q_ref + np.exp(-t) * (1.0 + t) * (q0 - q_ref[0])
    return q, q_ref


@pytest.mark.parametrize("n_joints", [3, 5, 8, 9])
@pytest.mark.parametrize("delta_deg", [120, 90, 72, 180, 100, 240, 45, 360, 119, 30])
def test_groups_match_the_closed_form(delta_deg, n_joints):
    q, q_ref = gait_run(delta_deg, n_joints)
    assert coinciding_joint_groups(q, q_ref) == closed_form_groups(delta_deg, n_joints)


def test_the_tapered6_case_of_issue_12():
    assert closed_form_groups(120, 5) == [(0, 3), (1, 4), (2,)]
    q, q_ref = gait_run(120, 5)
    assert coinciding_joint_groups(q, q_ref) == [(0, 3), (1, 4), (2,)]


def test_joints_that_start_apart_are_not_merged():
    q, q_ref = gait_run(120, 5, q0=[0.0, 0.0, 0.0, 0.1, 0.0])
    assert coinciding_joint_groups(q, q_ref) == [(0,), (1, 4), (2,), (3,)]
    # nor joints with equal angles but different references
    assert coinciding_joint_groups(q_ref[:, [0, 0]], q_ref[:, [0, 1]]) == [(0,), (1,)]


def test_a_tapered6_run_groups_q1_q4_and_q2_q5_and_plots(tmp_path):
    snake = snake_pin.load("tapered6")
    ctrl = paper_controller(snake)
    x0 = snake.straight_state(theta_n=math.pi / 2, p=(0.0, 1.0))
    traj = snake_pin.simulate(snake, ctrl, x0, np.zeros_like(x0), 3.0, dt_sample=0.05)
    q = traj.x[:, snake.layout.q]
    assert coinciding_joint_groups(q, traj.signals["q_ref"]) == [(0, 3), (1, 4), (2,)]
    paths = plot_paper_figures(traj, tmp_path, dpi=60)
    assert [p.name for p in paths] == [
        "fig3_compensator.png",
        "fig4_joints.png",
        "fig5_link_angles.png",
        "fig6_head_angle.png",
        "fig7_path.png",
    ]
    assert all(p.stat().st_size > 1000 for p in paths)
