"""Crash-safe files of a sweep: atomic replacement and the one-writer OS lock.

:func:`atomic_write` writes a file through a temporary file in the same folder
and ``os.replace``, so a reader sees the old file or the new one, never a part,
and no temporary file is left behind when writing fails. :class:`TableLock`
holds an exclusive, non-blocking ``fcntl.flock`` on ``<table>.lock`` while a
process writes a table.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

from snake_pin.errors import TableLockedError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX (Windows): no lock
    fcntl = None

__all__ = ["TableLock", "atomic_write", "lock_path"]


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: Permissions of a new file, as open() would give it (mkstemp alone gives 0o600).
_NEW_FILE_MODE = 0o666 & ~_read_umask()


def atomic_write(path: str | os.PathLike, write: Callable[[IO], None], *, binary=False) -> Path:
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
        mode = "wb" if binary else "w"
        kwargs = {} if binary else {"newline": "", "encoding": "utf-8"}
        with open(fd, mode, **kwargs) as fh:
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


def lock_path(table: str | os.PathLike) -> Path:
    """The lock file of a table: ``<table>.lock`` in the same folder."""
    table = Path(table)
    return table.with_name(table.name + ".lock")


class TableLock:
    """An exclusive OS lock on a table for one writer (``with TableLock(path): ...``).

    The lock is ``fcntl.flock(LOCK_EX | LOCK_NB)`` on ``<table>.lock``; the OS
    releases it when the process ends, however it ends, so a killed sweep never
    leaves a stale lock. The lock file itself stays (removing it would let two
    writers lock two different files). Without ``fcntl`` (not POSIX) it does nothing.

    Raises:
        TableLockedError: On entering, if another writer holds the lock (the
            table and lock file are named in the message).
    """

    def __init__(self, table: str | os.PathLike):
        self.table = Path(table)
        self.path = lock_path(self.table)
        self._fh = None

    def __enter__(self) -> TableLock:
        if fcntl is None:  # pragma: no cover
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a+b")  # noqa: SIM115 - held until __exit__
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.close()
            raise TableLockedError(
                f"{self.table} is being written by another process (it holds {self.path}); "
                "wait for that sweep to finish or write to another file",
                "out",
            ) from None
        except BaseException:
            fh.close()
            raise
        self._fh = fh
        return self

    def __exit__(self, *exc) -> None:
        if self._fh is not None:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None
