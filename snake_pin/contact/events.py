"""The hybrid plant's event functions (61)-(62) in the current mode, and their location.

After every accepted step the hybrid loop (:mod:`snake_pin.contact.hybrid`) evaluates them
at the step's end (one compiled call, :func:`.geometry.event_values`) and, where one crossed
its level, locates the first crossing on the solver's dense output by root finding.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ..errors import TwoSidedContactError
from .geometry import event_crossed, event_values

__all__ = ["EVENT_SLACK", "ROOT_XTOL", "Events"]

#: Event location tolerance [s].
ROOT_XTOL = 1e-13
#: An event function this close to its level is at it [m, or m/s x 1 s].
EVENT_SLACK = 1e-12


class Events:
    """The event functions (61)-(62) of the current mode, on states y."""

    def __init__(self, plant, field, n):
        self.plant, self.field, self.n = plant, field, n
        self.centres = np.ascontiguousarray(field.centres, dtype=float).reshape(-1, 2)
        self.radii = np.ascontiguousarray(field.radii, dtype=float).reshape(-1)
        self.tol = float(field.detach_tolerance)
        self.geo = plant._geometry
        self.half = 0.5 * np.asarray(plant.chain.lengths, dtype=float)

    def values(self, y, alpha):
        """(impact (N, K), detach (N,), gaps (N, K), sides (N, K)) at y: the event function
        values of :func:`~snake_pin.contact.geometry.event_values`; inactive entries are
        +-inf.

        As the paper: impacts (61) are those of free links, and a link in contact keeps its
        side alpha until it clears every peg by the tolerance (62).
        """
        n = self.n
        return event_values(y[:n], y[n : 2 * n], self.geo, self.half, self.centres,
                            self.radii, alpha, self.tol)  # fmt: skip

    def check_sides(self, t, gaps, sides, alpha):
        """Stop on a link that touches pegs on both of its sides, in a field with narrow gaps
        allowed (A4 broken by the user): one peg on its contact side within the detach
        tolerance and another inside the link's segment on the other side.

        A link rotated deep into its one peg, or the head gone into one end-on (Remark 12),
        sees that peg's centre cross its axis, so the peg reads as on its other side with
        none on its contact side: not two pegs, and the model goes on, as the paper's does
        (the link keeps alpha until it clears every peg), with the depth measured. In a
        field that keeps A4 a link reaches a second peg only that way, so it is not checked.
        """
        if not self.field.allow_narrow_gaps:
            return
        in_contact = alpha[:, None] != 0
        held = in_contact & (gaps <= self.tol) & (sides == alpha[:, None])
        other = in_contact & (gaps <= 0) & (sides == -alpha[:, None])
        bad = held.any(axis=1) & other.any(axis=1)
        if np.any(bad):
            link = int(np.flatnonzero(bad)[0])
            raise TwoSidedContactError(
                f"link {link + 1} (1-based) touches pegs on both of its sides (the field "
                f"allows gaps narrower than a link, A4)",
                t=float(t),
                links=(link,),
            )

    def locate(self, dense, t0, t1, alpha, start):
        """The first event in (t0, t1]: (t_e, "impact" | "detach", link) or None."""
        end = self.values(dense(t1), alpha)
        self.end, self.end_full = end[:2], end
        imp0, det0 = start
        if not event_crossed(imp0, det0, end[0], end[1]):
            return None
        cand = []
        for i, j in zip(*np.nonzero((end[0] < 0) & (imp0 >= 0)), strict=True):
            cand.append((self._root(dense, t0, t1, alpha, "impact", i, j), "impact", int(i)))
        for i in np.flatnonzero((end[1] > 0) & (det0 <= 0)):
            cand.append((self._root(dense, t0, t1, alpha, "detach", i, 0), "detach", int(i)))
        return min(cand) if cand else None

    def _root(self, dense, t0, t1, alpha, kind, i, j):
        def f(s):
            imp, det, _, _ = self.values(dense(s), alpha)
            return imp[i, j] if kind == "impact" else -det[i]

        f0 = f(t0)
        if not (f0 > 0):
            return t0
        # the crossing, then the first point past it (the event set is closed)
        r = brentq(f, t0, t1, xtol=ROOT_XTOL, rtol=4 * np.finfo(float).eps)
        return r if f(r) <= 0 else min(r + ROOT_XTOL, t1)
