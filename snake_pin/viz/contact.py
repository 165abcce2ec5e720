"""Pegs and contact forces in the viewers: what a hybrid run's contact record draws.

A trajectory with a :class:`snake_pin.contact.ContactRecord` (``traj.contact``) shows

* its pegs: cylinders of each peg's radius standing on the plane z = 0 at the peg centres
  (WORLD), :data:`PEG_RGBA` grey, ``0.5 * max(link length)`` tall (meshcat), or discs
  (video);
* per frame, the contact force on each link in contact as an arrow from the link's CM along
  the force: the link's normal n_i = (-sin theta_i, cos theta_i) (local +y, WORLD) times
  sgn(f_c,i), of length ``force_scale * |f_c,i|`` [m], ``force_scale`` in [m/N]
  (default :data:`DEFAULT_FORCE_SCALE`: 1 cm per 10 N). f_c,i is the record's signed force
  along local +y (the paper's alpha_i lambda_j(i)), linearly interpolated between the
  record's samples at the frame's simulated time, like the states.

A trajectory without a record is drawn exactly as before (no peg, no arrow object).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import StateError, ViewerError

__all__ = [
    "DEFAULT_FORCE_SCALE",
    "FORCE_RGBA",
    "PEG_RGBA",
    "ContactFrames",
    "ForceArrows",
    "check_force_scale",
    "contact_frames",
    "force_arrows",
]

#: Default length of a force arrow per newton [m/N] (0.1 m for 100 N).
DEFAULT_FORCE_SCALE = 1e-3
#: Largest force scale accepted [m/N] (1 km per newton: a typo, not a choice).
MAX_FORCE_SCALE = 1e3
#: Colour of the pegs (RGBA, 0..1).
PEG_RGBA = (0.45, 0.45, 0.48, 1.0)
#: Colour of the contact-force arrows (RGBA, 0..1).
FORCE_RGBA = (0.84, 0.10, 0.12, 1.0)


class ContactFrames(NamedTuple):
    """The contact overlay of a replay, at its frames.

    Attributes:
        centres: Peg centres (P, 2) [m], WORLD.
        radii: Peg radii (P,) [m].
        forces: Signed contact force f_c per frame and link (K, N) [N] along each link's
            local +y (0 without contact).
        scale: Arrow length per newton [m/N].
    """

    centres: np.ndarray
    radii: np.ndarray
    forces: np.ndarray
    scale: float

    @property
    def links(self) -> np.ndarray:
        """The links (0-based) in contact at some frame: the ones that get an arrow."""
        return np.flatnonzero(np.any(self.forces != 0.0, axis=0))


class ForceArrows(NamedTuple):
    """The force arrows of one frame, one row per link, WORLD.

    Attributes:
        origin: Arrow tails, the link CMs (N, 2) [m].
        direction: Unit directions of the forces (N, 2) [-] (the link normal times
            sgn(f_c); the link normal where f_c = 0).
        angle: Angle of ``direction`` from the world x-axis (N,) [rad].
        length: Arrow lengths scale * |f_c| (N,) [m] (0: no arrow).
    """

    origin: np.ndarray
    direction: np.ndarray
    angle: np.ndarray
    length: np.ndarray


def check_force_scale(scale) -> float:
    """``scale`` [m/N] as a float in (0, :data:`MAX_FORCE_SCALE`].

    Raises:
        ViewerError: Not a number, NaN, infinite, <= 0 or too large.
    """
    not_a_number = f"must be a number [m/N], got {scale!r}"
    if isinstance(scale, (bool, np.bool_, str, bytes)):
        raise _force_scale_error(not_a_number)
    try:
        s = float(scale)
    except (TypeError, ValueError):
        raise _force_scale_error(not_a_number) from None
    if not (0.0 < s <= MAX_FORCE_SCALE):  # written so that NaN fails
        raise _force_scale_error(f"must be > 0 and <= {MAX_FORCE_SCALE:g} [m/N], got {scale!r}")
    return s


def _force_scale_error(reason: str) -> ViewerError:
    return ViewerError(f"force_scale {reason}", "force_scale", reason)


def _record_field(contact):
    """The PegField of a record's ``field`` description (ObstacleError if malformed)."""
    from ..contact.obstacles import PegField

    return PegField.from_description(contact.field)


def contact_frames(contact, times, sim_times, n_links: int, force_scale) -> ContactFrames | None:
    """The pegs and the per-frame forces of ``contact`` (None: no record, nothing drawn).

    Args:
        contact: A :class:`~snake_pin.contact.ContactRecord` or None.
        times: The trajectory's sample times (T,) [s], increasing (checked by the caller).
        sim_times: Simulated times of the frames (K,) [s].
        n_links: Number of links N.
        force_scale: Arrow length per newton [m/N], see :func:`check_force_scale`.

    Raises:
        ViewerError: Bad force_scale.
        StateError: The record's contact_force is not a finite (T, N) array.
        ObstacleError: The record's field is not a valid PegField description.
    """
    scale = check_force_scale(force_scale)
    if contact is None:
        return None
    try:
        f = np.asarray(contact.contact_force, dtype=float)
    except (TypeError, ValueError):
        raise StateError("the contact record's contact_force must be numeric [N]") from None
    if f.shape != (len(times), n_links):
        raise StateError(
            f"the contact record's contact_force must have shape (T, N) = "
            f"({len(times)}, {n_links}), one row per sample, got {f.shape}"
        )
    if not np.all(np.isfinite(f)):
        raise StateError("the contact record's contact_force must be finite [N]")
    field = _record_field(contact)
    forces = np.column_stack([np.interp(sim_times, times, f[:, i]) for i in range(n_links)])
    return ContactFrames(field.centres, field.radii, forces, scale)


def force_arrows(snake, x, forces, scale: float) -> ForceArrows:
    """The force arrows at state ``x`` for the signed forces ``forces`` (N,) [N].

    Args:
        snake: The :class:`snake_pin.Snake`.
        x: State (N+2,) ``[q_1..q_N-1, theta_N, p_x, p_y]`` [rad, m].
        forces: Signed contact force f_c per link (N,) [N] along local +y.
        scale: Arrow length per newton [m/N] (checked).
    """
    s = check_force_scale(scale)
    f = np.asarray(forces, dtype=float).reshape(snake.n_links)
    theta = snake.link_angles(x)
    normal = np.column_stack([-np.sin(theta), np.cos(theta)])
    sign = np.where(f < 0.0, -1.0, 1.0)
    direction = normal * sign[:, None]
    angle = np.arctan2(direction[:, 1], direction[:, 0])
    return ForceArrows(snake.link_positions(x), direction, angle, s * np.abs(f))


def _peg_height(snake) -> float:
    """Height of the drawn peg cylinders [m]: half the longest link."""
    return 0.5 * float(np.max(snake.link_lengths))


def _arrow_height(snake) -> float:
    """Height z of the force arrows [m]: half way up the pegs, above the default links
    (the generated URDFs' links are 0.3 link lengths thick, centred on z = 0)."""
    return 0.5 * _peg_height(snake)


def _unit_arrow_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A flat arrow of length 1 along +x from the origin in the plane z = 0: (vertices (7, 3),
    triangles (3, 3)); scaled by (length, width, 1) it is an arrow of that length, see
    :func:`_arrow_scale`."""
    shaft, head, tip = 0.06, 0.2, 0.65  # half widths and where the head begins [-]
    vertices = np.array(
        [
            [0.0, -shaft, 0.0],
            [tip, -shaft, 0.0],
            [tip, shaft, 0.0],
            [0.0, shaft, 0.0],
            [tip, -head, 0.0],
            [1.0, 0.0, 0.0],
            [tip, head, 0.0],
        ],
        dtype=np.float32,
    )
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]], dtype=np.uint32)
    return vertices, faces


def _arrow_scale(snake, length: float) -> list[float]:
    """The (x, y, z) scale of the unit arrow for an arrow ``length`` [m] long: its width
    grows with the length up to a quarter of the longest link, then stays; 1e-9 for a zero
    length (a hidden arrow: meshcat cannot decompose a zero scale)."""
    sx = max(float(length), 1e-9)
    return [sx, min(sx, 0.25 * float(np.max(snake.link_lengths))), 1.0]


def _peg_objects(centres: np.ndarray, radii: np.ndarray, height: float):
    """(geometry, material, pose 4x4) of each peg's meshcat cylinder: radius r_j, ``height``
    [m] tall, standing on z = 0 at centre_j (WORLD)."""
    import meshcat.geometry as mg

    material = mg.MeshLambertMaterial(color=_rgb_int(PEG_RGBA))
    upright = np.eye(4)  # meshcat's cylinder axis is its local y: turn it onto z
    upright[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
    for c, r in zip(centres, radii, strict=True):
        pose = upright.copy()
        pose[:3, 3] = [c[0], c[1], 0.5 * height]
        yield mg.Cylinder(height, radius=float(r)), material, pose


def _arrow_object():
    """(geometry, material) of the meshcat unit force arrow (:func:`_unit_arrow_mesh`)."""
    import meshcat.geometry as mg

    vertices, faces = _unit_arrow_mesh()
    return (
        mg.TriangularMeshGeometry(vertices, faces),
        mg.MeshBasicMaterial(color=_rgb_int(FORCE_RGBA)),
    )


def _rgb_int(rgba) -> int:
    """0xRRGGBB of an RGBA (0..1) colour."""
    r, g, b = (min(255, max(0, int(round(float(c) * 255)))) for c in list(rgba)[:3])
    return (r << 16) | (g << 8) | b


def _scale_label(scale: float) -> str:
    """The legend's text for the arrow scale, e.g. ``"contact force (1 cm = 5 N)"``."""
    newtons_per_cm = 0.01 / scale
    text = f"{newtons_per_cm:.4g}"
    return f"contact force (1 cm = {text} N)"
