"""The hybrid plant of Liljebaeck et al. (2010), Sec. VI, simulated with a controller.

State (60): (x, xdot, alpha); the integrator carries y = [x, xdot, z] (z the controller's
states) and the loop holds alpha. Between events the flow (68)-(69) is integrated with the
flow LCP (53) in the right-hand side; after every accepted step the event functions are
checked on the step's end points and their first crossing is located on the solver's
dense output by root finding (as ``solve_ivp`` locates events):

* impact of link i on peg j (61): e_ij = max(gap_ij, side_ij v_n,i x 1 s) falls below 0
  while alpha_i = 0 (the link touches or overlaps the peg AND its CM moves towards it);
* detach of link i (62): min_j gap_ij - detach_tolerance rises above 0 while alpha_i != 0
  (ambiguity 8's hysteresis: a link leaves contact only once clear of every peg by it).

At the first event the step is cut there and the jump map (65)-(66) applied: alpha_i =
alpha-tilde(i) for every impacting link at once and one impulse LCP (58) for all of them
(ambiguity 9; repeated while the impulse makes another overlapping link move towards its
peg), alpha_i = 0 for a detaching one (xdot unchanged); then the solver restarts.

Measurements (``Controller.reads_measurements``) are sample-and-hold: the flow LCP's signed
contact force at the last accepted step (and after each jump), computed from the plant
with the torques of the held measurement. The P-matrix test of (53) runs at every accepted
step (ContactError with t if it fails). The controller's own ``jump`` is called after
every accepted step and every plant jump, as in :func:`snake_pin.simulate`.

One evaluation, for a controller with a compiled law (``Controller.compiled_law``) on no
model or on the plant: two compiled calls around Pinocchio's crba and nonLinearEffects
(:func:`snake_pin.closed_loop.closed_loop_state`, then
:func:`.flow_kernels.hybrid_derivative`); otherwise, and for an LCP left to Lemke or a
result that is not finite, :func:`.model.solve_flow` with ``controller.control`` in Python
(the general path, which raises the errors). The accepted step's measurement reuses the
step's last evaluation when it was at the same t, y and alpha (RK45's and DOP853's is).
The event values are one compiled call (:func:`.geometry.event_values`).
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
from numba import typeof, types

from ..closed_loop import MATRIX, VECTOR, law_workspace
from ..compile import entry_point
from ..controller import Measurements
from ..errors import (
    ContactError,
    SimulationError,
    StateError,
)
from ..integration import (
    _IMPLICIT,
    _METHODS,
    ReusedJacobian,
    _accepted_step,
    _check_budgets,
    _release,
    _tiny_steps,
)
from ..kernels import stack_derivative
from ..pin_data import CRBA_CONVENTION
from .events import EVENT_SLACK as _EVENT_SLACK
from .events import Events as _Events
from .flow_kernels import flow_measurement, hybrid_derivative, make_flow_scratch
from .geometry import smallest
from .lcp import MASKS
from .model import (
    FlowTerms,
    check_p_matrix,
    flow_residual,
    impact_lcp,
    signed_contact_force,
    solve_flow,
)
from .record import ContactRecord

__all__ = ["simulate_hybrid"]

_F64 = np.dtype(np.float64)


class _HybridRHS:
    """y = [x, xdot, z] -> dy/dt with the flow LCP (53) for the current alpha."""

    def __init__(self, plant, controller, field, progress=None):
        self.plant, self.controller, self.mu = plant, controller, field.mu
        self.friction_eps = field.friction_eps
        self.n = plant.n_links + 2
        self.alpha = np.zeros(plant.n_links, dtype=np.int64)
        self.held = Measurements(np.zeros(plant.n_links))
        self.reads = bool(controller.reads_measurements)
        self.progress = progress
        self.n_calls = 0
        self.pressed = np.zeros(plant.n_links, dtype=bool)  # lambda > 0 at the last solve
        # the last evaluation: (t, y, alpha) -> (FlowTerms, z_dot), or the dy of a fused one
        # (its solve in the scratch buffers), forgotten when the held measurement changes;
        # an accepted step of an FSAL method (RK45, DOP853) ends with one at its end point,
        # which measure() reuses
        self._last_key: tuple | None = None
        self._last: tuple | np.ndarray | None = None
        self._fused = _fused_parts(plant, controller, self)
        self.fused = self._fused is not None
        self._measurement = None
        if self._fused is not None:
            scratch = self._fused[-2]
            self._measurement = entry_point(flow_measurement, typeof(scratch), types.int64)

    def hold(self, measurements: Measurements) -> None:
        """Hold ``measurements`` for the controller from now on."""
        self.held = measurements
        self._last_key = self._last = None

    def torques(self, t, x, xdot, z):
        if self.reads:
            return self.controller.control(t, x, xdot, z, measurements=self.held)
        return self.controller.control(t, x, xdot, z)

    def flow(self, t, y, check_p=False):
        """(FlowTerms, z_dot) at (t, y) for the current alpha and held measurement (z_dot
        None if the last evaluation, at the same t and y, is reused)."""
        n = self.n
        key = (t, y.tobytes(), self.alpha.tobytes())
        if key == self._last_key and self._last is not None:
            if isinstance(self._last, np.ndarray) and self._fused is not None:  # fused: scratch
                lam, a_n, lcp, links, count = self._fused[-1]
                m = int(count[0])
                sol = FlowTerms(self._last[n : 2 * n], lam[:m].copy(), a_n[:m].copy(),
                                lcp[:m, :m].copy(), links[:m].copy())  # fmt: skip
                self._last = (sol, None)
            sol, z_dot = self._last
            if check_p:
                check_p_matrix(sol.lcp_matrix, sol.links, self.mu, t)
            return sol, z_dot
        x, xdot, z = y[:n], y[n : 2 * n], y[2 * n :]
        tau, z_dot = self.torques(t, x, xdot, z)
        sol = solve_flow(self.plant, x, xdot, tau, self.alpha, self.mu, self.friction_eps,
                         self.pressed, t=t, check_p=check_p)  # fmt: skip
        self._last_key, self._last = key, (sol, z_dot)
        return sol, z_dot

    def last_measurement(self, t, y):
        """(complementarity residual, signed f_c (N,) [N]) of the last evaluation if it was
        fused and at (t, y) in the current mode (an accepted step's end point), after the
        P-matrix test of (53) (ContactError, with t, if it fails); None otherwise (then
        :meth:`flow` evaluates afresh). One compiled call on the solve kept in the scratch
        buffers, the same numbers as :meth:`flow`'s."""
        fused = self._fused
        if fused is None or self._measurement is None or not isinstance(self._last, np.ndarray):
            return None
        if (t, y.tobytes(), self.alpha.tobytes()) != self._last_key:
            return None
        residual, quick_p, force = self._measurement(fused[-2], self.plant.n_links)
        if not quick_p:  # the exact test (and its error)
            lam, a_n, lcp, links, count = fused[-1]
            m = int(count[0])
            check_p_matrix(lcp[:m, :m].copy(), links[:m].copy(), self.mu, t)
        return residual, force

    def __call__(self, t, y):
        self.n_calls += 1
        fused = self._fused
        if fused is not None and y.__class__ is np.ndarray and y.dtype == _F64:
            state, derivative, shape, model, data, q, v, ws, scratch, buffers = fused
            if y.shape == shape and state(y, ws):
                M = pin.crba(model, data, q, CRBA_CONVENTION)
                nle = pin.nonLinearEffects(model, data, q, v)
                dy, usable = derivative(t, y, M, nle, ws, scratch)
                if usable:
                    if self.progress is not None:
                        self.progress.update(t)
                    # the solve stays in the scratch buffers until the next fused call
                    self._last_key = (t, y.tobytes(), self.alpha.tobytes())
                    self._last = dy
                    return dy
        return self.general(t, y)

    def general(self, t, y):
        """One evaluation through :meth:`flow` (the controller's ``control`` in Python), which
        raises the errors with their messages."""
        try:
            sol, z_dot = self.flow(t, y)
        except StateError:
            raise SimulationError(
                f"simulation diverged at t = {t:.6g} s (non-finite state or torque)", t=float(t)
            ) from None
        if z_dot is None:  # the last evaluation was at this (t, y): evaluate afresh
            self._last_key = self._last = None
            sol, z_dot = self.flow(t, y)
        if self.progress is not None:
            self.progress.update(t)
        dy, finite = stack_derivative(y[self.n : 2 * self.n], sol.xddot, z_dot)
        if not finite:
            raise SimulationError(f"simulation diverged at t = {t:.6g} s", t=float(t))
        return dy


def _fused_parts(plant, controller, rhs: _HybridRHS) -> tuple | None:
    """The entry points and records of the fused path (one compiled call before Pinocchio's
    crba and nonLinearEffects, one after: :func:`.flow_kernels.hybrid_derivative`), or None
    where it does not apply: a controller without a compiled law, or whose law reads a
    model other than the plant, or a plant that is not a Snake."""
    from ..dynamics import Snake

    law = controller.compiled_law()
    if law is None or not isinstance(plant, Snake) or law.model not in (None, plant):
        return None
    n = plant.n_links
    n_y = 2 * plant.layout.size + len(controller.state_names)
    ws, q, v, state = law_workspace(plant, law.record)
    buffers = (np.zeros(n), np.zeros(n), np.zeros((n, n)), np.zeros(n, dtype=np.int64),
               np.zeros(2, dtype=np.int64))  # fmt: skip
    scratch = make_flow_scratch(rhs.alpha, rhs.pressed, MASKS, rhs.mu, rhs.friction_eps,
                                *buffers)  # fmt: skip
    derivative = entry_point(hybrid_derivative, types.float64, VECTOR, MATRIX, VECTOR,
                             typeof(ws), typeof(scratch))  # fmt: skip
    return state, derivative, (n_y,), plant.model, plant.data, q, v, ws, scratch, buffers


class _Run:
    """One hybrid run: the solver, the mode alpha, the samples and the contact record."""

    def __init__(self, plant, controller, field, t_eval, opts):
        self.plant, self.controller, self.field = plant, controller, field
        self.n = plant.n_links + 2
        self.rhs = _HybridRHS(plant, controller, field, opts.get("progress"))
        self.events = _Events(plant, field, self.n)
        self.t_eval, self.opts = t_eval, opts
        self.jac = opts.get("jac")
        self.samples_t, self.samples_y, self.samples_alpha, self.samples_force = [], [], [], []
        self.impacts: list[tuple[float, int, float]] = []
        self.max_residual = self.max_penetration = self.penetration_time = 0.0
        self.n_detaches = 0
        self.i_sample = 0

    # -- the solver -----------------------------------------------------
    def start(self, t0, y):
        o = self.opts
        options = {"rtol": o["rtol"], "atol": o["atol"], "max_step": o["max_step"]}
        if self.jac is not None:
            self.jac.J = None  # the mode or the controller changed: a fresh Jacobian
            options["jac"] = self.jac
        try:
            return o["solver_class"](self.rhs, t0, y, o["t_final"], **options)
        except ValueError as exc:
            raise SimulationError(f"solver setup failed: {exc}") from None

    # -- measurements, jumps, samples -------------------------------------
    def measure(self, t, y):
        """Hold the plant's flow-LCP force at (t, y); P-matrix test; residual; depth."""
        found = self.rhs.last_measurement(t, y)
        if found is None:
            sol, _ = self.rhs.flow(t, y, check_p=True)
            residual = flow_residual(sol.lam, sol.a_n)
            force = signed_contact_force(self.rhs.alpha, sol.links, sol.lam, self.plant.n_links)
        else:
            residual, force = found
        self.max_residual = max(self.max_residual, residual)
        self.rhs.hold(Measurements(force))

    def controller_jump(self, t, y):
        if not self.controller.has_jump:
            return None
        n = self.n
        args = (t, y[:n], y[n : 2 * n], y[2 * n :])
        if self.rhs.reads:
            z_new = self.controller.jump(*args, measurements=self.rhs.held)
        else:
            z_new = self.controller.jump(*args)
        if z_new is None:
            return None
        return np.concatenate([y[: 2 * n], np.asarray(z_new, dtype=float)])

    def sample(self, dense, t_end, inclusive=True):
        te, i = self.t_eval, self.i_sample
        if i == len(te) or (te[i] > t_end if inclusive else te[i] >= t_end):
            return  # no sample due (most steps: the samples are 0.01 s apart)
        j = int(np.searchsorted(te, t_end, side="right" if inclusive else "left"))
        for k in range(self.i_sample, j):
            y = dense(te[k]) if dense is not None else self.y_now
            sol, _ = self.rhs.flow(te[k], y)
            self.samples_t.append(te[k])
            self.samples_y.append(np.array(y))
            self.samples_alpha.append(self.rhs.alpha.astype(np.int8))
            self.samples_force.append(
                signed_contact_force(self.rhs.alpha, sol.links, sol.lam, self.plant.n_links)
            )
        self.i_sample = max(self.i_sample, j)

    def depth(self, t, t_old, y, values=None):
        if values is None:
            values = self.events.values(y, self.rhs.alpha)
        _, _, gaps, sides = values
        self.events.check_sides(t, gaps, sides, self.rhs.alpha)
        d = float(-smallest(gaps))
        self.max_penetration = max(self.max_penetration, d)
        if d > self.field.detach_tolerance:
            self.penetration_time += t - t_old

    def jump(self, t, y, kind, link):
        """Apply the plant's jump map (65)-(66) at an event time t (``link`` the one whose
        event was located; the others at their event within _EVENT_SLACK join it)."""
        n, alpha = self.n, self.rhs.alpha
        imp, det, _, sides = self.events.values(y, alpha)
        if kind == "detach":
            det[link] = max(det[link], 0.0)
            leaving = np.flatnonzero(det >= -_EVENT_SLACK)
            alpha[leaving] = 0
            self.n_detaches += len(leaving)
            return y
        y = np.array(y)
        imp[link] = np.minimum(imp[link], np.where(imp[link] == imp[link].min(), 0.0, np.inf))
        for _ in range(self.plant.n_links):  # new impacting links after an impulse
            hit = np.flatnonzero(np.min(imp, axis=1) <= _EVENT_SLACK)
            if hit.size == 0:
                break
            for i in hit:
                alpha[i] = sides[i, int(np.argmin(imp[i]))]
            res = impact_lcp(self.plant, y[:n], y[n : 2 * n], alpha)
            y[n : 2 * n] = res.xdot_plus
            for link, lam in zip(res.links.tolist(), res.impulse.tolist(), strict=True):
                if link in hit or lam > 0:
                    self.impacts.append((float(t), int(link), float(lam)))
            imp, det, _, sides = self.events.values(y, alpha)
        return y

    # -- the loop ------------------------------------------------------------
    def step(self, solver, tiny):
        """One accepted step of the solver with simulate's checks (a failed step, divergence,
        stall, the budgets; :mod:`snake_pin.integration`); the new stall count."""
        o = self.opts
        t, _ = _accepted_step(solver, o["name"])
        tiny = _tiny_steps(solver, t, tiny, o["name"], hint="contact chatter?")
        _check_budgets(self.rhs, t, o["t_final"], o["max_rhs"], o["max_wall_time"], self.clock)
        return tiny

    def run(self, y0):
        self.clock = time.perf_counter()
        self.measure(0.0, y0)
        self.y_now = y0
        self.sample(None, 0.0)
        start = self.events.values(y0, self.rhs.alpha)[:2]
        solver, tiny = self.start(0.0, y0), 0
        while solver.status == "running":
            tiny = self.step(solver, tiny)
            t_old, t, dense = solver.t_old, solver.t, solver.dense_output()
            event = self.events.locate(dense, t_old, t, self.rhs.alpha, start)
            if event is None:
                y = solver.y
                self.sample(dense, t)
                self.depth(t, t_old, y, self.events.end_full)
                self.measure(t, y)
                y_new = self.controller_jump(t, y)
            else:
                t, kind, link = event
                self.sample(dense, t, inclusive=False)  # a sample at t gets the post-jump y
                y_pre = dense(t)
                self.depth(t, t_old, y_pre)
                y_jump = self.jump(t, y_pre, kind, link)
                self.measure(t, y_jump)
                y_new = self.controller_jump(t, y_jump)
                y_new = y_jump if y_new is None else y_new
            if y_new is None:
                start = self.events.end
                continue
            start = self.events.values(y_new, self.rhs.alpha)[:2]
            _release(solver)
            if t >= self.opts["t_final"]:
                self.y_now = y_new
                self.sample(None, t)
                return
            solver = self.start(t, y_new)
        _release(solver)
        self.y_now = solver.y
        self.sample(None, self.opts["t_final"])


def simulate_hybrid(
    plant,
    controller,
    x0,
    xdot0,
    z0,
    t_final,
    t_eval,
    *,
    obstacles,
    method,
    rtol,
    atol,
    max_step,
    jac_reuse,
    max_rhs,
    max_wall_time,
    progress=None,
):
    """The hybrid run behind ``snake_pin.simulate(..., obstacles=field)`` (inputs checked
    there): returns (t, Y, ContactRecord, n_rhs, n_jac, method_name, jac_used).

    Raises:
        ObstacleOverlapError, NarrowGapError: The field refused for this snake and x0.
        ContactError: The flow LCP's A is not a P-matrix at an accepted step (with t), or a
            link touches pegs on both sides in a field that allows narrow gaps
            (TwoSidedContactError).
        SimulationError: As :func:`snake_pin.simulate` (divergence, stall, budgets).
    """
    from .obstacles import PegField

    if not isinstance(obstacles, PegField):
        raise SimulationError(
            f"obstacles must be a snake_pin.contact.PegField, got {type(obstacles).__name__}"
        )
    obstacles.check(plant, x0)
    solver_class = _METHODS.get(method) if isinstance(method, str) else method
    name = method if isinstance(method, str) else getattr(method, "__name__", str(method))
    if not (isinstance(solver_class, type) and hasattr(solver_class, "step")):
        raise SimulationError(
            f"solver setup failed: method must be one of {', '.join(_METHODS)} "
            f"or an OdeSolver class, got {method!r}"
        )
    opts = {
        "solver_class": solver_class,
        "rtol": rtol,
        "atol": atol,
        "max_step": max_step,
        "t_final": t_final,
        "max_rhs": max_rhs,
        "max_wall_time": max_wall_time,
        "name": f"{name} (hybrid)",
        "progress": progress,
    }
    run = _Run(plant, controller, obstacles, t_eval, opts)
    if jac_reuse is not None and name in _IMPLICIT:
        run.jac = ReusedJacobian(run.rhs, float(jac_reuse))
    y0 = np.concatenate([x0, xdot0, z0])
    try:
        run.run(y0)
    except (SimulationError, ContactError) as exc:
        exc.n_rhs = run.rhs.n_calls  # type: ignore[union-attr]  # the evaluations spent
        raise
    record = ContactRecord(
        alpha=np.array(run.samples_alpha, dtype=np.int8),
        contact_force=np.array(run.samples_force),
        impacts=np.array(run.impacts, dtype=float).reshape(-1, 3),
        field=obstacles.describe(),
        max_residual=run.max_residual,
        max_penetration=max(run.max_penetration, 0.0),
        penetration_time=run.penetration_time,
        n_detaches=run.n_detaches,
    )
    n_jac = 0 if run.jac is None else run.jac.n_fresh
    return (
        np.array(run.samples_t),
        np.array(run.samples_y),
        record,
        run.rhs.n_calls,
        n_jac,
        name,
        run.jac is not None,
    )
