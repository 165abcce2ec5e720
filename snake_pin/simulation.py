"""Closed-loop simulation: the Controller protocol, simulate(), Trajectory.

The integrated state is ``y = [x, xdot, z]``: the paper's state x (N + 2),
its derivative xdot (N + 2) and the controller's own states z (for the
path-following controller z = [phi_o, phi_o_dot]). A run is a pure function
of its inputs: controllers hold only parameters.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, OdeSolver, Radau
from scipy.optimize import brentq

from .dynamics import Snake
from .errors import ControllerError, SimulationError, SnakePinError, StateError
from .state import check_vector

__all__ = [
    "Controller",
    "ControlOutput",
    "Trajectory",
    "simulate",
    "closed_loop_rhs",
    "DEFAULT_METHOD",
    "DEFAULT_RTOL",
    "DEFAULT_ATOL",
    "DEFAULT_JAC_REUSE",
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
# finite-difference one and reuses it (_ReusedJacobian); the Newton iteration converges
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


@dataclass(frozen=True)
class ControlOutput:
    """What a controller returns at one instant.

    Attributes:
        tau: Joint torques (N-1,) [N m], ordered as q.
        z_dot: Time derivative of the controller state (n_states,).
        xddot: Optional: the closed-loop xddot the controller already knows
            (e.g. from the partial linearisation); when given, simulate() uses
            it instead of a second forward-dynamics call. It must equal
            ``snake.forward_dynamics(x, xdot, tau)``.
    """

    tau: np.ndarray
    z_dot: np.ndarray
    xddot: np.ndarray | None = None

    # A controller builds one per right-hand-side evaluation: the generated __init__ of a
    # frozen dataclass (object.__setattr__ per field) costs about three times this.
    def __init__(self, tau: np.ndarray, z_dot: np.ndarray, xddot: np.ndarray | None = None):
        self.__dict__.update(tau=tau, z_dot=z_dot, xddot=xddot)


@runtime_checkable
class Controller(Protocol):
    """What :func:`simulate` needs from a controller.

    Attributes:
        n_links: The number of links the controller is built for, or None if any.
        state_names: Names of the controller states z (may be empty).

    Optionally, a method ``signals(snake, t, x, xdot, z) -> dict`` returns named
    signals (references, errors, torques) that :func:`simulate` records at the
    sample times; if the controller also has ``signals_batch(snake, t, x, xdot, z)``
    (all samples at once: t (T,), x and xdot (T, N+2), z (T, n_z) -> the same names,
    arrays (T, ...)), simulate calls that instead.
    """

    n_links: int | None
    state_names: tuple[str, ...]

    def initial_state(self) -> np.ndarray:
        """z at t = 0 (len(state_names),)."""

    def control(
        self, snake: Snake, t: float, x: np.ndarray, xdot: np.ndarray, z: np.ndarray
    ) -> ControlOutput:
        """Torques and controller-state derivative at time t [s]."""


@dataclass
class Trajectory:
    """A sampled closed-loop run.

    Attributes:
        t: Sample times (T,) [s].
        x: States (T, N+2), layout of :class:`snake_pin.StateLayout`.
        xdot: Their derivatives (T, N+2).
        z: Controller states (T, n_z).
        state_names: Names of the columns of z.
        signals: Named recorded signals, each (T,) or (T, k).
        meta: JSON-serialisable description of the run (snake, controller, solver).
    """

    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    z: np.ndarray
    state_names: tuple[str, ...] = ()
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def __getattr__(self, name: str):
        # controller states and signals by name: traj.phi_o, traj.theta_ref ...
        if name.startswith("__"):
            raise AttributeError(name)
        names = self.__dict__.get("state_names", ())
        if name in names:
            return self.z[:, names.index(name)]
        sig = self.__dict__.get("signals", {})
        if name in sig:
            return sig[name]
        raise AttributeError(f"Trajectory has no field, state or signal {name!r}")

    @property
    def n_links(self) -> int:
        """Number of links N."""
        return self.x.shape[1] - 2

    def save(self, path: str | os.PathLike) -> Path:
        """Write to ``.npz``: arrays t, x, xdot, z, each controller state and signal
        by name, and ``meta`` (JSON text)."""
        path = Path(path)
        arrays = {"t": self.t, "x": self.x, "xdot": self.xdot, "z": self.z}
        for i, name in enumerate(self.state_names):
            arrays[name] = self.z[:, i]
        for name, value in self.signals.items():
            arrays[f"signal__{name}"] = value
            arrays.setdefault(name, value)
        arrays["state_names"] = np.array(self.state_names, dtype=str)
        arrays["meta"] = np.array(json.dumps(self.meta))
        np.savez_compressed(path, **arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory written by :meth:`save`.

        Raises:
            SnakePinError: The file is missing, truncated, not an ``.npz`` or not
                a trajectory (the message says which file and why).
        """
        try:
            with np.load(path, allow_pickle=False) as data:
                if not hasattr(data, "files"):
                    raise ValueError("not an .npz archive")
                signals = {
                    k[len("signal__") :]: data[k] for k in data.files if k.startswith("signal__")
                }
                return cls(
                    t=data["t"],
                    x=data["x"],
                    xdot=data["xdot"],
                    z=data["z"],
                    state_names=tuple(str(s) for s in data["state_names"]),
                    signals=signals,
                    meta=json.loads(str(data["meta"])),
                )
        except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            if "allow_pickle" in str(exc):  # numpy's message for a file that is not .npz
                exc = "not an .npz archive"
            raise SnakePinError(f"cannot read trajectory {path}: {exc}") from None


class _Progress:
    """A one-line progress bar on stderr, updated at most every 0.5 s."""

    def __init__(self, t_final: float, stream=None):
        self.t_final = t_final
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.last = -1.0
        self.t_max = 0.0

    def update(self, t: float):
        self.t_max = max(self.t_max, t)
        now = time.perf_counter()
        if now - self.last < 0.5:
            return
        self.last = now
        frac = min(1.0, self.t_max / self.t_final) if self.t_final > 0 else 1.0
        elapsed = now - self.start
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        self.stream.write(
            f"\r[{bar}] {100 * frac:5.1f}%  t = {self.t_max:7.2f} / {self.t_final:g} s  "
            f"elapsed {elapsed:6.1f} s  left ~{eta:6.1f} s"
        )
        self.stream.flush()

    def close(self):
        self.last = -1.0
        self.update(self.t_max)
        self.stream.write("\n")
        self.stream.flush()


def _not_finite(t: float, y: np.ndarray, tau) -> SimulationError:
    """The error to raise when the state or its derivative is not finite."""
    if not np.all(np.isfinite(y)):
        bad = np.flatnonzero(~np.isfinite(y))
        return SimulationError(
            f"simulation diverged at t = {t:.6g} s: state entries {bad.tolist()} are not finite",
            t=float(t),
        )
    torques = "?" if tau is None else np.asarray(tau).tolist()
    return SimulationError(
        f"simulation diverged at t = {t:.6g} s: non-finite accelerations (torques {torques})",
        t=float(t),
    )


class _ClosedLoopRHS:
    """y = [x, xdot, z] -> dy/dt for the closed loop; counts its calls in ``n_calls``."""

    def __init__(self, snake: Snake, controller: Controller, progress=None):
        self.snake = snake
        self.control = controller.control
        self.progress = progress
        self.size = snake.layout.size
        self.n_calls = 0

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        self.n_calls += 1
        n = self.size
        snake = self.snake
        xdot = y[n : 2 * n]
        try:
            out = self.control(snake, t, y[:n], xdot, y[2 * n :])
        except StateError:  # the controller met a non-finite state
            raise _not_finite(t, y, None) from None
        xddot = out.xddot
        if xddot is None:
            xddot = snake.forward_dynamics(y[:n], xdot, out.tau)
        if self.progress is not None:
            self.progress.update(t)
        dy = np.concatenate((xdot, xddot, out.z_dot))
        # one cheap reduction: a sum of finite numbers is finite unless it overflows
        # (then the full check decides). y needs no check of its own: y0 is finite, and
        # y stays finite as long as every dy is.
        if not math.isfinite(sum(dy.tolist())) and not np.all(np.isfinite(dy)):
            raise _not_finite(t, y, out.tau)
        return dy


class _ReusedJacobian:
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
        self.J = None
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


_METHODS = {"RK23": RK23, "RK45": RK45, "DOP853": DOP853, "Radau": Radau, "BDF": BDF,
            "LSODA": LSODA}  # fmt: skip


def _integrate(rhs, y0, t_final, t_eval, method, rtol, atol, max_step, jac):
    """Step a scipy OdeSolver from 0 to t_final; return (t_eval, Y) sampled on t_eval.

    What solve_ivp does for simulate(), without its generic event machinery (which
    costs about as much per step as a right-hand side of the paper robot): the
    divergence check runs on each accepted step only (never on Jacobian probes or
    rejected trial steps); when max |y| crosses the limit, the crossing is located on the
    step's dense output as solve_ivp locates a terminal event.
    """
    solver_class = _METHODS.get(method) if isinstance(method, str) else method
    if not (isinstance(solver_class, type) and issubclass(solver_class, OdeSolver)):
        raise SimulationError(
            f"solver setup failed: method must be one of {', '.join(_METHODS)} or an "
            f"OdeSolver class, got {method!r}"
        )
    options = {"rtol": rtol, "atol": atol, "max_step": max_step}
    if jac is not None:
        options["jac"] = jac
    try:
        solver = solver_class(rhs, 0.0, y0, t_final, **options)
    except ValueError as exc:
        raise SimulationError(f"solver setup failed: {exc}") from None
    name = method if isinstance(method, str) else method.__name__
    limit = _DIVERGENCE_LIMIT
    ts, ys = [t_eval[:1]], [y0[:, None]]  # the first sample is y0 itself
    i = 1
    n_eval = len(t_eval)
    while solver.status == "running":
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
        if max(values) >= limit or -min(values) >= limit:
            raise _diverged(solver)
        if i < n_eval and t_eval[i] <= t:
            j = int(np.searchsorted(t_eval, t, side="right"))
            ts.append(t_eval[i:j])
            ys.append(solver.dense_output()(t_eval[i:j]))
            i = j
    return np.concatenate(ts), np.hstack(ys).T


def _diverged(solver) -> SimulationError:
    """The error of a step on which max |y| reached the divergence limit."""
    limit = _DIVERGENCE_LIMIT
    sol = solver.dense_output()

    def margin(t):
        return limit - float(np.max(np.abs(sol(t))))

    t_old, t = solver.t_old, solver.t
    t_stop = t if margin(t_old) <= 0 else brentq(margin, t_old, t, xtol=4 * _EPS, rtol=4 * _EPS)
    bad = np.flatnonzero(np.abs(sol(t_stop)) >= 0.999 * limit)
    return SimulationError(
        f"simulation diverged at t = {t_stop:.6g} s: state entries {bad.tolist()} reached "
        f"{limit:g} (layout [x, xdot, z])",
        t=float(t_stop),
    )


def closed_loop_rhs(snake: Snake, controller: Controller, *, progress=None) -> _ClosedLoopRHS:
    """The right-hand side ``rhs(t, y)`` that :func:`simulate` integrates, y = [x, xdot, z].

    Args:
        snake: The robot.
        controller: A :class:`Controller`.
        progress: Optional object whose ``update(t)`` is called at every evaluation.

    Returns:
        The callable; ``rhs.n_calls`` counts its evaluations. It raises
        :class:`SimulationError` when the state or its derivative is not finite.
    """
    return _ClosedLoopRHS(snake, controller, progress)


def simulate(
    snake: Snake,
    controller: Controller,
    x0,
    xdot0,
    t_final: float,
    *,
    z0=None,
    dt_sample: float = 0.05,
    method: str = DEFAULT_METHOD,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_step: float = math.inf,
    jac_reuse: float | None = DEFAULT_JAC_REUSE,
    progress: bool = False,
    record_signals: bool = True,
) -> Trajectory:
    """Integrate the closed loop of ``snake`` under ``controller`` with a scipy ODE solver.

    Args:
        snake: The robot.
        controller: Any object following the :class:`Controller` protocol.
        x0: Initial state (N+2,) [rad, rad, m].
        xdot0: Initial velocity (N+2,) [rad/s, rad/s, m/s].
        t_final: Duration [s] (> 0).
        z0: Initial controller state; default ``controller.initial_state()``.
        dt_sample: Sampling period of the returned trajectory [s].
        method: solve_ivp method ("LSODA", "RK45", "RK23", "DOP853", "Radau", "BDF") or
            an ``scipy.integrate.OdeSolver`` class.
        rtol, atol: Solver tolerances.
        max_step: Largest solver step [s].
        jac_reuse: For the implicit methods (LSODA, Radau, BDF): give the solver a
            finite-difference Jacobian of the closed loop and reuse it for up to this many
            seconds of simulated time [s] (0: a fresh one whenever the solver asks);
            None: the solver's own numerical Jacobian.
        progress: Show a progress bar on stderr.
        record_signals: Evaluate ``controller.signals`` at the sample times.

    Returns:
        The :class:`Trajectory`, with ``meta["n_rhs"]`` the number of
        right-hand-side evaluations (those of the Jacobians included),
        ``meta["n_jac"]`` the number of finite-difference Jacobians computed and
        ``meta["wall_time"]`` [s] of the integration.

    Raises:
        StateError: x0, xdot0 or z0 of the wrong shape or not finite.
        ControllerError: The controller is built for another number of links.
        SimulationError: The state diverged or the solver failed (says when and why).
    """
    n_links = getattr(controller, "n_links", None)
    if n_links is not None and n_links != snake.n_links:
        raise ControllerError(
            f"controller is built for {n_links} links, the snake has {snake.n_links}"
        )
    size = snake.layout.size
    x0 = check_vector(x0, size, "x0")
    xdot0 = check_vector(xdot0, size, "xdot0")
    names = tuple(getattr(controller, "state_names", ()))
    z0 = controller.initial_state() if z0 is None else z0
    z0 = check_vector(z0, len(names), "z0")
    try:
        t_final = float(t_final)
        dt_sample = float(dt_sample)
    except (TypeError, ValueError):
        raise SimulationError("t_final and dt_sample must be numbers") from None
    if not math.isfinite(t_final) or t_final <= 0:
        raise SimulationError(f"t_final must be finite and > 0 [s], got {t_final}")
    if not math.isfinite(dt_sample) or dt_sample <= 0:
        raise SimulationError(f"dt_sample must be finite and > 0 [s], got {dt_sample}")

    nz = len(names)
    bar = _Progress(t_final) if progress else None
    rhs = closed_loop_rhs(snake, controller, progress=bar)

    n_samples = int(math.floor(t_final / dt_sample + 1e-9)) + 1
    t_eval = np.arange(n_samples) * dt_sample
    if t_eval[-1] < t_final - 1e-12:
        t_eval = np.append(t_eval, t_final)
    y0 = np.concatenate([x0, xdot0, z0])

    jac = None
    method_name = method if isinstance(method, str) else getattr(method, "__name__", str(method))
    if jac_reuse is not None and method_name in _IMPLICIT:
        jac = _ReusedJacobian(rhs, float(jac_reuse))
    start = time.perf_counter()
    try:
        t_out, Y = _integrate(rhs, y0, t_final, t_eval, method, rtol, atol, max_step, jac)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    traj = Trajectory(
        t=t_out,
        x=Y[:, :size],
        xdot=Y[:, size : 2 * size],
        z=Y[:, 2 * size :].reshape(len(t_out), nz),
        state_names=names,
        meta={
            "snake": {
                "source": snake.source,
                "n_links": snake.n_links,
                "link_names": list(snake.link_names),
            },
            "controller": describe(controller),
            "solver": {
                "method": method_name,
                "rtol": rtol,
                "atol": atol,
                "max_step": max_step,
                "jac_reuse": jac_reuse if jac is not None else None,
            },
            "n_jac": 0 if jac is None else jac.n_fresh,
            "n_rhs": rhs.n_calls,
            "wall_time": wall,
            "t_final": t_final,
        },
    )
    if record_signals and hasattr(controller, "signals_batch"):
        traj.signals = controller.signals_batch(snake, traj.t, traj.x, traj.xdot, traj.z)
    elif record_signals and hasattr(controller, "signals"):
        rows = [
            controller.signals(snake, t, x, xd, z)
            for t, x, xd, z in zip(traj.t, traj.x, traj.xdot, traj.z, strict=True)
        ]
        if rows:
            traj.signals = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    return traj


def describe(obj) -> dict:
    """A JSON-friendly description of a controller (its ``describe()`` if it has one)."""
    if hasattr(obj, "describe"):
        return obj.describe()
    return {"type": type(obj).__name__}
