"""The right-hand side :func:`snake_pin.simulate` integrates, in two compiled calls.

One evaluation of the closed loop y = [x, xdot, z] -> dy/dt needs Pinocchio's mass
matrix and nonlinear effects (``crba``, ``nonLinearEffects``) and arithmetic before and
after them. When the controller offers a compiled law on its own model and that model is
the plant object itself (the nominal case: :meth:`snake_pin.Controller.compiled_law`), or
on no model at all (a law that reads none of the terms, e.g. the serpenoid PD), the
evaluation crosses between Python and compiled code as few times as Pinocchio allows:

1. :func:`closed_loop_state`: Pinocchio's (q, v) of y (one compiled call);
2. ``pin.crba`` and ``pin.nonLinearEffects`` (two Pinocchio calls);
3. :func:`closed_loop_derivative`: the dynamics terms, the controller's law on them, the
   plant's accelerations from the same terms, dy and whether it is finite (one call).

A controller's law enters step 3 through numba's ``overload`` of :func:`controller_law`
for the type of its record (see ``snake_control.kernels`` for the path-following law), so
snake_pin calls it without importing the controller's package. The compiled entry points
are taken once per right-hand side (:func:`snake_pin.compile.entry_point`), which skips
numba's per-call type dispatch (microseconds with records as arguments): the arguments'
types are checked here once, and y's on each call.

Any other case (a controller without a compiled law, a separate model, an object that is
not a Snake as the plant), and any evaluation whose result is not finite, goes through the
general path: ``controller.control`` in Python, then ``plant.forward_dynamics``; that path
also raises the errors, with their messages.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pinocchio as pin
from numba import typeof, types

from .compile import compiled, entry_point, record_type
from .controller import Controller, Measurements
from .errors import SimulationError, StateError
from .kernels import dynamics_terms, forward_from_terms, stack_derivative
from .linearization import DynamicsTerms
from .pin_data import CRBA_CONVENTION
from .workspace import make_workspace, workspace_state

__all__ = [
    "MATRIX",
    "VECTOR",
    "ClosedLoopRHS",
    "closed_loop_derivative",
    "closed_loop_state",
    "closed_loop_torques",
    "controller_law",
    "law_workspace",
]

_F64 = np.dtype(np.float64)


def controller_law(law, t, x, xdot, z, terms):
    """A controller's compiled law: (tau (N-1,) [N m], z_dot) at time t [s] from the state
    (x, xdot), the controller's states z and its model's
    :class:`~snake_pin.linearization.DynamicsTerms` at (x, xdot).

    This Python body is never run: it is the point at which a controller registers the law
    of its record type with ``numba.extending.overload`` (as ``snake_control.kernels``
    does for ``PathFollowingLaw``), for :func:`closed_loop_derivative` to call.
    """
    raise NotImplementedError("controller_law is compiled only (register it with overload)")


@compiled
def closed_loop_state(y, ws):
    """Write Pinocchio's q and v of y = [x, xdot, z] into the workspace ``ws`` (see
    :mod:`snake_pin.workspace`); whether x and xdot are finite."""
    n = ws.geo.n_links + 2
    return workspace_state(y[:n], y[n : 2 * n], ws)


@compiled
def closed_loop_torques(t, y, M, nle, ws):
    """(x, xdot, tau, z_dot) of y = [x, xdot, z] from Pinocchio's M and nle at the q and v
    of :func:`closed_loop_state`: the dynamics terms (written into ``ws.terms``) and the
    controller's law of record ``ws.law`` on them (x, xdot are views of y)."""
    n = ws.geo.n_links + 2
    x = y[:n]
    xdot = y[n : 2 * n]
    z = y[2 * n :]
    dynamics_terms(M, nle, x, xdot, ws.geo, ws.tables, ws.terms)
    tau, z_dot = controller_law(ws.law, t, x, xdot, z, ws.terms)
    return x, xdot, tau, z_dot


@compiled
def closed_loop_derivative(t, y, M, nle, ws):
    """dy/dt of y = [x, xdot, z] and whether it is finite: :func:`closed_loop_torques`, then
    the plant's xddot from the same terms (the plant is the controller's model)."""
    _, xdot, tau, z_dot = closed_loop_torques(t, y, M, nle, ws)
    xddot = forward_from_terms(ws.terms, tau)
    return stack_derivative(xdot, xddot, z_dot)


@compiled
def _replace_law(ws, law):
    """Put the law record ``law`` (of the type of ``ws.law``) into the workspace ``ws``."""
    ws.law = law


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


class ClosedLoopRHS:
    """y = [x, xdot, z] -> dy/dt: the controller's torques, the PLANT's forward dynamics.

    Args:
        plant: The simulated robot (a Snake, or any object with ``n_links`` and
            ``forward_dynamics``).
        controller: The :class:`Controller`.
        progress: Optional object whose ``update(t)`` is called at every evaluation.

    Attributes:
        n_calls: The evaluations so far.
        fused: Whether evaluations take the two-call compiled path (module docstring).
    """

    def __init__(self, plant: Any, controller: Controller, progress=None):
        self.forward = plant.forward_dynamics
        self.progress = progress
        self.size = plant.n_links + 2
        self.n_calls = 0
        self._plant = plant
        self._fused: tuple | None = None
        self._law_key: tuple | None = None  # (model, record type, len(y)) of the fused law
        self._replace_law: Any = None  # _replace_law's entry point for the workspace
        self.switch(controller)

    def switch(self, controller: Controller) -> None:
        """Evaluate ``controller`` from now on (the same plant; ``n_calls`` carries on).

        When its compiled law has the model, the record type and the state size of the
        current fused law, only the workspace's law record is replaced: no new workspace
        or entry points (the Gymnasium environment's training mode switches to a new
        controller every control period). Otherwise the fused path is built anew, or
        dropped.
        """
        plant = self._plant
        self.control = with_measurements(controller.control, controller, plant.n_links)
        law = controller.compiled_law()
        old, fused = self._law_key, self._fused
        if law is None:
            self._fused = self._law_key = None
        else:
            n_y = 2 * self.size + len(controller.state_names)
            key = (law.model, record_type(law.record), n_y)
            if fused is not None and old is not None and key[0] is old[0] and key[1:] == old[1:]:
                self._replace_law(fused[-1], law.record)
            else:
                self._fused = _fused_parts(plant, controller)
                self._law_key = None if self._fused is None else key
                if self._fused is not None:
                    self._replace_law = entry_point(_replace_law, typeof(self._fused[-1]), key[1])
        self.fused = self._fused is not None

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        self.n_calls += 1
        fused = self._fused
        if fused is not None and y.__class__ is np.ndarray and y.dtype == _F64:
            state, derivative, shape, model, data, q, v, ws = fused
            if y.shape == shape and state(y, ws):
                M = pin.crba(model, data, q, CRBA_CONVENTION)
                nle = pin.nonLinearEffects(model, data, q, v)
                dy, finite = derivative(t, y, M, nle, ws)
                if finite:
                    if self.progress is not None:
                        self.progress.update(t)
                    return dy
        return self.general(t, y)

    def general(self, t: float, y: np.ndarray) -> np.ndarray:
        """One evaluation on the general path (Python controller, plant.forward_dynamics),
        which raises SimulationError (or the controller's error) with its message."""
        n = self.size
        x = y[:n]
        xdot = y[n : 2 * n]
        try:
            tau, z_dot = self.control(t, x, xdot, y[2 * n :])
            xddot = self.forward(x, xdot, tau)
        except StateError:  # a non-finite state or torque
            raise _not_finite(t, y, None) from None
        if self.progress is not None:
            self.progress.update(t)
        # y needs no check of its own: y0 is finite, and y stays finite as long as every
        # dy is
        dy, finite = stack_derivative(xdot, xddot, z_dot)
        if not finite:
            raise _not_finite(t, y, tau)
        return dy


def _fused_parts(plant: Any, controller: Controller) -> tuple | None:
    """The entry points and records of the two-call path, or None where it does not apply."""
    from .dynamics import Snake

    law = controller.compiled_law()
    if law is None or not isinstance(plant, Snake) or law.model not in (None, plant):
        return None
    n_y = 2 * plant.layout.size + len(controller.state_names)
    ws, q, v, state = law_workspace(plant, law.record)
    derivative = entry_point(closed_loop_derivative, types.float64, VECTOR, MATRIX, VECTOR,
                             typeof(ws))  # fmt: skip
    return state, derivative, (n_y,), plant.model, plant.data, q, v, ws


#: The numba types of the fused paths' arguments: y (any strides: checked per call) and
#: Pinocchio's M (a dense copy, C-ordered, symmetric: read the same either way).
VECTOR = types.Array(types.float64, 1, "A")
MATRIX = types.Array(types.float64, 2, "C")


def law_workspace(plant: Any, record: Any) -> tuple[Any, np.ndarray, np.ndarray, Any]:
    """(ws, q, v, state): a workspace of the Snake ``plant``'s records with its own terms
    and Pinocchio (q, v) buffers and the controller's law ``record``, and the entry point
    of :func:`closed_loop_state` for it (the first of a fused path's two compiled calls)."""
    q = np.array(plant._geometry.q_template)
    v = np.zeros(plant.model.nv)
    terms = DynamicsTerms.empty(plant.n_links)
    ws = make_workspace(plant._geometry, plant._tables, terms, q, v, record)
    return ws, q, v, entry_point(closed_loop_state, VECTOR, typeof(ws))


def with_measurements(method, controller: Controller, n_links: int):
    """``method`` (control or jump) as simulate calls it: with the plant's Measurements
    (zero contact forces: no obstacles) for a controller that reads them."""
    if not controller.reads_measurements:
        return method
    zeros = np.zeros(n_links)
    zeros.setflags(write=False)  # shared by every call: a controller cannot change it
    return functools.partial(method, measurements=Measurements(zeros))
