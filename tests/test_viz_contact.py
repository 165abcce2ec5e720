"""Pegs and contact forces in the viewers (issue 19, item 7): the HTML replay, the live
viewer's scene, the video and ``snake-pin show``.

The trajectories are built here: a ContactRecord with chosen forces on a known state (the
expected arrows follow from the link angles Pinocchio places the link geometry at and the
CM positions), and one tiny real hybrid run (3 links, 0.04 s, one impact) for the command
line. The expected peg pixels of the video are predicted from the snake's own pixels (its
ends and row give the metres-to-pixels map), not from the plotting code.
"""

from __future__ import annotations

import base64
import math
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

pytest.importorskip("meshcat")
pytest.importorskip("matplotlib")
import umsgpack  # noqa: E402  (a meshcat dependency)

import snake_pin  # noqa: E402
from snake_pin import ViewerError  # noqa: E402
from snake_pin.contact import ContactRecord, Peg, PegField  # noqa: E402
from snake_pin.designs import get_design  # noqa: E402
from snake_pin.viz import (  # noqa: E402
    DEFAULT_FORCE_SCALE,
    SnakeViewer,
    export_html,
    offline_visualizer,
    write_video,
)

SCALE = 2e-3  # [m/N] a non-default arrow scale
FIELD = PegField((Peg(0.05, 0.3, 0.05), Peg(-0.4, -0.35, 0.08), Peg(0.6, -0.3, 0.03)))


@pytest.fixture(scope="module")
def snake():
    return snake_pin.Snake.from_design(get_design("liljeback2010"))  # 10 links of 0.14 m


def _run(snake, n=11):
    """times (0.1 s apart), an undulating state and chosen signed forces (both signs, zeros,
    a link only in contact later) with their record."""
    times = np.linspace(0.0, 1.0, n)
    xs = np.zeros((n, snake.layout.size))
    for i in range(snake.n_joints):
        xs[:, i] = 0.3 * np.sin(np.pi * times - i)
    xs[:, snake.layout.theta_n] = 0.2
    xs[:, snake.layout.p.start] = 0.1 * times
    f = np.zeros((n, snake.n_links))
    f[:, 2] = np.linspace(10.0, 60.0, n)  # pushed along +y
    f[:, 6] = -35.0  # along -y
    f[n // 2 :, 8] = 80.0  # in contact from the middle on
    record = ContactRecord(alpha=np.sign(f).astype(np.int8), contact_force=f,
                           field=FIELD.describe())  # fmt: skip
    return times, xs, f, record


def _commands(html: str) -> list[dict]:
    block = html.split("var commands = [", 1)[1].split("];", 1)[0]
    return [
        umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'"([A-Za-z0-9+/=]+)"', block)
    ]


def _numbered_uuids(commands) -> str:
    """The commands as text with each meshcat uuid replaced by its order of appearance."""

    def plain(obj):
        if isinstance(obj, dict):
            return {k: plain(v) for k, v in obj.items()}
        if isinstance(obj, (list, tuple)):
            return [plain(v) for v in obj]
        if isinstance(obj, umsgpack.Ext):  # typed arrays: compare their bytes
            return ("ext", obj.type, obj.data)
        return obj

    text = repr(plain(commands))
    seen: dict[str, int] = {}
    pattern = r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}"
    return re.sub(pattern, lambda m: f"uuid{seen.setdefault(m.group(0), len(seen))}", text)


def _tracks(commands, path: str) -> dict:
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    return {t["name"]: t["keys"] for t in clips[path]["tracks"]}


def _yaw(quat) -> float:
    qx, qy, qz, qw = quat
    return math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy**2 + qz**2))


def _matrix(cmd) -> np.ndarray:
    return np.array(cmd["matrix"], dtype=float).reshape(4, 4).T  # column-major


def test_html_pegs_are_the_fields_cylinders(snake, tmp_path):
    times, xs, _, record = _run(snake)
    html = export_html(snake, times, xs, tmp_path / "r.html", fps=10, contact=record).read_text()
    commands = _commands(html)
    objects = {c["path"]: c for c in commands if c["type"] == "set_object"}
    poses = {c["path"]: _matrix(c) for c in commands if c["type"] == "set_transform"}
    pegs = sorted((p for p in objects if p.startswith("/meshcat/overlays/pegs/")),
                  key=lambda p: int(p.rsplit("/", 1)[1]))  # fmt: skip
    assert len(pegs) == len(FIELD.pegs)
    radii, centres = [], []
    for path in pegs:
        (geometry,) = objects[path]["object"]["geometries"]
        assert geometry["type"] == "CylinderGeometry"
        assert geometry["radiusTop"] == geometry["radiusBottom"]
        radii.append(geometry["radiusTop"])
        T = poses[path]
        centres.append(T[:2, 3])
        assert_allclose(T[:3, :3] @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-12)  # upright
        assert_allclose(T[2, 3], 0.5 * geometry["height"], rtol=1e-12)  # stands on z = 0
    assert_allclose(centres, FIELD.centres, rtol=0, atol=1e-12)
    assert_allclose(radii, FIELD.radii, rtol=1e-12)
    # the legend names both, with the default scale
    assert "pegs (3)" in html and "contact force (1 cm = 10 N)" in html


@pytest.mark.parametrize("fps", [10.0, 20.0])
def test_html_arrows_follow_the_normal_with_length_scale_times_force(snake, tmp_path, fps):
    """At 10 fps every frame is a sample; at 20 fps every other frame lies half way between
    two samples, where the force and the state are the means of their neighbours."""
    times, xs, f, record = _run(snake)
    out = export_html(snake, times, xs, tmp_path / "r.html", fps=fps, contact=record,
                      force_scale=SCALE)  # fmt: skip
    commands = _commands(out.read_text())
    step = int(fps / 10)
    for i in (2, 6, 8):
        arrow = _tracks(commands, f"/meshcat/overlays/contact_forces/link_{i}")
        link = _tracks(commands, f"/meshcat/snake/visuals/link_{i + 1}_0")  # Pinocchio's pose
        assert len(arrow[".scale"]) == len(times) * step - (step - 1)
        for k, key in enumerate(arrow[".scale"]):
            a, b = divmod(k, step)
            force = f[a] if b == 0 else 0.5 * (f[a] + f[a + 1])
            x = xs[a] if b == 0 else 0.5 * (xs[a] + xs[a + 1])
            length = SCALE * abs(force[i])
            assert_allclose(key["value"][0], max(length, 1e-9), rtol=1e-12)
            # along the link normal (local +y, from Pinocchio's placement) times sgn(f)
            normal = _yaw(link[".quaternion"][k]["value"]) + math.copysign(0.5 * math.pi, force[i])
            yaw = _yaw(arrow[".quaternion"][k]["value"])
            assert abs(math.remainder(yaw - normal, 2 * math.pi)) < 1e-9
            # from the link's CM
            assert_allclose(arrow[".position"][k]["value"][:2], snake.link_positions(x)[i],
                            atol=1e-12)  # fmt: skip
    # links never in contact get no arrow at all
    paths = {c.get("path") for c in commands}
    assert "/meshcat/overlays/contact_forces/link_0" not in paths


def test_a_plain_run_renders_as_before(snake, tmp_path):
    """No record: no peg, no arrow, no legend row; the scene is the same command for command
    (meshcat's random uuids numbered in order) as with contact=None given and whatever
    force_scale (unused)."""
    times, xs, _, _ = _run(snake)
    plain = export_html(snake, times, xs, tmp_path / "a.html", fps=10).read_text()
    again = export_html(snake, times, xs, tmp_path / "b.html", fps=10, contact=None,
                        force_scale=0.123).read_text()  # fmt: skip
    assert _numbered_uuids(_commands(plain)) == _numbered_uuids(_commands(again))
    assert plain.split("</script>")[-1] == again.split("</script>")[-1]  # the overlay
    paths = {c.get("path", "") for c in _commands(plain)}
    assert not [p for p in paths if "pegs" in p or "contact_forces" in p]
    assert "pegs" not in plain.split("snake-legend", 1)[1] and "contact force" not in plain
    sv = SnakeViewer(snake, viewer=offline_visualizer())
    sv.play(times, xs, speed=1e3, fps=10)
    assert sv.viewer.window.object("/meshcat/overlays/pegs/0") is None


def test_live_viewer_draws_pegs_and_the_last_frames_arrows(snake):
    times, xs, f, record = _run(snake)
    sv = SnakeViewer(snake, viewer=offline_visualizer())
    frames = sv.play(times, xs, speed=1.0, fps=10, contact=record, force_scale=SCALE)  # 1 s
    assert frames == len(times)
    win = sv.viewer.window
    for j, peg in enumerate(FIELD.pegs):
        T = win.transform(f"/meshcat/overlays/pegs/{j}")
        assert_allclose(T[:2, 3], [peg.x, peg.y], atol=1e-12)
        (geometry,) = win.object(f"/meshcat/overlays/pegs/{j}")["object"]["geometries"]
        assert geometry["radiusTop"] == pytest.approx(peg.radius, rel=1e-12)
    theta = snake.link_angles(xs[-1])
    for i in (2, 6, 8):
        T = win.transform(f"/meshcat/overlays/contact_forces/link_{i}")
        # the unit arrow's +x axis, scaled: the force vector times SCALE
        expected = SCALE * f[-1, i] * np.array([-math.sin(theta[i]), math.cos(theta[i])])
        assert_allclose(T[:2, 0], expected, atol=1e-12)
        assert_allclose(T[:2, 3], snake.link_positions(xs[-1])[i], atol=1e-12)
    sv.draw_pegs(PegField((Peg(5.0, 5.0, 0.2),)))  # replaces the field drawn
    assert win.object("/meshcat/overlays/pegs/1") is None
    assert_allclose(win.transform("/meshcat/overlays/pegs/0")[:2, 3], [5.0, 5.0])


@pytest.mark.parametrize("bad", [0.0, -1e-3, math.nan, math.inf, "1", None, True])
def test_a_bad_force_scale_is_a_viewer_error(snake, tmp_path, bad):
    times, xs, _, record = _run(snake)
    with pytest.raises(ViewerError, match="force_scale"):
        export_html(snake, times, xs, tmp_path / "r.html", contact=record, force_scale=bad)
    with pytest.raises(ViewerError, match="force_scale"):
        write_video(snake, times, xs, tmp_path / "r.gif", contact=record, force_scale=bad)
    sv = SnakeViewer(snake, viewer=offline_visualizer())
    with pytest.raises(ViewerError, match="force_scale"):
        sv.play(times, xs, speed=1e3, contact=record, force_scale=bad)
    with pytest.raises(ViewerError, match="force_scale"):
        sv.draw_contact_forces(xs[0], np.zeros(snake.n_links), scale=bad)
    assert not list(tmp_path.iterdir())  # refused before anything is written


def test_a_record_of_the_wrong_length_is_refused(snake, tmp_path):
    times, xs, f, record = _run(snake)
    short = ContactRecord(alpha=record.alpha[:-1], contact_force=f[:-1], field=record.field)
    with pytest.raises(snake_pin.StateError, match="contact_force"):
        export_html(snake, times, xs, tmp_path / "r.html", contact=short)


# -- the video ----------------------------------------------------------------------------
def _gif_frame(path, k: int = 0) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as gif:
        gif.seek(k)
        return np.asarray(gif.convert("RGB")).astype(int)


def _still(snake, n=2):
    """A straight snake along +x, CM at the origin, not moving: (times, xs)."""
    return np.linspace(0.0, 0.1, n), np.zeros((n, snake.layout.size))


def _metres_to_pixels(rgb: np.ndarray, half_length: float):
    """(px per m, pixel of the world origin) from the straight snake's pixels (green body,
    orange head): it spans x in [-half_length, half_length] m at y = 0, drawn with round
    caps of half its thickness."""
    r, g, b = (rgb[..., i] for i in range(3))
    body = (g - r > 40) & (g - b > 25)
    head = (r - b > 120) & (g > 55) & (g < 130)
    snake = body | head
    h, w = snake.shape
    snake[int(0.6 * h) :, int(0.55 * w) :] = False  # the legend's keys
    ys, xs = np.nonzero(snake)
    thickness = np.count_nonzero(snake[:, int(np.median(xs))])
    px_per_m = (xs.max() - xs.min() + 1 - thickness) / (2 * half_length)
    return px_per_m, np.array([0.5 * (xs.max() + xs.min()), ys.mean()])


def test_a_video_frame_shows_the_peg_where_it_is(snake, tmp_path):
    times, xs = _still(snake)
    peg = Peg(0.35, 0.2, 0.06)
    record = ContactRecord(alpha=np.zeros((2, snake.n_links), dtype=np.int8),
                           contact_force=np.zeros((2, snake.n_links)),
                           field=PegField((peg,)).describe())  # fmt: skip
    plain = _gif_frame(write_video(snake, times, xs, tmp_path / "a.gif", fps=10))
    pegged = _gif_frame(write_video(snake, times, xs, tmp_path / "b.gif", fps=10, contact=record))
    px_per_m, origin = _metres_to_pixels(plain, 0.5 * float(np.sum(snake.link_lengths)))
    centre = origin + px_per_m * np.array([peg.x, -peg.y])  # image rows grow downwards
    changed = np.abs(pegged - plain).max(axis=2) > 30  # (the GIF palette shifts a little)
    h, w = changed.shape
    changed[int(0.6 * h) :, int(0.55 * w) :] = False  # the legend (lower right) gains rows
    ys, xs_ = np.nonzero(changed)
    assert_allclose([xs_.mean(), ys.mean()], centre, atol=2.0)  # [px]
    area = np.pi * (peg.radius * px_per_m) ** 2
    assert abs(changed.sum() - area) < 0.15 * area
    grey = pegged[ys, xs_]
    assert np.median(np.abs(grey - 255 * np.array([0.45, 0.45, 0.48])).max(axis=1)) < 20


def test_a_video_frame_shows_the_force_arrow_on_the_normal(snake, tmp_path):
    """A 100 N push along +y on link 8 (of 10) and 60 N along -y on link 3 at a 1e-3 m/N
    scale: red pixels from each CM, 0.1 m and 0.06 m long, on their own side."""
    times, xs = _still(snake)
    f = np.zeros((2, snake.n_links))
    f[:, 7], f[:, 2] = 100.0, -60.0
    record = ContactRecord(alpha=np.sign(f).astype(np.int8), contact_force=f,
                           field=PegField((Peg(0.0, 0.6, 0.02),)).describe())  # fmt: skip
    rgb = _gif_frame(write_video(snake, times, xs, tmp_path / "f.gif", fps=10, contact=record))
    px_per_m, origin = _metres_to_pixels(rgb, 0.5 * float(np.sum(snake.link_lengths)))
    r, g, b = (rgb[..., i] for i in range(3))
    red = (r - g > 90) & (r - b > 90)
    h, w = red.shape
    red[int(0.6 * h) :, int(0.55 * w) :] = False  # the legend's key
    cms = snake.link_positions(xs[0])
    for link, length in ((7, 0.1), (2, -0.06)):
        cx = origin[0] + px_per_m * cms[link, 0]
        near = red.copy()
        near[:, : int(cx - 15)] = near[:, int(cx + 15) :] = False
        ys, xs_ = np.nonzero(near)
        assert len(ys) > 10
        assert abs(xs_.mean() - cx) < 2.0
        tip = origin[1] - px_per_m * length  # the far end, image rows downwards
        far = ys.min() if length > 0 else ys.max()
        assert abs(far - tip) < 3.0


# -- the command line, with a real hybrid run --------------------------------------------
class _Push(snake_pin.Controller):
    """Constant joint torques [N m] (the test's own)."""

    def control(self, t, x, xdot, z):
        return np.array([1.0, -1.0]), np.zeros(0)


@pytest.fixture(scope="module")
def hybrid_npz(tmp_path_factory):
    """A 3-link snake moving at 0.5 m/s towards a peg 1 cm away: one impact at ~0.02 s,
    then a contact force (~20 N) on link 2; 0.04 s, ~0.5 s to simulate."""
    design = get_design("liljeback2010").replace(n_links=3)
    plant = snake_pin.Snake.from_design(design, snake_pin.IsotropicCoulombGround(0.3, 1e-2))
    field = PegField((Peg(0.0, 0.06, 0.05), Peg(0.3, -0.2, 0.04)))
    x0 = plant.layout.join(np.zeros(2), 0.0, np.zeros(2))
    xdot0 = plant.layout.join(np.zeros(2), 0.0, [0.0, 0.5])
    traj = snake_pin.simulate(plant, _Push(), x0, xdot0, 0.04, obstacles=field,
                              dt_sample=0.005, rtol=1e-6, atol=1e-8, method="RK45")  # fmt: skip
    assert traj.contact is not None and np.abs(traj.contact.contact_force).max() > 1.0
    path = tmp_path_factory.mktemp("hybrid") / "trajectory.npz"
    traj.save(path)
    return path, traj, field


def test_show_draws_the_recorded_pegs_and_forces(hybrid_npz, tmp_path, capsys):
    from snake_control.cli import main

    path, traj, field = hybrid_npz
    html, gif = tmp_path / "r.html", tmp_path / "r.gif"
    code = main(["show", str(path), "--html", str(html), "--video", str(gif), "--speed", "0.05",
                 "--fps", "10", "--force-scale", "0.004"])  # fmt: skip
    assert code == 0
    assert "2 pegs, contact forces at 0.004 m/N" in capsys.readouterr().out
    commands = _commands(html.read_text())
    objects = {c["path"]: c for c in commands if c["type"] == "set_object"}
    radii = [objects[f"/meshcat/overlays/pegs/{j}"]["object"]["geometries"][0]["radiusTop"]
             for j in range(2)]  # fmt: skip
    assert_allclose(radii, field.radii, rtol=1e-12)
    # frames every 0.005 s of simulated time (0.05 x 10 fps): frame k is sample k
    arrow = _tracks(commands, "/meshcat/overlays/contact_forces/link_1")
    f = traj.contact.contact_force[:, 1]
    for k in range(len(traj.t)):
        assert_allclose(arrow[".scale"][k]["value"][0], max(0.004 * abs(f[k]), 1e-9),
                        rtol=1e-9)  # fmt: skip
    bad = ["show", str(path), "--html", str(tmp_path / "x.html"), "--force-scale", "nan"]
    assert main(bad) == 2
    assert "--force-scale" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()
    assert DEFAULT_FORCE_SCALE == 1e-3  # the documented default (README, --help)
