"""Hostile inputs to the viewers and ``snake-pin show`` (issues 21 and 22).

* A trajectory's record cannot choose the folders meshes are read from, so the HTML
  export never inlines a file elsewhere on the machine; ``package://`` searches the
  URDF's folder and its two parents, as ``--package-dir``'s help says; a refused mesh
  does not tell whether the file exists.
* The live viewer's meshcat server listens on 127.0.0.1 and dies with its parent,
  even when the parent is killed by SIGKILL.
* ``--fps`` / ``--speed`` out of range are usage errors; write failures name the
  user's file; the frame limit is the documented one.
* The HTML replay frames the whole course and draws the CM trace only up to the
  frame on screen.
"""

from __future__ import annotations

import errno
import math
import os
import re
import select
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import snake_pin
from snake_control.cli import main
from snake_pin.errors import MeshError, ViewerError

pytest.importorskip("meshcat")
import umsgpack  # noqa: E402  (a meshcat dependency)

from snake_pin.viz import MAX_FRAMES, SnakeViewer, export_html, offline_visualizer  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore:zmq.eventloop.ioloop is deprecated")

_SECRET = "SECRET-MESH-BYTES-4711"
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


def _run(capsys, *args) -> tuple[int, str, str]:
    capsys.readouterr()
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def _one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("snake-pin: error: "), err
    return lines[0]


def _save(path: Path, plant: dict, n_links: int = 4, t_final: float = 1.0) -> Path:
    t = np.linspace(0.0, t_final, 11)
    x = np.zeros((t.size, n_links + 2))
    x[:, n_links] = 0.1 * t
    meta = snake_pin.TrajectoryMeta(plant=plant)
    return snake_pin.Trajectory(t, x, np.zeros_like(x), np.zeros((t.size, 0)), meta=meta).save(path)


@pytest.fixture(scope="module")
def paper_npz(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("paper_run")
    return _save(d / "paper.npz", snake_pin.simulation.plant_record(snake_pin.load("paper")))


def _mesh_urdf(filename: str) -> str:
    text = snake_pin.load("paper").chain.urdf_text
    return text.replace('<box size="0.14 0.042 0.042" />', f'<mesh filename="{filename}" />', 1)


def _secret(tmp_path: Path) -> Path:
    secret = tmp_path / "secret" / "secret.stl"
    secret.parent.mkdir(parents=True)
    secret.write_text(_STL.replace("solid box", f"solid {_SECRET}"))
    (secret.parent / "notes.txt").write_text("any file with a suffix")
    return secret


# ----------------------------------------------------------------------------
# issue 22, item 2: mesh roots come from the user, never from a file
# ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("filename", "urdf_path"),
    [
        ("secret.stl", "{secret_dir}/notes.txt"),  # "the URDF's folder" is the secret's
        ("{secret}", "{secret_dir}/notes.txt"),
        ("package://secret/secret.stl", "{tmp}/notes.txt"),  # a package root, too
    ],
)
def test_a_forged_trajectory_cannot_embed_a_file_elsewhere(capsys, tmp_path, filename, urdf_path):
    secret = _secret(tmp_path)
    (tmp_path / "notes.txt").write_text("x")
    fill = {"secret": secret, "secret_dir": secret.parent, "tmp": tmp_path}
    filename, urdf_path = filename.format(**fill), urdf_path.format(**fill)
    names = snake_pin.load("paper").link_names
    plant = {"urdf_text": _mesh_urdf(filename), "urdf_path": urdf_path, "head": "tip"}
    npz = _save(tmp_path / "forged.npz", {**plant, "link_names": list(names)})
    out = tmp_path / "out" / "replay.html"
    out.parent.mkdir()
    status, stdout, err = _run(capsys, "show", npz, "--html", out)
    assert status == 1, (stdout, err)
    line = _one_line_error(err)
    assert filename in line and "--package-dir" in line
    assert not out.exists()
    leaked = [p for p in tmp_path.rglob("*") if p.is_file() and _SECRET in p.read_text("latin1")]
    assert leaked == [secret]


def test_a_snake_rebuilt_from_a_record_names_no_folder(tmp_path):
    secret = _secret(tmp_path)
    plant = {"urdf_text": _mesh_urdf("secret.stl"), "urdf_path": str(secret.parent / "x.txt")}
    snake = snake_pin.TrajectoryMeta(plant=plant).rebuild_plant()
    assert snake.source == f"<recorded {secret.parent / 'x.txt'}>"
    with pytest.raises(MeshError, match="never searched"):
        SnakeViewer(snake, viewer=offline_visualizer())
    # the user's own package_dirs still work for it
    viewer = SnakeViewer(snake, viewer=offline_visualizer(), package_dirs=[secret.parent])
    assert viewer.visual_model.geometryObjects[0].meshPath == str(secret.resolve())


def test_package_uris_search_the_urdf_folder_and_its_two_parents(tmp_path, capsys):
    urdf_dir = tmp_path / "a3" / "a2" / "a1" / "urdf"
    urdf_dir.mkdir(parents=True)
    for level, folder in enumerate([urdf_dir, *urdf_dir.parents][:4]):
        (folder / f"pkg{level}").mkdir()
        (folder / f"pkg{level}" / "box.stl").write_text(_STL)
    for level in range(4):
        (urdf_dir / "snake.urdf").write_text(_mesh_urdf(f"package://pkg{level}/box.stl"))
        snake = snake_pin.Snake.from_urdf(urdf_dir / "snake.urdf", c_t=1.0, c_n=10.0)
        if level <= 2:
            SnakeViewer(snake, viewer=offline_visualizer())
        else:  # the third parent (and beyond) is not searched
            with pytest.raises(MeshError, match="cannot find"):
                SnakeViewer(snake, viewer=offline_visualizer())
    status, help_text, _ = _run(capsys, "show", "--help")
    assert status == 0
    assert "its two parents" in " ".join(help_text.split())


@pytest.mark.parametrize(
    "pattern",
    ["../../secret/{name}", "{secret_dir}/{name}", "package://robot/../../secret/{name}"],
)
def test_a_refusal_does_not_tell_whether_the_file_exists(tmp_path, pattern):
    secret = _secret(tmp_path)
    urdf_dir = tmp_path / "pkgs" / "robot"
    urdf_dir.mkdir(parents=True)
    messages = []
    for name in ("secret.stl", "missing.stl"):
        assert (secret.parent / name).exists() == (name == "secret.stl")
        filename = pattern.format(secret_dir=secret.parent, name=name)
        (urdf_dir / "snake.urdf").write_text(_mesh_urdf(filename))
        snake = snake_pin.Snake.from_urdf(urdf_dir / "snake.urdf", c_t=1.0, c_n=10.0)
        with pytest.raises(MeshError) as info:
            SnakeViewer(snake, viewer=offline_visualizer())
        messages.append(str(info.value).replace(filename, "FILE"))
    assert messages[0] == messages[1]
    assert str(secret) not in messages[0]


# ----------------------------------------------------------------------------
# issue 22, item 10: the meshcat server listens on 127.0.0.1 and dies with its parent
# ----------------------------------------------------------------------------
_CHILD = textwrap.dedent(
    """
    import time
    import snake_pin
    from snake_pin.viz import SnakeViewer

    viewer = SnakeViewer(snake_pin.load("paper"))
    print("SERVER", viewer.viewer.window.server_proc.pid, flush=True)
    time.sleep(600)
    """
)


def _gone(proc) -> bool:
    import psutil

    try:
        return proc.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


@pytest.mark.slow
def test_the_server_listens_on_loopback_and_dies_with_a_killed_parent():
    psutil = pytest.importorskip("psutil")
    child = subprocess.Popen(
        [sys.executable, "-c", _CHILD],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        stdin=subprocess.DEVNULL,
        text=True,
    )
    server = None
    try:
        deadline = time.monotonic() + 180.0
        line = ""
        while not line.startswith("SERVER"):  # meshcat's own lines (the URL) come first
            ready, _, _ = select.select([child.stdout], [], [], deadline - time.monotonic())
            assert ready, "the child did not start a viewer within 180 s"
            line = child.stdout.readline()
            assert line, "the child exited before starting a viewer"
        server = psutil.Process(int(line.split()[1]))
        deadline = time.monotonic() + 30.0
        ports: list = []
        while len(ports) < 2 and time.monotonic() < deadline:  # web (7000...) and zmq (6000...)
            ports = [c.laddr for c in server.net_connections("inet") if c.status == "LISTEN"]
            time.sleep(0.1)
        assert len(ports) >= 2, ports
        assert {a.ip for a in ports} == {"127.0.0.1"}, ports
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
        deadline = time.monotonic() + 30.0
        while not _gone(server) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _gone(server), "the meshcat server outlived its SIGKILLed parent"
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        if server is not None and not _gone(server):
            server.kill()


def test_the_host_is_checked_before_anything_starts(capsys, paper_npz):
    with pytest.raises(ViewerError, match="host"):
        SnakeViewer(snake_pin.load("paper"), host="not an address")
    status, _, err = _run(capsys, "show", paper_npz, "--host", "nowhere.invalid")
    assert status == 2
    assert "--host" in _one_line_error(err)


# ----------------------------------------------------------------------------
# issue 22, low items on show: ranges, and errors naming the user's file
# ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("option", "value", "output", "fragments"),
    [
        ("--fps", "1e-300", "r.html", ("--fps", "0.01", "240")),
        ("--fps", "1e-10", "r.mp4", ("--fps", "0.01", "240")),
        ("--speed", "1e300", "r.html", ("--speed", "1,000,000")),
    ],
)
def test_fps_and_speed_out_of_range_are_usage_errors(
    capsys, tmp_path, paper_npz, option, value, output, fragments
):
    flag = "--html" if output.endswith(".html") else "--video"
    status, stdout, err = _run(capsys, "show", paper_npz, flag, tmp_path / output, option, value)
    assert status == 2, (stdout, err)
    line = _one_line_error(err)
    for fragment in fragments:
        assert fragment in line, line
    assert list(tmp_path.iterdir()) == []


def _no_hidden_names(line: str, target: Path) -> None:
    assert str(target) in line, line
    assert f".{target.name}." not in line, line  # the temporary file beside it


def test_a_missing_output_folder_names_the_users_file(capsys, tmp_path, paper_npz):
    target = tmp_path / "no" / "such" / "r.html"
    status, _, err = _run(capsys, "show", paper_npz, "--html", target)
    assert status == 1
    _no_hidden_names(_one_line_error(err), target)


def test_a_full_disk_names_the_users_file(capsys, tmp_path, paper_npz, monkeypatch):
    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))

    target = tmp_path / "r.html"
    monkeypatch.setattr(Path, "write_text", full)
    status, _, err = _run(capsys, "show", paper_npz, "--html", target)
    monkeypatch.undo()
    assert status == 1
    line = _one_line_error(err)
    _no_hidden_names(line, target)
    assert os.strerror(errno.ENOSPC) in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_a_failing_video_encoder_names_the_users_file(
    capsys, tmp_path, paper_npz, monkeypatch, suffix
):
    pytest.importorskip("matplotlib")
    import matplotlib.animation as animation

    if suffix == ".gif":  # Pillow writes the GIF: it fails once it has written the file
        from PIL import Image

        save = Image.Image.save

        def failing_save(self, fp, *args, **kwargs):
            save(self, fp, *args, **kwargs)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(fp))

        monkeypatch.setattr(Image.Image, "save", failing_save)
    else:
        finish = animation.FFMpegWriter.finish

        def failing_finish(self):
            finish(self)  # the real encoder ends first: no process is left behind
            raise subprocess.CalledProcessError(1, ["ffmpeg", str(self.outfile)])

        monkeypatch.setattr(animation.FFMpegWriter, "finish", failing_finish)
    target = tmp_path / f"r{suffix}"
    status, _, err = _run(capsys, "show", paper_npz, "--video", target, "--fps", "5")
    assert status == 1
    _no_hidden_names(_one_line_error(err), target)
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------
# issue 21, item 7: the frame limit show documents is the one it enforces
# ----------------------------------------------------------------------------
def test_show_enforces_the_frame_limit_it_documents(capsys, tmp_path, paper_npz):
    _, help_text, _ = _run(capsys, "show", "--help")
    assert f"at most {MAX_FRAMES:,}" in " ".join(help_text.split())
    assert "at most 1,000,000" not in " ".join(help_text.split())
    # 1 s at --speed 0.002 and --fps 240: 120,001 frames, over the limit
    status, _, err = _run(
        capsys, "show", paper_npz, "--html", tmp_path / "r.html", "--speed", "0.002", "--fps", "240"
    )
    assert status == 2
    assert f"{MAX_FRAMES:,}" in _one_line_error(err)
    assert not (tmp_path / "r.html").exists()


# ----------------------------------------------------------------------------
# issue 21, item 3: the HTML replay frames the course; the trace lags the snake
# ----------------------------------------------------------------------------
_COURSE = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [0.0, 0.0]])  # [m]


def _course_run(snake, v: float = 0.1, dt: float = 0.5):
    """A straight snake whose CM goes round the 4 m square at v [m/s]."""
    seg = np.diff(_COURSE, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    s_end = np.concatenate([[0.0], np.cumsum(lengths)])
    times = np.arange(0.0, s_end[-1] / v + 1e-9, dt)
    xs = np.zeros((times.size, snake.layout.size))
    for k, s in enumerate(v * times):
        i = min(int(np.searchsorted(s_end, s, side="right")) - 1, len(seg) - 1)
        xs[k, snake.layout.p] = _COURSE[i] + (s - s_end[i]) * seg[i] / lengths[i]
        xs[k, snake.n_joints] = math.atan2(seg[i, 1], seg[i, 0])  # theta_N
    return times, xs


def _commands(html: str) -> list[dict]:
    block = html.split("var commands = [", 1)[1].split("];", 1)[0]
    return [
        umsgpack.unpackb(__import__("base64").b64decode(b))
        for b in re.findall(r'"([A-Za-z0-9+/=]+)"', block)
    ]


def _points(cmd: dict) -> np.ndarray:
    attr = cmd["object"]["geometries"][0]["data"]["attributes"]["position"]
    return np.frombuffer(attr["array"].data, dtype=np.float32).reshape(-1, 3)[:, :2]


def _value_at(track: dict | None, time_: float, default):
    """The value of a discrete (or stepwise-read) track at ``time_``."""
    if track is None:
        return default
    before = [k for k in track["keys"] if k["time"] <= time_ + 1e-9]
    return before[-1]["value"] if before else default


def test_the_html_replay_frames_the_course_and_the_trace_lags(tmp_path):
    from snake_pin.viz.scene import _camera_distance
    from snake_pin.viz.timing import resample_trajectory

    snake = snake_pin.load("paper")
    times, xs = _course_run(snake)
    fps, speed = 10.0, 20.0
    out = export_html(snake, times, xs, tmp_path / "r.html", path_xy=_COURSE, fps=fps, speed=speed)
    commands = _commands(out.read_text(encoding="utf-8"))
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}

    # the camera is fixed (no clip moves the scene) and frames the 4 m square
    assert "/meshcat" not in clips and "/Grid" not in clips
    (shift,) = [c for c in commands if c["type"] == "set_transform" and c["path"] == "/meshcat"]
    target = -np.asarray(shift["matrix"], dtype=float).reshape(4, 4, order="F")[:2, 3]
    np.testing.assert_allclose(target, [2.0, 2.0], atol=0.3)
    (cam,) = [c for c in commands if c["path"] == "/Cameras/default/rotated/<object>"]
    assert np.linalg.norm(cam["value"]) >= _camera_distance(4.0, 4.0)

    # every clip loops over its own keys: all end at the last frame, or they drift apart
    ends = {max(k["time"] for t in c["tracks"] for k in t["keys"]) for c in clips.values()}
    assert len(ends) == 1, ends

    # at t = 37 s the trace drawn is the CM's path up to t = 37 s, ending at the CM
    wall, sim, frames = resample_trajectory(times, xs, fps=fps, speed=speed)
    k = int(np.argmin(abs(sim - 37.0)))
    anim_time = float(wall[k] * fps)
    cm = frames[:, snake.layout.p]
    trace = [c for c in commands if c["type"] == "set_object"]
    trace = [c for c in trace if c["path"].startswith("/meshcat/overlays/cm_trace")]
    assert trace
    drawn = []
    for cmd in trace:
        if cmd["path"].endswith("/tip"):
            continue
        tracks = {t["name"]: t for t in clips.get(cmd["path"], {"tracks": []})["tracks"]}
        if _value_at(tracks.get(".visible"), anim_time, True):
            drawn.append(_points(cmd))
    pts = np.vstack(drawn)
    ahead = np.min(np.linalg.norm(pts[:, None, :] - cm[None, k + 1 :], axis=2), axis=1)
    behind = np.min(np.linalg.norm(pts[:, None, :] - cm[None, : k + 1], axis=2), axis=1)
    assert np.all(behind <= 1e-5), "the trace shows points the CM has not reached yet"
    assert ahead.size and np.max(ahead) > 0  # (cm[k+1:] is not empty)
    tip = {t["name"]: t for t in clips["/meshcat/overlays/cm_trace/tip"]["tracks"]}
    start = np.asarray(_value_at(tip[".position"], anim_time, None))[:2]
    qx, qy, qz, qw = _value_at(tip[".quaternion"], anim_time, None)
    angle = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy**2 + qz**2))
    length = _value_at(tip[".scale"], anim_time, None)[0]
    end = start + length * np.array([math.cos(angle), math.sin(angle)])
    np.testing.assert_allclose(end, cm[k], atol=1e-6)
    assert np.min(np.linalg.norm(pts - start, axis=1)) <= 1e-5  # the tip continues the trace
