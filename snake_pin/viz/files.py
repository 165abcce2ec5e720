"""Atomic output files: a replay or video appears complete or not at all."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_output"]


@contextlib.contextmanager
def atomic_output(path):
    """Yield a temporary path next to ``path``; on success move it onto ``path``.

    The temporary file is in the same folder (so :func:`os.replace` is atomic)
    and keeps the suffix of ``path`` (writers such as ffmpeg pick the format
    from it). If the block raises, the temporary file is removed and ``path``
    is left as it was.

    Args:
        path: The final file; its folder must exist.

    Yields:
        The temporary :class:`~pathlib.Path` to write.
    """
    out = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=f".tmp{out.suffix}", dir=out.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
