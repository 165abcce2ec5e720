"""The one-writer OS lock of a sweep table.

:class:`TableLock` holds an exclusive, non-blocking ``fcntl.flock`` on ``<table>.lock``
while a process writes a table. (Atomic replacement is :func:`snake_pin.io.atomic_write`,
re-exported here for the table code.)
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import BinaryIO

from snake_pin.errors import TableLockedError
from snake_pin.io import atomic_write

try:
    import fcntl

    _HAVE_FCNTL = True
except ImportError:  # pragma: no cover - not POSIX (Windows): no lock
    _HAVE_FCNTL = False

__all__ = ["TableLock", "atomic_write", "lock_path"]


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
        self._fh: BinaryIO | None = None

    def __enter__(self) -> TableLock:
        if not _HAVE_FCNTL:  # pragma: no cover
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
