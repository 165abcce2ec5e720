"""An exported HTML replay, opened from file:// in headless Chromium, shows the snake.

The page is rendered with software WebGL (SwiftShader) and screenshotted; the
test counts pixels of the link colours (green body, orange head) and checks
where they are, and it reads Chromium's network log to check that the page
itself requested nothing from the network. The DOM after the scripts ran
(``--dump-dom``) and the pixels of the overlay boxes show that the simulated
time (advanced by the animation clock) and the legend are on screen. DNS is disabled for the browser
(``--host-resolver-rules``), so it cannot reach any host either; the page must
render from the file alone.

Negative controls: a meshcat page without a snake and an empty page go through
the same check and must fail it, so that a blank or snake-less render can
never pass.

Skipped when no Chromium binary is found (``chromium``, ``chromium-browser``,
``google-chrome``); CI installs Debian's ``chromium``.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("meshcat")

import snake_pin  # noqa: E402
from snake_pin.viz import SnakeViewer, export_html, offline_visualizer  # noqa: E402

CHROMIUM = next(
    (p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p),
    None,
)
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no chromium binary (apt-get install chromium) for the browser test"
)

WIDTH, HEIGHT = 800, 600
#: Fewest pixels of each colour for the snake to count as drawn (the paper
#: snake covers ~13000 green and ~4800 orange pixels of the 480000).
MIN_BODY_PIXELS = 2000
MIN_HEAD_PIXELS = 400


def _flags(profile: Path, png: Path, netlog: Path) -> list[str]:
    return [
        "--headless",
        "--no-sandbox",  # CI runs as root
        "--disable-gpu",
        "--enable-unsafe-swiftshader",  # software WebGL without a GPU
        "--use-angle=swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-extensions",
        "--disable-default-apps",
        "--no-first-run",
        "--no-default-browser-check",
        "--hide-scrollbars",
        "--host-resolver-rules=MAP * ~NOTFOUND",  # no DNS: nothing can be reached
        f"--user-data-dir={profile}",
        f"--window-size={WIDTH},{HEIGHT}",
        "--virtual-time-budget=5000",
        f"--log-net-log={netlog}",
        f"--screenshot={png}",
        "--dump-dom",  # the DOM after the scripts ran, on stdout
    ]


def _render(html: Path, tmp_path: Path, tag: str):
    """Screenshot ``html`` in headless Chromium; return (RGB image, page requests, DOM text)."""
    png = tmp_path / f"{tag}.png"
    netlog = tmp_path / f"{tag}.netlog.json"
    cmd = [CHROMIUM, *_flags(tmp_path / f"profile-{tag}", png, netlog), html.resolve().as_uri()]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and png.is_file(), (
        f"chromium failed ({proc.returncode}):\n{proc.stderr[-3000:]}"
    )
    assert netlog.is_file(), "chromium wrote no network log"
    return _read_png(png), _page_requests(netlog), proc.stdout


def _read_png(path: Path) -> np.ndarray:
    try:
        from PIL import Image

        with Image.open(path) as img:
            return np.asarray(img.convert("RGB"))
    except ImportError:
        import matplotlib.image

        img = matplotlib.image.imread(str(path))
        return np.round(img[..., :3] * 255).astype(np.uint8)


def _page_requests(netlog: Path) -> list[str]:
    """URLs the page (a file:// document) asked the network stack for, from the net log."""
    text = netlog.read_text(encoding="utf-8", errors="replace").rstrip().rstrip(",")
    if not text.endswith("}"):  # a log cut at exit lacks its closing brackets
        text += "]}"
    log = json.loads(text)
    names = {v: k for k, v in log["constants"]["logEventTypes"].items()}
    urls = []
    for event in log.get("events", []):
        params = event.get("params", {})
        if names.get(event["type"]) != "URL_REQUEST_START_JOB":
            continue
        # Chromium's own background requests have no document; the page's have
        # the file:// site (and an opaque "null" initiator)
        if "file://" in str(params.get("site_for_cookies", "")) or params.get("initiator") in (
            "null",
            "file://",
        ):
            urls.append(params.get("url", ""))
    return urls


#: Screen boxes (x0, y0, x1, y1) [px] holding the overlays: the time (top left)
#: and the legend (bottom left), with room to spare; left out of the snake check.
TIME_BOX = (0, 0, 260, 70)
LEGEND_BOX = (0, HEIGHT - 140, 260, HEIGHT)
LEGEND_LABELS = ("snake", "desired path", "CM trace", "head reference direction")
#: Legend key colours (CSS, drawn exactly): path, CM trace, heading, body, head.
KEY_COLOURS = {
    "path": (0x2F, 0x5F, 0xBF),
    "trace": (0x20, 0x20, 0x20),
    "heading": (0x8E, 0x24, 0xAA),
    "body": (0x26, 0x8C, 0x3F),
    "head": (0xD8, 0x59, 0x19),
}
#: Fewest pixels of each key colour for a legend key to count as drawn (a key
#: is 26 x 6 px; the snake's is split 62 % body, 38 % head).
MIN_KEY_PIXELS = 40


def _in_box(img: np.ndarray, box) -> np.ndarray:
    x0, y0, x1, y1 = box
    inside = np.zeros(img.shape[:2], dtype=bool)
    inside[y0:y1, x0:x1] = True
    return inside


def _masks(img: np.ndarray):
    rgb = img.astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    # URDF body (0.15, 0.55, 0.25) and head (0.85, 0.35, 0.10), with room for shading
    green = (g - r > 40) & (g - b > 25) & (g > 60)
    orange = (r - g > 50) & (g - b > 30) & (r - b > 140)
    scene = ~(_in_box(img, TIME_BOX) | _in_box(img, LEGEND_BOX))  # not the legend keys
    return green & scene, orange & scene


def _check_overlays(img: np.ndarray, dom: str, t0: float, t1: float) -> dict:
    """Assert the time and legend are in the DOM and drawn; return what was read."""
    found = re.search(r'id="snake-time-value"[^>]*>\s*([-0-9.]+)\s*<', dom)
    assert found, "no simulated time in the page"
    t_shown = float(found.group(1))
    legend = re.search(r'id="snake-legend".*?</div>\s*</div>', dom, re.S)
    assert legend, "no legend in the page"
    text = re.sub(r"<[^>]+>", " ", legend.group(0))
    for label in LEGEND_LABELS:
        assert label in text, f"legend lacks {label!r}: {text!r}"
    # the time was advanced by the animation clock (about 5 s of virtual time ran)
    assert t0 < t_shown <= t1, f"time shown {t_shown} not in ({t0}, {t1}]"
    rgb = img.astype(int)
    keys = {}
    in_legend = _in_box(img, LEGEND_BOX)
    for name, colour in KEY_COLOURS.items():
        near = np.all(np.abs(rgb - np.array(colour)) <= 12, axis=-1)
        keys[name] = int((near & in_legend).sum())
    assert min(keys.values()) >= MIN_KEY_PIXELS, f"legend keys not drawn: {keys}"
    dark = (rgb.max(axis=-1) < 90) & _in_box(img, TIME_BOX)
    assert dark.sum() > 100, "time text not drawn"
    return {"t_shown": t_shown, "keys": keys, "time_text_pixels": int(dark.sum())}


def _check_snake_visible(img: np.ndarray) -> dict:
    """Assert the snake is drawn, large and near the centre; return the pixel counts."""
    assert img.shape == (HEIGHT, WIDTH, 3), img.shape
    flat = img.reshape(-1, 3)
    n_colours = len(np.unique(flat, axis=0))
    assert n_colours > 20 and float(flat.std(axis=0).max()) > 5.0, "blank page"
    green, orange = _masks(img)
    counts = {"body": int(green.sum()), "head": int(orange.sum()), "colours": n_colours}
    assert counts["body"] >= MIN_BODY_PIXELS, f"too few body (green) pixels: {counts}"
    assert counts["head"] >= MIN_HEAD_PIXELS, f"too few head (orange) pixels: {counts}"
    ys, xs = np.nonzero(green | orange)
    cx, cy = xs.mean(), ys.mean()
    counts.update(centre=(round(float(cx)), round(float(cy))), span=int(np.ptp(xs)))
    assert abs(cx - WIDTH / 2) < WIDTH / 4 and abs(cy - HEIGHT / 2) < HEIGHT / 4, (
        f"snake not near the image centre: {counts}"
    )
    assert np.ptp(xs) > 0.2 * WIDTH, f"snake too small: {counts}"
    # the head is at the +x end of a snake heading along +x
    hy, hx = np.nonzero(orange)
    assert hx.mean() > np.nonzero(green)[1].mean(), f"head not ahead of the body: {counts}"
    return counts


def _wave(snake, times, speed):
    xs = np.zeros((len(times), snake.layout.size))
    for i in range(snake.n_joints):
        xs[:, i] = 0.3 * np.sin(np.pi * times - i)  # q_i = 0.3 sin(pi t - i)
    xs[:, snake.layout.theta_n] = 0.0
    xs[:, snake.layout.p.start] = speed * times  # p moves along x
    return xs


@pytest.mark.slow
@pytest.mark.parametrize(
    ("design", "duration", "speed"),
    [("paper", 4.0, 0.05), ("tapered6", 20.0, 0.15)],  # fixed camera; camera following the CM
)
def test_exported_replay_shows_the_snake(design, duration, speed, tmp_path, record_property):
    snake = snake_pin.load(design)
    times = np.linspace(0.0, duration, int(duration * 20) + 1)
    xs = _wave(snake, times, speed)
    html = export_html(snake, times, xs, tmp_path / f"{design}.html", theta_ref=0.0, camera="auto")
    img, requests, dom = _render(html, tmp_path, design)
    assert requests == [], f"the page requested network resources: {requests}"
    counts = _check_snake_visible(img)
    overlays = _check_overlays(img, dom, times[0], times[-1])
    record_property("pixels", counts)
    record_property("overlays", overlays)
    print(f"{design}: {counts} {overlays}")


@pytest.mark.slow
def test_blank_or_snakeless_page_fails_the_check(tmp_path):
    # the replay page with everything but the snake: path, CM trace, heading, camera
    snake = snake_pin.load("paper")
    times = np.linspace(0.0, 4.0, 81)
    xs = _wave(snake, times, 0.05)
    viewer = SnakeViewer(snake, viewer=offline_visualizer())
    viewer.display(xs[0])
    viewer.draw_path()
    viewer.draw_cm_trace(xs)
    viewer.draw_heading(xs[0], 0.0)
    viewer.set_camera((0.1, 0.0, 0.0), (0.1, -0.2, 0.5))
    viewer.viz.displayVisuals(False)  # hide the links
    empty = tmp_path / "no_snake.html"
    empty.write_text(viewer.static_html(), encoding="utf-8")
    img, _, dom = _render(empty, tmp_path, "no_snake")
    with pytest.raises(AssertionError, match="too few body"):
        _check_snake_visible(img)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # rendered, not blank
    with pytest.raises(AssertionError, match="no simulated time"):
        _check_overlays(img, dom, 0.0, 4.0)

    blank = tmp_path / "blank.html"
    blank.write_text("<!DOCTYPE html><html><body></body></html>", encoding="utf-8")
    img, _, dom = _render(blank, tmp_path, "blank")
    with pytest.raises(AssertionError, match="blank page"):
        _check_snake_visible(img)
    with pytest.raises(AssertionError, match="no simulated time"):
        _check_overlays(img, dom, 0.0, 4.0)

    # the overlay markup without its styles: in the DOM, but the keys are not drawn
    bare = tmp_path / "bare.html"
    page = export_html(snake, times, xs, tmp_path / "full.html", theta_ref=0.0).read_text()
    bare.write_text(re.sub(r"<style>\n\.snake-overlay.*?</style>", "", page, flags=re.S))
    img, _, dom = _render(bare, tmp_path, "bare")
    with pytest.raises(AssertionError, match="legend keys not drawn"):
        _check_overlays(img, dom, 0.0, 4.0)


def test_network_log_catches_a_page_fetch(tmp_path):
    # the network check above is not vacuous: a page that fetches is caught
    page = tmp_path / "fetches.html"
    page.write_text(
        '<!DOCTYPE html><html><body><img src="http://example.invalid/x.png">'
        '<script>fetch("https://cdn.example.invalid/three.js").catch(() => 0)</script>'
        "</body></html>",
        encoding="utf-8",
    )
    _, requests, _ = _render(page, tmp_path, "fetches")
    assert any("example.invalid/x.png" in u for u in requests), requests
    assert any("cdn.example.invalid" in u for u in requests), requests
