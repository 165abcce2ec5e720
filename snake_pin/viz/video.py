"""Top-down video of a trajectory (``.mp4`` or ``.gif``) drawn with matplotlib: :func:`write_video`.

Needs the ``video`` extra (matplotlib; imageio-ffmpeg for ``.mp4``, whose
bundled ffmpeg binary matplotlib's ``FFMpegWriter`` runs; Pillow for ``.gif``).
"""

from __future__ import annotations

import contextlib
import logging
import math
import re
import subprocess
from pathlib import Path

import numpy as np

from ..errors import OptionalDependencyError, OutputError, ViewerError
from ..io import atomic_output
from .contact import (
    DEFAULT_FORCE_SCALE,
    FORCE_RGBA,
    PEG_RGBA,
    _scale_label,
    contact_frames,
    force_arrows,
)
from .scene import (
    _HEADING_COLOR,
    _PATH_COLOR,
    _TRACE_COLOR,
    BODY_RGBA,
    HEAD_RGBA,
    _arrow_points,
    _link_ends,
    _output_errors,
    _path_points,
)
from .timing import _check_times_states, _theta_ref_series, resample_trajectory

__all__ = ["write_video"]

_FORMATS = (".mp4", ".gif")
_SIZE_IN = (6.4, 4.8)  # figure size [in]: 640 x 480 px at dpi 100
_MIN_DPI, _MAX_DPI = 10.0, 600.0


def gif_frame_durations(n_frames: int, fps: float) -> list[int]:
    """Per-frame delays [ms] of a GIF played at ``fps``: multiples of 10 ms (a GIF counts
    in hundredths of a second) whose running sum is frame k's start k / fps, rounded to
    10 ms (30 fps: 30, 40, 30, 30, 40, ... ms; one constant int(1000 / fps) = 33 ms, stored
    as 30 ms, would play at 33 fps)."""
    starts = [10 * round(100.0 * k / fps) for k in range(n_frames + 1)]
    return [max(10, b - a) for a, b in zip(starts[:-1], starts[1:], strict=True)]


def _exact_gif_writer(base: type) -> type:
    """matplotlib's PillowWriter with :func:`gif_frame_durations` instead of one rounded
    delay for every frame."""

    class ExactPillowWriter(base):  # a subclass of the writer matplotlib gives at run time
        def finish(self):
            durations = gif_frame_durations(len(self._frames), self.fps)
            self._frames[0].save(self.outfile, save_all=True, append_images=self._frames[1:],
                                 duration=durations, loop=0)  # fmt: skip

    return ExactPillowWriter


def _import_matplotlib(suffix: str):
    """Import matplotlib and the writer for ``suffix``, or raise OptionalDependencyError."""
    try:
        import matplotlib
        import matplotlib.animation
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401
    except ImportError:
        raise OptionalDependencyError("matplotlib", "video") from None
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg
        except ImportError:
            raise OptionalDependencyError("imageio-ffmpeg", "video") from None
        return matplotlib, imageio_ffmpeg
    try:
        import PIL  # noqa: F401
    except ImportError:
        raise OptionalDependencyError("pillow", "video") from None
    return matplotlib, None


def _frame_box(ends: np.ndarray, margin: float, aspect: float):
    """(xlim, ylim) framing every link end of every frame, widened to ``aspect`` (w / h)."""
    pts = ends.reshape(-1, 2)
    lo = pts.min(axis=0) - margin
    hi = pts.max(axis=0) + margin
    centre, size = 0.5 * (lo + hi), hi - lo
    w, h = max(size[0], size[1] * aspect), max(size[1], size[0] / aspect)
    return (centre[0] - w / 2, centre[0] + w / 2), (centre[1] - h / 2, centre[1] + h / 2)


def write_video(
    snake,
    t,
    xs,
    path,
    *,
    fps: float = 30.0,
    speed: float = 1.0,
    path_xy=None,
    theta_ref=None,
    dpi: float = 100,
    contact=None,
    force_scale: float = DEFAULT_FORCE_SCALE,
) -> Path:
    """Write a top-down animation of a trajectory to ``.mp4`` or ``.gif``.

    Each frame shows the links as line segments (body green, head orange;
    from each link's CM, angle and length), the desired path, the CM trace so
    far, the head's reference direction as an arrow and the simulated time;
    with a contact record, its pegs (grey discs) and the contact forces (red
    arrows from the link CMs, see :mod:`snake_pin.viz.contact`).
    The view is fixed, framing the whole motion (x to the right, y up, equal
    scales, axes in metres). Frames follow :func:`resample_trajectory`: a
    trajectory spanning D seconds gives ``ceil(D * fps / speed) + 1`` frames
    (:func:`~snake_pin.viz.timing.replay_frame_count`), played at ``fps``. In
    a GIF, Pillow merges identical consecutive frames (keeping their total
    duration), which can only happen when the snake and the shown time do not
    change between two frames. The file is written atomically (a temporary
    file in the same folder, then renamed; removed on failure).

    Args:
        snake: The :class:`snake_pin.Snake`.
        t: Sample times (T,) [s], strictly increasing.
        xs: States (T, N+2) ``[q_1..q_N-1, theta_N, p_x, p_y]`` [rad, m].
        path: Output file, ``.mp4`` (H.264 through imageio-ffmpeg's ffmpeg)
            or ``.gif`` (Pillow); its folder must exist.
        fps: Frame rate [1/s], in [:data:`~snake_pin.viz.timing.MIN_FPS`,
            :data:`~snake_pin.viz.timing.MAX_FPS`].
        speed: Playback speed (2.0 is twice real time).
        path_xy: Desired path as points (M, 2) [m], drawn as a polyline; None for none.
        theta_ref: None, one reference heading [rad] or one per sample (T,).
        dpi: Pixels per inch of the 6.4 x 4.8 in figure (100: 640 x 480 px),
            in [10, 600].
        contact: The run's :class:`~snake_pin.contact.ContactRecord` (``traj.contact``)
            or None (default: nothing more is drawn): its pegs as discs of their radii
            at their centres, and per frame the contact force on each link in contact
            as an arrow from its CM along the force, ``force_scale * |f_c|`` long.
        force_scale: Arrow length per newton [m/N], > 0.

    Returns:
        The path written.

    Raises:
        OptionalDependencyError: matplotlib, imageio-ffmpeg (``.mp4``) or
            Pillow (``.gif``) is not installed.
        StateError: xs is not (len(t), N+2), t not increasing, bad theta_ref, or the
            record's forces not (len(t), N).
        ObstacleError: The record's field is not a valid PegField description.
        ViewerError: Unknown suffix, bad fps, speed, dpi, path_xy or force_scale, or more
            than :data:`~snake_pin.viz.timing.MAX_FRAMES` frames.
        OutputError: ``path`` is not a regular file or a new path (nothing is
            written), or writing failed (full disk; ffmpeg's reason): names ``path``.
    """
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in _FORMATS:
        raise ViewerError(f"video path must end in {' or '.join(_FORMATS)}, got {str(path)!r}")
    try:
        dpi = float(dpi)
    except (TypeError, ValueError):
        raise ViewerError(f"dpi must be a number, got {dpi!r}") from None
    if not (_MIN_DPI <= dpi <= _MAX_DPI):
        raise ViewerError(f"dpi must be in [{_MIN_DPI:g}, {_MAX_DPI:g}], got {dpi!r}")
    times, x = _check_times_states(t, xs, snake.layout.size)
    wall, sim, frames = resample_trajectory(times, x, fps=fps, speed=speed)
    fps, speed = float(fps), float(speed)
    ref = _theta_ref_series(theta_ref, times, sim)
    line = None if path_xy is None else _path_points(path_xy, "path_xy", ViewerError)
    cf = contact_frames(contact, times, sim, snake.n_links, force_scale)
    matplotlib, imageio_ffmpeg = _import_matplotlib(suffix)

    n = snake.n_links
    ends = np.array([_link_ends(snake, f) for f in frames])  # (K, 2N, 2)
    cm = frames[:, snake.layout.p]
    arrow_len = 2.0 * float(np.max(snake.link_lengths))
    xlim, ylim = _frame_box(ends, 1.2 * arrow_len, _SIZE_IN[0] / _SIZE_IN[1])
    digits = max(0, min(3, math.ceil(-math.log10(speed / fps) - 1e-9)))

    fig, artists = _figure(matplotlib, n, xlim, ylim, line, ref is not None, dpi, cf)
    links, trace, heading, clock, forces = artists
    arrow = _arrow_points(arrow_len).reshape(-1, 2, 2)  # 3 segments along +x

    if suffix == ".mp4":
        rc = {"animation.ffmpeg_path": imageio_ffmpeg.get_ffmpeg_exe()}
        writer = matplotlib.animation.FFMpegWriter(
            fps=fps, codec="h264", extra_args=["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"]
        )
    else:
        rc = {}
        writer = _exact_gif_writer(matplotlib.animation.PillowWriter)(fps=fps)
    with contextlib.ExitStack() as stack:
        stack.enter_context(_output_errors(out))
        stack.enter_context(matplotlib.rc_context(rc))
        tmp = stack.enter_context(atomic_output(out))
        stack.enter_context(_ffmpeg_failure_names(out, tmp))
        with writer.saving(fig, str(tmp), dpi):
            for k in range(len(frames)):
                links.set_segments(np.stack([ends[k, :n], ends[k, n:]], axis=1))
                trace.set_data(cm[: k + 1, 0], cm[: k + 1, 1])
                # from the head CM (middle of link N), along ref[k]; heading exists iff ref does
                if heading is not None and ref is not None:
                    c, s = math.cos(ref[k]), math.sin(ref[k])
                    head_cm = 0.5 * (ends[k, n - 1] + ends[k, 2 * n - 1])
                    heading.set_segments(arrow @ np.array([[c, s], [-s, c]]) + head_cm)
                if forces is not None and cf is not None:
                    forces.set_segments(_force_segments(snake, frames[k], cf.forces[k], cf.scale))
                clock.set_text(f"t = {sim[k]:.{digits}f} s")
                writer.grab_frame()
    return out


@contextlib.contextmanager
def _ffmpeg_failure_names(out: Path, tmp: Path):
    """Turn ffmpeg's failure (full disk...) into an OutputError naming ``out``, not ``tmp``.

    matplotlib logs ffmpeg's stderr as a warning and raises CalledProcessError; within the
    block the warning is kept off the terminal and its last line becomes the reason.
    """
    log = logging.getLogger("matplotlib.animation")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    except subprocess.CalledProcessError as exc:
        err = exc.stderr if isinstance(exc.stderr, str) else ""
        lines = [ln.strip() for ln in err.replace(str(tmp), str(out)).splitlines() if ln.strip()]
        last = re.sub(r"^\[[^]]*\]\s*", "", lines[-1]) if lines else ""
        reason = f"ffmpeg failed (exit status {exc.returncode})" + (f": {last}" if last else "")
        raise OutputError(out, f"cannot write: {reason}") from None
    finally:
        log.setLevel(level)


def _force_segments(snake, x, forces, scale: float) -> np.ndarray:
    """The line segments (3 per link in contact, (M, 2, 2) [m]) of the force arrows at x."""
    arrows = force_arrows(snake, x, forces, scale)
    segments = []
    for i in np.flatnonzero(arrows.length > 0):
        c, s = math.cos(arrows.angle[i]), math.sin(arrows.angle[i])
        local = _arrow_points(float(arrows.length[i])).reshape(-1, 2, 2)
        segments.append(local @ np.array([[c, s], [-s, c]]) + arrows.origin[i])
    return np.concatenate(segments) if segments else np.zeros((0, 2, 2))


def _contact_artists(ax, cf, handles: list):
    """Draw the pegs of ``cf`` (discs), add the force arrows' (empty) collection and both
    legend entries; return the collection."""
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch

    discs = [
        Circle((float(c[0]), float(c[1])), float(r))
        for c, r in zip(cf.centres, cf.radii, strict=True)
    ]
    edge = (0.6 * PEG_RGBA[0], 0.6 * PEG_RGBA[1], 0.6 * PEG_RGBA[2])
    ax.add_collection(PatchCollection(discs, facecolor=PEG_RGBA, edgecolor=edge, lw=0.8, zorder=1))
    handles.append(Patch(facecolor=PEG_RGBA, edgecolor=edge, label=f"pegs ({len(cf.radii)})"))
    forces = LineCollection([], colors=[FORCE_RGBA], linewidths=2.0, capstyle="round", zorder=4)
    ax.add_collection(forces)
    handles.append(Line2D([], [], color=FORCE_RGBA, lw=2.0, label=_scale_label(cf.scale)))
    return forces


def _figure(matplotlib, n: int, xlim, ylim, line, with_heading: bool, dpi: float, cf=None):
    """The figure and its animated artists ``(links, trace, heading, clock, forces)``
    (heading None without a reference, forces None without a contact record ``cf``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    fig = Figure(figsize=_SIZE_IN, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.11, 0.1, 0.86, 0.86))
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="0.88", linewidth=0.6)
    handles = [
        Line2D([], [], color=BODY_RGBA, lw=4, label="snake body"),
        Line2D([], [], color=HEAD_RGBA, lw=4, label="head"),
    ]
    if line is not None:
        ax.plot(line[:, 0], line[:, 1], color=f"#{_PATH_COLOR:06x}", lw=1.2, zorder=1)
        handles.append(Line2D([], [], color=f"#{_PATH_COLOR:06x}", lw=1.2, label="desired path"))
    (trace,) = ax.plot([], [], color=f"#{_TRACE_COLOR:06x}", lw=1.0, zorder=2)
    handles.append(Line2D([], [], color=f"#{_TRACE_COLOR:06x}", lw=1.0, label="CM trace"))
    heading = None
    if with_heading:
        heading = LineCollection([], colors=f"#{_HEADING_COLOR:06x}", linewidths=1.5, zorder=4)
        ax.add_collection(heading)
        handles.append(
            Line2D([], [], color=f"#{_HEADING_COLOR:06x}", lw=1.5, label="head reference")
        )
    colours = [BODY_RGBA] * (n - 1) + [HEAD_RGBA]
    links = LineCollection([], colors=colours, linewidths=5, capstyle="round", zorder=3)
    ax.add_collection(links)
    forces = None if cf is None else _contact_artists(ax, cf, handles)
    ax.legend(handles=handles, loc="lower right", fontsize=8, framealpha=0.9)
    clock = ax.text(
        0.02,
        0.97,
        "",
        transform=ax.transAxes,
        va="top",
        family="monospace",
        fontsize=11,
        bbox={"facecolor": "white", "edgecolor": "0.6", "alpha": 0.9},
        zorder=5,
    )
    return fig, (links, trace, heading, clock, forces)
