"""Bounded work (issue 13): a run that cannot finish stops with a named error, early.

``simulate`` stops a stalled solver (SimulationError), a run over its evaluation budget or
on pace for ten times it, and a run over its wall-time budget (RunBudgetError); the CLI
turns a Ctrl-C into exit 130 even when the interrupted code fails afterwards. No case
here waits for a budget of millions of evaluations: each stops within a bound the test
counts (evaluations, not seconds).
"""

from __future__ import annotations

import math
import os
import signal
import sys
import types

import numpy as np
import pytest

import snake_pin
from snake_control import JointTracking, LateralUndulation, PathFollowingController
from snake_control.cli.common import run_command
from snake_pin import (
    ControllerError,
    ControlOutput,
    ModelSizeError,
    RunBudgetError,
    SimulationError,
)
from snake_pin.integration import _PACE_CHECK_FRACTION, _PACE_MIN_CALLS, DEFAULT_MIN_RHS

TORQUE = 1e5  # [N m] on every joint
X0 = np.array([0.1, -0.1, 0.05, 0.0, 0.0, 0.0])  # [q1..q3 [rad], theta_N [rad], p [m]]


class ConstantTorque(snake_pin.Controller):
    """The same torque on every joint, counting its calls (one per evaluation)."""

    state_names: tuple[str, ...] = ()

    def __init__(self, n_links: int, torque: float):
        self.n_links = n_links
        self.torque = torque
        self.calls = 0

    def initial_state(self):
        return np.zeros(0)

    def control(self, t, x, xdot, z):
        self.calls += 1
        return ControlOutput(np.full(self.n_links - 1, self.torque), np.zeros(0))


@pytest.fixture(scope="module")
def paper():
    return snake_pin.load("paper")


def test_a_constant_huge_torque_stops_on_its_pace_with_an_explicit_budget(paper):
    """1e5 N m spins the joints at ~1e6 rad/s: millions of evaluations per simulated second.
    With max_rhs = 2e5 for 400 s, the run stops once it has spent a tenth of the budget,
    not after all of it."""
    controller = ConstantTorque(4, TORQUE)
    max_rhs = 200_000
    with pytest.raises(RunBudgetError) as info:
        snake_pin.simulate(paper, controller, X0, np.zeros(6), 400.0, max_rhs=max_rhs)
    err = info.value
    assert "on pace" in str(err) and "200000" in str(err)
    check_at = max(_PACE_MIN_CALLS, _PACE_CHECK_FRACTION * max_rhs)
    assert check_at <= controller.calls <= check_at + 100  # stopped at the first check
    assert 0.0 < err.t < 1.0  # [s] of the 400 s asked for


@pytest.mark.slow
def test_a_constant_huge_torque_stops_early_with_the_default_budget(paper):
    """The default budget of a 50 s run is DEFAULT_MIN_RHS = 1e6 evaluations: the run
    stops after a tenth of it."""
    controller = ConstantTorque(4, TORQUE)
    with pytest.raises(RunBudgetError, match="on pace"):
        snake_pin.simulate(paper, controller, X0, np.zeros(6), 50.0)
    assert controller.calls <= _PACE_CHECK_FRACTION * DEFAULT_MIN_RHS + 100


def test_a_run_over_a_small_budget_stops_at_it(paper):
    """Below _PACE_MIN_CALLS no pace is judged (a solver's first steps are tiny on
    purpose): a small budget is simply spent."""
    controller = ConstantTorque(4, TORQUE)
    with pytest.raises(RunBudgetError, match="more than 500 right-hand-side"):
        snake_pin.simulate(paper, controller, X0, np.zeros(6), 400.0, max_rhs=500)
    assert 500 < controller.calls <= 600


def test_the_paper_run_is_far_from_its_pace_limit(paper):
    """The check cannot stop a sound run: 20 s of the paper's run use a small fraction of
    the evaluations at which the pace is first judged."""
    from snake_control import scenario

    controller = scenario.paper_controller(paper)
    x0 = paper.straight_state(theta_n=scenario.THETA_N0, p=scenario.P0)
    traj = snake_pin.simulate(paper, controller, x0, np.zeros(6), 20.0, max_rhs=20_000)
    assert traj.meta.n_rhs < _PACE_MIN_CALLS / 2
    np.testing.assert_allclose(traj.t[-1], 20.0, rtol=0, atol=1e-12)


def test_a_gait_of_1e300_rad_is_refused_and_a_gain_of_1e300_stalls_and_is_stopped(paper):
    """``snake-pin simulate --alpha 1e300`` used to hang at t = 0: the gait now refuses the
    amplitude by name; a joint gain of 1e300 1/s^2 still reaches the solver, which stalls."""
    with pytest.raises(ControllerError, match="alpha"):
        LateralUndulation(alpha=1e300)
    controller = PathFollowingController(paper, tracking=JointTracking(k_p=1e300))
    with pytest.raises(SimulationError, match="stalled at t = 0 s") as info:
        snake_pin.simulate(paper, controller, X0, np.zeros(6), 400.0)
    assert info.value.t == 0.0
    assert not isinstance(info.value, RunBudgetError)


def test_an_absolute_tolerance_of_1e_300_stalls_and_is_stopped(paper):
    from snake_control import scenario

    controller = scenario.paper_controller(paper)
    x0 = paper.straight_state(theta_n=scenario.THETA_N0, p=scenario.P0)
    with pytest.raises(SimulationError, match="stalled"):
        snake_pin.simulate(paper, controller, x0, np.zeros(6), 400.0, atol=1e-300, rtol=1e-13)


@pytest.mark.parametrize(
    ("option", "value", "fragment"),
    [
        ("atol", math.nan, "atol"),
        ("rtol", math.nan, "rtol"),
        ("atol", math.inf, "atol"),
        ("rtol", 1e-300, "rtol must be >= 1e-13"),
        ("max_rhs", 0, "max_rhs"),
        ("max_rhs", True, "max_rhs"),
        ("max_rhs", 1.5, "max_rhs"),
        ("max_wall_time", math.nan, "max_wall_time"),
        ("max_wall_time", -1.0, "max_wall_time"),
    ],
)
def test_bad_budgets_and_tolerances_are_named_before_any_evaluation(paper, option, value, fragment):
    controller = ConstantTorque(4, 0.0)
    with pytest.raises(SimulationError, match=fragment):
        snake_pin.simulate(paper, controller, X0, np.zeros(6), 1.0, **{option: value})
    assert controller.calls == 0


def test_a_wall_time_budget_stops_the_run(paper):
    controller = ConstantTorque(4, TORQUE)
    with pytest.raises(RunBudgetError, match="wall-time budget of 0.01 s"):
        snake_pin.simulate(paper, controller, X0, np.zeros(6), 400.0, max_wall_time=0.01)
    assert controller.calls < _PACE_MIN_CALLS  # stopped long before any evaluation budget


# -- the CLI's exit status -----------------------------------------------------------------


def test_a_failure_after_a_swallowed_ctrl_c_exits_130(capsys):
    """numba compiles through ctypes callbacks, which swallow a KeyboardInterrupt ("Exception
    ignored on calling ctypes callback") and leave the compilation to fail later with an
    unrelated RuntimeError. After a Ctrl-C, that failure is the interruption: exit 130."""

    def compile_interrupted(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10_000):  # the handler runs between bytecodes
                pass
        except KeyboardInterrupt:
            pass  # what the ctypes callback does with it
        raise RuntimeError("no compiled object yet for <Library 'dynamics_terms'>")

    assert run_command(compile_interrupted, None) == 130
    err = capsys.readouterr().err
    assert err.strip() == "snake-pin: interrupted"


def test_a_command_that_finishes_after_a_swallowed_ctrl_c_exits_130(capsys):
    """The swallowed interrupt as a ctypes callback reports it (sys.unraisablehook): the
    report stays off the terminal, and the command's Ctrl-C still exits 130."""

    def callback():
        raise KeyboardInterrupt

    def finishes(args):
        sys.unraisablehook(_unraisable(KeyboardInterrupt(), callback))
        return 0

    assert run_command(finishes, None) == 130
    assert capsys.readouterr().err.strip() == "snake-pin: interrupted"
    assert run_command(lambda args: 0, None) == 0  # the next command starts afresh


def test_other_unraisable_reports_go_to_the_previous_hook(monkeypatch):
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", seen.append)

    def finishes(args):
        sys.unraisablehook(_unraisable(ValueError("a real problem"), finishes))
        return 0

    assert run_command(finishes, None) == 0
    assert [str(u.exc_value) for u in seen] == ["a real problem"]
    assert sys.unraisablehook == seen.append  # restored


def _unraisable(exc, obj):
    return types.SimpleNamespace(
        exc_type=type(exc), exc_value=exc, exc_traceback=None, err_msg=None, object=obj
    )


def test_the_same_failure_without_ctrl_c_is_a_bug_with_its_traceback():
    def broken(args):
        raise RuntimeError("no compiled object yet")

    with pytest.raises(RuntimeError, match="no compiled object"):
        run_command(broken, None)


def test_a_model_too_big_for_memory_is_reported_by_its_message(capsys):
    """ModelSizeError is a MemoryError, but the CLI prints its message, not "out of memory"."""

    def too_long(args):
        raise ModelSizeError("a snake of 900 links needs about 21.8 GiB", 900, 2**35, 2**30)

    assert run_command(too_long, None) == 1
    assert capsys.readouterr().err.strip() == (
        "snake-pin: error: a snake of 900 links needs about 21.8 GiB"
    )
