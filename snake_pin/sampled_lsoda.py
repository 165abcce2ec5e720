"""LSODA stepped by scipy's compiled code from one check time to the next: the fast path of
:func:`snake_pin.integration.integrate` for runs without discrete jumps.

scipy's LSODA solver class takes one step per Python call (``itask = 5``); here the same
compiled LSODA runs to each output time in one call (``itask = 4``: steps, then interpolates
at the output time, never past t_final), so Python runs only at the right-hand side and
every :data:`CHECK_INTERVAL` of simulated time (or sooner, at each sample). The steps, and
so the solution, are those of the step-by-step path (the same solver, tolerances and
Jacobian); only the samples are interpolated by LSODA itself instead of scipy's dense
output (the same polynomial: on the paper's 400 s run the two agree to 8e-11 of the state,
with the same 57,722 evaluations).
The paper's 400 s run integrates in 0.50-0.65 s (two bench runs) instead of 1.10 s.

The checks of the step-by-step path run here at the check times only. Whatever the
step-by-step path would report with a location (a failed step, an error from the loop,
max |y| at the divergence limit, a stall) ends this path instead: it returns the last
check time it reached with a finite, bounded state, and the caller replays from there
step by step, which reports the error where it happens. The compiled loop takes at most
:data:`MAX_STEPS` steps per call (LSODA's own limit), so the time between two checks is
bounded for any input.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from scipy.integrate import OdeSolver

__all__ = ["CHECK_INTERVAL", "MAX_STEPS", "Reached", "run_between_samples", "supports"]

#: Longest stretch of simulated time between two checks [s] (the default sample period).
CHECK_INTERVAL = 0.05
#: Most LSODA steps in one compiled call (beyond it, the caller replays step by step).
MAX_STEPS = 500
_NORMAL_UP_TO_TCRIT = 4  # LSODA's itask: to tout (interpolated), never past rwork[0]
_ONE_STEP = 5  # LSODA's itask: one step, never past rwork[0] (what scipy's solver does)
_T_FIRST = 1  # the right-hand side and the Jacobian take (t, y)


class Reached(NamedTuple):
    """How far :func:`run_between_samples` went.

    Attributes:
        Y: Samples (len(t_eval), n): rows 0 .. n_samples - 1 are filled.
        n_samples: The samples reached (len(t_eval) when the run is done).
        t: The last check time reached [s]; y: the state there (n,).
    """

    Y: np.ndarray
    n_samples: int
    t: float
    y: np.ndarray


def supports(solver: OdeSolver) -> bool:
    """Whether ``solver`` is a scipy LSODA whose compiled stepper this module can call (the
    C port of recent scipy, 1.17 here, with its state arrays); otherwise the caller steps in
    Python."""
    integrator: Any = getattr(getattr(solver, "_lsoda_solver", None), "_integrator", None)
    args = getattr(integrator, "call_args", None)
    return (callable(getattr(integrator, "runner", None))
            and isinstance(getattr(integrator, "state_doubles", None), np.ndarray)
            and isinstance(getattr(integrator, "state_ints", None), np.ndarray)
            and isinstance(args, list) and len(args) == 7
            and integrator.rwork[0] == solver.t_bound)  # fmt: skip


def run_between_samples(solver: OdeSolver, rhs: Callable, jac: Callable | None,
                        t_eval: np.ndarray, limit: float, check: Callable[[float], None],
                        max_rhs: int | None = None) -> Reached:  # fmt: skip
    """Samples of the solver's run at ``t_eval`` (t_eval[0] = solver.t), as far as it goes.

    Args:
        solver: A fresh scipy LSODA (``supports(solver)``) from (t_eval[0], y0) to t_final.
        rhs: The right-hand side it was built with, f(t, y) [per s].
        jac: Its Jacobian J(t, y) or None.
        t_eval: Increasing sample times [s], t_eval[0] = solver.t.
        limit: The divergence limit on |y| (checked at each check time).
        check: Called with each check time [s]; raises to stop the run (budgets).
        max_rhs: The evaluation budget (``rhs.n_calls`` counts them): the run stops as
            its evaluation max_rhs + 1 is asked for, so that the replay reports the budget
            within one step of it, as the step-by-step path does.

    Returns:
        The :class:`Reached` record: the run is done when ``n_samples == len(t_eval)``;
        otherwise it stopped at ``t`` (a failed step, a ValueError from the loop, |y| at the
        limit, more than :data:`MAX_STEPS` steps in one call, or the budget spent), for a
        replay from there.
    """
    integrator: Any = solver._lsoda_solver._integrator
    rtol, atol, _, istate, rwork, iwork, jt = integrator.call_args
    iwork[5] = MAX_STEPS
    run = integrator.runner
    doubles, ints = integrator.state_doubles, integrator.state_ints
    jac_arg = jac if jac is not None else _no_jacobian
    fun = rhs if max_rhs is None else _within_budget(rhs, max_rhs)
    y = np.array(solver.y, dtype=float)  # the compiled stepper writes into it
    t = float(t_eval[0])
    Y = np.empty((len(t_eval), y.size))
    Y[0] = y
    k = 1
    good = Reached(Y, 1, t, y.copy())
    itask = _ONE_STEP  # the first step as scipy's solver takes it (LSODA's first step size
    # depends on the output time asked for: t_final there)
    while k < len(t_eval):
        t_out = solver.t_bound if itask == _ONE_STEP else min(float(t_eval[k]), t + CHECK_INTERVAL)
        try:
            y, t, istate = run(fun, y, t, t_out, rtol, atol, itask, istate, rwork, iwork,
                               jac_arg, jt, (), _T_FIRST, (), doubles, ints)  # fmt: skip
        except (ValueError, _BudgetSpent):  # e.g. a StateError of the loop: the replay
            return good  # reports it where it happens
        values = y.tolist()
        if istate < 0 or max(values) >= limit or -min(values) >= limit:
            return good
        if itask == _ONE_STEP:
            itask = _NORMAL_UP_TO_TCRIT
        elif t_out == t_eval[k]:
            Y[k] = y
            k += 1
        good = Reached(Y, k, t, y.copy())
        check(t)
    return good


class _BudgetSpent(Exception):
    """Raised through the compiled stepper when the evaluation budget is spent."""


def _within_budget(rhs: Any, max_rhs: int) -> Callable:
    """``rhs`` that raises _BudgetSpent instead of its evaluation max_rhs + 1."""

    def fun(t, y):
        if rhs.n_calls >= max_rhs:
            raise _BudgetSpent
        return rhs(t, y)

    return fun


def _no_jacobian() -> None:
    """The Jacobian argument when LSODA makes its own (never called)."""
    return None
