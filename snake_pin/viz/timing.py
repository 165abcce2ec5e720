"""Replay timing: checking trajectories and resampling them to a fixed frame rate.

Frame k of a replay is shown ``k / fps`` seconds of wall-clock time after the
start and shows the state at simulated time ``times[0] + speed * k / fps``.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import StateError

__all__ = ["resample_trajectory"]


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
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise StateError("times and xs must be finite")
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
        fps: Frame rate [1/s] > 0.
        speed: Playback speed > 0 (2.0 plays twice as fast as real time).

    Returns:
        ``(wall_times, sim_times, frames)``: wall-clock frame times (K,) [s]
        from 0, the simulated times (K,) [s] and the interpolated states (K, n).

    Raises:
        StateError: Shapes do not match, non-finite values or times not increasing.
        ValueError: fps or speed not a positive finite number.
    """
    t, x = _check_times_states(times, xs)
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be > 0 [1/s], got {fps}")
    if not (np.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be > 0, got {speed}")
    duration = (t[-1] - t[0]) / speed  # wall-clock [s]
    n = int(math.floor(duration * fps + 1e-9)) + 1
    wall = np.arange(n) / fps
    if duration - wall[-1] > 1e-9 / fps:
        wall = np.append(wall, duration)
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
    if ref.shape != (len(times),) or not np.all(np.isfinite(ref)):
        raise StateError(
            f"theta_ref must be one angle [rad] or one per sample, shape ({len(times)},); "
            f"got shape {ref.shape}"
        )
    return np.interp(sim_times, times, np.unwrap(ref))
