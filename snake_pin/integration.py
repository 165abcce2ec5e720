"""Stepping scipy's ODE solvers for :func:`snake_pin.simulate`: defaults, a reused
finite-difference Jacobian, divergence, stall and budget checks, discrete jumps.
"""

from __future__ import annotations

import math
import threading
import time
import weakref
from typing import Any

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, OdeSolver, Radau
from scipy.optimize import brentq

from . import sampled_lsoda
from .errors import RunBudgetError, SimulationError
from .rk45 import CompiledRK45

__all__ = [
    "DEFAULT_ATOL",
    "DEFAULT_JAC_REUSE",
    "DEFAULT_METHOD",
    "DEFAULT_MIN_RHS",
    "DEFAULT_RHS_PER_SECOND",
    "DEFAULT_RTOL",
    "MIN_RTOL",
    "SOLVERS",
    "ReusedJacobian",
    "divergence_error",
    "integrate",
]

# Default integrator, tolerances and Jacobian reuse, chosen from measurements
# (python benchmarks/bench.py --integrators): the paper's reference run (N = 4, 400 s);
# the numbers of right-hand-side evaluations are deterministic; the CM error is against
# LSODA at rtol 1e-11, atol 1e-13 (which agrees with DOP853 at 1e-12 / 1e-14 to 1.1e-9 m):
#
#   method  rtol / atol  Jacobian                   RHS evaluations   max CM error
#   RK45    1e-6 / 1e-8  -                                  381,470   1.2e-9 m
#   RK45    1e-4 / 1e-6  -                                  416,870   1.0e-9 m
#   DOP853  1e-6 / 1e-8  -                                  585,998   1.1e-9 m
#   Radau   1e-6 / 1e-8  scipy's                 fails at t = 40 s (*)
#   Radau   1e-6 / 1e-8  reused 2 s                         172,227   3.9e-8 m
#   BDF     1e-6 / 1e-8  scipy's                 fails at t = 247 s (*)
#   BDF     1e-6 / 1e-8  reused 2 s                          68,317   2.7e-5 m  (**)
#   LSODA   1e-8 / 1e-9  its own (the old default)           97,612   6.2e-7 m
#   LSODA   1e-6 / 1e-8  its own                             98,759   9.5e-6 m
#   LSODA   1e-4 / 1e-6  its own                             64,473   3.5e-4 m
#   LSODA   1e-6 / 1e-8  fresh at every request             103,933   8.7e-6 m
#   LSODA   1e-6 / 1e-8  reused 0.5 / 2 / 10 s   53,242 / 45,739 / 44,397   ~5e-6 m
#   LSODA   1e-8 / 1e-9  reused 2 / 5 / 20 s     60,052 / 58,026 / 57,440   5.4e-7 m
#   LSODA   1e-7 / 1e-9  reused 2 s                          56,820   1.5e-6 m
#   LSODA   1e-5 / 1e-7  reused 2 s                          35,403   7.1e-6 m
#   LSODA   1e-4 / 1e-6  reused 2 s                          28,380   1.8e-4 m
#
# The head-angle loop (k_theta = 500) has an eigenvalue near -499 1/s, so the explicit
# methods are held to steps of a few ms by stability (looser tolerances do not help).
# The implicit ones take 8-25 ms steps but, with their own numerical Jacobian, spend half
# of the evaluations or more on it (N + 2 ... 2N + 6 each). The closed loop's Jacobian
# changes slowly (the stiff part has constant gains), so simulate() supplies a
# finite-difference one and reuses it (ReusedJacobian); the Newton iteration converges
# as well with it, and the error control is unaffected. (*) scipy's num_jac grows its
# step without bound on the column d/dp_x, which is exactly zero for a path along the
# x-axis, until it probes the model at infinity. (**) scipy's BDF and Radau are Python
# and cost 2-4x more per evaluation than LSODA (Fortran). The tolerances stay at the old
# 1e-8 / 1e-9: tests/test_simulation.py's coasting test needs the exponential decay of
# the CM speed to 1e-6 relative, which rtol = 1e-6 misses by 3.6x and 1e-7 meets by only
# 1.5x, for a saving of 5 %. With the reused Jacobian the reference run takes 58,026
# evaluations instead of 97,612, at the same accuracy.

#: Default solve_ivp-style method of :func:`simulate`.
DEFAULT_METHOD = "LSODA"
#: Default relative tolerance.
DEFAULT_RTOL = 1e-8
#: Default absolute tolerance.
DEFAULT_ATOL = 1e-9
#: Seconds of simulated time for which the implicit solvers reuse a Jacobian (see simulate).
DEFAULT_JAC_REUSE = 5.0
_IMPLICIT = ("LSODA", "Radau", "BDF")

_DIVERGENCE_LIMIT = 1e6  # |state entry| beyond this is called divergence
#: Smallest relative tolerance (below it, double precision cannot meet the request).
MIN_RTOL = 1e-13
#: Default evaluation budget of simulate(): max(DEFAULT_MIN_RHS, DEFAULT_RHS_PER_SECOND *
#: t_final) (the paper's reference run needs about 145 per simulated second).
DEFAULT_RHS_PER_SECOND = 20_000
DEFAULT_MIN_RHS = 1_000_000
_STALL_STEP = 1e-12  # relative step below which a step counts as stalled
_STALL_STEPS = 1000  # stalled steps in a row before simulate gives up
# The pace check: once a run has spent this fraction of its evaluation budget (and at
# least _PACE_MIN_CALLS evaluations: a solver's first steps are tiny by design), it stops
# if, at its pace so far, finishing would take more than _PACE_FACTOR times the budget.
# E.g. a constant 1e5 N m torque on the paper snake needs 8e6 evaluations per simulated
# second, 400 times the default budget's pace of 2e4 (the paper's run needs about 146).
_PACE_CHECK_FRACTION = 0.1
_PACE_MIN_CALLS = 10_000
_PACE_FACTOR = 10.0


class ReusedJacobian:
    """Finite-difference Jacobian of rhs(t, y), reused for up to ``reuse`` seconds of t.

    For the implicit solvers the Jacobian only enters the Newton iteration matrix, not the
    error control: an older one costs at most a few more iterations, never accuracy. The
    closed loop's stiff part (the head-angle loop, k_theta = 500) has constant gains, so
    its Jacobian changes slowly; reusing it saves most of the N + 2 ... 2N + 6
    evaluations each fresh one costs. (It also avoids scipy's own numerical Jacobian for
    Radau/BDF, whose step factor grows without bound on a column that is exactly zero,
    e.g. d/dp_x for a path along the x-axis, until it probes the model at infinity.)
    """

    def __init__(self, rhs, reuse: float):
        self.rhs = rhs
        self.reuse = reuse
        self.t = -math.inf  # where the Jacobian in use was computed
        self.t_asked = math.nan  # the last time the solver asked for one
        self.J: np.ndarray | None = None
        self.n_fresh = 0

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        # a second request at the same t means the Newton iteration failed with the
        # Jacobian given: then a fresh one
        again, self.t_asked = t == self.t_asked, t
        if self.J is not None and abs(t - self.t) <= self.reuse and not again:
            return self.J
        f0 = self.rhs(t, y)
        h = _FD_STEP * np.maximum(np.abs(y), 1.0)
        J = np.empty((len(f0), len(y)))
        yj = y.copy()
        for j, hj in enumerate(h.tolist()):
            yj[j] = y[j] + hj
            J[:, j] = (self.rhs(t, yj) - f0) / (yj[j] - y[j])
            yj[j] = y[j]
        self.t, self.J = t, J
        self.n_fresh += 1
        return J


_EPS = np.finfo(float).eps
_FD_STEP = math.sqrt(_EPS)


class _Work:
    """A pair of LSODA work arrays and the solver that uses it (weakly), if any."""

    __slots__ = ("iwork", "owner", "rwork")

    def __init__(self, rwork: np.ndarray, iwork: np.ndarray) -> None:
        self.rwork, self.iwork = rwork, iwork
        self.owner: weakref.ref | None = None

    def free(self) -> bool:
        return self.owner is None or self.owner() is None


_WORK = threading.local()  # per thread: {(len(rwork), len(iwork)): [_Work, ...]}


class _ReusedWorkLSODA(LSODA):
    """scipy's LSODA on work arrays reused from solvers that are done.

    scipy 1.17's C LSODA wrapper (``scipy.integrate._odepack.lsoda``) keeps one reference
    to the ``rwork`` and ``iwork`` arrays it is given at every step, so they are never
    freed: each solver leaks them (about 1.6 kB for 8 states; 2.5 kB per step of the gym
    environment, which starts a solver per step). This subclass gives each new solver a
    pair of the same sizes that no solver uses any more (released by :func:`integrate`,
    or its solver freed), with the fresh pair's contents copied in, so the leaked pairs
    are bounded by the number of solvers in use at once. The numbers are the same, bit
    for bit. If scipy's internals differ (another version), nothing is swapped.
    """

    def __init__(self, fun, t0, y0, t_bound, **options) -> None:
        super().__init__(fun, t0, y0, t_bound, **options)
        self._work: _Work | None = None
        integrator: Any = getattr(getattr(self, "_lsoda_solver", None), "_integrator", None)
        args = getattr(integrator, "call_args", None)
        rwork, iwork = getattr(integrator, "rwork", None), getattr(integrator, "iwork", None)
        if not (isinstance(rwork, np.ndarray) and isinstance(iwork, np.ndarray)
                and isinstance(args, list) and len(args) > 5
                and args[4] is rwork and args[5] is iwork):  # fmt: skip
            return
        pairs = _WORK.__dict__.setdefault("pairs", {}).setdefault((rwork.size, iwork.size), [])
        work = next((w for w in pairs if w.free()), None)
        if work is None:
            work = _Work(rwork, iwork)
            pairs.append(work)
        else:
            work.rwork[:], work.iwork[:] = rwork, iwork
        work.owner = weakref.ref(self)
        integrator.rwork = args[4] = work.rwork
        integrator.iwork = args[5] = work.iwork
        self._work = work

    def release(self) -> None:
        """Give the work arrays back (the solver must not step after this)."""
        if self._work is not None and self._work.owner is not None:
            if self._work.owner() is self:
                self._work.owner = None
        self._work = None


def _release(solver: OdeSolver) -> None:
    release = getattr(solver, "release", None)
    if release is not None:
        release()


# "RK45" is scipy's RK45 with its arithmetic compiled: the same steps and numbers
# (snake_pin.rk45)
_METHODS = {"LSODA": _ReusedWorkLSODA, "RK45": CompiledRK45, "RK23": RK23, "DOP853": DOP853,
            "Radau": Radau, "BDF": BDF}  # fmt: skip
#: The solver names :func:`simulate` accepts (scipy's OdeSolver classes).
SOLVERS = tuple(_METHODS)


def integrate(rhs, y0, t_final, t_eval, method, rtol, atol, max_step, jac, *, jump=None,
               size=0, max_rhs=None, max_wall_time=None):  # fmt: skip
    """Step a scipy OdeSolver from 0 to t_final; return (t_eval, Y) sampled on t_eval.

    What solve_ivp does for simulate(), without its generic event machinery (which
    costs about as much per step as a right-hand side of the paper robot): the
    divergence check runs on each accepted step only (never on Jacobian probes or
    rejected trial steps); when max |y| crosses the limit, the crossing is located on the
    step's dense output as solve_ivp locates a terminal event. After each accepted step,
    ``jump(t, x, xdot, z)`` may return a new controller state (a discrete switch, e.g. of
    the active way-point): the solver then restarts from there. The work is bounded: more
    than ``max_rhs`` evaluations (or, once a tenth of them is spent, a pace that would need
    more than ten times as many by ``t_final``) or ``max_wall_time`` seconds raise
    RunBudgetError, and a solver whose steps stay below ``_STALL_STEP`` x max(1, t) for
    ``_STALL_STEPS`` steps in a row raises SimulationError (stalled).
    """
    solver_class = _solver_class(method)
    options = {"rtol": rtol, "atol": atol, "max_step": max_step}
    if jac is not None:
        options["jac"] = jac

    def start(t0, y_start):
        try:
            return solver_class(rhs, t0, y_start, t_final, **options)
        except ValueError as exc:
            raise SimulationError(f"solver setup failed: {exc}") from None

    clock = time.perf_counter()

    def check(t):
        _check_budgets(rhs, t, t_final, max_rhs, max_wall_time, clock)

    solver = start(0.0, y0)
    if jump is None and sampled_lsoda.supports(solver):
        try:  # compiled stepping between check times; a replay where it stops
            reached = sampled_lsoda.run_between_samples(
                solver, rhs, jac, t_eval, _DIVERGENCE_LIMIT, check, max_rhs
            )
        finally:
            _release(solver)
        k = reached.n_samples
        if k == len(t_eval):
            return t_eval, reached.Y
        solver = start(reached.t, reached.y)
        t_rest, Y_rest = _stepwise(solver, start, t_eval[k:], method, jac, jump, size, check)
        return np.concatenate([t_eval[:k], t_rest]), np.vstack([reached.Y[:k], Y_rest])
    t_out, Y = _stepwise(solver, start, t_eval[1:], method, jac, jump, size, check)
    return np.concatenate([t_eval[:1], t_out]), np.vstack([y0[None, :], Y])


def _stepwise(solver, start, t_eval, method, jac, jump, size, check):
    """integrate()'s step-by-step loop: (t_eval, Y) sampled on t_eval (all after the
    solver's start) from the dense output of each accepted step, with the stall and budget
    checks (``check(t)``) and the jumps after each."""
    name = method if isinstance(method, str) else method.__name__
    ts, ys = [t_eval[:0]], [np.empty((len(solver.y), 0))]
    i = 0
    n_eval = len(t_eval)
    tiny = 0
    while solver.status == "running":
        t, y = _accepted_step(solver, name)
        if i < n_eval and t_eval[i] <= t:
            j = int(np.searchsorted(t_eval, t, side="right"))
            ts.append(t_eval[i:j])
            ys.append(solver.dense_output()(t_eval[i:j]))
            i = j
        tiny = _tiny_steps(solver, t, tiny, name)
        check(t)
        if jump is not None and solver.status == "running":
            z_new = jump(t, y[:size], y[size : 2 * size], y[2 * size :])
            if z_new is not None:
                y_new = np.concatenate([y[: 2 * size], np.asarray(z_new, dtype=float)])
                if jac is not None:
                    jac.J = None  # the loop changed: a fresh Jacobian
                _release(solver)  # LSODA's work arrays, for the next solver
                solver = start(t, y_new)
    _release(solver)
    return np.concatenate(ts), np.hstack(ys).T


def _solver_class(method) -> type[OdeSolver]:
    """The OdeSolver class of a method name or class (SimulationError for anything else)."""
    solver_class = _METHODS.get(method) if isinstance(method, str) else method
    if not (isinstance(solver_class, type) and issubclass(solver_class, OdeSolver)):
        raise SimulationError(
            f"solver setup failed: method must be one of {', '.join(_METHODS)} or an "
            f"OdeSolver class, got {method!r}"
        )
    return solver_class


def _accepted_step(solver: OdeSolver, name: str) -> tuple[float, np.ndarray]:
    """One accepted step of ``solver``: its (t, y), or SimulationError when the step
    failed or max |y| crossed the divergence limit (located on the step's dense output)."""
    try:
        message = solver.step()
    except ValueError as exc:  # e.g. a StateError or ControllerError from the loop
        raise SimulationError(
            f"solver {name} failed at t = {solver.t:.6g} s: {exc}", t=float(solver.t)
        ) from None
    if solver.status == "failed":
        raise SimulationError(
            f"solver {name} failed at t = {solver.t:.6g} s: {message}", t=float(solver.t)
        )
    t, y = solver.t, solver.y
    values = y.tolist()
    if max(values) >= _DIVERGENCE_LIMIT or -min(values) >= _DIVERGENCE_LIMIT:
        raise _diverged(solver)
    return t, y


#: What a stall of the smooth closed loop usually means (the hybrid plant names its own).
_STALL_HINT = "a stiff or singular closed loop; check the gains and the tolerances"


def _tiny_steps(solver: OdeSolver, t: float, tiny: int, name: str, hint: str = _STALL_HINT) -> int:
    """The count of steps in a row below ``_STALL_STEP`` x max(1, t), this one included;
    SimulationError (stalled, with ``hint`` on its likely cause) when it reaches
    ``_STALL_STEPS``."""
    step = t - solver.t_old if solver.t_old is not None else math.inf
    tiny = tiny + 1 if step < _STALL_STEP * max(1.0, abs(t)) else 0
    if tiny >= _STALL_STEPS:
        raise SimulationError(
            f"solver {name} stalled at t = {t:.6g} s: {tiny} steps in a row below "
            f"{_STALL_STEP:g} x max(1, t) ({hint})",
            t=float(t),
        )
    return tiny


def _check_budgets(rhs, t: float, t_final: float, max_rhs: int | None,
                   max_wall_time: float | None, clock: float) -> None:  # fmt: skip
    """RunBudgetError when the run is over (or on pace to exceed) its evaluation budget, or
    has run longer than ``max_wall_time`` [s] since ``clock`` (time.perf_counter)."""
    if max_rhs is not None:
        _check_budget(rhs.n_calls, max_rhs, t, t_final)
    if max_wall_time is not None and time.perf_counter() - clock > max_wall_time:
        raise RunBudgetError(
            f"wall-time budget of {max_wall_time:g} s exceeded at t = {t:.6g} s", t=float(t)
        )


def _check_budget(n_calls: int, max_rhs: int, t: float, t_final: float) -> None:
    """Raise RunBudgetError if the run is over its evaluation budget, or on pace for more
    than ``_PACE_FACTOR`` times it (checked once it has spent ``_PACE_CHECK_FRACTION`` of
    it and at least ``_PACE_MIN_CALLS`` evaluations)."""
    if n_calls > max_rhs:
        raise RunBudgetError(
            f"run budget exceeded: more than {max_rhs} right-hand-side evaluations by "
            f"t = {t:.6g} s",
            t=float(t),
        )
    if n_calls >= max(_PACE_MIN_CALLS, _PACE_CHECK_FRACTION * max_rhs) and 0.0 < t < t_final:
        projected = n_calls * (t_final / t)
        if projected > _PACE_FACTOR * max_rhs:
            raise RunBudgetError(
                f"run budget would be exceeded: {n_calls} right-hand-side evaluations by "
                f"t = {t:.6g} s ({n_calls / t:.3g} per simulated second), on pace for about "
                f"{projected:.2g} by t_final = {t_final:g} s, more than {_PACE_FACTOR:g} x the "
                f"budget of {max_rhs} (a stiff or fast-spinning closed loop: check the torques "
                "and the gains, or raise max_rhs)",
                t=float(t),
            )


def _diverged(solver) -> SimulationError:
    """The error of a step on which max |y| reached the divergence limit."""
    limit = _DIVERGENCE_LIMIT
    sol = solver.dense_output()

    def margin(t):
        return limit - float(np.max(np.abs(sol(t))))

    t_old, t = solver.t_old, solver.t
    t_stop = t if margin(t_old) <= 0 else brentq(margin, t_old, t, xtol=4 * _EPS, rtol=4 * _EPS)
    return divergence_error(t_stop, np.flatnonzero(np.abs(sol(t_stop)) >= 0.999 * limit))


def divergence_error(t: float, entries: np.ndarray) -> SimulationError:
    """The SimulationError of a run whose state entries ``entries`` (indices into
    y = [x, xdot, z]) reached the divergence limit at t [s]."""
    return SimulationError(
        f"simulation diverged at t = {t:.6g} s: state entries {entries.tolist()} reached "
        f"{_DIVERGENCE_LIMIT:g} (layout [x, xdot, z])",
        t=float(t),
    )
