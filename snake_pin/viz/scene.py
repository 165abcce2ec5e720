"""Shared scene helpers: colours, the meshcat import, lines, arrows, poses and the camera plan.

World frame: the snake moves in the plane z = 0 (x to the right, y up in the
top-down view); lengths are in metres, angles in radians.
"""

from __future__ import annotations

import contextlib
import math
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import OptionalDependencyError, OutputError, StateError, ViewerError

__all__ = ["BODY_RGBA", "HEAD_RGBA"]

#: Colour of the body links in the generated URDFs (RGBA, 0..1).
BODY_RGBA = (0.15, 0.55, 0.25, 1.0)
#: Colour of the head link in the generated URDFs (RGBA, 0..1).
HEAD_RGBA = (0.85, 0.35, 0.10, 1.0)

_ROOT = "snake"  # pinocchio's root node: geometry at /meshcat/snake/visuals/<name>
_OVERLAYS = "overlays"
_LINE_Z = 0.002  # [m] height of the drawn lines, just above meshcat's grid (z = 0)
_PATH_COLOR = 0x2F5FBF  # blue
_TRACE_COLOR = 0x202020  # near black
_HEADING_COLOR = 0x8E24AA  # purple
_BACKGROUND = ([0.97, 0.97, 0.97], [0.78, 0.78, 0.80])  # top, bottom (light grey)
_FOV_Y = math.radians(75.0)  # meshcat's default perspective camera
_ASPECT = 4.0 / 3.0  # window aspect ratio assumed when framing the camera
_TILT = math.radians(25.0)  # camera tilt from the vertical (0: straight down)
_CAMERAS = ("auto", "fit", "follow")


def _import_meshcat():
    """Import meshcat (and its submodules) or raise OptionalDependencyError."""
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import umsgpack
    except ImportError:
        raise OptionalDependencyError("meshcat", "viz") from None
    return meshcat, umsgpack


def _vec2(value, name: str) -> np.ndarray:
    """value as two finite floats (raises StateError)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise StateError(f"{name} must be two numbers, got {value!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise StateError(f"{name} must be two finite numbers, got {value!r}")
    return arr


def _path_points(points, name: str = "path points", error: type[Exception] = StateError):
    """A desired path as a finite (M, 2) polyline, M >= 2 [m]; ``error`` (naming ``name``)
    otherwise: StateError for the viewer, ViewerError for the video."""
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} must be an (M, 2) array [m], got {points!r}") from None
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.all(np.isfinite(pts)):
        raise error(f"{name} must be at least two finite points (M, 2) [m], got shape {pts.shape}")
    return pts


def _translation(p) -> np.ndarray:
    """4x4 pose translating by p (3,) [m]."""
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _rot_z(angle: float, translation) -> np.ndarray:
    """4x4 pose rotating by ``angle`` [rad] about z, then translating by (3,) [m]."""
    T = np.eye(4)
    c, s = math.cos(angle), math.sin(angle)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = translation
    return T


def _line(points_xy, color: int, segments: bool = False, z: float = _LINE_Z):
    """A meshcat line (or line segments) through points (n, 2) [m] at height z."""
    import meshcat.geometry as mg

    pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    position = np.vstack([pts.T, np.full(len(pts), z)]).astype(np.float32)
    geometry = mg.PointsGeometry(position)
    material = mg.LineBasicMaterial(color=color, linewidth=2.0)
    return (mg.LineSegments if segments else mg.Line)(geometry, material)


def _arrow_points(length: float) -> np.ndarray:
    """Segments (pairs of points) of an arrow along +x from the origin [m]."""
    head = 0.25 * length
    return np.array(
        [
            [0.0, 0.0],
            [length, 0.0],
            [length, 0.0],
            [length - head, 0.4 * head],
            [length, 0.0],
            [length - head, -0.4 * head],
        ]
    )


def _camera_distance(width: float, height: float) -> float:
    """Distance [m] at which a (width x height) [m] patch fills the default view."""
    tan_y = math.tan(_FOV_Y / 2)
    tan_x = tan_y * _ASPECT
    return max(width / (2 * tan_x), height / (2 * tan_y), 0.05)


def _eye_offset(distance: float) -> np.ndarray:
    """Camera position relative to its target: above, tilted towards -y [m]."""
    return distance * np.array([0.0, -math.sin(_TILT), math.cos(_TILT)])


def _link_ends(snake, x) -> np.ndarray:
    """Both ends of every link at state x, (2N, 2) [m]: tail ends, then head ends.

    Row i is link i's CM minus half its length along theta_i, row N + i the CM plus it.
    """
    cm = snake.link_positions(x)
    theta = snake.link_angles(x)
    half = 0.5 * snake.link_lengths[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    return np.vstack([cm - half, cm + half])


def _camera_plan(ends: np.ndarray, cm_xy: np.ndarray, width: float, camera, path_xy=None):
    """(mode, target, distance) of the export camera.

    Args:
        ends: Link end points per frame (K, 2N, 2) [m].
        cm_xy: CM per frame (K, 2) [m].
        width: Margin added around the snake [m].
        camera: "auto", "fit" or "follow".
        path_xy: Points of the drawn path (M, 2) [m] in the world frame, or None: "fit"
            frames them too (a circle or a way-point course the run only begins).
    """
    margin = 1.3
    pts = ends.reshape(-1, 2)
    if path_xy is not None:
        pts = np.vstack([pts, np.asarray(path_xy, dtype=float).reshape(-1, 2)])
    lo = pts.min(axis=0) - width
    hi = pts.max(axis=0) + width
    fit_d = margin * _camera_distance(*(hi - lo))
    radius = float(np.max(np.linalg.norm(ends - cm_xy[:, None, :], axis=2))) + width
    follow_d = margin * _camera_distance(2 * radius, 2 * radius)
    if camera == "auto":
        camera = "fit" if fit_d <= 2.0 * follow_d else "follow"
    if camera == "fit":
        return "fit", np.append(0.5 * (lo + hi), 0.0), fit_d
    return "follow", np.append(cm_xy[0], 0.0), follow_d


def _animate_pose(frame_node, T: np.ndarray) -> None:
    """Key the position and orientation of a pose (4x4) into a meshcat animation frame.

    Same keys as ``AnimationFrameVisualizer.set_transform`` (three.js
    quaternion order x, y, z, w), with Pinocchio's faster quaternion.
    """
    quat = pin.Quaternion(np.ascontiguousarray(T[:3, :3])).coeffs()  # x, y, z, w
    frame_node.set_property("position", "vector3", T[:3, 3].tolist())
    frame_node.set_property("quaternion", "quaternion", quat.tolist())


@contextlib.contextmanager
def _output_errors(out: Path) -> Iterator[None]:
    """Failures writing the output file ``out`` name ``out``, not the hidden temporary file
    beside it that is really written (and removed) by :func:`snake_pin.io.atomic_output`.

    An OSError (ENOSPC, EACCES, EROFS, ...) is raised again, same errno (and class), with
    ``filename`` = ``out``; a video encoder that stops (ffmpeg's exit status, or the broken
    pipe to it) is a ViewerError naming ``out``.
    """
    try:
        yield
    except OutputError:  # snake_pin.io named the user's file already
        raise
    except BrokenPipeError:
        raise ViewerError(f"cannot write {out}: the video encoder stopped early") from None
    except subprocess.CalledProcessError as exc:
        raise ViewerError(
            f"cannot write {out}: the video encoder failed (exit status {exc.returncode}; "
            "a full disk or an unwritable folder?)"
        ) from None
    except OSError as exc:
        if exc.errno is None:
            raise OSError(f"cannot write {out}: {exc}") from None
        raise OSError(exc.errno, exc.strerror, str(out)) from None  # its subclass, by errno
