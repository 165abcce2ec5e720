"""The one-writer OS lock of a sweep table.

:class:`TableLock` holds an exclusive, non-blocking ``fcntl.flock`` on ``<table>.lock``
while a process writes a table. (Atomic replacement is :func:`snake_pin.io.atomic_write`
and opening in place :func:`snake_pin.io.open_regular`, re-exported here for the table
code.)
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from snake_pin.errors import OutputError
from snake_pin.io import atomic_write, open_regular

from ..errors import TableLockedError

try:
    import fcntl

    _HAVE_FCNTL = True
except ImportError:  # pragma: no cover - not POSIX (Windows): no lock
    _HAVE_FCNTL = False

__all__ = ["TableLock", "atomic_write", "lock_path", "open_regular"]


def lock_path(table: str | os.PathLike) -> Path:
    """The lock file of a table: ``<table>.lock`` in the same folder."""
    table = Path(table)
    return table.with_name(table.name + ".lock")


class TableLock:
    """An exclusive OS lock on a table for one writer (``with TableLock(path): ...``).

    The lock is ``fcntl.flock(LOCK_EX | LOCK_NB)`` on ``<table>.lock``; the OS
    releases it when the process ends, however it ends, so a killed sweep never
    leaves a stale lock (its lock file stays, and is reused). A writer that finishes
    removes the lock file while it still holds the lock; a writer that got the lock of
    a file removed (or replaced) meanwhile sees that its inode is no longer the one at
    the path and tries again on the new file, so two writers never hold locks on two
    different files. The lock file is opened without following a symbolic link and must
    be a regular file (:func:`snake_pin.io.open_regular`). Without ``fcntl`` (not
    POSIX) it does nothing.

    Raises:
        TableLockedError: On entering, if another writer holds the lock (the
            table and lock file are named in the message).
        OutputError: On entering, if the lock file is a symbolic link, a device, a
            FIFO, a socket or a folder, or cannot be created.
    """

    #: Attempts to lock the file at the path before giving up (each retry means that
    #: another writer removed or replaced the lock file between our open and our lock).
    ATTEMPTS = 100

    def __init__(self, table: str | os.PathLike):
        self.table = Path(table)
        self.path = lock_path(self.table)
        self._fd: int | None = None

    def __enter__(self) -> TableLock:
        if not _HAVE_FCNTL:  # pragma: no cover
            return self
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(
                self.path, f"cannot create its folder: {exc.strerror}", exc.errno
            ) from None
        for _ in range(self.ATTEMPTS):
            fd = open_regular(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC)
            try:
                if self._lock(fd):
                    self._fd = fd
                    return self
            except BaseException:
                os.close(fd)
                raise
            os.close(fd)
        raise TableLockedError(  # pragma: no cover - needs a writer racing 100 times
            f"{self.path} keeps being replaced by other writers of {self.table}", "out"
        )

    def _lock(self, fd: int) -> bool:
        """Lock ``fd``; True if it is still the file at the path (else retry)."""
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise TableLockedError(
                f"{self.table} is being written by another process (it holds {self.path}); "
                "wait for that sweep to finish or write to another file",
                "out",
            ) from None
        return _same_file(fd, self.path)

    def __exit__(self, *exc) -> None:
        if self._fd is None:
            return
        try:  # unlink while holding the lock, and only our own file
            if _same_file(self._fd, self.path):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(self.path)
        finally:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


def _same_file(fd: int, path: Path) -> bool:
    """Whether the open ``fd`` is the file now at ``path`` (not removed nor replaced)."""
    try:
        now = os.lstat(path)
    except FileNotFoundError:
        return False
    held = os.fstat(fd)
    return (held.st_dev, held.st_ino) == (now.st_dev, now.st_ino)
