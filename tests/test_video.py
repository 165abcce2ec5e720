"""Tests of snake_pin.viz.write_video: frame count, motion, format, errors, atomic writes.

The GIF is decoded with Pillow and the MP4 with imageio-ffmpeg's ``read_frames``;
the snake's pixels (the body's green) must move between the first and last frame.
"""

from __future__ import annotations

import builtins
import math
import os

import numpy as np
import pytest

pytest.importorskip("matplotlib")

import snake_pin  # noqa: E402
from snake_pin import OptionalDependencyError, ViewerError  # noqa: E402
from snake_pin.viz import replay_frame_count, write_video  # noqa: E402


@pytest.fixture(scope="module")
def snake():
    return snake_pin.load("paper")


def _wave(snake, times, speed=0.15):
    xs = np.zeros((len(times), snake.layout.size))
    for i in range(snake.n_joints):
        xs[:, i] = 0.3 * np.sin(np.pi * times - i)
    xs[:, snake.layout.p.start] = speed * times  # p moves along +x
    return xs


def _green_centre(rgb: np.ndarray) -> np.ndarray:
    """Mean pixel (x, y) of the body colour (0.15, 0.55, 0.25), loosely (video compression)."""
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    mask = (g - r > 40) & (g - b > 25)
    assert mask.sum() > 50, f"no snake in the frame ({mask.sum()} green pixels)"
    ys, xs = np.nonzero(mask)
    return np.array([xs.mean(), ys.mean()])


def test_gif_has_the_documented_frames_and_the_snake_moves(snake, tmp_path):
    from PIL import Image

    times = np.linspace(0.0, 2.05, 42)  # 2.05 s: the last frame is off the 1/fps grid
    xs = _wave(snake, times)
    out = write_video(
        snake, times, xs, tmp_path / "run.gif", fps=10, dpi=50, path_xy=[[-1, 0], [2, 0]]
    )
    assert out == tmp_path / "run.gif"
    expected = math.ceil(2.05 * 10 / 1.0) + 1
    assert expected == replay_frame_count(2.05, fps=10) == 22
    with Image.open(out) as gif:
        assert gif.n_frames == expected
        assert gif.size == (320, 240)  # 6.4 x 4.8 in at 50 dpi
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"))
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"))
    shift = _green_centre(last) - _green_centre(first)
    assert shift[0] > 10, f"the snake did not move right: {shift}"  # p_x grew by 0.31 m


def test_mp4_has_the_documented_frames_and_the_snake_moves(snake, tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    times = np.linspace(0.0, 2.5, 26)
    xs = _wave(snake, times)
    out = write_video(
        snake, times, xs, tmp_path / "run.mp4", fps=12, speed=2.0, theta_ref=0.1, dpi=50
    )
    frames = imageio_ffmpeg.read_frames(str(out))
    meta = next(frames)
    decoded = [np.frombuffer(f, dtype=np.uint8) for f in frames]
    expected = math.ceil(2.5 * 12 / 2.0) + 1  # 16
    assert len(decoded) == expected == replay_frame_count(2.5, fps=12, speed=2.0)
    assert meta["fps"] == pytest.approx(12.0)
    w, h = meta["size"]
    assert (w, h) == (320, 240)
    first, last = (f.reshape(h, w, 3) for f in (decoded[0], decoded[-1]))
    shift = _green_centre(last) - _green_centre(first)
    assert shift[0] > 10, f"the snake did not move right: {shift}"


def test_write_video_rejects_bad_parameters_and_writes_nothing(snake, tmp_path):
    times = np.linspace(0.0, 1.0, 11)
    xs = _wave(snake, times)
    cases = [
        ({"path": tmp_path / "run.avi"}, "must end in"),
        ({"dpi": 0}, "dpi"),
        ({"dpi": math.nan}, "dpi"),
        ({"fps": math.nan}, "fps"),
        ({"speed": -1.0}, "speed"),
        ({"path_xy": [[0.0, 0.0]]}, "path_xy"),
        ({"path_xy": [[0.0, 0.0], [1.0, math.inf]]}, "path_xy"),
    ]
    for kwargs, match in cases:
        path = kwargs.pop("path", tmp_path / "run.gif")
        with pytest.raises(ViewerError, match=match):
            write_video(snake, times, xs, path, **kwargs)
    with pytest.raises(ViewerError, match="MAX_FRAMES"):
        write_video(snake, [0.0, 1e9], xs[:2], tmp_path / "run.gif")
    assert list(tmp_path.iterdir()) == []


def test_write_video_is_atomic(snake, tmp_path, monkeypatch):
    times = np.linspace(0.0, 0.5, 6)
    out = tmp_path / "run.gif"
    out.write_bytes(b"old")

    def fail(*args):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        write_video(snake, times, _wave(snake, times), out, fps=10, dpi=20)
    assert out.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]  # the temporary file is gone


@pytest.mark.parametrize(
    ("missing", "suffix", "package"),
    [
        ("matplotlib", ".gif", "matplotlib"),
        ("imageio_ffmpeg", ".mp4", "imageio-ffmpeg"),
        ("PIL", ".gif", "pillow"),
    ],
)
def test_missing_video_dependency_names_the_extra(
    snake, tmp_path, monkeypatch, missing, suffix, package
):
    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name == missing or name.startswith(missing + "."):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    times = np.linspace(0.0, 0.5, 6)
    with pytest.raises(OptionalDependencyError) as info:
        write_video(snake, times, _wave(snake, times), tmp_path / f"run{suffix}")
    assert info.value.package == package
    assert "pip install 'snake-pin[video]'" in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_a_30_fps_gif_plays_at_30_fps(snake, tmp_path):
    """GIF delays count hundredths of a second: 30 fps needs 30, 40, 30 ms ... (before,
    every frame got int(1000 / 30) = 33 ms, stored as 30 ms: 33 fps)."""
    from PIL import Image

    fps = 30.0  # [1/s]
    times = np.linspace(0.0, 1.0, 21)
    out = write_video(snake, times, _wave(snake, times), tmp_path / "run.gif", fps=fps, dpi=20)
    with Image.open(out) as gif:
        n = gif.n_frames
        delays = []
        for k in range(n):
            gif.seek(k)
            delays.append(gif.info["duration"])
    assert n == replay_frame_count(1.0, fps=fps) == 31
    assert all(d % 10 == 0 for d in delays)
    starts = np.cumsum([0, *delays[:-1]])  # [ms] when each frame is shown
    np.testing.assert_allclose(starts, 1000.0 * np.arange(n) / fps, rtol=0, atol=5.0 + 1e-9)
