"""Closed-loop simulation: simulate() a :class:`~snake_pin.controller.Controller` on a plant.

The integrated state is ``y = [x, xdot, z]``: the paper's state x (N + 2),
its derivative xdot (N + 2) and the controller's own states z (for the
path-following controller z = [phi_o, phi_o_dot]). A run is a pure function
of its inputs: controllers hold only parameters.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from .checks import positive_number
from .closed_loop import ClosedLoopRHS, with_measurements
from .compile import is_interrupt
from .controller import Controller
from .dynamics import Snake
from .errors import ControllerError, SimulationError
from .integration import (
    _IMPLICIT,
    DEFAULT_ATOL,
    DEFAULT_JAC_REUSE,
    DEFAULT_METHOD,
    DEFAULT_MIN_RHS,
    DEFAULT_RHS_PER_SECOND,
    DEFAULT_RTOL,
    MIN_RTOL,
    SOLVERS,
    ReusedJacobian,
    integrate,
)
from .rk4 import integrate_fixed_step
from .state import check_vector
from .trajectory import MAX_SAMPLES, Trajectory, TrajectoryMeta, plant_record

__all__ = [
    "Trajectory",
    "TrajectoryMeta",
    "SOLVERS",
    "simulate",
    "Advance",
    "Advancer",
    "advance",
    "closed_loop_rhs",
    "DEFAULT_METHOD",
    "DEFAULT_RTOL",
    "DEFAULT_ATOL",
    "DEFAULT_JAC_REUSE",
    "MAX_SAMPLES",
    "MIN_RTOL",
    "plant_record",
]


class _Progress:
    """A tqdm progress bar over simulated time [s] (renders in terminals and Jupyter)."""

    def __init__(self, t_final: float):
        from tqdm.auto import tqdm

        fmt = "{l_bar}{bar}| {n:.1f}/{total:g} s [{elapsed}<{remaining}]"
        self.bar = tqdm(total=t_final, desc="simulate", bar_format=fmt)
        self.t_max = 0.0
        self.t_shown = 0.0
        self.step = t_final / 200.0

    def update(self, t: float):
        if t > self.t_max:
            self.t_max = t
            if t - self.t_shown >= self.step:
                self.bar.update(t - self.t_shown)
                self.t_shown = t

    def close(self):
        self.bar.update(self.t_max - self.t_shown)
        self.bar.close()


def closed_loop_rhs(plant: Snake, controller: Controller, *, progress=None) -> ClosedLoopRHS:
    """The right-hand side ``rhs(t, y)`` that :func:`simulate` integrates, y = [x, xdot, z].

    Args:
        plant: The simulated robot in its environment.
        controller: A :class:`Controller`.
        progress: Optional object whose ``update(t)`` is called at every evaluation.

    Returns:
        The callable; ``rhs.n_calls`` counts its evaluations. It raises
        :class:`SimulationError` when the state or its derivative is not finite.
    """
    return ClosedLoopRHS(plant, controller, progress)


class Advance(NamedTuple):
    """The closed loop's state after :func:`advance`.

    Attributes:
        x, xdot: The plant's state and its rate (N+2,); z: the controller's states.
        n_rhs: The right-hand-side evaluations spent.
    """

    x: np.ndarray
    xdot: np.ndarray
    z: np.ndarray
    n_rhs: int


def advance(plant: Snake, controller: Controller, x0, xdot0, duration: float, n_steps: int,
            *, z0=None) -> Advance:  # fmt: skip
    """The closed loop after ``duration`` [s] in ``n_steps`` fixed RK4 steps: a lean
    :func:`simulate` without error control, samples or a trajectory (for many short
    segments, e.g. reinforcement learning; the step is the caller's accuracy choice; an
    :class:`Advancer` does many segments on one plant without rebuilding its right-hand side).

    The same right-hand side as :func:`simulate` (the plant's own dynamics), the same
    divergence check and controller jumps (after each step). x0, xdot0 and z0 (default
    ``controller.initial_state()``) must be finite vectors of the right sizes (StateError);
    ``duration`` > 0 [s] and ``n_steps`` >= 1 (SimulationError).
    """
    return Advancer(plant)(controller, x0, xdot0, duration, n_steps, z0=z0)


class Advancer:
    """:func:`advance` for many segments on one plant, each with its own controller: the
    closed loop's right-hand side is built once and switched to each segment's controller
    (:meth:`snake_pin.closed_loop.ClosedLoopRHS.switch`: with compiled laws of one record
    type, only the law's record changes).

    Args:
        plant: The simulated robot in its environment.
    """

    def __init__(self, plant: Snake):
        self.plant = plant
        self._rhs: ClosedLoopRHS | None = None

    def __call__(self, controller: Controller, x0, xdot0, duration: float, n_steps: int,
                 *, z0=None) -> Advance:  # fmt: skip
        """:func:`advance` of this plant under ``controller`` (the same arguments)."""
        size = self.plant.n_links + 2
        x0 = check_vector(x0, size, "x0")
        xdot0 = check_vector(xdot0, size, "xdot0")
        z0 = controller.initial_state() if z0 is None else z0
        z0 = check_vector(z0, len(controller.state_names), "z0")
        duration = _positive_number("duration", duration, "s")
        if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
            raise SimulationError(f"n_steps must be a whole number >= 1, got {n_steps!r}")
        rhs = self._rhs
        if rhs is None:
            rhs = self._rhs = closed_loop_rhs(self.plant, controller)
        else:
            rhs.switch(controller)
        calls = rhs.n_calls
        jump = controller.jump if controller.has_jump else None
        y = integrate_fixed_step(rhs, np.concatenate([x0, xdot0, z0]), duration, n_steps,
                                 jump=jump, size=size)  # fmt: skip
        return Advance(y[:size], y[size : 2 * size], y[2 * size :], rhs.n_calls - calls)


def _positive_number(name: str, value, unit: str, upper: float = math.inf) -> float:
    """:func:`snake_pin.checks.positive_number` raising SimulationError."""
    return positive_number(name, value, unit, upper, error=SimulationError)


def simulate(
    plant: Snake,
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
    max_rhs: int | None = None,
    max_wall_time: float | None = None,
    obstacles=None,
    contact=None,
) -> Trajectory:
    """Integrate the closed loop: the controller's torques drive the PLANT's dynamics.

    ``simulate`` always integrates ``plant.forward_dynamics`` (its Pinocchio model plus
    its environment's forces) from the torques the controller returns; the controller
    computes them from time, the measured state and its own states only, with its own
    model of the robot (which may differ from the plant).

    Args:
        plant: The simulated robot: a :class:`snake_pin.Snake` with its environment, or any
            object with ``n_links`` and ``forward_dynamics(x, xdot, tau)`` (e.g. an
            independent reference model; then the meta records only ``n_links``).
        controller: A :class:`Controller` (an instance of a subclass).
        x0: Initial state (N+2,) [rad, rad, m].
        xdot0: Initial velocity (N+2,) [rad/s, rad/s, m/s].
        t_final: Duration [s] (> 0).
        z0: Initial controller state; default ``controller.initial_state()``.
        dt_sample: Sampling period of the returned trajectory [s]; at most
            :data:`MAX_SAMPLES` samples.
        method: One of :data:`SOLVERS` or a ``scipy.integrate.OdeSolver`` class.
        rtol, atol: Solver tolerances (finite, > 0; rtol >= 1e-13).
        max_step: Largest solver step [s].
        jac_reuse: For the implicit methods (LSODA, Radau, BDF): give the solver a
            finite-difference Jacobian of the closed loop and reuse it for up to this many
            seconds of simulated time [s] (0: a fresh one whenever the solver asks);
            None: the solver's own numerical Jacobian.
        progress: Show a progress bar (tqdm) on stderr.
        record_signals: Record ``controller.signals_batch`` at the sample times.
        max_rhs: Evaluation budget (RunBudgetError beyond it, or as soon as a run that has
            spent a tenth of it is on pace to need ten times it by t_final); default
            max(DEFAULT_MIN_RHS, DEFAULT_RHS_PER_SECOND x t_final).
        max_wall_time: Wall-time budget of the integration [s] (RunBudgetError beyond it);
            default none.
        obstacles: A :class:`snake_pin.contact.PegField`: run the hybrid plant of
            Liljebaeck et al. (2010) in it (:func:`snake_pin.contact.hybrid.simulate_hybrid`:
            unilateral contact with friction, impacts, detachment) and record
            ``traj.contact``; None (default): no obstacles, the plain run.
        contact: The contact model among ``obstacles``: None (default) is the paper's
            hybrid model above; a :class:`snake_pin.contact.PhysicalContact` runs the
            physical model instead (capsule links, the obstacle's normal, a Coulomb cone
            solved by Pinocchio's ADMM or PGS; a fixed-step plant,
            :func:`snake_pin.contact.stepping.simulate_physical`: ``method``, ``rtol``,
            ``atol``, ``max_step`` and ``jac_reuse`` do not apply, ``max_rhs`` bounds its
            steps). Its record is in ``traj.meta.extra["contact_model"]``.

    A controller that overrides :meth:`Controller.jump` may switch its state after each
    accepted step (return the new z, or None); the solver restarts from there.

    Returns:
        The :class:`Trajectory`; its :class:`TrajectoryMeta` records the plant, the
        environment, the controller, the solver, the evaluation counts and the wall time.

    Raises:
        StateError: x0, xdot0 or z0 of the wrong shape or not finite.
        ControllerError: ``controller`` is not a :class:`Controller`, or is built for
            another number of links.
        SimulationError: Bad tolerances or durations, the state diverged, the solver
            failed or stalled (says when and why); RunBudgetError (a SimulationError) when
            a budget is exceeded. Its ``n_rhs`` is the number of evaluations spent.
    """
    _check_controller(plant, controller)
    size = plant.n_links + 2
    x0 = check_vector(x0, size, "x0")
    xdot0 = check_vector(xdot0, size, "xdot0")
    names = tuple(controller.state_names)
    z0 = controller.initial_state() if z0 is None else z0
    z0 = check_vector(z0, len(names), "z0")
    opts = _checked_options(t_final, dt_sample, rtol, atol, max_step, max_rhs, max_wall_time)
    t_eval = _sample_times(opts.t_final, opts.dt_sample)
    bar = _Progress(opts.t_final) if progress else None
    options = {
        "method": method,
        "rtol": opts.rtol,
        "atol": opts.atol,
        "max_step": max_step,
        "jac_reuse": jac_reuse,
        "max_rhs": opts.max_rhs,
        "max_wall_time": opts.max_wall_time,
    }
    try:
        if contact is not None:
            return _simulate_physical(plant, controller, x0, xdot0, z0, opts.t_final, t_eval,
                                      bar, obstacles=obstacles, contact=contact,
                                      record_signals=record_signals, max_rhs=opts.max_rhs,
                                      max_wall_time=opts.max_wall_time)  # fmt: skip
        if obstacles is not None:
            return _simulate_hybrid(plant, controller, x0, xdot0, z0, opts.t_final, t_eval,
                                    bar, obstacles=obstacles, record_signals=record_signals,
                                    **options)  # fmt: skip
        return _simulate_plain(plant, controller, np.concatenate([x0, xdot0, z0]),
                               opts.t_final, t_eval, bar, record_signals=record_signals,
                               **options)  # fmt: skip
    except SystemError as exc:  # Ctrl-C while a compiled kernel ran (integrating or
        if is_interrupt(exc):  # recording): numba wraps it
            raise KeyboardInterrupt from None
        raise


def _check_controller(plant: Snake, controller: Controller) -> None:
    """Refuse (ControllerError) a controller that is not a :class:`Controller` or is built
    for another number of links than the plant's."""
    if not isinstance(controller, Controller):
        raise ControllerError(
            f"simulate needs a snake_pin.Controller (subclass it and define control()), got "
            f"a {type(controller).__name__}"
        )
    n_links = controller.n_links
    if n_links is not None and n_links != plant.n_links:
        raise ControllerError(
            f"controller is built for {n_links} links, the plant has {plant.n_links}"
        )


class _Options(NamedTuple):
    """simulate()'s checked durations [s], tolerances [-] and budgets."""

    t_final: float
    dt_sample: float
    rtol: float
    atol: float
    max_rhs: int
    max_wall_time: float | None


def _checked_options(t_final, dt_sample, rtol, atol, max_step, max_rhs,
                     max_wall_time) -> _Options:  # fmt: skip
    """simulate()'s durations, tolerances and budgets as checked numbers (SimulationError
    naming the first bad one); ``max_rhs`` None becomes the default budget for t_final."""
    t_final = _positive_number("t_final", t_final, "s")
    dt_sample = _positive_number("dt_sample", dt_sample, "s")
    rtol = _positive_number("rtol", rtol, "-", upper=1.0)
    atol = _positive_number("atol", atol, "-")
    if rtol < MIN_RTOL:
        raise SimulationError(f"rtol must be >= {MIN_RTOL:g} (double precision), got {rtol}")
    if not (max_step > 0):
        raise SimulationError(f"max_step must be > 0 [s], got {max_step}")
    if max_rhs is None:
        max_rhs = int(max(DEFAULT_MIN_RHS, DEFAULT_RHS_PER_SECOND * t_final))
    elif isinstance(max_rhs, bool) or not isinstance(max_rhs, int) or max_rhs < 1:
        raise SimulationError(f"max_rhs must be a whole number >= 1, got {max_rhs!r}")
    if max_wall_time is not None:
        max_wall_time = _positive_number("max_wall_time", max_wall_time, "s")
    return _Options(t_final, dt_sample, rtol, atol, max_rhs, max_wall_time)


def _sample_times(t_final: float, dt_sample: float) -> np.ndarray:
    """The sample times [s]: 0, dt_sample, ... and t_final itself (SimulationError beyond
    :data:`MAX_SAMPLES` samples)."""
    n_samples = math.floor(t_final / dt_sample + 1e-9) + 1
    if n_samples > MAX_SAMPLES:
        raise SimulationError(
            f"t_final / dt_sample = {t_final:g} / {dt_sample:g} asks for {n_samples:.3g} "
            f"samples, more than MAX_SAMPLES = {MAX_SAMPLES:,}: raise dt_sample"
        )
    t_eval = np.arange(n_samples) * dt_sample
    if t_eval[-1] < t_final - 1e-12:
        t_eval = np.append(t_eval, t_final)
    return t_eval


def _simulate_plain(plant, controller, y0, t_final, t_eval, bar, *, record_signals, method,
                    rtol, atol, max_step, jac_reuse, max_rhs,
                    max_wall_time) -> Trajectory:  # fmt: skip
    """simulate() without obstacles: the plant's smooth dynamics from y0 = [x0, xdot0, z0]."""
    size = plant.n_links + 2
    rhs = closed_loop_rhs(plant, controller, progress=bar)
    jac = None
    method_name = method if isinstance(method, str) else getattr(method, "__name__", str(method))
    if jac_reuse is not None and method_name in _IMPLICIT:
        jac = ReusedJacobian(rhs, float(jac_reuse))
    start = time.perf_counter()
    try:
        t_out, Y = integrate(rhs, y0, t_final, t_eval, method, rtol, atol, max_step, jac,
                              jump=with_measurements(controller.jump, controller, size - 2)
                              if controller.has_jump else None,
                              size=size, max_rhs=max_rhs, max_wall_time=max_wall_time)  # fmt: skip
    except SimulationError as exc:
        exc.n_rhs = rhs.n_calls  # the evaluations spent, for a sweep's row
        raise
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    solver = {"method": method_name, "rtol": rtol, "atol": atol, "max_step": max_step,
              "jac_reuse": jac_reuse if jac is not None else None}  # fmt: skip
    return _trajectory(plant, controller, t_out, Y, tuple(controller.state_names), solver,
                       t_final, rhs.n_calls, 0 if jac is None else jac.n_fresh, wall,
                       record_signals)  # fmt: skip


def _trajectory(plant, controller, t_out, Y, names, solver, t_final, n_rhs, n_jac, wall,
                record_signals, contact=None) -> Trajectory:  # fmt: skip
    """The Trajectory of a run: states, meta, signals (and the contact record)."""
    size = plant.n_links + 2
    traj = Trajectory(
        t=t_out,
        x=Y[:, :size],
        xdot=Y[:, size : 2 * size],
        z=Y[:, 2 * size :].reshape(len(t_out), len(names)),
        state_names=names,
        meta=TrajectoryMeta(
            plant=plant_record(plant) if isinstance(plant, Snake) else {"n_links": plant.n_links},
            environment=plant.environment.describe() if isinstance(plant, Snake) else {},
            controller=controller.describe(),
            solver=solver,
            t_final=t_final,
            n_rhs=n_rhs,
            n_jac=n_jac,
            wall_time=wall,
        ),
        contact=contact,
    )
    if record_signals:
        traj.signals = controller.signals_batch(traj.t, traj.x, traj.xdot, traj.z)
    return traj


def _simulate_hybrid(plant, controller, x0, xdot0, z0, t_final, t_eval, bar, *, obstacles,
                     record_signals, **options) -> Trajectory:  # fmt: skip
    """simulate() with obstacles: the hybrid loop of snake_pin.contact.hybrid."""
    from .contact.hybrid import simulate_hybrid

    if not isinstance(plant, Snake):
        raise SimulationError("a run with obstacles needs a snake_pin.Snake plant")
    start = time.perf_counter()
    try:
        t_out, Y, record, n_rhs, n_jac, name, jac_used = simulate_hybrid(
            plant, controller, x0, xdot0, z0, t_final, t_eval, obstacles=obstacles,
            progress=bar, **options)  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    solver = {"method": name, "rtol": options["rtol"], "atol": options["atol"],
              "max_step": options["max_step"],
              "jac_reuse": options["jac_reuse"] if jac_used else None}  # fmt: skip
    return _trajectory(plant, controller, t_out, Y, tuple(controller.state_names), solver,
                       t_final, n_rhs, n_jac, wall, record_signals, contact=record)  # fmt: skip


def _simulate_physical(plant, controller, x0, xdot0, z0, t_final, t_eval, bar, *, obstacles,
                       contact, record_signals, max_rhs, max_wall_time) -> Trajectory:  # fmt: skip
    """simulate() with the physical contact model: snake_pin.contact.stepping."""
    from .contact.physical import PhysicalContact
    from .contact.stepping import simulate_physical

    if obstacles is None:
        raise SimulationError("contact= needs obstacles= (a snake_pin.contact.PegField)")
    if not isinstance(contact, PhysicalContact):
        raise SimulationError(
            f"contact must be None or a snake_pin.contact.PhysicalContact, got "
            f"{type(contact).__name__}"
        )
    if not isinstance(plant, Snake):
        raise SimulationError("a run with obstacles needs a snake_pin.Snake plant")
    start = time.perf_counter()
    try:
        t_out, Y, record, n_steps, n_bad = simulate_physical(
            plant, controller, x0, xdot0, z0, t_final, t_eval, obstacles=obstacles,
            contact=contact, max_rhs=max_rhs, max_wall_time=max_wall_time,
            progress=bar)  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    solver = {"method": f"time-stepping ({contact.solver})", "rtol": None, "atol": None,
              "max_step": contact.time_step, "jac_reuse": None}  # fmt: skip
    traj = _trajectory(plant, controller, t_out, Y, tuple(controller.state_names), solver,
                       t_final, n_steps, 0, wall, record_signals, contact=record)  # fmt: skip
    traj.meta.extra["contact_model"] = {**contact.describe(), "n_steps": n_steps,
                                        "n_unconverged_solves": n_bad}  # fmt: skip
    return traj
