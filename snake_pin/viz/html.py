"""Self-contained HTML replay of a trajectory: :func:`export_html`.

The page is meshcat's viewer script (``main.min.js``, shipped with the meshcat
package) inlined, with the scene and a keyframe animation embedded as base64
msgpack commands decoded synchronously by the page: no ``fetch``, no URL is
loaded, no server is started (the scene is recorded by an
:class:`~snake_pin.viz.recorder.OfflineWindow`).
"""

from __future__ import annotations

import base64
import math
from pathlib import Path

import numpy as np

from ..errors import OptionalDependencyError, ViewerError
from ..io import atomic_output
from .contact import (
    DEFAULT_FORCE_SCALE,
    FORCE_RGBA,
    PEG_RGBA,
    _arrow_scale,
    _scale_label,
    contact_frames,
    force_arrows,
)
from .meshcat_viewer import SnakeViewer
from .recorder import offline_visualizer
from .scene import (
    _CAMERAS,
    _HEADING_COLOR,
    _OVERLAYS,
    _PATH_COLOR,
    _TRACE_COLOR,
    _animate_pose,
    _camera_plan,
    _eye_offset,
    _import_meshcat,
    _line,
    _link_ends,
    _output_errors,
    _rot_z,
    _translation,
)
from .timing import _check_times_states, _theta_ref_series, resample_trajectory

__all__ = ["export_html"]

_TRACE_PIECES = 400  # most pieces of the animated CM trace (each shown from its last frame on)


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
{overlay}
</body>
</html>
"""

# The time and legend drawn over the 3-D view (plain HTML: nothing is fetched).
_OVERLAY = """<style>
.snake-overlay {{ position: absolute; left: 10px; padding: 5px 9px; color: #202020;
  background: rgba(255, 255, 255, 0.88); border: 1px solid #a0a0a0; border-radius: 4px;
  font: 14px/1.45 sans-serif; pointer-events: none; user-select: none; }}
#snake-time {{ top: 10px; font: bold 16px/1.3 monospace; }}
#snake-legend {{ bottom: 10px; }}
#snake-legend .key {{ display: inline-block; width: 26px; height: 6px; margin-right: 8px;
  vertical-align: middle; }}
</style>
<div id="snake-time" class="snake-overlay">
t = <span id="snake-time-value">{t0}</span> s{speed}
</div>
<div id="snake-legend" class="snake-overlay">
{legend}
</div>
<script>
(function () {{
  // simulated time of the frame shown: t0 + speed * (animation clock), at most t1
  var t0 = {t0_js}, t1 = {t1_js}, speed = {speed_js}, digits = {digits};
  var out = document.getElementById("snake-time-value");
  function tick() {{
    var a = viewer.animator;
    var wall = (a && a.duration > 0) ? a.time : 0;
    out.textContent = Math.min(t0 + speed * wall, t1).toFixed(digits);
    window.requestAnimationFrame(tick);
  }}
  tick();
}})();
</script>"""


def _hex(rgba) -> str:
    """CSS colour of an RGBA (0..1) or 0xRRGGBB colour."""
    if isinstance(rgba, int):
        return f"#{rgba:06x}"
    r, g, b = (min(255, max(0, int(float(c) * 255))) for c in list(rgba)[:3])
    return f"#{r:02x}{g:02x}{b:02x}"


def _overlay_html(t0: float, t1: float, speed: float, fps: float, legend) -> str:
    """The time display and the legend ``[(label, css background), ...]`` of the page."""
    digits = max(0, min(3, math.ceil(-math.log10(speed / fps) - 1e-9)))
    items = "\n".join(
        f'<div class="item"><span class="key" style="background: {css}"></span>{label}</div>'
        for label, css in legend
    )
    return _OVERLAY.format(
        t0=f"{t0:.{digits}f}",
        speed="" if speed == 1.0 else f" (speed &times;{speed:g})",
        legend=items,
        t0_js=repr(float(t0)),
        t1_js=repr(float(t1)),
        speed_js=repr(float(speed)),
        digits=digits,
    )


def _scene_html(commands: list[dict], title: str = "snake_pin", overlay: str = "") -> str:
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
    return _PAGE.format(title=safe_title, mainminjs=mainminjs, commands=encoded, overlay=overlay)


def _trace_pieces(n_frames: int) -> list[tuple[int, int]]:
    """Frame ranges ``(a, b)`` of the CM trace's pieces: piece ``cm[a..b]`` is shown from
    frame b on; at most ``_TRACE_PIECES`` pieces, covering frames 0..n_frames-1."""
    step = max(1, math.ceil((n_frames - 1) / _TRACE_PIECES))
    ends = [*range(0, n_frames - 1, step), n_frames - 1]
    return list(zip(ends[:-1], ends[1:], strict=True))


def _draw_trace(sv, cm_xy: np.ndarray) -> list[tuple[int, int]]:
    """Draw the CM trace (K, 2) [m] as hidden pieces and a moving tip; their ranges."""
    pieces = _trace_pieces(len(cm_xy))
    for i, (a, b) in enumerate(pieces):
        node = sv.viewer[f"{_OVERLAYS}/cm_trace/{i:04d}"]
        node.set_object(_line(cm_xy[a : b + 1], _TRACE_COLOR))
        node.set_property("visible", False)
    sv.viewer[f"{_OVERLAYS}/cm_trace/tip"].set_object(_line([[0, 0], [1, 0]], _TRACE_COLOR))
    return pieces


def _animate_trace(frame, k: int, cm_xy: np.ndarray, pieces, shown: int) -> int:
    """Key frame k of the trace: show the pieces that end at k, stretch the tip from the
    last shown piece's end to the CM of frame k. Returns how many pieces are shown."""
    while shown < len(pieces) and pieces[shown][1] <= k:
        frame[f"{_OVERLAYS}/cm_trace/{shown:04d}"].set_property("visible", "boolean", True)
        shown += 1
    last = pieces[-1][1]  # each clip loops over its own keys: all must span frames 0..last
    for i in range(len(pieces)):
        if (k == 0 and i >= shown) or (k == last and pieces[i][1] < last):
            frame[f"{_OVERLAYS}/cm_trace/{i:04d}"].set_property("visible", "boolean", k > 0)
    start = cm_xy[pieces[shown - 1][1]] if shown else cm_xy[0]
    d = cm_xy[k] - start
    T = _rot_z(math.atan2(d[1], d[0]), [start[0], start[1], 0.0])
    tip = frame[f"{_OVERLAYS}/cm_trace/tip"]
    _animate_pose(tip, T)
    tip.set_property("scale", "vector3", [max(float(np.hypot(*d)), 1e-9), 1.0, 1.0])
    return shown


def export_html(
    snake,
    times,
    xs,
    path,
    fps: float = 30.0,
    theta_ref=None,
    path_line=((0.0, 0.0), (1.0, 0.0)),
    camera="fit",
    *,
    speed: float = 1.0,
    cm_trace: bool = True,
    loop: bool = True,
    heading_length: float = 0.3,
    path_length: float = 20.0,
    package_dirs=None,
    title: str | None = None,
    path_xy=None,
    contact=None,
    force_scale: float = DEFAULT_FORCE_SCALE,
) -> Path:
    """Write a replay of a trajectory as ONE self-contained HTML file.

    The page is meshcat's viewer with the scene and a keyframe animation of
    every link's geometry (position and orientation at each frame) embedded;
    it plays at once in any WebGL browser, from ``file://``, with no server
    and no network access (nothing is fetched). The meshcat controls (top
    right, "Open Controls" > Animations) pause, scrub and change the speed.
    No meshcat server is started: the scene is recorded by an
    :class:`OfflineWindow`. Over the view, HTML elements show the simulated
    time of the frame on screen (``#snake-time``, top left; it follows the
    animation clock, pauses and scrubbing included) and a legend
    (``#snake-legend``, bottom left: snake, desired path, CM trace, head
    reference direction, pegs, contact-force scale, those drawn). The file is written atomically (a
    temporary file in the same folder, then renamed).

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
        camera: ``"fit"`` (default): fixed, framing the whole motion and
            ``path_xy`` (centred on the bounding box of the links over all frames and
            the path's points); ``"follow"``: moves with the CM, framing the snake;
            ``"auto"``: ``"fit"`` unless the motion is so long that the snake would
            look small, then ``"follow"``; or ``(target, position)``, two 3-vectors
            [m] in the world frame. The view is from above, tilted 25 degrees
            towards -y (x to the right), framed for a 4:3 window.
        speed: Playback speed (> 0; 2.0 is twice real time).
        cm_trace: Draw the CM trajectory as a polyline that grows with the replay:
            at each frame, the CM's path up to that frame only (in at most 400
            pieces, each shown from its last frame on, and a segment from the last
            piece shown to the current CM).
        loop: Repeat the animation forever; False plays it once.
        heading_length: Length of the heading arrow [m].
        path_length: Length of the path line drawn [m].
        path_xy: The desired path as points (M, 2) [m] (any path: a circle's or a
            spline's samples, way-points), drawn as a polyline instead of ``path_line``.
        package_dirs: Mesh folders, as for :class:`SnakeViewer`.
        title: Page title (default: ``"snake_pin replay"``).
        contact: The run's :class:`~snake_pin.contact.ContactRecord` (``traj.contact``)
            or None (default: nothing more is drawn). Its pegs are drawn as cylinders
            (``overlays/pegs/<j>``) and the contact force on each link in contact as an
            arrow from its CM along the force, ``force_scale * |f_c|`` long
            (``overlays/contact_forces/link_<i>``, animated; see
            :mod:`snake_pin.viz.contact`); the legend lists both.
        force_scale: Arrow length per newton [m/N], > 0.

    Returns:
        The path written.

    Raises:
        OptionalDependencyError: meshcat is not installed.
        StateError: xs is not (len(times), N+2), times not increasing, bad theta_ref
            or path_xy, or the record's forces are not (len(times), N).
        ObstacleError: The record's field is not a valid PegField description.
        ViewerError: Bad fps, speed, camera, heading_length or force_scale, or more than
            :data:`~snake_pin.viz.timing.MAX_FRAMES` frames.
        MeshError: A visual mesh cannot be loaded or lies outside the URDF's
            folder and package roots.
    """
    _import_meshcat()
    t, x = _check_times_states(times, xs, snake.layout.size)
    wall, sim, frames = resample_trajectory(t, x, fps=fps, speed=speed)
    ref = _theta_ref_series(theta_ref, t, sim)
    _check_camera(camera, heading_length)
    cf = contact_frames(contact, t, sim, snake.n_links, force_scale)
    sv = SnakeViewer(snake, viewer=offline_visualizer(), package_dirs=package_dirs)
    vis = sv.viewer
    vis["/Axes"].set_property("visible", False)
    sv.display(frames[0])
    if path_xy is not None:
        sv.draw_path_xy(path_xy)
    elif path_line is not None:
        point, direction = path_line
        sv.draw_path(point, direction, length=path_length)
    cm_xy = frames[:, snake.layout.p]
    trace = cm_trace and len(frames) > 1  # drawn up to the frame shown, never ahead
    pieces = _draw_trace(sv, cm_xy) if trace else []
    if ref is not None:
        sv.draw_heading(frames[0], ref[0], length=heading_length)
    if cf is not None:
        _draw_contact(sv, frames[0], cf)
    mode = _place_camera(sv, snake, frames, cm_xy, camera, path_xy)
    anim = _animation(sv, frames, wall * fps, fps, ref, pieces if trace else None, mode, cf)
    if len(frames) > 1:  # a one-frame clip has zero duration: show the static scene
        vis.set_animation(anim, play=True, repetitions=math.inf if loop else 1)
    shown_path = path_xy is not None or path_line is not None
    legend = _legend(sv, shown_path, trace, ref is not None, cf)
    overlay = _overlay_html(float(t[0]), float(t[-1]), float(speed), float(fps), legend)
    html = _scene_html(vis.window.commands(), title=title or "snake_pin replay", overlay=overlay)
    out = Path(path)
    with _output_errors(out), atomic_output(out) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return out


def _check_camera(camera, heading_length) -> None:
    """ViewerError unless camera is a mode name or (target, position), and heading_length
    is > 0 and finite [m]."""
    if isinstance(camera, str):
        if camera not in _CAMERAS:
            raise ViewerError(
                f"camera must be one of {_CAMERAS} or (target, position), got {camera!r}"
            )
    elif not (isinstance(camera, (tuple, list)) and len(camera) == 2):
        raise ViewerError(f"camera must be one of {_CAMERAS} or (target, position), got {camera!r}")
    if not isinstance(heading_length, (int, float)) or not (0 < heading_length < math.inf):
        raise ViewerError(f"heading_length must be > 0 and finite [m], got {heading_length!r}")


def _place_camera(sv, snake, frames, cm_xy, camera, path_xy) -> str:
    """Set the camera; return its mode ("fit", "follow" or "fixed")."""
    if not isinstance(camera, str):
        target, position = camera
        sv.set_camera(target, position)
        return "fixed"
    ends = np.array([_link_ends(snake, f) for f in frames])  # (K, 2N, 2)
    width = float(np.max(snake.link_lengths)) * 0.3
    mode, target, dist = _camera_plan(ends, cm_xy, width, camera, path_xy)
    sv.set_camera(target, target + _eye_offset(dist))
    return mode


def _draw_contact(sv, x0, cf) -> None:
    """The pegs, and an arrow node for every link in contact at some frame, shown at x0."""
    sv._draw_pegs(cf.centres, cf.radii)
    for i in cf.links:
        sv._force_node(int(i))
    sv.draw_contact_forces(x0, cf.forces[0], cf.scale)


def _animate_forces(frame, sv, xk, forces, cf) -> None:
    """Key the force arrows of one frame: pose at the CM along the force, scale
    (L, width, 1) with L = scale |f_c| [m], 1e-9 when f_c = 0. No "visible" key: an arrow
    mesh hidden before meshcat 0.3.2's animation started never reappeared in headless
    Chromium whatever its visible track said (the CM trace's line pieces do reappear; the
    cause is not known), so an arrow is shrunk instead."""
    arrows = force_arrows(sv.snake, xk, forces, cf.scale)
    for i in cf.links:
        node = frame[f"{_OVERLAYS}/contact_forces/link_{i}"]
        length = float(arrows.length[i])
        _animate_pose(node, sv.force_pose(arrows.origin[i], arrows.angle[i]))
        node.set_property("scale", "vector3", _arrow_scale(sv.snake, length))


def _animation(sv, frames, frame_numbers, fps, ref, pieces, mode, cf=None):
    """The keyframe animation: every geometry's pose, the heading arrow, the CM trace
    (``pieces`` None: none), the contact-force arrows (``cf`` None: none) and, in "follow"
    mode, the scene shifted under the CM."""
    from meshcat.animation import Animation

    vis = sv.viewer
    cm_xy = frames[:, sv.snake.layout.p]
    anim = Animation(default_framerate=fps)
    nodes = sv.node_names
    shown = 0
    for k, xk in enumerate(frames):
        placements = sv.geometry_placements(xk)
        with anim.at_frame(vis, float(frame_numbers[k])) as frame:
            for name, T in zip(nodes, placements, strict=True):
                _animate_pose(frame[name], T)
            if ref is not None:
                _animate_pose(frame[f"{_OVERLAYS}/heading"], sv.heading_transform(xk, ref[k]))
            if pieces is not None:
                shown = _animate_trace(frame, k, cm_xy, pieces, shown)
            if cf is not None:
                _animate_forces(frame, sv, xk, cf.forces[k], cf)
            if mode == "follow":  # keep the CM at the orbit centre (see set_camera)
                shift = _translation([-cm_xy[k, 0], -cm_xy[k, 1], 0.0])
                _animate_pose(frame, shift)
                _animate_pose(frame["/Grid"], shift)
    return anim


def _legend(sv, path: bool, trace: bool, heading: bool, cf=None) -> list[tuple[str, str]]:
    """The legend's (label, CSS colour) rows for what is drawn."""
    geoms = sv.visual_model.geometryObjects
    body, head = _hex(geoms[0].meshColor), _hex(geoms[-1].meshColor)
    legend = [("snake (body, head)", f"linear-gradient(90deg, {body} 62%, {head} 62%)")]
    if path:
        legend.append(("desired path", _hex(_PATH_COLOR)))
    if trace:
        legend.append(("CM trace", _hex(_TRACE_COLOR)))
    if heading:
        legend.append(("head reference direction", _hex(_HEADING_COLOR)))
    if cf is not None:
        legend.append((f"pegs ({len(cf.radii)})", _hex(PEG_RGBA)))
        legend.append((_scale_label(cf.scale), _hex(FORCE_RGBA)))
    return legend
