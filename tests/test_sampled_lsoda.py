"""LSODA stepped in compiled code between samples (snake_pin.sampled_lsoda) against the
step-by-step path it replaces for runs without jumps: the same steps, and every check of
the step-by-step path (divergence, loop errors, budgets, the step limit) still reported."""

import numpy as np
import pytest
from scipy.integrate import LSODA, RK45
from test_simulation import Runaway  # s' = s^2: s = 1e6 at t = 1 - 1e-6 s

import snake_pin
from snake_control.config import PAPER, build_run
from snake_pin import ControllerError, ControlOutput, RunBudgetError, SimulationError, sampled_lsoda


class FailsAfter(snake_pin.Controller):
    """Zero torques until ``t_fail`` [s], then a ControllerError (a ValueError)."""

    n_links = None
    state_names = ()

    def __init__(self, t_fail):
        self.t_fail = t_fail

    def initial_state(self):
        return np.zeros(0)

    def control(self, t, x, xdot, z):
        if t > self.t_fail:
            raise ControllerError(f"refused at t = {t}")
        return ControlOutput(tau=np.zeros(len(x) - 3), z_dot=np.zeros(0))


@pytest.fixture
def calls(monkeypatch):
    """Counts the calls of the compiled path (to know which path a run took)."""
    seen = []
    original = sampled_lsoda.run_between_samples

    def spy(*args, **kwargs):
        seen.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(sampled_lsoda, "run_between_samples", spy)
    return seen


def _step_by_step(monkeypatch):
    monkeypatch.setattr(sampled_lsoda, "supports", lambda solver: False)


def test_the_paper_run_takes_the_same_steps_on_both_paths(monkeypatch, calls):
    run = build_run(PAPER)
    fast = run.simulate(t_final=20.0)
    assert calls == [1]
    _step_by_step(monkeypatch)
    slow = run.simulate(t_final=20.0)
    assert calls == [1]
    # the same evaluations, so the same steps; the samples differ only by interpolation
    assert fast.meta.n_rhs == slow.meta.n_rhs
    np.testing.assert_array_equal(fast.t, slow.t)
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.xdot, slow.xdot, rtol=0, atol=1e-8)
    np.testing.assert_allclose(fast.z, slow.z, rtol=0, atol=1e-9)


def test_a_divergence_is_located_as_on_the_step_by_step_path(monkeypatch, calls):
    snake = snake_pin.load("paper")
    x0, xdot0 = snake.straight_state(0.0), np.zeros(6)
    with pytest.raises(SimulationError, match=r"diverged at t = ") as fast:
        snake_pin.simulate(snake, Runaway(), x0, xdot0, 5.0)
    assert calls == [1]
    _step_by_step(monkeypatch)
    with pytest.raises(SimulationError, match=r"diverged at t = ") as slow:
        snake_pin.simulate(snake, Runaway(), x0, xdot0, 5.0)
    for info in (fast, slow):  # s = 1e6 at t = 1 - 1e-6 (closed form)
        assert info.value.t == pytest.approx(1.0 - 1e-6, abs=1e-7)
        assert "[12]" in str(info.value)


def test_an_error_of_the_loop_is_reported_where_it_happens(monkeypatch, calls):
    snake = snake_pin.load("paper")
    x0, xdot0 = snake.straight_state(0.0), np.zeros(6)
    errors = []
    for path in ("fast", "step by step"):
        if path != "fast":
            _step_by_step(monkeypatch)
        with pytest.raises(SimulationError, match=r"solver LSODA failed at t = .*refused") as info:
            snake_pin.simulate(snake, FailsAfter(0.73), x0, xdot0, 2.0)
        errors.append(info.value)
    assert calls == [1]
    # reported at the start of the step that failed (before 0.73 s), whose trial
    # evaluation after 0.73 s raised (LSODA's steps on a snake at rest are long)
    for exc in errors:
        assert exc.t < 0.73 < float(str(exc).rsplit("refused at t = ", 1)[1])


@pytest.mark.parametrize("max_rhs", [300, 2_000])
def test_the_evaluation_budget_stops_within_one_step_of_it(calls, max_rhs):
    run = build_run(PAPER)
    with pytest.raises(RunBudgetError, match=f"more than {max_rhs} right-hand-side") as info:
        run.simulate(t_final=60.0, max_rhs=max_rhs)
    assert calls == [1]
    assert max_rhs < info.value.n_rhs <= max_rhs + 20  # a step: a few, or a Jacobian (13)


def test_the_wall_time_budget_is_checked(calls):
    run = build_run(PAPER)
    with pytest.raises(RunBudgetError, match="wall-time budget of 0.001 s exceeded"):
        run.simulate(t_final=60.0, max_wall_time=1e-3)


def test_past_the_step_limit_the_run_goes_on_step_by_step(monkeypatch, calls):
    run = build_run(PAPER)
    reference = run.simulate(t_final=5.0)
    monkeypatch.setattr(sampled_lsoda, "MAX_STEPS", 2)  # every call hands over at once
    traj = run.simulate(t_final=5.0)
    assert calls == [1, 1]
    np.testing.assert_allclose(traj.x, reference.x, rtol=0, atol=1e-6)


def test_only_scipys_compiled_lsoda_is_supported():
    def f(t, y):
        return -y

    assert sampled_lsoda.supports(LSODA(f, 0.0, np.ones(2), 1.0))
    assert not sampled_lsoda.supports(RK45(f, 0.0, np.ones(2), 1.0))


def test_only_a_way_point_path_needs_jumps(calls):
    straight = build_run(PAPER)
    assert not straight.controller.has_jump  # so simulate may step in compiled code
    waypoints = build_run(PAPER.replace({"controller.guidance.path": "waypoints:0,0;4,0;4,4"}))
    assert waypoints.controller.has_jump
    waypoints.simulate(t_final=1.0)
    assert calls == []  # the step-by-step path, which switches way-points after each step
