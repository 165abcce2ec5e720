"""The time-stepping plant of the physical contact model (:mod:`.physical`).

``snake_pin.simulate(plant, controller, ..., obstacles=field, contact=PhysicalContact())``
runs this loop instead of the paper's event-driven hybrid plant. One step of h [s]
(semi-implicit Euler at the velocity level, Moreau-Jean style):

1. the controller's torques tau and state derivative z' at (t, x, xdot, z), with the
   measured contact forces of the previous step (sample-and-hold, as the hybrid plant);
2. the free velocity v_free = xdot + h M^-1 (B tau - h(x, xdot)) from the plant's
   ``forward_dynamics`` (its Pinocchio model and its ground forces, explicit);
3. the capsule contacts within the activation distance, their Jacobian J and the
   Delassus G = J M^-1 J^T, and the impulses lambda from Pinocchio's conic solver
   (:class:`~.physical.PinocchioConeSolver`, Coulomb cone mu_o = ``field.mu``);
4. xdot+ = v_free + M^-1 J^T lambda, x+ = x + h xdot+, z+ = z + h z'; then the
   controller's ``jump`` (if it has one) at (t + h, x+, xdot+, z+).

The samples at ``t_eval`` interpolate (x, xdot, z) linearly between the steps around
them; their contact force is that of the step that ends at or after the sample. The
:class:`~.record.ContactRecord`: ``contact_force`` (T, N) is each link's total contact
force (lambda / h) along its local +y [N] (the sign convention of the paper's f_c, so
the obstacle-aided controller and ``obstacle_summary`` read it unchanged), ``alpha`` its
sign, ``max_residual`` the solver's largest reported residual, ``max_penetration`` the
deepest capsule overlap (R + w - distance) at the steps [m], ``penetration_time`` the
time with an overlap above ``field.detach_tolerance``; there are no impact or detach
events in a time-stepping model (``impacts`` is empty, ``n_detaches`` 0).
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from ..controller import Measurements
from ..errors import RunBudgetError, SimulationError, StateError
from ..integration import _check_budget
from .geometry import link_segments
from .physical import (
    PhysicalContact,
    PinocchioConeSolver,
    capsule_contacts,
    contact_point_jacobian,
    delassus,
)
from .record import ContactRecord

__all__ = ["StepResult", "contact_step", "simulate_physical"]


class StepResult(NamedTuple):
    """One contact step.

    Attributes:
        xdot: The post-step velocity xdot+ (N+2,).
        force: Each link's contact force along its local +y (N,) [N] (lambda / h).
        force_world: Each link's contact force (N, 2) [N], WORLD.
        min_gap: Each link's smallest capsule gap (N,) [m] at the step's start.
        impulse: Per active contact (lambda_t, lambda_z, lambda_n) (m, 3) [N s].
        links: The active contacts' links (m,).
        residual: The solver's residual (0 without contacts).
        converged: Whether the solver met its tolerances (True without contacts).
    """

    xdot: np.ndarray
    force: np.ndarray
    force_world: np.ndarray
    min_gap: np.ndarray
    impulse: np.ndarray
    links: np.ndarray
    residual: float
    converged: bool


def contact_step(snake, solver: PinocchioConeSolver, field, x, v_free, M, h: float) -> StepResult:
    """Solve the step's contact impulses at x from the free velocity v_free (N+2,).

    Args:
        snake: The plant.
        solver: Pinocchio's cone solver (its params give w, baumgarte, activation).
        field: The :class:`~.obstacles.PegField`.
        x: State (N+2,) [rad, rad, m] at the step's start.
        v_free: Velocity without contact at the step's end (N+2,).
        M: Mass matrix at x (N+2, N+2), the paper's coordinates.
        h: Step [s].
    """
    params = solver.params
    n = snake.n_links
    seg = link_segments(snake, x)
    contacts, min_gap = capsule_contacts(
        seg, field.centres, field.radii, params.link_half_width, params.activation_distance
    )
    m = len(contacts.link)
    if m == 0:
        zero = np.zeros(n)
        return StepResult(v_free.copy(), zero, np.zeros((n, 2)), min_gap,
                          np.zeros((0, 3)), contacts.link, 0.0, True)  # fmt: skip
    J = contact_point_jacobian(snake, x, contacts)
    G, MinvJt = delassus(M, J)
    g = J @ v_free
    gap = contacts.gap
    push = np.maximum(params.correction_rate * gap, -params.max_correction_speed)
    g[2::3] += np.where(gap >= 0.0, gap / h, push)
    sol = solver.solve(G, g)
    lam = sol.impulse
    xdot = v_free + MinvJt @ lam.ravel()
    nrm = contacts.normal
    tan = np.column_stack([-nrm[:, 1], nrm[:, 0]])
    f_pair = (lam[:, 2, None] * nrm + lam[:, 0, None] * tan) / h
    force_world = np.zeros((n, 2))
    np.add.at(force_world, contacts.link, f_pair)
    e_y = np.column_stack([-seg.tangent[:, 1], seg.tangent[:, 0]])
    force = np.einsum("nd,nd->n", force_world, e_y)
    return StepResult(xdot, force, force_world, min_gap, lam, contacts.link,
                      sol.residual, sol.converged)  # fmt: skip


class _Loop:
    """The fixed-step loop: state, samples and the contact record's running figures."""

    def __init__(self, plant, controller, field, params, t_eval, opts):
        self.plant, self.controller, self.field = plant, controller, field
        self.params, self.t_eval, self.opts = params, t_eval, opts
        self.size = plant.n_links + 2
        self.reads = bool(controller.reads_measurements)
        self.solver = PinocchioConeSolver(plant, field.mu, params)
        self.held = Measurements(np.zeros(plant.n_links))
        self.samples: list[np.ndarray] = []
        self.forces: list[np.ndarray] = []
        self.max_residual = self.max_penetration = self.penetration_time = 0.0
        self.n_unconverged = 0
        self.n_steps = 0

    def control(self, t, x, xdot, z):
        if self.reads:
            return self.controller.control(t, x, xdot, z, measurements=self.held)
        return self.controller.control(t, x, xdot, z)

    def jump(self, t, x, xdot, z):
        if not self.controller.has_jump:
            return None
        if self.reads:
            return self.controller.jump(t, x, xdot, z, measurements=self.held)
        return self.controller.jump(t, x, xdot, z)

    def step(self, t, y, h):
        n = self.size
        x, xdot, z = y[:n], y[n : 2 * n], y[2 * n :]
        tau, z_dot = self.control(t, x, xdot, z)
        a_free = np.array(self.plant.forward_dynamics(x, xdot, tau))
        M = self.plant.dynamics_terms(x, xdot).mass_matrix.copy()
        res = contact_step(self.plant, self.solver, self.field, x, xdot + h * a_free, M, h)
        self.max_residual = max(self.max_residual, res.residual)
        self.n_unconverged += not res.converged
        depth = float(-res.min_gap.min())
        self.max_penetration = max(self.max_penetration, depth)
        if depth > self.field.detach_tolerance:
            self.penetration_time += h
        y_new = np.concatenate([x + h * res.xdot, res.xdot, z + h * np.asarray(z_dot)])
        if not np.all(np.isfinite(y_new)):
            raise SimulationError(f"simulation diverged at t = {t:.6g} s", t=float(t))
        self.held = Measurements(res.force)
        z_new = self.jump(t + h, y_new[:n], y_new[n : 2 * n], y_new[2 * n :])
        if z_new is not None:
            y_new[2 * n :] = np.asarray(z_new, dtype=float)
        return y_new, res.force

    def run(self, y0, t_final):
        o, te = self.opts, self.t_eval
        n_steps = max(1, math.ceil(t_final / self.params.time_step - 1e-9))
        h = t_final / n_steps
        clock = time.perf_counter()
        y, force, i = np.array(y0, dtype=float), np.zeros(self.plant.n_links), 0
        for k in range(n_steps):
            t = k * h
            y_new, force_new = self.step(t, y, h)
            self.n_steps += 1
            while i < len(te) and te[i] <= t + h * (1 + 1e-12):
                s = min(max((te[i] - t) / h, 0.0), 1.0)
                self.samples.append(y if s == 0.0 else (1 - s) * y + s * y_new)
                self.forces.append(force if s == 0.0 else force_new)
                i += 1
            y, force = y_new, force_new
            if o["progress"] is not None:
                o["progress"].update(t + h)
            if np.max(np.abs(y)) >= 1e8:
                raise SimulationError(f"simulation diverged at t = {t + h:.6g} s", t=t + h)
            _check_budget(self.n_steps, o["max_rhs"], t + h, t_final)
            if o["max_wall_time"] is not None and time.perf_counter() - clock > o["max_wall_time"]:
                raise RunBudgetError(
                    f"wall-time budget of {o['max_wall_time']:g} s exceeded at t = {t + h:.6g} s",
                    t=t + h,
                )
        while i < len(te):  # t_final itself
            self.samples.append(y)
            self.forces.append(force)
            i += 1


def simulate_physical(plant, controller, x0, xdot0, z0, t_final, t_eval, *, obstacles,
                      contact, max_rhs, max_wall_time, progress=None):  # fmt: skip
    """The run behind ``snake_pin.simulate(..., obstacles=field, contact=PhysicalContact())``
    (inputs checked there): returns (t, Y, ContactRecord, n_steps, n_unconverged).

    ``max_rhs`` bounds the number of steps (one controller and one dynamics evaluation
    each).

    Raises:
        ObstacleOverlapError, NarrowGapError: The field refused for this snake and x0
            (``PegField.check``, the paper's segment links).
        SimulationError: Divergence; RunBudgetError beyond the step or wall-time budget.
    """
    from .obstacles import PegField

    if not isinstance(obstacles, PegField):
        raise SimulationError(
            f"obstacles must be a snake_pin.contact.PegField, got {type(obstacles).__name__}"
        )
    if not isinstance(contact, PhysicalContact):
        raise SimulationError(
            f"contact must be a snake_pin.contact.PhysicalContact, got {type(contact).__name__}"
        )
    obstacles.check(plant, x0)
    opts = {"max_rhs": max_rhs, "max_wall_time": max_wall_time, "progress": progress}
    loop = _Loop(plant, controller, obstacles, contact, t_eval, opts)
    try:
        loop.run(np.concatenate([x0, xdot0, z0]), t_final)
    except StateError:
        raise SimulationError("simulation diverged (non-finite state or torque)") from None
    except SimulationError as exc:
        exc.n_rhs = loop.n_steps
        raise
    forces = np.array(loop.forces)
    record = ContactRecord(
        alpha=np.sign(forces).astype(np.int8),
        contact_force=forces,
        field=obstacles.describe(),
        max_residual=loop.max_residual,
        max_penetration=max(loop.max_penetration, 0.0),
        penetration_time=loop.penetration_time,
        n_detaches=0,
    )
    return np.asarray(t_eval, dtype=float), np.array(loop.samples), record, loop.n_steps, \
        loop.n_unconverged  # fmt: skip
