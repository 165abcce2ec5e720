"""``snake-pin simulate --path/--guidance/--sigma/--accept-radius/--loop`` and every path drawn.

The options build the guidance of ``snake_control`` (checked field by field); bad values
are one line on stderr with exit status 2, before any output folder is made. Each kind of
path, recorded in a short run, is drawn by ``show --html`` (read back from the scene's
embedded meshcat commands), by ``show --video`` (the points handed to ``write_video``,
and one GIF written) and in Fig. 7 (the ``Line2D`` read back). The README's one command
for a way-point course runs, shortened, as a subprocess.
"""

from __future__ import annotations

import base64
import math
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

import snake_pin
from snake_control import PathFollowingController
from snake_control.cli import build_parser, main
from snake_control.cli.simulate import guidance_of
from snake_control.guidance import IntegralLOS, LOSGuidance
from snake_control.paths import Circle, Line, Spline, Waypoints, parse_path, path_from_dict

pytestmark = pytest.mark.filterwarnings("ignore:zmq.eventloop.ioloop is deprecated")

REPO = Path(__file__).resolve().parents[1]

#: One of each path kind, with a start (CM, head angle) that is not the circle's centre.
PATHS = {
    "line": ("line:0,1,1,1", (0.0, 0.0), 0.0),
    "circle": ("circle:1,2,2", (1.0, -0.5), 0.0),
    "circle-cw": ("circle:0,0,1.5,cw", (0.0, 2.0), 0.0),
    "waypoints": ("waypoints:0,0;5,2;10,0", (0.0, -0.5), 0.0),
    "spline": ("spline:0,0;4,1;8,-1;12,0", (0.0, -0.5), 0.0),
    "spline-closed": ("spline-closed:0,0;3,0;3,3;0,3", (0.0, -0.5), 0.0),
}


def _args(*argv):
    return build_parser().parse_args(["simulate", "--design", "paper", "--out", "x", *argv])


def _run(capsys, *argv):
    capsys.readouterr()
    status = main([str(a) for a in argv])
    out = capsys.readouterr()
    return status, out.out, out.err


# ----------------------------------------------------------------------------
# options -> guidance
# ----------------------------------------------------------------------------
def test_default_is_the_papers_los_on_the_x_axis():
    g = guidance_of(_args())
    assert type(g) is LOSGuidance
    assert g.look_ahead == 3.0
    assert g.path == Line(point=(0.0, 0.0), direction=(1.0, 0.0))
    assert g.sigma == 0.0


@pytest.mark.parametrize("name", sorted(PATHS))
def test_each_path_kind_is_parsed_into_the_guidance(name):
    spec = PATHS[name][0]
    g = guidance_of(_args("--path", spec, "--look-ahead", "1.5"))
    assert g.look_ahead == 1.5
    expected = parse_path(spec)
    assert g.path == expected
    assert g.path.describe() == expected.describe()


def test_ilos_sigma_accept_radius_and_loop_reach_the_guidance():
    g = guidance_of(_args("--path", "waypoints:0,0;4,0;4,4", "--guidance", "ilos",
                          "--sigma", "0.25", "--accept-radius", "0.3", "--loop"))  # fmt: skip
    assert type(g) is IntegralLOS
    assert (g.integral_gain, g.sigma) == (0.25, 0.25)
    assert g.path == Waypoints(points=((0, 0), (4, 0), (4, 4)), accept_radius=0.3, loop=True)
    g = guidance_of(_args("--guidance", "ilos"))  # sigma: IntegralLOS's default
    assert g.integral_gain == IntegralLOS(look_ahead=1.0).integral_gain == 1.0
    g = guidance_of(_args("--path", "waypoints:0,0;1,0"))  # Waypoints' defaults
    assert (g.path.accept_radius, g.path.loop) == (0.5, False)


def test_controller_of_a_waypoint_ilos_run_has_its_states(tmp_path, capsys):
    status, out, err = _run(capsys, "simulate", "--design", "paper", "--path",
                            "waypoints:0,0;0.3,0;0.3,1", "--accept-radius", "0.2",
                            "--guidance", "ilos", "--sigma", "0.1", "--p0=0,0", "--theta0", "0",
                            "--t-final", "6", "--no-progress", "--out", tmp_path)  # fmt: skip
    assert status == 0, err
    traj = snake_pin.Trajectory.load(tmp_path / "trajectory.npz")
    g = traj.meta.controller["guidance"]
    assert g == {
        "type": "IntegralLOS",
        "look_ahead": 3.0,
        "path": {"type": "Waypoints", "points": [[0.0, 0.0], [0.3, 0.0], [0.3, 1.0]],
                 "accept_radius": 0.2, "loop": False},
        "integral_gain": 0.1,
    }  # fmt: skip
    assert traj.z.shape[1] == 4  # phi_o, phi_o_dot, y_int, segment
    seg = traj.z[:, 3]
    # the first switch happens at the first sample inside the circle of acceptance of (0.3, 0)
    inside = np.hypot(traj.p[:, 0] - 0.3, traj.p[:, 1]) < 0.2
    assert inside.any() and seg[0] == 0 and seg[-1] == 1
    k = int(np.argmax(seg == 1))
    assert inside[k] and not inside[: k - 1].any()


BAD = {
    "one waypoint": (["--path", "waypoints:0,0"], "at least 2 points"),
    "repeated point": (["--path", "waypoints:0,0;1,1;1,1"], "same point"),
    "radius 0": (["--path", "circle:0,0,0"], "radius must be finite and > 0"),
    "radius < 0": (["--path", "circle:0,0,-2"], "radius must be finite and > 0"),
    "zero direction": (["--path", "line:0,0,0,0"], "nonzero"),
    "line arity": (["--path", "line:1,2"], "takes 4 numbers"),
    "unknown kind": (["--path", "ellipse:0,0,1"], "unknown path kind 'ellipse'"),
    "no kind": (["--path", "0,0,1,0"], "KIND:VALUES"),
    "not numbers": (["--path", "circle:a,b,c"], "not a list of numbers"),
    "spline of 2": (["--path", "spline:0,0;1,0"], "at least 3 points"),
    "Delta 0": (["--look-ahead", "0"], "--look-ahead: must be > 0"),
    "Delta < 0": (["--look-ahead=-1"], "--look-ahead: must be > 0"),
    "sigma < 0": (["--guidance", "ilos", "--sigma=-0.1"], "--sigma: must be >= 0"),
    "sigma nan": (["--guidance", "ilos", "--sigma", "nan"], "finite"),
    "sigma without ilos": (["--sigma", "1"], "--sigma applies to --guidance ilos"),
    "unknown guidance": (["--guidance", "pid"], "invalid choice: 'pid'"),
    "accept radius 0": (["--path", "waypoints:0,0;1,0", "--accept-radius", "0"], "> 0"),
    "accept radius, circle": (["--path", "circle:0,0,2", "--accept-radius", "1"],
                              "--accept-radius applies to a waypoints: path, not to a circle"),
    "loop, line": (["--loop"], "--loop applies to a waypoints: path, not to a line"),
    "start at the centre": (["--path", "circle:1,2,3", "--p0=1,2"], "centre of the circle"),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_values_are_one_line_errors_with_status_2(capsys, tmp_path, name):
    argv, fragment = BAD[name]
    out = tmp_path / "never"
    status, stdout, err = _run(capsys, "simulate", "--design", "paper", "--t-final", "1",
                               "--no-progress", "--out", out, *argv)  # fmt: skip
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("snake-pin: error: "), err
    assert fragment in lines[0], lines[0]
    assert "Traceback" not in err and stdout == ""
    assert not out.exists()


def test_help_lists_the_guidance_options(capsys):
    status, out, _ = _run(capsys, "simulate", "--help")
    assert status == 0
    for flag in ("--path KIND:VALUES", "--guidance {los,ilos}", "--sigma SIGMA",
                 "--accept-radius M", "--loop"):  # fmt: skip
        assert flag in out


# ----------------------------------------------------------------------------
# every path draws
# ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 2 s run of the paper robot on each path: {name: (trajectory file, trajectory)}."""
    d = tmp_path_factory.mktemp("paths")
    snake = snake_pin.load("paper")
    out = {}
    for name, (spec, p0, theta0) in PATHS.items():
        ctrl = PathFollowingController(snake, guidance=LOSGuidance(1.5, path=parse_path(spec)))
        x0 = snake.straight_state(theta_n=theta0, p=p0)
        traj = snake_pin.simulate(snake, ctrl, x0, np.zeros(snake.layout.size), 2.0,
                                  dt_sample=0.1)  # fmt: skip
        out[name] = (traj.save(d / f"{name}.npz"), traj)
    return out


def _expected_points(traj) -> np.ndarray:
    """What should be drawn: the recorded path's draw_points(); a line over the CM motion."""
    path = path_from_dict(traj.meta.controller["guidance"]["path"])
    if isinstance(path, Line):
        along = (traj.p - path.point) @ np.asarray(path.direction)
        return path.draw_points(2, span=(along.min() - 2.0, along.max() + 2.0))
    return path.draw_points(400)


def _check_drawn(name, traj, pts):
    """pts (M, 2) is the path of traj: closed-form checks per kind, and draw_points()."""
    path = path_from_dict(traj.meta.controller["guidance"]["path"])
    assert_allclose(pts, _expected_points(traj), atol=1e-5)  # float32 in the scene
    if isinstance(path, Line):  # two ends on the line, covering the CM motion +- 2 m
        d = np.asarray(path.direction)
        normal = np.array([-d[1], d[0]])
        assert_allclose((pts - path.point) @ normal, 0.0, atol=1e-5)
        along = (traj.p - path.point) @ d
        assert_allclose(np.sort((pts - path.point) @ d), [along.min() - 2, along.max() + 2],
                        atol=1e-5)  # fmt: skip
    elif isinstance(path, Circle):  # on the circle, all the way round
        r = np.hypot(*(pts - path.center).T)
        assert_allclose(r, path.radius, rtol=1e-6)
        angles = np.arctan2(*(pts - path.center).T[::-1])
        assert np.max(np.diff(np.sort(angles))) < 0.05 and np.ptp(angles) > 2 * math.pi - 0.05
    elif isinstance(path, Waypoints):  # the way-points, in order
        assert_allclose(pts, np.asarray(path.points), atol=1e-6)
    elif isinstance(path, Spline):  # through every knot, the closed one back to its start
        for q in path.points:
            assert np.min(np.hypot(*(pts - q).T)) < 1e-5, q
        assert_allclose(pts[0], path.points[0], atol=1e-6)
        assert_allclose(pts[-1], path.points[-1], atol=1e-6)
    else:  # pragma: no cover
        raise AssertionError(name)


def _scene_path_points(html: str) -> np.ndarray:
    import umsgpack

    block = html.split("var commands = [", 1)[1].split("];", 1)[0]
    commands = [umsgpack.unpackb(base64.b64decode(b))
                for b in re.findall(r'"([A-Za-z0-9+/=]+)"', block)]  # fmt: skip
    (cmd,) = [c for c in commands
              if c["type"] == "set_object" and c["path"] == "/meshcat/overlays/path"]  # fmt: skip
    attr = cmd["object"]["geometries"][0]["data"]["attributes"]["position"]
    arr = attr["array"]
    values = np.frombuffer(arr.data if hasattr(arr, "data") else arr, dtype=np.float32)
    xyz = values.reshape(-1, attr["itemSize"])
    assert_allclose(xyz[:, 2], 0.002, atol=1e-7)  # just above the grid
    return xyz[:, :2].astype(float)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_show_html_draws_each_path(capsys, tmp_path, recorded, name):
    pytest.importorskip("meshcat")
    npz, traj = recorded[name]
    html = tmp_path / "replay.html"
    status, out, err = _run(capsys, "show", npz, "--html", html, "--fps", "5")
    assert status == 0, err
    text = html.read_text(encoding="utf-8")
    _check_drawn(name, traj, _scene_path_points(text))
    assert "desired path" in text  # the legend


def test_show_video_draws_the_path(capsys, tmp_path, recorded, monkeypatch):
    pytest.importorskip("PIL")
    import snake_pin.viz as viz

    seen = {}
    real = viz.write_video

    def spy(*args, **kwargs):
        seen[Path(args[3]).name] = np.asarray(kwargs["path_xy"])
        return real(*args, **kwargs)

    monkeypatch.setattr(viz, "write_video", spy)
    for name in ("circle", "waypoints"):
        npz, traj = recorded[name]
        gif = tmp_path / f"{name}.gif"
        status, out, err = _run(capsys, "show", npz, "--video", gif, "--fps", "4")
        assert status == 0, err
        assert gif.read_bytes()[:6] == b"GIF89a"
        _check_drawn(name, traj, seen[gif.name])
    status, _, err = _run(capsys, "show", npz, "--video", tmp_path / "x.avi")
    assert status == 2 and "--video takes a .mp4 or .gif file" in err
    assert not (tmp_path / "x.avi").exists()


@pytest.mark.parametrize("name", sorted(PATHS))
def test_fig7_draws_each_path(recorded, name):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from snake_control.figures import plot_path

    _, traj = recorded[name]
    ax = Figure().add_subplot()
    line = plot_path(ax, traj, margin=2.0)
    assert line.get_gid() == "desired_path"
    assert [ln for ln in ax.get_lines() if ln.get_gid() == "desired_path"] == [line]
    _check_drawn(name, traj, np.column_stack(line.get_data()))
    cm = [ln for ln in ax.get_lines() if ln.get_label() == "CM of the robot"]
    assert_allclose(np.column_stack(cm[0].get_data()), traj.p)


def test_an_old_record_without_path_draws_its_line():
    from snake_control.figures import desired_path_xy

    t = np.linspace(0.0, 1.0, 3)
    x = np.zeros((3, 6))
    x[:, 4] = [1.0, 2.0, 3.0]
    meta = snake_pin.TrajectoryMeta(controller={"guidance": {"point": [0.0, 1.0],
                                                             "direction": [2.0, 0.0]}})  # fmt: skip
    traj = snake_pin.Trajectory(t=t, x=x, xdot=np.zeros_like(x), z=np.zeros((3, 0)), meta=meta)
    assert_allclose(desired_path_xy(traj, margin=0.5), [[0.5, 1.0], [3.5, 1.0]])


# ----------------------------------------------------------------------------
# the README's one command
# ----------------------------------------------------------------------------
def _readme_course_command() -> str:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("## Guidance on any path", 1)[1]
    block = section.split("```bash", 1)[1].split("```", 1)[0]
    (command,) = [ln for ln in block.replace("\\\n", " ").splitlines()
                  if ln.startswith("snake-pin simulate")]  # fmt: skip
    return command.split("  #", 1)[0].strip()


@pytest.mark.slow
def test_readme_way_point_course_command_runs(tmp_path):
    pytest.importorskip("meshcat")
    command = _readme_course_command()
    argv = shlex.split(command.replace("&&", " && "))
    assert "&&" in argv and argv.count("snake-pin") == 2
    i = argv.index("--t-final")
    assert float(argv[i + 1]) >= 300  # long enough for the course, in the README
    argv[i + 1] = "4"  # shortened here
    out = tmp_path / "course"
    argv = [a.replace("runs/course", str(out)) for a in argv]
    exe = Path(sys.executable).with_name("snake-pin")
    prog = [str(exe)] if exe.exists() else [sys.executable, "-m", "snake_control.cli"]
    cut = argv.index("&&")
    for part in (argv[1:cut], argv[cut + 2 :]):
        proc = subprocess.run(prog + part + (["--no-progress"] if part[0] == "simulate" else []),
                              capture_output=True, text=True, timeout=300,
                              stdin=subprocess.DEVNULL, cwd=tmp_path)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
    traj = snake_pin.Trajectory.load(out / "trajectory.npz")
    record = traj.meta.controller["guidance"]["path"]
    assert record["type"] == "Waypoints" and record["loop"] is True
    assert traj.meta.plant["design"]["name"] == "paper_snake"
    assert traj.t[-1] == pytest.approx(4.0)
    html = (out / "replay.html").read_text(encoding="utf-8")
    assert_allclose(_scene_path_points(html), record["points"], atol=1e-6)
