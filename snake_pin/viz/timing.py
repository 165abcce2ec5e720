"""Replay timing: checking trajectories and resampling them to a fixed frame rate.

Frame k of a replay is shown ``k / fps`` seconds of wall-clock time after the
start and shows the state at simulated time ``times[0] + speed * k / fps``; a
last frame at the final time closes the replay. A trajectory spanning D
seconds of simulated time therefore gives ``ceil(D * fps / speed) + 1`` frames
(:func:`replay_frame_count`). Every replay (live viewer, HTML export, video)
checks that number against :data:`MAX_FRAMES` before allocating anything.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import StateError, ViewerError

__all__ = [
    "MAX_FPS",
    "MAX_FRAMES",
    "MAX_SPEED",
    "MIN_FPS",
    "replay_frame_count",
    "resample_trajectory",
]

#: Most frames one replay may have (a 55 min replay at 30 fps).
MAX_FRAMES = 100_000
#: Highest frame rate accepted [1/s].
MAX_FPS = 240.0
#: Lowest frame rate accepted [1/s] (one frame per 100 s; ffmpeg refuses far lower rates).
MIN_FPS = 0.01
#: Highest playback speed accepted (times real time).
MAX_SPEED = 1.0e6


def _bounded(value, name: str, limit: float, unit: str = "", low: float = 0.0) -> float:
    """value as a float in (0, limit] (in [low, limit] if low > 0); NaN, inf, out of range
    and non-numbers raise ViewerError."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ViewerError(f"{name} must be a number, got {value!r}") from None
    if not (v > 0) or not (low <= v <= limit):  # written so that NaN fails
        lower = f">= {low:g}" if low > 0 else "> 0"
        raise ViewerError(f"{name} must be {lower} and <= {limit:g}{unit}, got {value!r}")
    return v


def replay_frame_count(duration: float, fps: float = 30.0, speed: float = 1.0) -> int:
    """Number of frames of a replay of ``duration`` seconds of simulated time.

    ``ceil(duration * fps / speed) + 1``: one frame every ``1 / fps`` seconds
    of wall-clock time from the first sample, plus a last frame at the final
    time when it falls between two (to within 1e-9 frame).

    Args:
        duration: Simulated time spanned, ``times[-1] - times[0]`` [s], >= 0.
        fps: Frame rate [1/s], in [:data:`MIN_FPS`, :data:`MAX_FPS`].
        speed: Playback speed, in (0, :data:`MAX_SPEED`] (2.0: twice real time).

    Returns:
        The frame count K, 1 <= K <= :data:`MAX_FRAMES`.

    Raises:
        ViewerError: fps or speed out of range, duration negative or not
            finite, or more than :data:`MAX_FRAMES` frames.
    """
    fps = _bounded(fps, "fps", MAX_FPS, " [1/s]", low=MIN_FPS)
    speed = _bounded(speed, "speed", MAX_SPEED)
    try:
        d = float(duration)
    except (TypeError, ValueError):
        raise ViewerError(f"duration must be a number [s], got {duration!r}") from None
    if not (0 <= d < math.inf):
        raise ViewerError(f"duration must be finite and >= 0 [s], got {duration!r}")
    grid = d / speed * fps  # frame intervals, a float: nothing allocated yet
    if not (grid < MAX_FRAMES):
        raise ViewerError(
            f"a replay of {d:g} s at {fps:g} fps and speed {speed:g} has about "
            f"{grid + 1:.3g} frames, more than MAX_FRAMES = {MAX_FRAMES}; "
            "raise speed or lower fps"
        )
    n = int(math.floor(grid + 1e-9)) + 1
    if d / speed - (n - 1) / fps > 1e-9 / fps:
        n += 1
    if n > MAX_FRAMES:
        raise ViewerError(f"{n} frames is more than MAX_FRAMES = {MAX_FRAMES}")
    return n


def _check_states(xs, width: int) -> np.ndarray:
    """xs as a finite (T, width) float array, T >= 1 (raises StateError)."""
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


def _require_finite(values: np.ndarray, name: str) -> None:
    """StateError naming ``name`` and its first non-finite sample (NaN, inf)."""
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        k = int(bad[0][0])
        raise StateError(
            f"{name} is not finite at sample {k} ({values[tuple(bad[0])]}); it must be finite"
        )


def _check_times_states(times, xs, width: int | None = None):
    """(times, xs) as finite float arrays of matching length, times increasing."""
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
    _require_finite(t, "times")
    _require_finite(x, "xs")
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
        fps: Frame rate [1/s], in [:data:`MIN_FPS`, :data:`MAX_FPS`].
        speed: Playback speed, in (0, :data:`MAX_SPEED`] (2.0 plays twice as
            fast as real time).

    Returns:
        ``(wall_times, sim_times, frames)``: wall-clock frame times (K,) [s]
        from 0, the simulated times (K,) [s] and the interpolated states (K, n),
        with K = :func:`replay_frame_count` of ``times[-1] - times[0]``.

    Raises:
        StateError: Shapes do not match, non-finite values or times not increasing.
        ViewerError: fps or speed out of range, or more than :data:`MAX_FRAMES` frames.
    """
    t, x = _check_times_states(times, xs)
    n = replay_frame_count(t[-1] - t[0], fps, speed)  # checks fps, speed and the count
    fps, speed = float(fps), float(speed)
    duration = (t[-1] - t[0]) / speed  # wall-clock [s]
    wall = np.arange(n) / fps
    wall[-1] = min(wall[-1], duration)  # the appended last frame, off the grid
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
    if ref.shape != (len(times),):
        raise StateError(
            f"theta_ref must be one angle [rad] or one per sample, shape ({len(times)},); "
            f"got shape {ref.shape}"
        )
    _require_finite(ref, "theta_ref")
    return np.interp(sim_times, times, np.unwrap(ref))
