"""Atomic file output: a temporary file in the same folder, then a rename.

A reader (or a crash, or a full disk) never sees a half-written file: either the old
file stays or the new one is complete, and no temporary file is left behind on failure.
Every output of the project (trajectories, summaries, figures, HTML, videos, URDFs,
tables) goes through :func:`atomic_write` or :func:`atomic_output`.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_output", "atomic_write", "atomic_write_text"]


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: Permissions of a new file, as open() would give it (mkstemp alone gives 0o600).
_NEW_FILE_MODE = 0o666 & ~_read_umask()


def atomic_write(
    path: str | os.PathLike[str], write: Callable[[IO[Any]], object], *, binary: bool = False
) -> Path:
    """Write ``path`` atomically: ``write(fh)`` into a temporary file beside it, fsync, rename.

    Args:
        path: The file to create or replace (its folder is created).
        write: Called with the open temporary file (text, UTF-8, ``newline=""``,
            or binary if ``binary``); it writes the whole content.
        binary: Open the temporary file in binary mode.

    Returns:
        ``path`` as a Path.

    Raises:
        Whatever ``write`` raises; the temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        try:  # keep the permissions of the file replaced, or those of a new file
            os.chmod(tmp, path.stat().st_mode & 0o7777)
        except FileNotFoundError:
            os.chmod(tmp, _NEW_FILE_MODE)
        fh: IO[Any]
        if binary:
            fh = open(fd, "wb")
        else:
            fh = open(fd, "w", newline="", encoding="utf-8")
        with fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)
    return path


def _fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (best effort: not every OS can open a folder)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); on success move it onto ``path``.

    For writers that take a file name (matplotlib, ffmpeg). The temporary file keeps the
    suffix of ``path`` (writers pick the format from it) and gets the permissions
    :func:`atomic_write` gives. If the block raises, it is removed and ``path`` is left as
    it was.
    """
    out = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=f".tmp{out.suffix}",
                                    dir=out.parent)  # fmt: skip
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        try:
            os.chmod(tmp, out.stat().st_mode & 0o7777)
        except FileNotFoundError:
            os.chmod(tmp, _NEW_FILE_MODE)
        yield tmp
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(out.parent)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda fh: fh.write(text))
