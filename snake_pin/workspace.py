"""One compiled argument for all of a snake's records: the workspace the kernels are called with.

A kernel called from Python unboxes each argument, and a NamedTuple record field by field:
the 17 fields of :class:`snake_pin.kernels.Geometry` cost about 1.1 us a call on this
machine (loaded), more than the arithmetic of a paper robot's evaluation. A
:class:`Workspace` (a numba structref) holds the records and the scratch arrays of one
Snake (and, for the closed loop, the controller's law record) by reference; it unboxes as
one pointer (about 0.1 us). Python keeps its own references to the same arrays (q and v,
which Pinocchio reads, and the DynamicsTerms, which the Snake returns): the kernels write
into them in place.

The wrappers below are the kernels as the Snake and the closed loop call them; each is
called through its entry point for the workspace's type (:func:`snake_pin.compile.entry_point`).
"""

from __future__ import annotations

from typing import Any

from numba import types
from numba.experimental import structref
from numba.extending import overload

from .compile import compiled
from .kernels import (
    dynamics_terms,
    forward_from_terms,
    generalized_force,
    root_configuration,
    root_velocity,
)

__all__ = [
    "Workspace",
    "make_workspace",
    "workspace_force",
    "workspace_forward",
    "workspace_state",
    "workspace_terms",
]


@structref.register
class WorkspaceType(types.StructRef):
    """The numba type of a :class:`Workspace` (its fields' types)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class Workspace(structref.StructRefProxy):
    """A snake's records for the kernels: ``geo`` (Geometry), ``tables``
    (EnvironmentTables), ``terms`` (DynamicsTerms), ``q`` and ``v`` (Pinocchio's
    configuration and velocity scratch) and ``law`` (a controller's record, or 0). Built
    by :func:`make_workspace`; opaque to Python."""


structref.define_boxing(WorkspaceType, Workspace)


def _new_workspace(geo, tables, terms, q, v, law):
    raise NotImplementedError("compiled only")


@overload(_new_workspace)
def _new_workspace_overload(geo, tables, terms, q, v, law):
    fields = [("geo", geo), ("tables", tables), ("terms", terms), ("q", q), ("v", v),
              ("law", law)]  # fmt: skip
    workspace_type = WorkspaceType(fields)

    def new(geo, tables, terms, q, v, law):
        ws = structref.new(workspace_type)
        ws.geo = geo
        ws.tables = tables
        ws.terms = terms
        ws.q = q
        ws.v = v
        ws.law = law
        return ws

    return new


@compiled
def _make(geo, tables, terms, q, v, law):
    return _new_workspace(geo, tables, terms, q, v, law)


def make_workspace(geo, tables, terms, q, v, law: Any = 0) -> Workspace:
    """The :class:`Workspace` of these records (held by reference, not copied)."""
    return _make(geo, tables, terms, q, v, law)


@compiled
def workspace_state(x, xdot, ws):
    """Pinocchio's q and v of (x, xdot) into ``ws.q``, ``ws.v``; whether x, xdot are finite."""
    cos_phi, sin_phi, finite = root_configuration(x, xdot, ws.geo, ws.q)
    root_velocity(x, xdot, cos_phi, sin_phi, ws.geo, ws.v)
    return finite


@compiled
def workspace_terms(M, nle, x, xdot, ws):
    """:func:`snake_pin.kernels.dynamics_terms` into ``ws.terms``."""
    dynamics_terms(M, nle, x, xdot, ws.geo, ws.tables, ws.terms)


@compiled
def workspace_forward(ws, tau):
    """:func:`snake_pin.kernels.forward_from_terms` on ``ws.terms``."""
    return forward_from_terms(ws.terms, tau)


@compiled
def workspace_force(x, xdot, ws):
    """:func:`snake_pin.kernels.generalized_force` of ``ws``'s environment."""
    return generalized_force(x, xdot, ws.geo, ws.tables)
