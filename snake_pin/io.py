"""Atomic file output: a temporary file in the same folder, then a rename.

A reader (or a crash, or a full disk) never sees a half-written file: either the old
file stays or the new one is complete, and no temporary file is left behind on failure.
Every output of the project (trajectories, summaries, figures, HTML, videos, URDFs,
tables) goes through :func:`atomic_write` or :func:`atomic_output`.

Only a regular file or a new path is written. The target is checked with ``os.lstat``
before anything is written (and again just before the rename): a device (``/dev/null``,
``/dev/full``), a FIFO, a socket, a folder or a symbolic link is refused with
:class:`~snake_pin.errors.OutputError`. A symbolic link is refused rather than followed
(a planted link would redirect the output) or replaced (``/dev/stdout`` is one). An
``OSError`` of the writing itself (full disk, read-only or unwritable folder) becomes an
:class:`~snake_pin.errors.OutputError` that names the user's path, never the temporary
file. :func:`open_regular` opens a file in place (append, lock files) under the same rule.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from .errors import OutputError

__all__ = ["atomic_output", "atomic_write", "atomic_write_text", "check_output", "open_regular"]


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: Permissions of a new file, as open() would give it (mkstemp alone gives 0o600).
_NEW_FILE_MODE = 0o666 & ~_read_umask()

_KINDS = (
    (stat.S_ISLNK, "a symbolic link"),
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
)


def _refusal(path: Path, mode: int) -> OutputError:
    kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
    what = kind if kind.startswith("not") else f"is {kind}"
    if stat.S_ISLNK(mode):
        with contextlib.suppress(OSError):
            what += f" (to {os.readlink(path)}), not followed: give the file itself"
    return OutputError(path, f"{what}; only a regular file or a new path is written")


def _os_error(path: Path, exc: OSError, doing: str = "cannot write") -> OutputError:
    reason = exc.strerror or str(exc) or type(exc).__name__
    return OutputError(path, f"{doing}: {reason}", exc.errno)


def check_output(path: str | os.PathLike[str]) -> os.stat_result | None:
    """Check that ``path`` may be written: a regular file (returns its ``os.lstat``) or new.

    Raises:
        OutputError: ``path`` is a symbolic link, a folder, a device, a FIFO or a socket,
            or cannot be examined (a parent is not a folder, no permission).
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise _os_error(path, exc, "cannot examine it") from None
    if not stat.S_ISREG(st.st_mode):
        raise _refusal(path, st.st_mode)
    return st


def _prepare(path: Path, make_folder: bool) -> int:
    """Check ``path`` (and create its folder); the permissions the new file gets."""
    st = check_output(path)
    if make_folder:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _os_error(path, exc, f"cannot create its folder {path.parent}") from None
    return _NEW_FILE_MODE if st is None else st.st_mode & 0o7777


def _mkstemp(path: Path, suffix: str) -> tuple[int, str]:
    try:
        return tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    except OSError as exc:
        raise _os_error(path, exc) from None


def _replace(tmp: str | os.PathLike[str], path: Path) -> None:
    """Move ``tmp`` onto ``path`` unless ``path`` became something else than a file."""
    check_output(path)  # narrows the window of a swap during a long write
    os.replace(tmp, path)


def _is_ours(exc: OSError, tmp: str | os.PathLike[str]) -> bool:
    """Whether ``exc`` is about writing the temporary file (not about another file)."""
    return exc.filename is None or str(exc.filename) == str(tmp)


def atomic_write(
    path: str | os.PathLike[str], write: Callable[[IO[Any]], object], *, binary: bool = False
) -> Path:
    """Write ``path`` atomically: ``write(fh)`` into a temporary file beside it, fsync, rename.

    Args:
        path: The file to create or replace (its folder is created): a regular file or a
            new path.
        write: Called with the open temporary file (text, UTF-8, ``newline=""``,
            or binary if ``binary``); it writes the whole content.
        binary: Open the temporary file in binary mode.

    Returns:
        ``path`` as a Path.

    Raises:
        OutputError: ``path`` is not a regular file or a new path (nothing is written), or
            writing failed (full disk, no permission...): the message names ``path``.
        Whatever else ``write`` raises. On any failure the temporary file is removed and
        ``path`` is untouched.
    """
    path = Path(path)
    mode = _prepare(path, make_folder=True)
    fd, tmp = _mkstemp(path, ".tmp")
    try:
        os.chmod(tmp, mode)  # the permissions of the file replaced, or those of a new file
        fh: IO[Any]
        if binary:
            fh = open(fd, "wb")
        else:
            fh = open(fd, "w", newline="", encoding="utf-8")
        with fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        _replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, OutputError) and _is_ours(exc, tmp):
            raise _os_error(path, exc) from None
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
    :func:`atomic_write` gives; the folder of ``path`` must exist. ``path`` is checked as
    :func:`atomic_write` does, before anything is written, and an ``OSError`` about the
    temporary file becomes an :class:`~snake_pin.errors.OutputError` naming ``path``. If
    the block raises, the temporary file is removed and ``path`` is left as it was.
    """
    out = Path(path)
    mode = _prepare(out, make_folder=False)  # its folder must exist, as for open()
    fd, tmp_name = _mkstemp(out, f".tmp{out.suffix}")
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        os.chmod(tmp, mode)
        yield tmp
        _replace(tmp, out)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError) and not isinstance(exc, OutputError) and _is_ours(exc, tmp):
            raise _os_error(out, exc) from None
        raise
    _fsync_dir(out.parent)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda fh: fh.write(text))


def open_regular(path: str | os.PathLike[str], flags: int, mode: int = 0o666) -> int:
    """``os.open(path, flags)`` of a regular file only (a lock file, a file appended to).

    A symbolic link is not followed (``O_NOFOLLOW``) and a device, FIFO, socket or folder
    is refused: checked with ``os.lstat`` before opening (opening a device can act on
    it), then with ``os.fstat`` of what was opened (``O_NONBLOCK``: a FIFO swapped in
    meanwhile does not block the open).

    Returns:
        The file descriptor (blocking mode).

    Raises:
        OutputError: ``path`` is not a regular file (or a new path with ``O_CREAT``), or
            cannot be opened; the message names ``path`` and the reason.
    """
    path = Path(path)
    check_output(path)
    nofollow = getattr(os, "O_NOFOLLOW", 0)
    nonblock = getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags | nofollow | nonblock, mode)
    except OSError as exc:
        if os.path.islink(path):
            raise _refusal(path, stat.S_IFLNK) from None
        raise _os_error(path, exc, "cannot open it") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise _refusal(path, st.st_mode)
        if nonblock:
            os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd
