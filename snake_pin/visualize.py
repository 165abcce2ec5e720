"""Meshcat visualisation of a snake: live viewer, replays and self-contained HTML export.

Two ways to look at a snake, both built on Pinocchio's
:class:`pinocchio.visualize.MeshcatVisualizer` and the visual geometry of the
snake's URDF (boxes or cylinders with the URDF material colours: green body
links, orange head; meshes for a foreign URDF):

* :class:`SnakeViewer`: a live viewer. By default it starts a meshcat server
  (a ``python -m meshcat.servers.zmqserver`` subprocess, owned by the viewer
  and killed by :meth:`SnakeViewer.close`, at the end of a ``with`` block or at
  interpreter exit) and prints the URL to open in a browser. Pass
  ``zmq_url=...`` to use a server started separately (``meshcat-server``), or
  ``viewer=offline_visualizer()`` to record the scene in memory with no server
  at all (what the tests and :func:`export_html` do).
* :func:`export_html`: one self-contained HTML file that replays a trajectory
  in any browser, with no server and no network: the meshcat viewer script
  (``main.min.js``, shipped with the meshcat package) is inlined and the scene
  and animation are embedded as base64 msgpack commands decoded synchronously
  by the page (no ``fetch``, no URL is loaded). The export never starts a
  server: it records into an :class:`OfflineWindow`.

Scripts and the browser:
    A live viewer only shows something once a browser has opened its URL, and
    the server dies with the script. Call :func:`wait_for_browser` after
    creating the viewer (and, if you like, at the end of the script): it prints
    the URL and waits for Enter (or ``timeout`` seconds); with no interactive
    standard input (CI, pipes) and no timeout it returns at once, so it never
    hangs a batch run::

        viewer = SnakeViewer(snake)
        wait_for_browser(viewer, timeout=None)   # Enter once the page is open
        viewer.play(times, xs)

World frame: the snake moves in the plane z = 0 (x to the right, y up in the
top-down view); lengths are in metres, angles in radians, times in seconds.
"""

from __future__ import annotations

import base64
import math
import os
import select
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import MeshError, OptionalDependencyError, SnakePinError, StateError

__all__ = [
    "BODY_RGBA",
    "HEAD_RGBA",
    "MeshError",
    "OfflineWindow",
    "SnakeViewer",
    "export_html",
    "offline_visualizer",
    "resample_trajectory",
    "wait_for_browser",
]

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


# ----------------------------------------------------------------------------
# optional dependency
# ----------------------------------------------------------------------------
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


# ----------------------------------------------------------------------------
# a server-less meshcat window
# ----------------------------------------------------------------------------
class _Node:
    __slots__ = ("children", "object", "properties", "transform", "animation")

    def __init__(self):
        self.children: dict[str, _Node] = {}
        self.object = None
        self.properties: list[dict] = []
        self.transform = None
        self.animation = None

    def walk(self):
        yield self
        for child in self.children.values():
            yield from child.walk()


def _split(path: str) -> list[str]:
    return [p for p in path.split("/") if p]


class OfflineWindow:
    """A meshcat window that records the scene in memory instead of sending it to a server.

    It stands in for ``meshcat.visualizer.ViewerWindow``: wrap it in
    ``meshcat.Visualizer(window=OfflineWindow())`` (or call
    :func:`offline_visualizer`) and every ``set_object``, ``set_transform``,
    ``set_property``, ``set_animation`` and ``delete`` is kept in a scene tree,
    exactly as the meshcat server keeps it, so that :meth:`get_scene` (hence
    ``Visualizer.static_html()``) returns a self-contained page. No process,
    socket or port is involved.

    Attributes:
        web_url: Always None (there is no server to browse to).
    """

    web_url = None
    zmq_url = None
    server_proc = None

    def __init__(self):
        self._tree = _Node()

    # -- the ViewerWindow interface ------------------------------------
    def send(self, command) -> None:
        """Record one meshcat command (anything with a ``lower()`` giving a command dict)."""
        data = command.lower()
        kind = data["type"]
        path = _split(data.get("path", ""))
        if kind == "delete":
            if not path:
                self._tree = _Node()
            else:
                parent = self._find(path[:-1])
                parent.children.pop(path[-1], None)
            return
        node = self._find(path)
        if kind == "set_object":
            node.object = data
            node.properties = []
        elif kind == "set_transform":
            node.transform = data
        elif kind == "set_property":
            node.properties.append(data)
        elif kind == "set_animation":
            node.animation = data
        else:
            raise SnakePinError(f"OfflineWindow: unsupported meshcat command {kind!r}")

    def get_scene(self, title: str = "snake_pin") -> str:
        """The recorded scene as one self-contained HTML page (see :func:`export_html`)."""
        return _scene_html(self.commands(), title=title)

    def open(self):
        """No browser to open: a no-op (there is no server)."""
        return self

    def wait(self) -> str:
        """Nothing to wait for: returns at once."""
        return "ok"

    def connect_zmq(self) -> None:
        """No socket: a no-op."""

    def get_image(self):
        """Not available: there is no browser rendering the scene."""
        raise SnakePinError("an offline meshcat window cannot capture images (no browser)")

    # -- inspection -----------------------------------------------------
    def _find(self, path, create: bool = True) -> _Node | None:
        node = self._tree
        for name in path:
            if name not in node.children:
                if not create:
                    return None
                node.children[name] = _Node()
            node = node.children[name]
        return node

    def commands(self) -> list[dict]:
        """The recorded command dicts in the order a browser replays them (depth first)."""
        out = []
        for node in self._tree.walk():
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def object(self, path: str) -> dict | None:
        """The ``set_object`` command recorded at ``path`` (e.g. ``"/meshcat/snake"``), or None."""
        node = self._find(_split(path), create=False)
        return None if node is None else node.object

    def transform(self, path: str) -> np.ndarray | None:
        """The 4x4 homogeneous transform last set at ``path``, or None if never set."""
        node = self._find(_split(path), create=False)
        if node is None or node.transform is None:
            return None
        # meshcat sends matrix.T.flatten(): column-major, as three.js reads it
        return np.array(node.transform["matrix"], dtype=float).reshape(4, 4).T

    def properties(self, path: str) -> dict:
        """The properties set at ``path``, ``{name: last value}``."""
        node = self._find(_split(path), create=False)
        if node is None:
            return {}
        return {p["property"]: p["value"] for p in node.properties}

    def animation(self) -> dict | None:
        """The recorded ``set_animation`` command, or None."""
        return self._tree.animation


def offline_visualizer():
    """A ``meshcat.Visualizer`` backed by an :class:`OfflineWindow` (no server, no network).

    Returns:
        The visualizer; its ``window`` attribute is the :class:`OfflineWindow`
        and its ``static_html()`` gives a self-contained page.

    Raises:
        OptionalDependencyError: meshcat is not installed.
    """
    meshcat, _ = _import_meshcat()
    return meshcat.Visualizer(window=OfflineWindow())


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{mainminjs}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  // meshcat commands (msgpack, base64), replayed synchronously in order.
  var commands = [
{commands}
  ];
  for (var i = 0; i < commands.length; i++) {{
    var raw = atob(commands[i]);
    var bytes = new Uint8Array(raw.length);
    for (var j = 0; j < raw.length; j++) bytes[j] = raw.charCodeAt(j);
    viewer.handle_command_bytearray(bytes);
  }}
}})();
</script>
</body>
</html>
"""


def _scene_html(commands: list[dict], title: str = "snake_pin") -> str:
    meshcat, umsgpack = _import_meshcat()
    js_path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    try:
        mainminjs = js_path.read_text(encoding="utf-8")
    except OSError as exc:
        raise OptionalDependencyError("meshcat", "viz") from exc
    encoded = ",\n".join(
        '"' + base64.b64encode(umsgpack.packb(c)).decode("ascii") + '"' for c in commands
    )
    safe_title = title.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return _PAGE.format(title=safe_title, mainminjs=mainminjs, commands=encoded)


# ----------------------------------------------------------------------------
# trajectories
# ----------------------------------------------------------------------------
def _check_states(xs, width: int) -> np.ndarray:
    try:
        x = np.asarray(xs, dtype=float)
    except (TypeError, ValueError):
        raise StateError("xs must be a numeric array") from None
    if x.ndim != 2 or x.shape[1] != width or x.shape[0] == 0:
        raise StateError(
            f"xs must have shape (T, {width}) (x = [q_1..q_N-1, theta_N, p_x, p_y] per row), "
            f"got shape {x.shape}"
        )
    if not np.all(np.isfinite(x)):
        raise StateError("xs must be finite")
    return x


def _check_times_states(times, xs, width: int | None = None):
    try:
        t = np.asarray(times, dtype=float)
        x = np.asarray(xs, dtype=float)
    except (TypeError, ValueError):
        raise StateError("times and xs must be numeric arrays") from None
    if t.ndim != 1 or t.size == 0:
        raise StateError(f"times must be a non-empty 1-D array [s], got shape {t.shape}")
    if x.ndim != 2 or x.shape[0] != t.size:
        raise StateError(
            f"xs must have shape (len(times), state size) = ({t.size}, ...), got shape {x.shape}"
        )
    if width is not None and x.shape[1] != width:
        raise StateError(
            f"xs must have {width} columns (x = [q_1..q_N-1, theta_N, p_x, p_y]), "
            f"got shape {x.shape}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise StateError("times and xs must be finite")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise StateError("times must be strictly increasing")
    return t, x


def resample_trajectory(times, xs, fps: float = 30.0, speed: float = 1.0):
    """Resample a trajectory to a fixed frame rate by linear interpolation.

    Frame k is shown at wall-clock time ``k / fps`` and shows the state at
    simulated time ``times[0] + speed * k / fps``. A last frame at the final
    time ``times[-1]`` is appended when it does not fall on the frame grid (its
    wall time is then not a multiple of ``1 / fps``).

    Args:
        times: Sample times (T,) [s], strictly increasing.
        xs: States (T, n), one row per sample (any width).
        fps: Frame rate [1/s] > 0.
        speed: Playback speed > 0 (2.0 plays twice as fast as real time).

    Returns:
        ``(wall_times, sim_times, frames)``: wall-clock frame times (K,) [s]
        from 0, the simulated times (K,) [s] and the interpolated states (K, n).

    Raises:
        StateError: Shapes do not match, non-finite values or times not increasing.
        ValueError: fps or speed not a positive finite number.
    """
    t, x = _check_times_states(times, xs)
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be > 0 [1/s], got {fps}")
    if not (np.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be > 0, got {speed}")
    duration = (t[-1] - t[0]) / speed  # wall-clock [s]
    n = int(math.floor(duration * fps + 1e-9)) + 1
    wall = np.arange(n) / fps
    if duration - wall[-1] > 1e-9 / fps:
        wall = np.append(wall, duration)
    sim = t[0] + speed * wall
    sim[-1] = min(sim[-1], t[-1])
    frames = np.column_stack([np.interp(sim, t, x[:, j]) for j in range(x.shape[1])])
    return wall, sim, frames


def _theta_ref_series(theta_ref, times, sim_times) -> np.ndarray | None:
    """theta_ref (scalar or one value per sample) at the frame times [rad]."""
    if theta_ref is None:
        return None
    ref = np.asarray(theta_ref, dtype=float)
    if ref.ndim == 0:
        if not np.isfinite(ref):
            raise StateError(f"theta_ref must be finite, got {theta_ref}")
        return np.full(len(sim_times), float(ref))
    if ref.shape != (len(times),) or not np.all(np.isfinite(ref)):
        raise StateError(
            f"theta_ref must be one angle [rad] or one per sample, shape ({len(times)},); "
            f"got shape {ref.shape}"
        )
    return np.interp(sim_times, times, np.unwrap(ref))


def _vec2(value, name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise StateError(f"{name} must be two numbers, got {value!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise StateError(f"{name} must be two finite numbers, got {value!r}")
    return arr


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _rot_z(angle: float, translation) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(angle), math.sin(angle)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = translation
    return T


# ----------------------------------------------------------------------------
# geometry
# ----------------------------------------------------------------------------
def _default_package_dirs(snake) -> list[str]:
    """The URDF's folder and its ancestors (up to 5 levels): ``package://NAME/...``
    resolves when NAME sits in one of them (ROS and example-robot-data layouts)."""
    source = Path(str(getattr(snake, "source", "")))
    if source.suffix and source.is_file():
        d = source.resolve().parent
        return [str(p) for p in [d, *d.parents][:6]]
    return []


def _visual_model(snake, package_dirs) -> pin.GeometryModel:
    """The visual GeometryModel of the snake's URDF (raises MeshError on a missing mesh)."""
    if package_dirs is None:
        dirs = _default_package_dirs(snake)
    elif isinstance(package_dirs, (str, os.PathLike)):
        dirs = [str(package_dirs)]
    else:
        dirs = [str(p) for p in package_dirs]
    try:
        return pin.buildGeomFromUrdfString(
            snake.model, snake.snake_model.urdf_text, pin.GeometryType.VISUAL, package_dirs=dirs
        )
    except (ValueError, RuntimeError, OSError) as exc:
        raise MeshError(
            f"cannot load the visual geometry of {snake.source}: {exc} "
            f"(searched package_dirs={dirs or 'none'}; pass package_dirs=[...] with the "
            "folder(s) holding the meshes or the ROS packages they refer to)",
            name=str(exc),
        ) from None


def _line(points_xy, color: int, segments: bool = False, z: float = _LINE_Z):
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


# ----------------------------------------------------------------------------
# the viewer
# ----------------------------------------------------------------------------
class SnakeViewer:
    """Show a :class:`snake_pin.Snake` in meshcat, with its path, CM trace and heading.

    Args:
        snake: The snake (its ``model`` and the URDF in ``snake.snake_model.urdf_text``).
        viewer: An existing ``meshcat.Visualizer`` to draw into, e.g.
            :func:`offline_visualizer` for a server-less, in-memory scene. None
            (default) creates one: it connects to ``zmq_url`` if given, else
            starts a meshcat server subprocess that this object owns and kills
            in :meth:`close`.
        open: Open the viewer URL in the default web browser.
        zmq_url: ZMQ URL of a running meshcat server (``meshcat-server``
            prints it), used only when ``viewer`` is None. Connecting blocks
            until that server answers.
        package_dirs: Folder(s) where Pinocchio looks for the URDF's meshes
            (``package://`` and relative paths). None: the URDF file's folder
            and its two parents, when the snake was loaded from a file.

    Raises:
        OptionalDependencyError: meshcat is not installed (``pip install 'snake-pin[viz]'``).
        MeshError: A visual mesh cannot be found or loaded.

    Attributes:
        snake: The snake shown.
        viz: The ``pinocchio.visualize.MeshcatVisualizer``.
        viewer: The ``meshcat.Visualizer``.
        visual_model: The visual ``pin.GeometryModel``.
        node_names: Meshcat path (relative to the viewer root) of each visual
            geometry, in the order of ``visual_model.geometryObjects``.
    """

    def __init__(
        self, snake, viewer=None, open: bool = False, zmq_url: str | None = None, package_dirs=None
    ):
        meshcat, _ = _import_meshcat()
        from pinocchio.visualize import MeshcatVisualizer

        self.snake = snake
        self.visual_model = _visual_model(snake, package_dirs)
        self._owns_server = viewer is None and zmq_url is None
        if viewer is None:
            viewer = meshcat.Visualizer(zmq_url=zmq_url)
        self.viewer = viewer
        try:
            self.viz = MeshcatVisualizer(snake.model, None, self.visual_model)
            self.viz.initViewer(viewer=viewer, open=open)
            self._load_model()
            self.node_names = [
                self.viz.getViewerNodeName(g, pin.GeometryType.VISUAL)
                for g in self.visual_model.geometryObjects
            ]
            self.viewer["/Background"].set_property("top_color", _BACKGROUND[0])
            self.viewer["/Background"].set_property("bottom_color", _BACKGROUND[1])
            self._heading_length = None
            self.display(snake.straight_state())
        except BaseException:
            self.close()
            raise

    def _load_model(self) -> None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            self.viz.loadViewerModel(rootNodeName=_ROOT)
        for w in caught:
            text = str(w.message)
            if any(
                key in text
                for key in ("Error while loading", "not supported", "Unknown mesh", "Unsupported")
            ):
                raise MeshError(
                    f"meshcat cannot display the visual geometry of {self.snake.source}: {text}",
                    name=text,
                )
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)

    # -- lifecycle ------------------------------------------------------
    def close(self) -> None:
        """Kill the meshcat server this viewer started (if any) and close its socket."""
        window = getattr(getattr(self, "viewer", None), "window", None)
        if not getattr(self, "_owns_server", False) or window is None:
            return
        proc = getattr(window, "server_proc", None)
        if proc is not None and proc.poll() is None:
            proc.kill()
        if proc is not None:
            proc.wait()
            for stream in (proc.stdout, proc.stderr):
                if stream is not None:
                    stream.close()
        sock = getattr(window, "zmq_socket", None)
        if sock is not None and not sock.closed:
            sock.close(linger=0)
        self._owns_server = False

    def __enter__(self) -> SnakeViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def url(self) -> str | None:
        """The URL to open in a browser, or None for an offline (server-less) viewer."""
        return self.viewer.url()

    def static_html(self) -> str:
        """The current scene as a self-contained HTML page."""
        return self.viewer.static_html()

    # -- drawing ----------------------------------------------------------
    def geometry_placements(self, x) -> list[np.ndarray]:
        """World poses (4x4) of the visual geometries at state x, as displayed.

        Args:
            x: Paper state (N+2,) ``[q_1..q_N-1, theta_N, p_x, p_y]`` [rad, m].

        Returns:
            One homogeneous transform per geometry (order of :attr:`node_names`),
            mesh scale not included.
        """
        q, _ = self.snake.to_pinocchio(x)
        pin.forwardKinematics(self.snake.model, self.viz.data, q)
        pin.updateGeometryPlacements(
            self.snake.model, self.viz.data, self.visual_model, self.viz.visual_data
        )
        return [M.homogeneous.copy() for M in self.viz.visual_data.oMg]

    def display(self, x) -> None:
        """Show the snake at the paper state x.

        Args:
            x: State (N+2,) ``[q_1..q_N-1, theta_N, p_x, p_y]`` [rad, m].

        Raises:
            StateError: x has the wrong length or non-finite entries.
        """
        q, _ = self.snake.to_pinocchio(x)
        self.viz.display(q)

    def draw_path(self, point=(0.0, 0.0), direction=(1.0, 0.0), length: float = 20.0) -> None:
        """Draw the desired straight path as a line.

        Args:
            point: A point of the path (p_x, p_y) [m]; the segment drawn is centred on it.
            direction: Direction of the path (any length, not zero).
            length: Length of the segment drawn [m].

        Raises:
            StateError: point or direction not two finite numbers, or direction zero.
        """
        p0 = _vec2(point, "point")
        d = _vec2(direction, "direction")
        norm = float(np.linalg.norm(d))
        if norm < 1e-12:
            raise StateError("direction must not be zero")
        if not (np.isfinite(length) and length > 0):
            raise StateError(f"length must be > 0 [m], got {length}")
        d = d / norm
        ends = [p0 - 0.5 * length * d, p0 + 0.5 * length * d]
        self.viewer[f"{_OVERLAYS}/path"].set_object(_line(ends, _PATH_COLOR))

    def draw_cm_trace(self, xs) -> None:
        """Draw the polyline of the CM positions p of a trajectory.

        Args:
            xs: States (T, N+2), one per row [rad, m].

        Raises:
            StateError: xs is not a (T, N+2) finite array.
        """
        x = _check_states(xs, self.snake.layout.size)
        pts = x[:, self.snake.layout.p]
        if len(pts) == 1:
            pts = np.vstack([pts, pts])
        self.viewer[f"{_OVERLAYS}/cm_trace"].set_object(_line(pts, _TRACE_COLOR))

    def heading_transform(self, x, theta_ref: float) -> np.ndarray:
        """Pose (4x4) of the heading arrow: at the head CM, rotated by theta_ref about z."""
        head = self.snake.link_positions(x)[-1]
        return _rot_z(float(theta_ref), [head[0], head[1], _LINE_Z])

    def draw_heading(self, x, theta_ref: float, length: float = 0.3) -> None:
        """Draw an arrow from the head CM in the head's reference direction theta_ref.

        Args:
            x: State (N+2,) [rad, m].
            theta_ref: Reference heading of the head [rad] (from the world x-axis).
            length: Arrow length [m].

        Raises:
            StateError: x is invalid or theta_ref not finite.
        """
        if not np.isfinite(theta_ref):
            raise StateError(f"theta_ref must be finite, got {theta_ref}")
        node = self.viewer[f"{_OVERLAYS}/heading"]
        if self._heading_length != length:
            node.set_object(_line(_arrow_points(length), _HEADING_COLOR, segments=True, z=0.0))
            self._heading_length = length
        node.set_transform(self.heading_transform(x, theta_ref))

    def set_camera(self, target, position) -> None:
        """Look at ``target`` from ``position`` (world frame [m]); the mouse orbits ``target``.

        meshcat 0.3.2's orbit controls always look at (and orbit around) the
        browser scene's origin, so the snake's scene (this viewer's root node)
        and meshcat's grid are shifted by ``-target`` to bring ``target``
        there; poses set by :meth:`display` stay in world coordinates relative
        to that root.

        Args:
            target: Point looked at (3,) [m].
            position: Camera position (3,) [m].
        """
        target = np.asarray(target, dtype=float).reshape(3)
        offset = np.asarray(position, dtype=float).reshape(3) - target
        if not (np.all(np.isfinite(target)) and np.all(np.isfinite(offset))):
            raise StateError("camera target and position must be finite")
        if np.linalg.norm(offset) < 1e-9:
            raise StateError("camera position must differ from its target")
        shift = _translation(-target)
        self.viewer.set_transform(shift)
        self.viewer["/Grid"].set_transform(shift)
        # the camera sits in meshcat's y-up "rotated" frame: (x, y, z)_world -> (x, z, -y)
        local = [float(offset[0]), float(offset[2]), float(-offset[1])]
        self.viewer["/Cameras/default/rotated/<object>"].set_property("position", local)

    def play(self, times, xs, speed: float = 1.0, theta_ref=None, fps: float = 30.0) -> int:
        """Replay a trajectory in real time (times ``speed``), resampled to ``fps``.

        Blocks for about ``(times[-1] - times[0]) / speed`` seconds.

        Args:
            times: Sample times (T,) [s], strictly increasing.
            xs: States (T, N+2) [rad, m].
            speed: Playback speed (> 0; 2.0 is twice real time).
            theta_ref: None, one reference heading [rad] or one per sample (T,):
                drawn as an arrow at the head (see :meth:`draw_heading`).
            fps: Frame rate [1/s].

        Returns:
            The number of frames shown.

        Raises:
            StateError: xs is not (len(times), N+2) or times not increasing.
        """
        t, x = _check_times_states(times, xs, self.snake.layout.size)
        wall, sim, frames = resample_trajectory(t, x, fps=fps, speed=speed)
        ref = _theta_ref_series(theta_ref, t, sim)
        start = time.perf_counter()
        for k, xk in enumerate(frames):
            delay = start + wall[k] - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            self.display(xk)
            if ref is not None:
                self.draw_heading(xk, ref[k])
        return len(frames)


def wait_for_browser(viewer, timeout: float | None = None, stream=None) -> bool:
    """Print the viewer URL and wait until the user is ready (Enter) or ``timeout`` passes.

    Use it in scripts so they neither hang nor exit (killing the meshcat
    server) before someone has opened the page. It does not wait for a browser
    to connect (meshcat keeps the scene and sends it to a browser that opens
    the URL later).

    * ``timeout=None``: wait for Enter on an interactive standard input; with
      no interactive input (CI, a pipe, ``/dev/null``) return at once.
    * ``timeout=T``: wait at most T seconds [s]; Enter ends the wait earlier
      when standard input is interactive.

    Args:
        viewer: A :class:`SnakeViewer` or a ``meshcat.Visualizer``.
        timeout: Longest wait [s], or None (see above).
        stream: Where to print (default ``sys.stdout``).

    Returns:
        True if Enter was pressed, False otherwise.
    """
    out = sys.stdout if stream is None else stream
    url = viewer.url()
    if url is None:
        print("meshcat viewer is offline (no server, no URL); nothing to wait for", file=out)
        return False
    stdin = sys.stdin
    interactive = stdin is not None and hasattr(stdin, "isatty") and stdin.isatty()
    if timeout is None:
        print(f"meshcat viewer: open {url}", file=out)
        if not interactive:
            return False
        print("press Enter to continue...", file=out, flush=True)
        try:
            stdin.readline()
        except (EOFError, OSError, ValueError):
            return False
        return True
    timeout = max(0.0, float(timeout))
    print(f"meshcat viewer: open {url} (continuing in {timeout:g} s)", file=out, flush=True)
    if interactive:
        try:
            ready, _, _ = select.select([stdin], [], [], timeout)
        except (OSError, ValueError):  # e.g. no select() on this stream
            time.sleep(timeout)
            return False
        if ready:
            stdin.readline()
            return True
        return False
    time.sleep(timeout)
    return False


# ----------------------------------------------------------------------------
# HTML export
# ----------------------------------------------------------------------------
def _link_ends(snake, x) -> np.ndarray:
    """Both ends of every link at state x, (2N, 2) [m] (CM -+ half the link length)."""
    cm = snake.link_positions(x)
    theta = snake.link_angles(x)
    half = 0.5 * snake.link_lengths[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    return np.vstack([cm - half, cm + half])


def _camera_plan(ends: np.ndarray, cm_xy: np.ndarray, width: float, camera):
    """(mode, target, distance) of the export camera.

    Args:
        ends: Link end points per frame (K, 2N, 2) [m].
        cm_xy: CM per frame (K, 2) [m].
        width: Margin added around the snake [m].
        camera: "auto", "fit" or "follow".
    """
    margin = 1.3
    pts = ends.reshape(-1, 2)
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


def export_html(
    snake,
    times,
    xs,
    path,
    fps: float = 30.0,
    theta_ref=None,
    path_line=((0.0, 0.0), (1.0, 0.0)),
    camera="auto",
    *,
    speed: float = 1.0,
    cm_trace: bool = True,
    loop: bool = True,
    heading_length: float = 0.3,
    path_length: float = 20.0,
    package_dirs=None,
    title: str | None = None,
) -> Path:
    """Write a replay of a trajectory as ONE self-contained HTML file.

    The page is meshcat's viewer with the scene and a keyframe animation of
    every link's geometry (position and orientation at each frame) embedded;
    it plays at once in any WebGL browser, from ``file://``, with no server
    and no network access (nothing is fetched). The meshcat controls (top
    right, "Open Controls" > Animations) pause, scrub and change the speed.
    No meshcat server is started: the scene is recorded by an
    :class:`OfflineWindow`.

    Args:
        snake: The :class:`snake_pin.Snake`.
        times: Sample times (T,) [s], strictly increasing.
        xs: States (T, N+2) ``[q_1..q_N-1, theta_N, p_x, p_y]`` [rad, m].
        path: Output file (``.html``); its folder must exist.
        fps: Frame rate of the animation [1/s] (the trajectory is resampled
            by linear interpolation, see :func:`resample_trajectory`).
        theta_ref: None, one reference heading [rad] or one per sample (T,):
            an arrow from the head CM in that direction, animated.
        path_line: ``(point, direction)`` of the desired straight path, drawn
            as a line of ``path_length`` [m] centred on ``point``; None for none.
        camera: ``"fit"``: fixed, framing the whole motion (centred on the
            bounding box of the links over all frames); ``"follow"``: moves with the
            CM, framing the snake; ``"auto"`` (default): ``"fit"`` unless the
            motion is so long that the snake would look small, then
            ``"follow"``; or ``(target, position)``, two 3-vectors [m] in the
            world frame. The view is from above, tilted 25 degrees towards -y
            (x to the right), framed for a 4:3 window.
        speed: Playback speed (> 0; 2.0 is twice real time).
        cm_trace: Draw the CM trajectory as a polyline.
        loop: Repeat the animation forever; False plays it once.
        heading_length: Length of the heading arrow [m].
        path_length: Length of the path line drawn [m].
        package_dirs: Mesh folders, as for :class:`SnakeViewer`.
        title: Page title (default: ``"snake_pin replay"``).

    Returns:
        The path written.

    Raises:
        OptionalDependencyError: meshcat is not installed.
        StateError: xs is not (len(times), N+2), times not increasing, bad theta_ref.
        MeshError: A visual mesh cannot be loaded.
    """
    _import_meshcat()
    from meshcat.animation import Animation

    t, x = _check_times_states(times, xs, snake.layout.size)
    wall, sim, frames = resample_trajectory(t, x, fps=fps, speed=speed)
    ref = _theta_ref_series(theta_ref, t, sim)
    if isinstance(camera, str) and camera not in _CAMERAS:
        raise ValueError(f"camera must be one of {_CAMERAS} or (target, position), got {camera!r}")

    sv = SnakeViewer(snake, viewer=offline_visualizer(), package_dirs=package_dirs)
    vis = sv.viewer
    vis["/Axes"].set_property("visible", False)
    sv.display(frames[0])
    if path_line is not None:
        point, direction = path_line
        sv.draw_path(point, direction, length=path_length)
    if cm_trace:
        sv.draw_cm_trace(x)
    if ref is not None:
        sv.draw_heading(frames[0], ref[0], length=heading_length)

    ends = np.array([_link_ends(snake, f) for f in frames])  # (K, 2N, 2)
    cm_xy = frames[:, snake.layout.p]
    width = float(np.max(snake.link_lengths)) * 0.3
    if isinstance(camera, str):
        mode, target, dist = _camera_plan(ends, cm_xy, width, camera)
        sv.set_camera(target, target + _eye_offset(dist))
    else:
        mode = "fixed"
        target, position = camera
        sv.set_camera(target, position)

    anim = Animation(default_framerate=fps)
    nodes = sv.node_names
    for k, xk in enumerate(frames):
        placements = sv.geometry_placements(xk)
        with anim.at_frame(vis, float(wall[k] * fps)) as frame:
            for name, T in zip(nodes, placements, strict=True):
                _animate_pose(frame[name], T)
            if ref is not None:
                _animate_pose(frame[f"{_OVERLAYS}/heading"], sv.heading_transform(xk, ref[k]))
            if mode == "follow":  # keep the CM at the orbit centre (see set_camera)
                shift = _translation([-cm_xy[k, 0], -cm_xy[k, 1], 0.0])
                _animate_pose(frame, shift)
                _animate_pose(frame["/Grid"], shift)
    if len(frames) > 1:  # a one-frame clip has zero duration: show the static scene
        vis.set_animation(anim, play=True, repetitions=math.inf if loop else 1)

    html = vis.window.get_scene(title=title or "snake_pin replay")
    out = Path(path)
    out.write_text(html, encoding="utf-8")
    return out
