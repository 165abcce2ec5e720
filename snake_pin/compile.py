"""The one decorator of the compiled kernels: numba's njit with an on-disk cache.

numba caches compiled code next to the sources (``__pycache__``), else in the user's cache
folder. A read-only install with a read-only home has neither: then the cache goes to a
per-user folder under the system's temporary directory, and if even that cannot be
written, the kernels compile in memory at their first call (slower start, same results).
``NUMBA_CACHE_DIR`` overrides all of this, as numba documents.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from typing import Any

from numba import njit
from numba.core import config

__all__ = ["compiled"]


def _fallback_cache_dir() -> str:
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return os.path.join(tempfile.gettempdir(), f"snake_pin-numba-{uid}")


def compiled(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.njit(cache=True)``, falling back cleanly where no cache can be written."""
    try:
        return njit(cache=True)(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        pass
    if not config.CACHE_DIR:
        try:
            path = _fallback_cache_dir()
            os.makedirs(path, mode=0o700, exist_ok=True)
            config.CACHE_DIR = path
            return njit(cache=True)(fn)
        except (OSError, RuntimeError):
            config.CACHE_DIR = ""
    return njit(cache=False)(fn)
