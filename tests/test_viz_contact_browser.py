"""An exported HTML replay with a contact record, in headless Chromium: the pegs are drawn
and a force arrow that starts at zero shows once its force does.

Regression test: an arrow mesh hidden (``visible`` false) before the animation started stayed
hidden in meshcat 0.3.2's page whatever its visible track said; the arrows are now shrunk to
1e-9 m instead. Negative control: the same page with zero forces has no red pixels.
Skipped without a Chromium binary; slow (two renders with software WebGL).
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

pytest.importorskip("meshcat")

import snake_pin  # noqa: E402
from snake_pin.contact import ContactRecord, Peg, PegField  # noqa: E402
from snake_pin.designs import get_design  # noqa: E402
from snake_pin.viz import export_html  # noqa: E402

CHROMIUM = next(
    (p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p),
    None,
)
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary for the browser test"),
]
WIDTH, HEIGHT = 800, 600
LEGEND = (slice(HEIGHT - 160, HEIGHT), slice(0, 300))  # rows, columns of the legend box


def _screenshot(html, tmp_path, tag: str) -> np.ndarray:
    from PIL import Image

    png = tmp_path / f"{tag}.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
           "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--hide-scrollbars",
           "--host-resolver-rules=MAP * ~NOTFOUND", f"--user-data-dir={tmp_path / tag}",
           f"--window-size={WIDTH},{HEIGHT}", "--virtual-time-budget=4000",
           f"--screenshot={png}", html.resolve().as_uri()]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and png.is_file(), proc.stderr[-2000:]
    with Image.open(png) as img:
        return np.asarray(img.convert("RGB")).astype(int)


def _page(tmp_path, tag: str, push: float):
    """A still 10-link snake; link 4's force is 0 at t = 0 and ``push`` [N] from 0.05 s on."""
    snake = snake_pin.Snake.from_design(get_design("liljeback2010"))
    times = np.array([0.0, 0.05, 10.0])
    xs = np.zeros((3, snake.layout.size))
    f = np.zeros((3, snake.n_links))
    f[1:, 3] = push
    field = PegField((Peg(0.2, 0.25, 0.06),))
    record = ContactRecord(alpha=np.sign(f).astype(np.int8), contact_force=f,
                           field=field.describe())  # fmt: skip
    return export_html(snake, times, xs, tmp_path / f"{tag}.html", fps=10, contact=record)


def _red(rgb: np.ndarray) -> int:
    r, g, b = (rgb[..., i] for i in range(3))
    red = (r > 170) & (g < 60) & (b < 70)  # the arrow (214, 25, 31), not the head (217, 89, 25)
    red[LEGEND] = False
    return int(red.sum())


def _grey(rgb: np.ndarray) -> int:
    r, g, b = (rgb[..., i] for i in range(3))
    grey = (abs(r - g) < 12) & (b - r >= -4) & (b - r < 20) & (r > 60) & (r < 150)
    grey[LEGEND] = False
    return int(grey.sum())


def test_the_arrow_appears_once_its_force_does_and_the_peg_is_drawn(tmp_path):
    pushed = _screenshot(_page(tmp_path, "pushed", 150.0), tmp_path, "pushed")
    control = _screenshot(_page(tmp_path, "zero", 0.0), tmp_path, "zero")
    assert _red(control) == 0
    assert _red(pushed) > 60, "the force arrow is not on screen"
    assert _grey(pushed) > 300 and _grey(control) > 300, "the peg is not on screen"
