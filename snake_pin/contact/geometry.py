"""Contact geometry: link segments, their distances to the pegs, the side variable (32).

Link i occupies the segment L_i = {c_i + s t_i, s in [-l_i, l_i]} (31), c_i its CM, t_i its
unit tangent (local +x) and l_i half its length, all WORLD. The gap of link i to peg j is
dist(centre_j, L_i) - R_j [m]: <= 0 when they intersect (30)-(31).

The side of contact (32), read by ambiguity 7: alpha-tilde(i) = -sgn(n_i . r_ij), r_ij the
vector from the CM of link i to the centre of the peg j that intersects it (the nearest
such, by gap), n_i the link's local +y axis: a peg on the +y side gives alpha = -1 (the
force pushes the link along -y, away from the peg).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import kernels
from ..compile import compiled
from ..errors import ObstacleError
from ..kernels import link_kinematics

__all__ = [
    "EVENT_RANGE",
    "Segments",
    "check_pegs",
    "contact_side",
    "event_crossed",
    "event_values",
    "link_segments",
    "peg_gaps",
    "smallest",
]


class Segments(NamedTuple):
    """The links as segments, WORLD.

    Attributes:
        centre: CM positions (N, 2) [m].
        tangent: Unit tangents, local +x (N, 2) [-].
        half: Half lengths l_i (N,) [m].
        v_t: CM velocities along the tangent (N,) [m/s] (zeros without xdot).
        v_n: CM velocities along the normal, local +y (N,) [m/s] (zeros without xdot).
    """

    centre: np.ndarray
    tangent: np.ndarray
    half: np.ndarray
    v_t: np.ndarray
    v_n: np.ndarray


def link_segments(snake, x: np.ndarray, xdot: np.ndarray | None = None) -> Segments:
    """The segments of the links at x [rad, rad, m] (and their CM velocities at xdot).

    The CMs come from the Snake's compiled kinematics (the same geometry as Pinocchio's
    CM frames); each link is taken as the segment of its length centred on its CM.
    """
    x = np.ascontiguousarray(x, dtype=float)
    xd = np.zeros_like(x) if xdot is None else np.ascontiguousarray(xdot, dtype=float)
    _, _, E, c, cdot, _ = kernels.link_kinematics(x, xd, snake._geometry)
    local = cdot * E.conjugate()  # v_t + i v_n
    return Segments(
        centre=np.column_stack([c.real, c.imag]),
        tangent=np.column_stack([E.real, E.imag]),
        half=0.5 * np.asarray(snake.chain.lengths, dtype=float),
        v_t=local.real.copy(),
        v_n=local.imag.copy(),
    )


@compiled
def _pair_normal(rx, ry, tx, ty):
    """n_i . r and the side (32) -sgn(n_i . r) of the vector r = (rx, ry) from a link's CM
    to a peg's centre, n_i = (-t_y, t_x) the link's local +y."""
    normal = ry * tx - rx * ty
    return normal, -int(np.sign(normal))


@compiled
def _pair_gap(rx, ry, tx, ty, half, radius, normal):
    """dist(centre, L_i) - R [m] for r = (rx, ry) from the CM to the peg's centre, the
    link's tangent t, half length l and ``normal`` = n_i . r (:func:`_pair_normal`)."""
    along = rx * tx + ry * ty
    s = min(max(along, -half), half)
    return np.hypot(along - s, normal) - radius


@compiled
def _gaps(cx, cy, tx, ty, half, centres, radii):
    """(gaps (N, K) [m], sides (N, K) int64) of the segments (centre c, tangent t, half
    length) to the pegs: see :func:`peg_gaps`."""
    n, n_pegs = cx.shape[0], centres.shape[0]
    gaps = np.empty((n, n_pegs))
    sides = np.empty((n, n_pegs), dtype=np.int64)
    for i in range(n):
        for j in range(n_pegs):
            rx = centres[j, 0] - cx[i]
            ry = centres[j, 1] - cy[i]
            normal, sides[i, j] = _pair_normal(rx, ry, tx[i], ty[i])
            gaps[i, j] = _pair_gap(rx, ry, tx[i], ty[i], half[i], radii[j], normal)
    return gaps, sides


#: A (link, peg) pair whose peg's centre is farther than l_i + R_j + EVENT_RANGE from the
#: link's CM (so that the peg is more than this from every point of the link) is out of
#: the event functions' range [m]: its gap reads +inf. No link crosses it within one
#: solver step, and only the nearest pegs decide an event, a detachment, a side or a
#: depth.
EVENT_RANGE = 0.5


@compiled
def event_values(x, xdot, geo, half, centres, radii, alpha, detach_tolerance):
    """The event functions (61)-(62) at (x, xdot) in one pass (the hybrid plant's
    :class:`~snake_pin.contact.hybrid` events, called at every accepted step and root
    iteration): (impact (N, K) = max(gap, side v_n x 1 s) for free links, +inf for links in
    contact; detach (N,) = min_j gap - detach_tolerance for links in contact, -inf for
    free ones; gaps (N, K) [m], +inf beyond :data:`EVENT_RANGE`; sides (N, K)), alpha (N,)
    int64. Within the range the gaps are :func:`peg_gaps`', to the bit. A kernel: the
    shapes are not checked (the hybrid loop's are right by construction; from Python,
    use :func:`peg_gaps`)."""
    _, _, E, c, cdot, _ = link_kinematics(x, xdot, geo)
    v_n = (cdot * E.conjugate()).imag
    n, n_pegs = c.shape[0], centres.shape[0]
    impact = np.empty((n, n_pegs))
    detach = np.empty(n)
    gaps = np.empty((n, n_pegs))
    sides = np.empty((n, n_pegs), dtype=np.int64)
    for i in range(n):
        free = alpha[i] == 0
        cx, cy, tx, ty, l_i = c[i].real, c[i].imag, E[i].real, E[i].imag, half[i]
        lowest = np.inf
        for j in range(n_pegs):
            rx = centres[j, 0] - cx
            ry = centres[j, 1] - cy
            normal, sides[i, j] = _pair_normal(rx, ry, tx, ty)
            reach = l_i + radii[j] + EVENT_RANGE
            if rx * rx + ry * ry > reach * reach:
                g = np.inf
            else:
                g = _pair_gap(rx, ry, tx, ty, l_i, radii[j], normal)
            gaps[i, j] = g
            w = sides[i, j] * v_n[i]
            impact[i, j] = (g if (g >= w or g != g) else w) if free else np.inf  # np.maximum
            if g < lowest or g != g:
                lowest = g
        detach[i] = -np.inf if free else lowest - detach_tolerance
    return impact, detach, gaps, sides


@compiled
def event_crossed(impact0, detach0, impact1, detach1):
    """Whether an event function crossed its level between two states: an impact value
    from >= 0 to < 0, or a detach value from <= 0 to > 0 (the first test of the events'
    location, before any root finding)."""
    for i in range(impact1.shape[0]):
        for j in range(impact1.shape[1]):
            if impact1[i, j] < 0 and impact0[i, j] >= 0:
                return True
    for i in range(detach1.shape[0]):
        if detach1[i] > 0 and detach0[i] <= 0:
            return True
    return False


@compiled
def smallest(values):
    """The smallest entry of ``values`` (nan if one is, as ``np.min``)."""
    out = np.inf
    for v in values.ravel():
        if v != v:
            return v
        out = min(out, v)
    return out


def check_pegs(caller: str, centres, radii) -> None:
    """ObstacleError naming ``caller`` unless centres is (K, 2) and radii (K,)."""
    centres, radii = np.asarray(centres), np.asarray(radii)
    if centres.ndim != 2 or centres.shape[1] != 2 or radii.shape != (centres.shape[0],):
        raise ObstacleError(
            f"{caller} needs centres (K, 2) [m] and radii (K,) [m], got shapes "
            f"{centres.shape} and {radii.shape}"
        )


def peg_gaps(seg: Segments, centres: np.ndarray, radii: np.ndarray):
    """Gaps (N, K) [m] between the links and the pegs, and the sides (N, K) in {-1, 0, 1}.

    gap_ij = dist(centre_j, L_i) - R_j; side_ij = -sgn(n_i . (centre_j - c_i)) (32).

    Raises:
        ObstacleError: ``centres`` not (K, 2) or ``radii`` not (K,).
    """
    check_pegs("peg_gaps", centres, radii)

    def column(a):
        return np.ascontiguousarray(a, dtype=float)

    return _gaps(column(seg.centre[:, 0]), column(seg.centre[:, 1]), column(seg.tangent[:, 0]),
                 column(seg.tangent[:, 1]), column(seg.half), column(centres).reshape(-1, 2),
                 column(radii).reshape(-1))  # fmt: skip


def contact_side(snake, x, field, link: int) -> int:
    """alpha-tilde(link) of (32) (ambiguity 7): the side of the peg that intersects the link
    (the deepest one), or of the nearest peg (by gap) if none does.

    Args:
        snake: The Snake.
        x: State (N+2,) [rad, rad, m].
        field: The :class:`PegField`.
        link: The link, 0-based (tail first).

    Returns:
        -1 or +1 (0 only if the peg centre lies on the link's axis).
    """
    seg = link_segments(snake, np.asarray(x, dtype=float))
    gaps, sides = peg_gaps(seg, field.centres, field.radii)
    j = int(np.argmin(gaps[link]))
    return int(sides[link, j])
