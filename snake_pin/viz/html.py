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
from .meshcat_viewer import SnakeViewer
from .recorder import offline_visualizer
from .scene import (
    _CAMERAS,
    _OVERLAYS,
    _animate_pose,
    _camera_plan,
    _eye_offset,
    _import_meshcat,
    _link_ends,
    _translation,
)
from .timing import _check_times_states, _theta_ref_series, resample_trajectory

__all__ = ["export_html"]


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
        ViewerError: Bad fps, speed, camera or heading_length, or more than
            :data:`~snake_pin.viz.timing.MAX_FRAMES` frames.
        MeshError: A visual mesh cannot be loaded or lies outside the URDF's
            folder and package roots.
    """
    _import_meshcat()
    from meshcat.animation import Animation

    t, x = _check_times_states(times, xs, snake.layout.size)
    wall, sim, frames = resample_trajectory(t, x, fps=fps, speed=speed)
    ref = _theta_ref_series(theta_ref, t, sim)
    if isinstance(camera, str):
        if camera not in _CAMERAS:
            raise ViewerError(
                f"camera must be one of {_CAMERAS} or (target, position), got {camera!r}"
            )
    elif not (isinstance(camera, (tuple, list)) and len(camera) == 2):
        raise ViewerError(f"camera must be one of {_CAMERAS} or (target, position), got {camera!r}")
    if not (0 < heading_length < math.inf):
        raise ViewerError(f"heading_length must be > 0 and finite [m], got {heading_length!r}")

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
