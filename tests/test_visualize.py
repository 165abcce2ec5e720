"""Tests of snake_pin.viz: geometry placement, overlays, replay resampling, HTML export.

All but one test use the server-less OfflineWindow (the scene is recorded in
memory); ``test_live_viewer_kills_its_server`` starts a real meshcat server on
the loopback interface and checks that close() ends it. Nothing waits for a
browser.
"""

from __future__ import annotations

import base64
import builtins
import io
import math
import os
import re
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from numpy.testing import assert_allclose

pytest.importorskip("meshcat")
import umsgpack  # noqa: E402  (a meshcat dependency)

import snake_pin  # noqa: E402
from snake_pin import (  # noqa: E402
    MeshError,
    OptionalDependencyError,
    SnakePinError,
    StateError,
    ViewerError,
)
from snake_pin.viz import (  # noqa: E402
    BODY_RGBA,
    HEAD_RGBA,
    MAX_FPS,
    MAX_FRAMES,
    MAX_SPEED,
    OfflineWindow,
    SnakeViewer,
    export_html,
    offline_visualizer,
    replay_frame_count,
    resample_trajectory,
    wait_for_browser,
)

DESIGNS = ("paper", "tapered6")


@pytest.fixture(scope="module", params=DESIGNS)
def snake(request):
    return snake_pin.load(request.param)


def _offline(snake) -> SnakeViewer:
    return SnakeViewer(snake, viewer=offline_visualizer())


def _nonzero_state(snake) -> np.ndarray:
    n = snake.n_joints
    q = 0.4 * np.sin(1.3 * np.arange(1, n + 1))  # all nonzero, mixed signs
    return snake.layout.join(q, 0.7, [0.35, -0.2])


def _wave(snake, times, speed=0.1) -> np.ndarray:
    """A synthetic undulating trajectory: q_i = 0.3 sin(pi t - i), theta_N = 0, p_x = speed t."""
    xs = np.zeros((len(times), snake.layout.size))
    for i in range(snake.n_joints):
        xs[:, i] = 0.3 * np.sin(np.pi * times - i)
    xs[:, snake.layout.p.start] = speed * times
    return xs


def _color(rgba) -> int:
    """Pinocchio's conversion of a URDF rgba (float32 in the GeometryObject) to 0xRRGGBB."""
    r, g, b = (int(float(np.float32(c)) * 255) for c in rgba[:3])
    return r * 256**2 + g * 256 + b


def _points(object_cmd: dict) -> np.ndarray:
    """The (n, 3) vertex positions of a meshcat line object command."""
    attr = object_cmd["object"]["geometries"][0]["data"]["attributes"]["position"]
    return np.frombuffer(attr["array"].data, dtype=np.float32).reshape(-1, 3)


# ----------------------------------------------------------------------------
# the viewer and its geometry
# ----------------------------------------------------------------------------
def test_viewer_builds_with_urdf_geometry_and_colours(snake):
    viewer = _offline(snake)
    window = viewer.viewer.window
    assert isinstance(window, OfflineWindow)
    assert viewer.url() is None
    assert len(viewer.node_names) == snake.n_links
    assert [g.name for g in viewer.visual_model.geometryObjects] == [
        f"{name}_0" for name in snake.link_names
    ]
    for i, name in enumerate(viewer.node_names):
        cmd = window.object(f"/meshcat/{name}")
        assert cmd is not None, name
        (material,) = cmd["object"]["materials"]
        (geometry,) = cmd["object"]["geometries"]
        assert geometry["type"] == "BoxGeometry"
        expected = HEAD_RGBA if i == snake.n_links - 1 else BODY_RGBA
        assert material["color"] == _color(expected), name
    # green body, orange head: 0x268C3F and 0xD85919
    assert _color(BODY_RGBA) == 0x268C3F
    assert _color(HEAD_RGBA) == 0xD85919


def test_display_places_each_link_at_pinocchio_pose(snake):
    viewer = _offline(snake)
    x = _nonzero_state(snake)
    viewer.display(x)
    window = viewer.viewer.window

    # independent Pinocchio computation: fresh data, fresh geometry model
    model = snake.model
    data = model.createData()
    gmodel = pin.buildGeomFromUrdfString(model, snake.chain.urdf_text, pin.GeometryType.VISUAL)
    gdata = gmodel.createData()
    q, _ = snake.to_pinocchio(x)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    pin.updateGeometryPlacements(model, data, gmodel, gdata)

    cm = snake.link_positions(x)
    theta = snake.link_angles(x)
    for i, name in enumerate(viewer.node_names):
        T = window.transform(f"/meshcat/{name}")
        assert T is not None, name
        assert_allclose(T, gdata.oMg[i].homogeneous, atol=1e-12, err_msg=name)
        # the box sits on the link's CM frame (data.oMf), x-axis along the link
        oMf = data.oMf[snake.chain.cm_frame_ids[i]]
        assert_allclose(T[:3, 3], oMf.translation, atol=1e-12)
        assert_allclose(T[:3, 0], oMf.rotation[:, 0], atol=1e-12)
        # ... which is the paper's geometry: CM p_i and angle theta_i
        assert_allclose(T[:2, 3], cm[i], atol=1e-12)
        assert_allclose(T[:2, 0], [math.cos(theta[i]), math.sin(theta[i])], atol=1e-12)
        assert T[2, 3] == pytest.approx(0.0, abs=1e-12)
    # the state is not the neutral one: links are not all aligned
    assert np.ptp(theta) > 0.3


def test_display_rejects_bad_state(snake):
    viewer = _offline(snake)
    with pytest.raises(StateError):
        viewer.display(np.zeros(snake.layout.size + 1))
    with pytest.raises(StateError):
        viewer.display(np.full(snake.layout.size, np.nan))


def test_overlays_path_trace_heading(snake):
    viewer = _offline(snake)
    window = viewer.viewer.window
    viewer.draw_path(point=(1.0, 2.0), direction=(0.0, 3.0), length=4.0)
    pts = _points(window.object("/meshcat/overlays/path"))
    assert_allclose(pts[:, :2], [[1.0, 0.0], [1.0, 4.0]], atol=1e-6)

    times = np.linspace(0.0, 2.0, 11)
    xs = _wave(snake, times)
    viewer.draw_cm_trace(xs)
    pts = _points(window.object("/meshcat/overlays/cm_trace"))
    assert_allclose(pts[:, :2], xs[:, snake.layout.p], atol=1e-6)

    x = _nonzero_state(snake)
    viewer.draw_heading(x, theta_ref=0.5, length=0.3)
    T = window.transform("/meshcat/overlays/heading")
    assert_allclose(T[:2, 3], snake.link_positions(x)[-1], atol=1e-12)
    assert math.atan2(T[1, 0], T[0, 0]) == pytest.approx(0.5)
    arrow = _points(window.object("/meshcat/overlays/heading"))
    assert np.max(arrow[:, 0]) == pytest.approx(0.3)

    with pytest.raises(StateError):
        viewer.draw_path(direction=(0.0, 0.0))
    with pytest.raises(StateError):
        viewer.draw_path(point=(1.0, 2.0, 3.0))
    with pytest.raises(StateError):
        viewer.draw_heading(x, theta_ref=float("nan"))


def test_set_camera_shifts_scene_to_orbit_centre(snake):
    viewer = _offline(snake)
    window = viewer.viewer.window
    viewer.set_camera(target=(1.0, 2.0, 0.0), position=(1.0, 1.0, 3.0))
    assert_allclose(window.transform("/meshcat")[:3, 3], [-1.0, -2.0, 0.0])
    assert_allclose(window.transform("/Grid")[:3, 3], [-1.0, -2.0, 0.0])
    # camera offset (0, -1, 3) in meshcat's y-up camera frame: (x, z, -y)
    props = window.properties("/Cameras/default/rotated/<object>")
    assert_allclose(props["position"], [0.0, 3.0, 1.0])
    with pytest.raises(ViewerError):
        viewer.set_camera((0, 0, 0), (0, 0, 0))
    with pytest.raises(ViewerError):
        viewer.set_camera((0, 0), (0, 0, 1))


# ----------------------------------------------------------------------------
# replay
# ----------------------------------------------------------------------------
def test_resample_trajectory_values():
    times = np.array([0.0, 1.0, 2.0])
    xs = np.array([[0.0, 10.0], [1.0, 20.0], [3.0, 40.0]])
    wall, sim, frames = resample_trajectory(times, xs, fps=2.0)
    assert_allclose(wall, [0.0, 0.5, 1.0, 1.5, 2.0])
    assert_allclose(sim, [0.0, 0.5, 1.0, 1.5, 2.0])
    assert_allclose(frames, [[0, 10], [0.5, 15], [1, 20], [2, 30], [3, 40]])

    # twice real time: half the wall-clock time, same simulated span
    wall, sim, frames = resample_trajectory(times, xs, fps=2.0, speed=2.0)
    assert_allclose(wall, [0.0, 0.5, 1.0])
    assert_allclose(sim, [0.0, 1.0, 2.0])
    assert_allclose(frames, xs)

    # a start time other than 0, and a duration off the frame grid: last frame appended
    wall, sim, frames = resample_trajectory([5.0, 5.5], [[0.0], [3.0]], fps=3.0)
    assert_allclose(wall, [0.0, 1 / 3, 0.5])
    assert_allclose(sim, [5.0, 5.0 + 1 / 3, 5.5])
    assert_allclose(frames[:, 0], [0.0, 2.0, 3.0])

    # slow motion
    wall, sim, frames = resample_trajectory([0.0, 1.0], [[0.0], [1.0]], fps=4.0, speed=0.5)
    assert_allclose(wall, np.arange(9) / 4)
    assert_allclose(frames[:, 0], np.arange(9) / 8)

    # one sample: one frame
    wall, sim, frames = resample_trajectory([0.3], [[1.0, 2.0]])
    assert_allclose(wall, [0.0])
    assert_allclose(frames, [[1.0, 2.0]])


def test_resample_trajectory_rejects_bad_input():
    with pytest.raises(StateError):
        resample_trajectory([0.0, 1.0], np.zeros((3, 2)))  # rows != len(times)
    with pytest.raises(StateError):
        resample_trajectory([0.0, 0.0], np.zeros((2, 2)))  # not increasing
    with pytest.raises(StateError):
        resample_trajectory([0.0, 1.0], [[0.0], [np.inf]])
    for bad in (0.0, -1.0, math.nan, math.inf, "fast", None):
        with pytest.raises(ViewerError, match="fps"):
            resample_trajectory([0.0, 1.0], np.zeros((2, 2)), fps=bad)
        with pytest.raises(ViewerError, match="speed"):
            resample_trajectory([0.0, 1.0], np.zeros((2, 2)), speed=bad)
    with pytest.raises(ViewerError, match="fps"):
        resample_trajectory([0.0, 1.0], np.zeros((2, 2)), fps=2 * MAX_FPS)
    with pytest.raises(ViewerError, match="speed"):
        resample_trajectory([0.0, 1.0], np.zeros((2, 2)), speed=2 * MAX_SPEED)
    assert issubclass(ViewerError, SnakePinError) and issubclass(ViewerError, ValueError)


def test_replay_frame_count_is_bounded_before_anything_is_allocated(monkeypatch):
    assert replay_frame_count(0.0) == 1
    assert replay_frame_count(2.0, fps=2.0) == 5  # ceil(2 * 2) + 1, both ends
    assert replay_frame_count(0.5, fps=3.0) == 3  # ceil(1.5) + 1: last frame off the grid
    assert replay_frame_count(1.0, fps=4.0, speed=0.5) == 9
    for duration in (math.nan, math.inf, -1.0):
        with pytest.raises(ViewerError, match="duration"):
            replay_frame_count(duration)
    # the limit itself, then one frame past it
    limit_s = (MAX_FRAMES - 1) / 30.0
    assert replay_frame_count(limit_s, fps=30.0) == MAX_FRAMES
    with pytest.raises(ViewerError, match="MAX_FRAMES"):
        replay_frame_count(limit_s + 1 / 30.0, fps=30.0)

    # a 1e12 s trajectory is refused before any frame array is made
    def no_alloc(*args, **kwargs):
        raise AssertionError("allocated before checking the frame count")

    monkeypatch.setattr(np, "arange", no_alloc)
    with pytest.raises(ViewerError, match="MAX_FRAMES"):
        resample_trajectory([0.0, 1e12], np.zeros((2, 6)), fps=30.0)
    with pytest.raises(ViewerError, match="MAX_FRAMES"):
        resample_trajectory([0.0, 1e300], np.zeros((2, 6)), fps=240.0, speed=1e-300)


def test_play_shows_every_frame_and_ends_at_last_state(snake, monkeypatch):
    viewer = _offline(snake)
    shown = []
    display = viewer.display
    monkeypatch.setattr(viewer, "display", lambda x: (shown.append(np.array(x)), display(x)))
    times = np.linspace(0.0, 1.0, 6)
    xs = _wave(snake, times)
    # 1 s of simulated time at 10x speed, 30 fps: 0.1 s of wall clock, 4 frames
    n = viewer.play(times, xs, speed=10.0, theta_ref=np.linspace(0.0, 0.2, 6))
    _, _, frames = resample_trajectory(times, xs, fps=30.0, speed=10.0)
    assert n == len(frames) == 4
    assert_allclose(np.array(shown), frames)
    last = viewer.viewer.window.transform(f"/meshcat/{viewer.node_names[-1]}")
    assert_allclose(last[:2, 3], snake.link_positions(xs[-1])[-1], atol=1e-12)
    heading = viewer.viewer.window.transform("/meshcat/overlays/heading")
    assert math.atan2(heading[1, 0], heading[0, 0]) == pytest.approx(0.2)


def test_wrong_width_trajectory_raises_state_error(snake, tmp_path):
    viewer = _offline(snake)
    times = np.linspace(0.0, 1.0, 5)
    bad = np.zeros((5, snake.layout.size - 1))
    with pytest.raises(StateError, match="columns"):
        viewer.play(times, bad)
    with pytest.raises(StateError):
        viewer.draw_cm_trace(bad)
    with pytest.raises(StateError):
        export_html(snake, times, bad, tmp_path / "bad.html")
    with pytest.raises(StateError):
        export_html(snake, times[:-1], _wave(snake, times), tmp_path / "bad.html")
    with pytest.raises(StateError):
        export_html(snake, times, _wave(snake, times), tmp_path / "bad.html", theta_ref=np.zeros(3))
    assert not (tmp_path / "bad.html").exists()
    # StateError is a SnakePinError and a ValueError
    assert issubclass(StateError, SnakePinError) and issubclass(StateError, ValueError)


# ----------------------------------------------------------------------------
# HTML export
# ----------------------------------------------------------------------------
_FETCH_PATTERNS = [
    r"""src\s*=\s*["']?\s*(https?:)?//""",
    r"""href\s*=\s*["']?\s*(https?:)?//""",
    r"""import\s[^;]{0,200}?from\s*["'](https?:)?//""",
    r"""import\s*\(\s*["'](https?:)?//""",
    r"""fetch\s*\(\s*["'](https?:)?//""",
    r"""url\(\s*["']?(https?:)?//""",
    r"""@import""",
    r"""new\s+WebSocket\s*\(\s*["']""",
]


def _embedded_commands(html: str) -> list[dict]:
    block = html.split("var commands = [", 1)[1].split("];", 1)[0]
    return [
        umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'"([A-Za-z0-9+/=]+)"', block)
    ]


def _loose_strings(obj):
    if isinstance(obj, str):
        yield obj
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _loose_strings(k)
            yield from _loose_strings(v)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            yield from _loose_strings(v)


def _child_pids() -> set[int]:
    me = os.getpid()
    out = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == me:
                out.add(int(entry.name))
    return out


def test_export_html_is_self_contained_with_animation(snake, tmp_path):
    times = np.linspace(0.0, 2.0, 21)
    xs = _wave(snake, times)
    before = _child_pids() if sys.platform.startswith("linux") else set()
    out = export_html(snake, times, xs, tmp_path / "replay.html", fps=10, theta_ref=0.1)
    if sys.platform.startswith("linux"):
        assert _child_pids() <= before, "export_html must not start a server process"
    assert out == tmp_path / "replay.html"
    html = out.read_text(encoding="utf-8")

    # one file: meshcat's viewer inlined, nothing loaded from anywhere
    assert "MeshCat.Viewer" in html and "<script src" not in html.replace(" ", "")
    assert "<link" not in html
    for pattern in _FETCH_PATTERNS:
        assert not re.search(pattern, html), pattern
    commands = _embedded_commands(html)
    for s in _loose_strings(commands):
        assert not re.match(r"\s*(https?:)?//", s), s

    # the animation: one clip per link geometry node (+ heading), one key per frame
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    assert anim["options"]["play"] is True
    assert anim["options"]["repetitions"] == math.inf  # loops
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    viewer_nodes = [f"/meshcat/snake/visuals/{name}_0" for name in snake.link_names]
    assert set(viewer_nodes) <= set(clips)
    assert "/meshcat/overlays/heading" in clips
    wall, _, frames = resample_trajectory(times, xs, fps=10)
    for i, node in enumerate(viewer_nodes):
        clip = clips[node]
        assert clip["fps"] == 10
        tracks = {t["name"]: t for t in clip["tracks"]}
        assert set(tracks) == {".position", ".quaternion"}
        keys = tracks[".position"]["keys"]
        assert [k["time"] for k in keys] == pytest.approx(list(wall * 10))
        for k in (0, len(frames) // 2, len(frames) - 1):
            assert_allclose(keys[k]["value"][:2], snake.link_positions(frames[k])[i], atol=1e-9)
            qx, qy, qz, qw = tracks[".quaternion"]["keys"][k]["value"]
            assert math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy**2 + qz**2)) == pytest.approx(
                math.remainder(snake.link_angles(frames[k])[i], 2 * math.pi), abs=1e-9
            )
    # overlays and camera are in the scene
    paths = {c.get("path") for c in commands}
    assert {"/meshcat/overlays/path", "/meshcat/overlays/cm_trace/tip"} <= paths
    assert "/meshcat/overlays/cm_trace/0000" in paths  # the trace's first piece
    assert any(
        c["type"] == "set_property" and c["path"] == "/Cameras/default/rotated/<object>"
        for c in commands
    )


def test_the_fit_camera_frames_the_drawn_path_too():
    """A run that only begins a 2 m circle: "fit" centres on (and frames) the circle, not
    only the snake's short motion."""
    from snake_pin.viz.scene import _camera_distance, _camera_plan

    # a 0.5 m snake moving 0.2 m along +x near (2, 0), on a circle of radius 2 about 0
    ends = np.array([[[1.75, 0.0], [2.25, 0.0]], [[1.95, 0.0], [2.45, 0.0]]])  # [m]
    cm = ends.mean(axis=1)
    angles = np.linspace(0.0, 2 * np.pi, 181)
    circle = 2.0 * np.column_stack([np.cos(angles), np.sin(angles)])  # [m]
    mode, target, dist = _camera_plan(ends, cm, 0.1, "fit", circle)
    assert mode == "fit"
    assert_allclose(target, [0.225, 0.0, 0.0], atol=1e-12)  # box [-2, 2.45] x [-2, 2]
    assert_allclose(dist, 1.3 * _camera_distance(4.45 + 0.2, 4.0 + 0.2), rtol=1e-12)
    # without the path, the same motion is framed alone
    _, target_alone, dist_alone = _camera_plan(ends, cm, 0.1, "fit")
    assert_allclose(target_alone, [2.1, 0.0, 0.0], atol=1e-12)
    assert dist_alone < dist / 5


def test_export_html_follow_camera_and_single_frame(tmp_path):
    snake = snake_pin.load("paper")
    times = np.linspace(0.0, 20.0, 201)
    xs = _wave(snake, times, speed=0.2)  # 4 m: too long to frame with a large snake
    html = export_html(
        snake, times, xs, tmp_path / "long.html", path_line=None, camera="auto"
    ).read_text()
    commands = _embedded_commands(html)
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    assert "/meshcat" in clips and "/Grid" in clips  # the scene follows the CM
    keys = {t["name"]: t for t in clips["/meshcat"]["tracks"]}[".position"]["keys"]
    assert_allclose(keys[-1]["value"][:2], -xs[-1, snake.layout.p], atol=1e-9)
    assert "/meshcat/overlays/path" not in {c.get("path") for c in commands}

    # one sample: a still scene, no animation
    html = export_html(snake, [0.0], xs[:1], tmp_path / "still.html").read_text()
    assert not [c for c in _embedded_commands(html) if c["type"] == "set_animation"]

    with pytest.raises(ViewerError, match="camera"):
        export_html(snake, times, xs, tmp_path / "x.html", camera="sideways")
    with pytest.raises(ViewerError, match="camera"):
        export_html(snake, times, xs, tmp_path / "x.html", camera=(0.0, 0.0, 1.0))
    with pytest.raises(ViewerError, match="fps"):
        export_html(snake, times, xs, tmp_path / "x.html", fps=math.nan)
    with pytest.raises(ViewerError, match="MAX_FRAMES"):
        export_html(snake, [0.0, 1e9], xs[:2], tmp_path / "x.html")
    assert not (tmp_path / "x.html").exists()


# ----------------------------------------------------------------------------
# live server, waiting, optional dependency, meshes
# ----------------------------------------------------------------------------
def test_live_viewer_kills_its_server():
    snake = snake_pin.load("paper")
    with SnakeViewer(snake, open=False) as viewer:
        proc = viewer.viewer.window.server_proc
        assert proc is not None and proc.poll() is None
        assert viewer.url().startswith("http://127.0.0.1:")
        viewer.display(_nonzero_state(snake))
    assert proc.poll() is not None  # killed and reaped by close()
    viewer.close()  # idempotent


def test_wait_for_browser_never_blocks(monkeypatch):
    out = io.StringIO()
    assert wait_for_browser(_offline(snake_pin.load("paper")), stream=out) is False
    assert "offline" in out.getvalue()

    class FakeViewer:
        def url(self):
            return "http://127.0.0.1:7000/static/"

    monkeypatch.setattr(sys, "stdin", io.StringIO(""))  # not interactive (as in CI)
    out = io.StringIO()
    assert wait_for_browser(FakeViewer(), timeout=None, stream=out) is False
    assert "http://127.0.0.1:7000/static/" in out.getvalue()
    out = io.StringIO()
    assert wait_for_browser(FakeViewer(), timeout=0.01, stream=out) is False
    assert "continuing in 0.01 s" in out.getvalue()


def test_missing_meshcat_raises_optional_dependency_error(monkeypatch, tmp_path):
    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name == "meshcat" or name.startswith("meshcat."):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    snake = snake_pin.load("paper")
    for call in (
        lambda: SnakeViewer(snake),
        lambda: offline_visualizer(),
        lambda: export_html(snake, [0.0, 1.0], np.zeros((2, 6)), tmp_path / "x.html"),
    ):
        with pytest.raises(OptionalDependencyError) as info:
            call()
        assert "pip install 'snake-pin[viz]'" in str(info.value)
        assert info.value.package == "meshcat"
        assert isinstance(info.value, ImportError)


_STL = """solid box
facet normal 0 0 1
 outer loop
  vertex 0 -0.02 0
  vertex 0.14 -0.02 0
  vertex 0.14 0.02 0
 endloop
endfacet
endsolid box
"""


def _urdf_with_mesh(tmp_path: Path, filename: str) -> Path:
    text = snake_pin.load("paper").chain.urdf_text
    text = text.replace('<box size="0.14 0.042 0.042" />', f'<mesh filename="{filename}" />', 1)
    path = tmp_path / "robot" / "snake.urdf"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_urdf_meshes_load_from_package_dirs(tmp_path):
    urdf = _urdf_with_mesh(tmp_path, "meshes/box.stl")
    (urdf.parent / "meshes").mkdir()
    (urdf.parent / "meshes" / "box.stl").write_text(_STL)
    snake = snake_pin.Snake.from_urdf(urdf, c_t=1.0, c_n=10.0)
    viewer = _offline(snake)  # default package_dirs: the URDF's folder
    cmd = viewer.viewer.window.object(f"/meshcat/{viewer.node_names[0]}")
    assert cmd["object"]["geometries"][0]["format"] == "stl"
    assert viewer.visual_model.geometryObjects[0].meshPath.endswith("meshes/box.stl")

    # package:// URIs resolve against package_dirs
    urdf2 = _urdf_with_mesh(tmp_path / "other", "package://robot/meshes/box.stl")
    snake2 = snake_pin.Snake.from_urdf(urdf2, c_t=1.0, c_n=10.0)
    viewer2 = SnakeViewer(snake2, viewer=offline_visualizer(), package_dirs=[tmp_path])
    assert viewer2.visual_model.geometryObjects[0].meshPath == str(
        tmp_path / "robot" / "meshes" / "box.stl"
    )


def test_missing_mesh_raises_mesh_error(tmp_path):
    urdf = _urdf_with_mesh(tmp_path, "package://nowhere/meshes/missing.stl")
    snake = snake_pin.Snake.from_urdf(urdf, c_t=1.0, c_n=10.0)
    with pytest.raises(MeshError, match="package_dirs") as info:
        SnakeViewer(snake, viewer=offline_visualizer())
    assert "missing.stl" in str(info.value)
    assert isinstance(info.value, SnakePinError)


# ----------------------------------------------------------------------------
# mesh paths stay inside the URDF's folder and package roots (issue 13)
# ----------------------------------------------------------------------------
_SECRET = "SECRET-BYTES-1234"


def _confinement_tree(tmp_path: Path):
    """tmp/pkgs/robot/urdf/ (the URDF's folder, package root tmp/pkgs) and tmp/secret/."""
    secret = tmp_path / "secret" / "secret.stl"
    secret.parent.mkdir()
    secret.write_text(_STL.replace("solid box", f"solid {_SECRET}"))
    urdf_dir = tmp_path / "pkgs" / "robot" / "urdf"
    (urdf_dir / "meshes").mkdir(parents=True)
    (urdf_dir / "meshes" / "box.stl").write_text(_STL)
    return urdf_dir, secret


def _snake_with_mesh(urdf_dir: Path, filename: str):
    text = snake_pin.load("paper").chain.urdf_text
    text = text.replace('<box size="0.14 0.042 0.042" />', f'<mesh filename="{filename}" />', 1)
    (urdf_dir / "snake.urdf").write_text(text)
    return snake_pin.Snake.from_urdf(urdf_dir / "snake.urdf", c_t=1.0, c_n=10.0)


@pytest.mark.parametrize(
    "filename",
    [
        "package://robot/../../secret/secret.stl",
        "package://../secret/secret.stl",
        "{secret}",
        "file://{secret}",
        "../../../secret/secret.stl",
        "meshes/link.stl",  # a symbolic link inside the URDF folder, to the secret
        "http://example.invalid/box.stl",
    ],
)
def test_mesh_paths_outside_the_urdf_roots_are_refused(tmp_path, filename):
    urdf_dir, secret = _confinement_tree(tmp_path)
    (urdf_dir / "meshes" / "link.stl").symlink_to(secret)
    filename = filename.format(secret=secret)
    snake = _snake_with_mesh(urdf_dir, filename)
    pkgs = tmp_path / "pkgs"
    for package_dirs in (None, [pkgs]):
        with pytest.raises(MeshError) as info:
            SnakeViewer(snake, viewer=offline_visualizer(), package_dirs=package_dirs)
        assert filename in str(info.value)
        assert info.value.name == filename
        out = tmp_path / "replay.html"
        with pytest.raises(MeshError, match="mesh path|does not name|cannot find"):
            export_html(snake, [0.0], [snake.straight_state()], out, package_dirs=package_dirs)
        assert not out.exists()
    written = [p for p in tmp_path.rglob("*") if p.is_file() and not p.is_symlink()]
    assert [p for p in written if _SECRET in p.read_text("latin1")] == [secret]


def test_mesh_paths_inside_the_roots_load(tmp_path):
    urdf_dir, _ = _confinement_tree(tmp_path)
    box = urdf_dir / "meshes" / "box.stl"
    for filename in (
        "meshes/box.stl",
        "./meshes/../meshes/box.stl",
        str(box),
        f"file://{box}",
        "package://robot/urdf/meshes/box.stl",
    ):
        snake = _snake_with_mesh(urdf_dir, filename)
        viewer = SnakeViewer(snake, viewer=offline_visualizer(), package_dirs=None)
        assert viewer.visual_model.geometryObjects[0].meshPath == str(box.resolve()), filename
    # explicit package_dirs replace the ancestors: package:// then resolves only there
    snake = _snake_with_mesh(urdf_dir, "package://robot/urdf/meshes/box.stl")
    SnakeViewer(snake, viewer=offline_visualizer(), package_dirs=[tmp_path / "pkgs"])
    with pytest.raises(MeshError, match="cannot find"):
        SnakeViewer(snake, viewer=offline_visualizer(), package_dirs=[urdf_dir])


def test_collada_texture_outside_the_roots_is_refused(tmp_path):
    urdf_dir, secret = _confinement_tree(tmp_path)
    (urdf_dir / "meshes" / "body.dae").write_text(
        '<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">'
        "<library_images><image id='i'><init_from>../../../../secret/secret.stl</init_from>"
        "</image></library_images></COLLADA>"
    )
    snake = _snake_with_mesh(urdf_dir, "meshes/body.dae")
    with pytest.raises(MeshError, match="texture") as info:
        SnakeViewer(snake, viewer=offline_visualizer())
    assert str(secret) in str(info.value)


# ----------------------------------------------------------------------------
# the replay explains itself (issue 12); outputs are written atomically
# ----------------------------------------------------------------------------
def _legend(html: str) -> str:
    return html.split('id="snake-legend"', 1)[1].split("\n</div>\n<script>", 1)[0]


def _legend_labels(html: str) -> list[str]:
    block = _legend(html)
    return re.findall(r'<div class="item"><span class="key"[^>]*></span>([^<]+)</div>', block)


def test_export_html_shows_time_and_legend(tmp_path):
    snake = snake_pin.load("paper")
    times = np.linspace(2.0, 6.0, 41)
    xs = _wave(snake, times)
    html = export_html(snake, times, xs, tmp_path / "r.html", theta_ref=0.0).read_text()
    # the time element, starting at t0 and driven by the animation clock
    assert re.search(
        r'<div id="snake-time"[^>]*>\s*t = <span id="snake-time-value">2\.00</span> s', html
    )
    assert "var t0 = 2.0, t1 = 6.0, speed = 1.0, digits = 2;" in html
    assert "viewer.animator" in html and "requestAnimationFrame" in html
    assert _legend_labels(html) == [
        "snake (body, head)",
        "desired path",
        "CM trace",
        "head reference direction",
    ]
    # the keys use the colours drawn in the scene
    for colour in ("#268c3f", "#d85919", "#2f5fbf", "#202020", "#8e24aa"):
        assert colour in _legend(html)
    # only what is drawn is explained; the speed is shown when not real time
    html = export_html(
        snake, times, xs, tmp_path / "r.html", path_line=None, cm_trace=False, speed=10.0
    ).read_text()
    assert _legend_labels(html) == ["snake (body, head)"]
    assert "s (speed &times;10)" in html and "digits = 1;" in html


def test_export_html_is_written_atomically(tmp_path, monkeypatch):
    snake = snake_pin.load("paper")
    times = np.linspace(0.0, 1.0, 11)
    out = tmp_path / "r.html"
    export_html(snake, times, _wave(snake, times), out)
    assert [p.name for p in tmp_path.iterdir()] == ["r.html"]
    before = out.read_bytes()

    def fail(*args):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        export_html(snake, times, _wave(snake, times, speed=0.3), out)
    assert out.read_bytes() == before  # the old file is intact
    assert [p.name for p in tmp_path.iterdir()] == ["r.html"]  # no temporary file left


def test_import_snake_pin_does_not_import_meshcat_or_matplotlib():
    import subprocess

    code = (
        "import sys, snake_pin, snake_pin.viz; snake_pin.viz.resample_trajectory; "
        "print([m for m in sys.modules if m.split('.')[0] in ('meshcat', 'matplotlib')])"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[]"
