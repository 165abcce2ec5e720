"""The live meshcat viewer of a snake (:class:`SnakeViewer`) and :func:`wait_for_browser`.

By default a :class:`SnakeViewer` starts a meshcat server (meshcat's bridge in a
subprocess, see :mod:`snake_pin.viz.server`: listening on 127.0.0.1 unless
``host`` says otherwise, owned by the viewer and killed by
:meth:`SnakeViewer.close`, at the end of a ``with`` block, at interpreter exit or
when the viewer's process dies, even by SIGKILL) and prints the URL to open in a
browser. Pass ``zmq_url=...`` to use a
server started separately (``meshcat-server``), or
``viewer=offline_visualizer()`` to record the scene in memory with no server
at all (what the tests and :func:`snake_pin.viz.export_html` do).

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
"""

from __future__ import annotations

import select
import sys
import time
import warnings

import numpy as np
import pinocchio as pin

from ..errors import MeshError, StateError, ViewerError
from .contact import (
    DEFAULT_FORCE_SCALE,
    _arrow_height,
    _arrow_object,
    _arrow_scale,
    _peg_height,
    _peg_objects,
    contact_frames,
    force_arrows,
)
from .meshes import _visual_model
from .scene import (
    _BACKGROUND,
    _HEADING_COLOR,
    _LINE_Z,
    _OVERLAYS,
    _PATH_COLOR,
    _ROOT,
    _TRACE_COLOR,
    _arrow_points,
    _import_meshcat,
    _line,
    _path_points,
    _rot_z,
    _translation,
    _vec2,
)
from .server import DEFAULT_HOST, _kill, check_host, start_server
from .timing import _check_states, _check_times_states, _theta_ref_series, resample_trajectory

__all__ = ["SnakeViewer", "wait_for_browser"]


class SnakeViewer:
    """Show a :class:`snake_pin.Snake` in meshcat, with its path, CM trace and heading.

    Args:
        snake: The snake (its ``model`` and the URDF in ``snake.chain.urdf_text``).
        viewer: An existing ``meshcat.Visualizer`` to draw into, e.g.
            :func:`offline_visualizer` for a server-less, in-memory scene. None
            (default) creates one: it connects to ``zmq_url`` if given, else
            starts a meshcat server subprocess that this object owns and kills
            in :meth:`close`.
        open: Open the viewer URL in the default web browser.
        zmq_url: ZMQ URL of a running meshcat server (``meshcat-server``
            prints it), used only when ``viewer`` is None. Connecting blocks
            until that server answers.
        package_dirs: Package root folder(s) for the URDF's ``package://``
            meshes (also allowed for relative and absolute paths). None: the
            folder of the URDF file the snake was loaded from and its two
            parents (none for a snake rebuilt from a trajectory's record). Every
            mesh must resolve inside the URDF's folder, these roots or the
            package's own folders (see :mod:`snake_pin.viz.meshes`).
        host: Interface the web server of the meshcat server started here listens
            on (an IP address or ``"localhost"``): ``"127.0.0.1"`` (default) is this
            machine only, ``"0.0.0.0"`` every interface (anyone who can reach the
            machine sees the scene). Used only when a server is started.

    Raises:
        OptionalDependencyError: meshcat is not installed (``pip install 'snake-pin[viz]'``).
        MeshError: A visual mesh cannot be found or loaded, or resolves
            outside the URDF's folder and package roots.
        ViewerError: ``host`` is not an address, or the server does not start.

    Attributes:
        snake: The snake shown.
        viz: The ``pinocchio.visualize.MeshcatVisualizer``.
        viewer: The ``meshcat.Visualizer``.
        visual_model: The visual ``pin.GeometryModel``.
        node_names: Meshcat path (relative to the viewer root) of each visual
            geometry, in the order of ``visual_model.geometryObjects``.
    """

    def __init__(
        self,
        snake,
        viewer=None,
        open: bool = False,
        zmq_url: str | None = None,
        package_dirs=None,
        host: str = DEFAULT_HOST,
    ):
        meshcat, _ = _import_meshcat()
        from pinocchio.visualize import MeshcatVisualizer

        self.snake = snake
        self._owns_server = viewer is None and zmq_url is None
        if self._owns_server:
            check_host(host)
        self.visual_model = _visual_model(snake, package_dirs)
        if viewer is None:
            viewer = start_server(host) if zmq_url is None else meshcat.Visualizer(zmq_url=zmq_url)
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
            self._heading_length: float | None = None
            self._force_nodes: set[int] = set()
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
        if proc is not None:
            _kill(proc)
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
        self.draw_path_xy([p0 - 0.5 * length * d, p0 + 0.5 * length * d])

    def draw_path_xy(self, points) -> None:
        """Draw the desired path as the polyline through ``points`` (any path: a line's
        ends, a circle's or a spline's samples, way-points), replacing the one drawn.

        Args:
            points: At least two finite points (M, 2) [m], WORLD.

        Raises:
            StateError: points is not a finite (M, 2) array with M >= 2.
        """
        self.viewer[f"{_OVERLAYS}/path"].set_object(_line(_path_points(points), _PATH_COLOR))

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

    def draw_pegs(self, field) -> None:
        """Draw the pegs of a :class:`snake_pin.contact.PegField`, replacing those drawn.

        Each peg is a grey cylinder of its radius standing on the plane z = 0 at its
        centre (WORLD), half the longest link tall, at ``overlays/pegs/<index>``.

        Raises:
            ViewerError: ``field`` is not a PegField.
        """
        from ..contact.obstacles import PegField

        if not isinstance(field, PegField):
            raise ViewerError(f"draw_pegs takes a PegField, got {type(field).__name__}")
        self._draw_pegs(field.centres, field.radii)

    def _draw_pegs(self, centres: np.ndarray, radii: np.ndarray) -> None:
        """Peg cylinders at centres (P, 2) [m] WORLD with radii (P,) [m]."""
        node = self.viewer[f"{_OVERLAYS}/pegs"]
        node.delete()
        for j, (geometry, material, pose) in enumerate(
            _peg_objects(centres, radii, _peg_height(self.snake))
        ):
            node[str(j)].set_object(geometry, material)
            node[str(j)].set_transform(pose)

    def _force_node(self, link: int):
        """The arrow node of ``link`` (0-based), its unit arrow created on first use."""
        node = self.viewer[f"{_OVERLAYS}/contact_forces/link_{link}"]
        if link not in self._force_nodes:
            node.set_object(*_arrow_object())
            self._force_nodes.add(link)
        return node

    def force_pose(self, origin, angle: float) -> np.ndarray:
        """Pose (4x4, no scale) of a force arrow: at ``origin`` (2,) [m] WORLD, at the arrow
        height (a quarter of the longest link above z = 0), rotated by ``angle`` [rad]."""
        return _rot_z(float(angle), [origin[0], origin[1], _arrow_height(self.snake)])

    def draw_contact_forces(self, x, forces, scale: float = DEFAULT_FORCE_SCALE) -> None:
        """Draw the contact force on each link as an arrow from its CM (see
        :mod:`snake_pin.viz.contact`): along the link normal times sgn(f_c), of length
        ``scale * |f_c|`` [m]; a link with f_c = 0 shows none (its arrow, once drawn, is
        shrunk to 1e-9 m).

        Args:
            x: State (N+2,) [rad, m].
            forces: Signed contact force per link (N,) [N] along its local +y (a row of
                ``traj.contact.contact_force``).
            scale: Arrow length per newton [m/N], > 0.

        Raises:
            ViewerError: Bad scale.
            StateError: x invalid or forces not N finite numbers.
        """
        f = np.asarray(forces, dtype=float)
        if f.shape != (self.snake.n_links,) or not np.all(np.isfinite(f)):
            raise StateError(f"forces must be {self.snake.n_links} finite numbers [N]")
        arrows = force_arrows(self.snake, x, f, scale)
        for i in sorted(self._force_nodes | set(np.flatnonzero(f != 0.0).tolist())):
            node = self._force_node(i)
            length = float(arrows.length[i])
            scaled = self.force_pose(arrows.origin[i], arrows.angle[i])
            scaled[:3, :3] *= _arrow_scale(self.snake, length)
            node.set_transform(scaled)  # f_c = 0: shrunk to 1e-9 m, not hidden (see html)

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

        Raises:
            ViewerError: Not two finite 3-vectors, or position equal to target.
        """
        try:
            target = np.asarray(target, dtype=float).reshape(3)
            offset = np.asarray(position, dtype=float).reshape(3) - target
        except (TypeError, ValueError):
            raise ViewerError(
                f"camera target and position must be 3-vectors [m], got {target!r}, {position!r}"
            ) from None
        if not (np.all(np.isfinite(target)) and np.all(np.isfinite(offset))):
            raise ViewerError("camera target and position must be finite")
        if np.linalg.norm(offset) < 1e-9:
            raise ViewerError("camera position must differ from its target")
        shift = _translation(-target)
        self.viewer.set_transform(shift)
        self.viewer["/Grid"].set_transform(shift)
        # the camera sits in meshcat's y-up "rotated" frame: (x, y, z)_world -> (x, z, -y)
        local = [float(offset[0]), float(offset[2]), float(-offset[1])]
        self.viewer["/Cameras/default/rotated/<object>"].set_property("position", local)

    def play(
        self,
        times,
        xs,
        speed: float = 1.0,
        theta_ref=None,
        fps: float = 30.0,
        *,
        contact=None,
        force_scale: float = DEFAULT_FORCE_SCALE,
    ) -> int:
        """Replay a trajectory in real time (times ``speed``), resampled to ``fps``.

        Blocks for about ``(times[-1] - times[0]) / speed`` seconds.

        Args:
            times: Sample times (T,) [s], strictly increasing.
            xs: States (T, N+2) [rad, m].
            speed: Playback speed (> 0; 2.0 is twice real time).
            theta_ref: None, one reference heading [rad] or one per sample (T,):
                drawn as an arrow at the head (see :meth:`draw_heading`).
            fps: Frame rate [1/s].
            contact: The run's :class:`~snake_pin.contact.ContactRecord`
                (``traj.contact``) or None: its pegs are drawn, and at each frame the
                contact forces as arrows (:meth:`draw_contact_forces`).
            force_scale: Arrow length per newton [m/N], > 0.

        Returns:
            The number of frames shown.

        Raises:
            StateError: xs is not (len(times), N+2), times not increasing, or the
                record's forces not (len(times), N).
            ViewerError: fps, speed or force_scale out of range, or more than
                :data:`~snake_pin.viz.timing.MAX_FRAMES` frames.
        """
        t, x = _check_times_states(times, xs, self.snake.layout.size)
        wall, sim, frames = resample_trajectory(t, x, fps=fps, speed=speed)
        ref = _theta_ref_series(theta_ref, t, sim)
        cf = contact_frames(contact, t, sim, self.snake.n_links, force_scale)
        if cf is not None:
            self._draw_pegs(cf.centres, cf.radii)
        start = time.perf_counter()
        for k, xk in enumerate(frames):
            delay = start + wall[k] - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            self.display(xk)
            if ref is not None:
                self.draw_heading(xk, ref[k])
            if cf is not None:
                self.draw_contact_forces(xk, cf.forces[k], cf.scale)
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
