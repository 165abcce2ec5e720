"""``snake-pin show``: replay a trajectory in meshcat, or export it as one HTML file or a video.

Each draws the recorded guidance path (line, circle, way-points, spline) as points.

The live viewer owns a meshcat server subprocess, listening on 127.0.0.1 unless --host
says otherwise; SIGTERM and SIGHUP (as well as Ctrl-C) close it before the command exits,
and it exits by itself when the command dies in any other way (SIGKILL included), so no
server outlives the command (see :mod:`snake_pin.viz.server`).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import select
import sys
import time
import zipfile
from pathlib import Path

import numpy as np

from snake_pin.dynamics import Snake
from snake_pin.errors import CLIError, MeshError, SnakePinError, ViewerError
from snake_pin.io import check_output
from snake_pin.viz.contact import DEFAULT_FORCE_SCALE, check_force_scale
from snake_pin.viz.server import DEFAULT_HOST, check_host
from snake_pin.viz.timing import MAX_FPS, MAX_SPEED, MIN_FPS, replay_frame_count

from .common import (
    MAX_FRAMES,
    MAX_WAIT,
    PROG,
    add_command,
    add_snake_source,
    exit_on_signals,
    load_snake,
    nonnegative,
    number,
    printable,
    shipped_list,
    usage_error,
)

__all__ = ["add_parser", "run"]

_EPILOG = f"""\
Without --design/--urdf the snake is taken from the trajectory: a shipped design or
the URDF text it was simulated with, which the trajectory records (the file itself need
not exist any more; meshes it names need --urdf or --package-dir). The desired path
drawn is the one the run followed (a line over the CM's motion, a circle, the
way-points, a spline). Without --html or --video a meshcat server is started and its
URL printed; the replay starts once Enter is pressed (interactive terminal) or after
--wait seconds; with no interactive input and no --wait it starts at once. After the
replay, Enter (or Ctrl-C) closes the viewer. A run with pegs (simulate --scenario, or
obstacles in its configuration) shows them, and the contact force on each link in contact
as a red arrow from its CM along the force, --force-scale metres per newton long (in the
viewer, the HTML replay and the video). A replay lasts (simulated time) / --speed
and has ceil((simulated time) / --speed * --fps) + 1 frames, at most {MAX_FRAMES:,}.

examples:
  {PROG} show runs/tapered6/trajectory.npz --speed 5
  {PROG} show runs/tapered6/trajectory.npz --html replay.html --speed 10
  {PROG} show runs/course/trajectory.npz --video course.mp4 --speed 20 --fps 15
  {PROG} show run.npz --urdf my_snake.urdf --wait 10
  {PROG} show run.npz --package-dir /opt/ros/share --html replay.html
  {PROG} show runs/serpenoid/trajectory.npz --video pegs.mp4 --force-scale 0.005
"""


def _load_trajectory(path: str):
    from snake_pin.simulation import Trajectory

    p = Path(path)
    if not p.is_file():
        raise CLIError(f"cannot read trajectory {path}: no such file")
    if not zipfile.is_zipfile(p):
        raise CLIError(
            f"cannot read trajectory {path}: not an .npz archive (write one with "
            f"'{PROG} simulate ... --out DIR')"
        )
    return Trajectory.load(p)  # bounded; a SnakePinError names what is wrong


def _infer_snake(traj, path: str) -> tuple[Snake, str]:
    """The plant a trajectory was simulated with, rebuilt from its meta (or CLIError)."""
    ask = f"pass --design NAME (shipped: {shipped_list()}) or --urdf PATH"
    plant = traj.meta.plant
    if not {"design", "urdf_text", "urdf_path"} & set(plant):
        source = plant.get("source")
        said = f" (it names {printable(repr(source), limit=200)} only)" if source else ""
        raise CLIError(f"{path} does not record the snake it was simulated with{said}; {ask}")
    try:
        snake = traj.meta.rebuild_plant()
    except SnakePinError as exc:
        raise CLIError(f"{path}: cannot rebuild its snake ({exc}); {ask}") from None
    if "design" in plant:
        return snake, f"design {snake.design.name if snake.design else '?'}"
    return snake, printable(plant.get("source", "the recorded snake"), limit=200)


def _path_xy(traj) -> np.ndarray:
    """The recorded guidance path as points (M, 2) [m] (a line over the CM motion).

    ``snake_control.figures.desired_path_xy``: the viewers take plain points, the path
    objects stay in snake_control (imported here, lazily, by the command line only).
    """
    try:
        from snake_control.figures import desired_path_xy
    except ImportError as exc:
        raise CLIError(
            f"cannot import the controllers of this project ({exc}); reinstall snake-pin"
        ) from None
    try:
        return desired_path_xy(traj)
    except SnakePinError as exc:
        raise CLIError(f"the trajectory's path record is invalid ({exc})") from None


def _check_frame_count(args, traj) -> None:
    """The replay's frame count, as every viewer counts it (usage error above MAX_FRAMES)."""
    duration = float(traj.t[-1] - traj.t[0])
    try:
        replay_frame_count(duration, fps=args.fps, speed=args.speed)
    except ViewerError:
        frames = duration / args.speed * args.fps + 1  # inf on overflow
        usage_error(
            args,
            f"{duration:g} s at --speed {args.speed:g} and --fps {args.fps:g} is "
            f"{frames:.3g} frames, more than the {MAX_FRAMES:,} of a replay (a higher --speed "
            "or a lower --fps)",
        )


def run(args) -> int:
    """Replay or export the trajectory; 0 on success."""
    if args.video is not None and Path(args.video).suffix.lower() not in (".mp4", ".gif"):
        usage_error(args, f"--video takes a .mp4 or .gif file, got {args.video!r}")
    for target in (args.html, args.video):  # refused before the rendering, not after it
        if target is not None:
            check_output(target)
    traj = _load_trajectory(args.trajectory)
    _check_frame_count(args, traj)
    if args.design is not None or args.urdf is not None:
        snake = load_snake(args, need_friction=False)
        label = args.design if args.design is not None else str(args.urdf)
    else:
        snake, label = _infer_snake(traj, args.trajectory)
    if snake.n_links != traj.n_links:
        raise CLIError(
            f"{args.trajectory} is of a {traj.n_links}-link snake, "
            f"{label} has {snake.n_links} links"
        )
    try:
        if args.html is not None or args.video is not None:
            if args.html is not None:
                _export(args, snake, traj, label)
            if args.video is not None:
                _video(args, snake, traj, label)
            _record_replays(args)
            return 0
        with exit_on_signals():
            return _live(args, snake, traj, label)
    except MeshError as exc:
        if exc.needs != "package_dirs":
            raise
        remedy = "pass --package-dir DIR with the folder(s) holding the meshes or the ROS packages"
        raise MeshError(f"{exc.problem}; {remedy}", name=exc.name, problem=exc.problem,
                        needs=exc.needs) from None  # fmt: skip


def _export(args, snake, traj, label) -> int:
    from snake_pin.viz import export_html

    path = export_html(
        snake,
        traj.t,
        traj.x,
        args.html,
        fps=args.fps,
        theta_ref=traj.signals.get("theta_ref"),
        path_xy=_path_xy(traj),
        speed=args.speed,
        package_dirs=args.package_dir,
        title=f"snake-pin replay: {Path(args.trajectory).name}",
        contact=traj.contact,
        force_scale=args.force_scale,
    )
    print(
        f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB; {label}, "
        f"{traj.t[-1] - traj.t[0]:g} s at speed {args.speed:g}{_contact_note(args, traj)})"
    )
    return 0


def _video(args, snake, traj, label) -> int:
    from snake_pin.viz import write_video

    path = write_video(
        snake,
        traj.t,
        traj.x,
        args.video,
        fps=args.fps,
        speed=args.speed,
        path_xy=_path_xy(traj),
        theta_ref=traj.signals.get("theta_ref"),
        contact=traj.contact,
        force_scale=args.force_scale,
    )
    print(
        f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB; {label}, "
        f"{traj.t[-1] - traj.t[0]:g} s at speed {args.speed:g}{_contact_note(args, traj)})"
    )
    return 0


def _contact_note(args, traj) -> str:
    """ ", P pegs, contact forces at S m/N" for a run with a contact record, else ""."""
    if traj.contact is None:
        return ""
    pegs = traj.contact.field.get("pegs", [])
    return f", {len(pegs)} pegs, contact forces at {args.force_scale:g} m/N"


def _force_scale(text: str) -> float:
    """An arrow length per newton [m/N], > 0 and finite."""
    value = number(text)
    try:
        return check_force_scale(value)
    except ViewerError as exc:
        raise argparse.ArgumentTypeError(exc.reason) from None


def _interactive() -> bool:
    stdin = sys.stdin
    return stdin is not None and hasattr(stdin, "isatty") and stdin.isatty()


def _wait(prompt: str, timeout: float | None) -> None:
    """Print ``prompt`` and wait for Enter (interactive stdin) or ``timeout`` seconds.

    No interactive input and no timeout: return at once (never hang a batch run).
    """
    if not _interactive():
        if timeout:
            print(f"continuing in {timeout:g} s", flush=True)
            time.sleep(timeout)
        return
    print(prompt, flush=True)
    try:
        ready, _, _ = select.select([sys.stdin], [], [], timeout)
        if ready:
            sys.stdin.readline()
    except (OSError, ValueError):  # no select() on this stream
        if timeout:
            time.sleep(timeout)


def _live(args, snake, traj, label) -> int:
    from snake_pin.viz import SnakeViewer

    path_xy = _path_xy(traj)
    with contextlib.redirect_stdout(io.StringIO()):  # the server's own URL line: ours below
        viewer = SnakeViewer(snake, package_dirs=args.package_dir, host=args.host)
    with viewer:
        viewer.draw_path_xy(path_xy)
        viewer.draw_cm_trace(traj.x)
        viewer.display(traj.x[0])
        print(f"meshcat viewer: open {viewer.url()} in a browser", flush=True)
        within = "" if args.wait is None else f" (or wait {args.wait:g} s)"
        _wait(f"then press Enter to start the replay{within}; Ctrl-C quits", args.wait)
        duration = (traj.t[-1] - traj.t[0]) / args.speed
        print(f"replaying {label}: {duration:.1f} s at speed {args.speed:g} (Ctrl-C stops)")
        theta_ref = traj.signals.get("theta_ref")
        viewer.play(traj.t, traj.x, speed=args.speed, theta_ref=theta_ref, fps=args.fps,
                    contact=traj.contact, force_scale=args.force_scale)  # fmt: skip
        if _interactive():
            _wait("replay finished; press Enter to close the viewer (Ctrl-C also works)", None)
        else:
            print("replay finished; closing the viewer")
    return 0


def _fps(text: str) -> float:
    """A frame rate in [MIN_FPS, MAX_FPS] [1/s] (what the viewers and the encoders take)."""
    value = number(text)
    if not (MIN_FPS <= value <= MAX_FPS):
        raise argparse.ArgumentTypeError(
            f"must be in [{MIN_FPS:g}, {MAX_FPS:g}] [1/s], got {text!r}"
        )
    return value


def _speed(text: str) -> float:
    """A playback speed in (0, MAX_SPEED]."""
    value = number(text)
    if not (0 < value <= MAX_SPEED):
        raise argparse.ArgumentTypeError(f"must be in (0, {MAX_SPEED:,.0f}], got {text!r}")
    return value


def _host(text: str) -> str:
    """An IP address literal or "localhost" (the live viewer's interface)."""
    try:
        return check_host(text)
    except ViewerError as exc:
        raise argparse.ArgumentTypeError(exc.reason) from None


def _wait_seconds(text: str) -> float:
    value = nonnegative(text)
    if not (value <= MAX_WAIT):
        raise argparse.ArgumentTypeError(f"must be <= {MAX_WAIT:g} s, got {text!r}")
    return value


def add_parser(sub) -> None:
    """Add ``show`` to the subparsers ``sub``."""
    p = add_command(
        sub,
        "show",
        "Replay a trajectory.npz written by 'snake-pin simulate' in a meshcat viewer "
        "(browser), or export it as one HTML file that plays offline.",
        _EPILOG,
        run,
    )
    p.add_argument("trajectory", metavar="TRAJECTORY.npz", help="trajectory file")
    add_snake_source(p, required=False)
    p.add_argument(
        "--html", metavar="FILE", help="write a self-contained HTML animation instead of a viewer"
    )
    p.add_argument(
        "--video",
        metavar="FILE.mp4|FILE.gif",
        help="write a top-down video (matplotlib; .mp4 through imageio-ffmpeg, .gif through "
        "Pillow) instead of a viewer; with --html, both",
    )
    p.add_argument(
        "--package-dir",
        action="append",
        metavar="DIR",
        help="folder where the URDF's meshes (package://, relative paths) are looked up; "
        "repeatable (default: the folder of the --urdf FILE given and its two parents; a URDF "
        "taken from the trajectory gets none, only this package's own folders)",
    )
    p.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        metavar="X",
        help=f"playback speed, 2 = twice real time, in (0, {MAX_SPEED:,.0f}] (default 1)",
    )
    p.add_argument(
        "--fps",
        type=_fps,
        default=30.0,
        metavar="F",
        help=f"frame rate [1/s], in [{MIN_FPS:g}, {MAX_FPS:g}] (default 30)",
    )
    p.add_argument(
        "--force-scale",
        type=_force_scale,
        default=DEFAULT_FORCE_SCALE,
        metavar="M_PER_N",
        help="length of a contact-force arrow per newton [m/N], > 0 (default "
        f"{DEFAULT_FORCE_SCALE:g}: 1 cm per {0.01 / DEFAULT_FORCE_SCALE:g} N); runs with pegs only",
    )
    p.add_argument(
        "--host",
        type=_host,
        default=DEFAULT_HOST,
        metavar="ADDR",
        help="live viewer: interface its web server listens on, an IP address of this machine "
        f"(default {DEFAULT_HOST}, this machine only; 0.0.0.0: every interface, anyone who can "
        "reach the machine sees the replay)",
    )
    p.add_argument(
        "--wait",
        type=_wait_seconds,
        metavar="SECONDS",
        help="live viewer: wait at most this long for Enter before playing, <= "
        f"{MAX_WAIT:g} (default: wait for Enter on a terminal, not at all otherwise)",
    )


#: The options of 'snake-pin show' that name a file it writes (a replay, a video).
_SHOW_OUTPUTS = ("html", "video")


def _record_replays(args) -> None:
    """A replay or video that 'show' wrote into a run's folder joins the run's manifest, so
    that 'simulate --overwrite' deletes it with the run (see snake_pin.run_folder)."""
    from snake_pin.run_folder import MANIFEST, record_outputs

    for dest in _SHOW_OUTPUTS:
        value = getattr(args, dest, None)
        if not isinstance(value, str):
            continue
        path = Path(value)
        if path.is_file() and (path.parent / MANIFEST).is_file():
            try:
                record_outputs(path.parent, [path])
            except OSError as exc:  # the replay is written; only its listing failed
                print(f"{PROG}: warning: {path.parent / MANIFEST} not updated: {exc}",
                      file=sys.stderr)  # fmt: skip
