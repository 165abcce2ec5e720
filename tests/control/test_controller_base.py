"""The Controller base class: simulate takes only Controllers, and what a controller's
optional parts do (way-point jumps, signals, its description) reaches every front end that
runs it, the sweep runner included (issue 18: sweeps never switched way-points)."""

from __future__ import annotations

import numpy as np
import pytest

import snake_pin
from snake_control import LOSGuidance, PathFollowingController
from snake_control.experiments import RunSpec, run_one
from snake_control.metrics import path_following_summary
from snake_control.paths import Waypoints
from snake_pin import Controller, ControllerError, ControlOutput

COURSE = "waypoints:0,0;1,0;1,2"  # [m]: east 1 m, then north 2 m
ACCEPT_RADIUS = 0.3  # [m]
T_FINAL = 60.0  # [s]


class _DuckTyped:  # has everything the old protocol asked for, but is no Controller
    n_links = None
    state_names = ()

    def initial_state(self):
        return np.zeros(0)

    def control(self, t, x, xdot, z):
        return ControlOutput(np.zeros(len(x) - 3), np.zeros(0))


def test_simulate_refuses_what_is_not_a_controller_by_name():
    snake = snake_pin.load("paper")
    with pytest.raises(ControllerError, match=r"snake_pin\.Controller.*_DuckTyped"):
        snake_pin.simulate(snake, _DuckTyped(), snake.straight_state(0.0), np.zeros(6), 1.0)


def test_the_base_class_defaults():
    class Zero(Controller):
        def control(self, t, x, xdot, z):
            return ControlOutput(np.zeros(len(x) - 3), np.zeros(0))

    ctrl = Zero()
    assert ctrl.jump(0.0, None, None, None) is None and not ctrl.has_jump
    assert ctrl.signals_batch(None, None, None, None) == {}
    assert ctrl.describe() == {"type": "Zero"}
    with pytest.raises(TypeError):  # control() is abstract
        Controller()  # type: ignore[abstract]


@pytest.fixture(scope="module")
def course_runs():
    """The same way-point course through simulate() and through a sweep row."""
    spec = RunSpec(path=COURSE, accept_radius=ACCEPT_RADIUS, t_final=T_FINAL,
                   theta_n0=0.0, p0=(0.0, 0.0))  # fmt: skip
    row = run_one(spec)
    snake = snake_pin.load("paper")
    path = Waypoints(points=((0.0, 0.0), (1.0, 0.0), (1.0, 2.0)), accept_radius=ACCEPT_RADIUS)
    ctrl = PathFollowingController(snake, guidance=LOSGuidance(look_ahead=spec.look_ahead,
                                                               path=path))  # fmt: skip
    x0 = snake.straight_state(theta_n=0.0, p=(0.0, 0.0))
    traj = snake_pin.simulate(snake, ctrl, x0, np.zeros(6), T_FINAL)
    return row, traj, ctrl


def test_a_sweep_row_switches_way_points_as_simulate_does(course_runs):
    row, traj, ctrl = course_runs
    segment = traj.z[:, ctrl.state_names.index("segment")]
    assert segment[0] == 0 and segment[-1] == 1  # it reached the corner and turned north
    summary = path_following_summary(traj)
    assert abs(summary["final_cross_track_error_m"]) < 0.05  # on the second leg
    assert row["status"] == "ok"
    np.testing.assert_allclose(row["final_cross_track_error_m"],
                               summary["final_cross_track_error_m"], rtol=0, atol=1e-9)  # fmt: skip
    assert row["n_rhs"] == traj.meta.n_rhs  # counted from the run's own record


def test_a_failed_row_still_counts_its_evaluations():
    row = run_one(RunSpec(t_final=5.0, max_rhs=300))
    assert row["status"] == "error" and "RunBudgetError" in row["error"]
    assert 300 < row["n_rhs"] <= 320  # the check runs at accepted steps
