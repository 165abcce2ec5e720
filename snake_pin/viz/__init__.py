"""Looking at a snake: live meshcat viewer, self-contained HTML replay, video.

* :class:`SnakeViewer` (:mod:`.meshcat_viewer`): a live meshcat viewer showing
  a state, the desired path, the CM trace and the head's reference direction,
  and replaying trajectories; :func:`wait_for_browser` keeps a script alive
  until someone has opened its URL.
* :func:`export_html` (:mod:`.html`): ONE self-contained HTML file replaying a
  trajectory in any browser, with no server and no network.
* :class:`OfflineWindow` / :func:`offline_visualizer` (:mod:`.recorder`):
  a meshcat window recording commands in memory (no server).
* :func:`write_video` (:mod:`.video`): a top-down ``.mp4`` or ``.gif`` of a
  trajectory drawn with matplotlib.
* :func:`resample_trajectory` (:mod:`.timing`): the frame grid every replay uses.
* :mod:`.contact`: what a hybrid run's contact record draws in all three (pegs, contact
  forces as arrows of :data:`DEFAULT_FORCE_SCALE` [m/N] unless told otherwise).

meshcat and matplotlib are optional (extras ``viz`` and ``video``): names are
imported on first use, so ``import snake_pin`` and ``import snake_pin.viz``
never import them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # for type checkers and linters; at run time see __getattr__
    from .contact import DEFAULT_FORCE_SCALE, FORCE_RGBA, PEG_RGBA
    from .html import export_html
    from .meshcat_viewer import SnakeViewer, wait_for_browser
    from .recorder import OfflineWindow, offline_visualizer
    from .scene import BODY_RGBA, HEAD_RGBA
    from .timing import (
        MAX_FPS,
        MAX_FRAMES,
        MAX_SPEED,
        MIN_FPS,
        replay_frame_count,
        resample_trajectory,
    )
    from .video import write_video

__all__ = [
    "BODY_RGBA",
    "DEFAULT_FORCE_SCALE",
    "FORCE_RGBA",
    "HEAD_RGBA",
    "MAX_FPS",
    "MAX_FRAMES",
    "MAX_SPEED",
    "MIN_FPS",
    "OfflineWindow",
    "PEG_RGBA",
    "SnakeViewer",
    "export_html",
    "offline_visualizer",
    "replay_frame_count",
    "resample_trajectory",
    "wait_for_browser",
    "write_video",
]

_HOME = {
    "BODY_RGBA": "scene",
    "DEFAULT_FORCE_SCALE": "contact",
    "FORCE_RGBA": "contact",
    "PEG_RGBA": "contact",
    "HEAD_RGBA": "scene",
    "MAX_FPS": "timing",
    "MAX_FRAMES": "timing",
    "MAX_SPEED": "timing",
    "MIN_FPS": "timing",
    "replay_frame_count": "timing",
    "OfflineWindow": "recorder",
    "SnakeViewer": "meshcat_viewer",
    "export_html": "html",
    "offline_visualizer": "recorder",
    "resample_trajectory": "timing",
    "wait_for_browser": "meshcat_viewer",
    "write_video": "video",
}


def __getattr__(name: str):
    """Import a public name from its module on first access (PEP 562)."""
    module = _HOME.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
