"""The one decorator of the compiled kernels: numba's njit with a checked on-disk cache.

numba's cache files are pickles, and loading one runs whatever it says: a cache folder is
as trusted as the code. So the kernels cache only in folders that no other user can write
to or swap, looked for in this order:

1. ``NUMBA_CACHE_DIR``, trusted as numba documents (the user chose it);
2. ``__pycache__`` next to the sources, if writable: trusted like the sources themselves
   (whoever can write there can already edit the ``.py`` files and Python's ``.pyc``);
3. numba's user cache folder (``~/.cache/numba``, or ``$XDG_CACHE_HOME/numba``);
4. a private folder ``snake_pin-numba-<uid>`` under the system's temporary directory,
   created with mode 700.

Folders 3 and 4 are used only if every folder from ``/`` down to them (symbolic links
resolved) is owned by root or the user and, where others may write to it, sticky (as
``/tmp`` is), so that nobody else can rename or replace them; the cache folder itself must
belong to the user and not be writable by others, and folder 4 must not be a symbolic
link nor open to group or others at all (mode 700). A folder that fails these checks is
not read, with one warning; without any usable folder the kernels compile in memory at
their first call (slower start, same results). ``NUMBA_CACHE_LOCATOR_CLASSES`` replaces
this list, as numba documents.

A cache entry that cannot be loaded (a truncated or garbage ``.nbi`` index or ``.nbc``
data file) is deleted and its kernel recompiled, with one warning.
"""

from __future__ import annotations

import glob
import hashlib
import os
import stat
import sys
import tempfile
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, typeof
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    InTreeCacheLocator,
    UserProvidedCacheLocator,
    UserWideCacheLocator,
    ZipCacheLocator,
)
from numba.misc.appdirs import AppDirs

__all__ = ["CompileCacheWarning", "compiled", "entry_point", "is_interrupt", "record_type"]


class CompileCacheWarning(UserWarning):
    """A compiled-kernel cache folder or entry was not used (the kernels still run)."""


_WARNED: set[str] = set()
_ROOTS: dict[tuple[str, bool], str | None] = {}


def _warn_once(key: str, message: str) -> None:
    if key not in _WARNED:
        _WARNED.add(key)
        warnings.warn(message, CompileCacheWarning, stacklevel=2)


class _UntrustedError(Exception):
    """A cache folder that another user could write to or swap (the message says why)."""


def _check_folder(path: str, st: os.stat_result, euid: int) -> None:
    """Refuse a folder on the way to a cache root: not a directory, a symbolic link, owned
    by someone else than root or the user, or writable by others without the sticky bit."""
    if stat.S_ISLNK(st.st_mode) or not stat.S_ISDIR(st.st_mode):
        raise _UntrustedError(f"{path} is not a directory (or was swapped for a link)")
    if st.st_uid not in (0, euid):
        raise _UntrustedError(f"{path} is owned by uid {st.st_uid}")
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH) and not st.st_mode & stat.S_ISVTX:
        raise _UntrustedError(f"{path} is writable by others (mode {st.st_mode & 0o7777:o})")


def _check_chain(real: str, euid: int) -> None:
    """Check every folder from ``/`` down to ``real`` (a path without symbolic links)."""
    path = os.sep
    _check_folder(path, os.lstat(path), euid)
    for part in real.strip(os.sep).split(os.sep):
        if part:
            path = os.path.join(path, part)
            _check_folder(path, os.lstat(path), euid)


def _check_root(path: str, euid: int, private: bool) -> None:
    """The cache root itself: the user's, not writable by others; mode 700 if private."""
    st = os.lstat(path)
    if stat.S_ISLNK(st.st_mode):
        raise _UntrustedError(f"{path} is a symbolic link")
    if not stat.S_ISDIR(st.st_mode):
        raise _UntrustedError(f"{path} is not a directory")
    if st.st_uid != euid:
        raise _UntrustedError(f"{path} is owned by uid {st.st_uid}, not {euid}")
    loose = st.st_mode & (0o077 if private else stat.S_IWGRP | stat.S_IWOTH)
    if loose:
        raise _UntrustedError(f"{path} has mode {st.st_mode & 0o7777:o}, open to others")


def _make_folders(path: str) -> None:
    """``os.makedirs`` with mode 700 for every folder it creates, not only the last."""
    missing = []
    while not os.path.lexists(path):
        missing.append(path)
        path = os.path.dirname(path)
    for folder in reversed(missing):
        try:
            os.mkdir(folder, 0o700)
        except FileExistsError:
            pass  # created meanwhile: checked with the others


def _make_root(path: str, private: bool) -> str:
    """Create (if missing) and check the cache root ``path``; return its real path.

    Raises:
        _UntrustedError: another user could write to it or swap it.
        OSError: it cannot be created.
    """
    euid = os.geteuid()
    if private:  # the root itself must not be a link: only its parent is resolved
        parent = os.path.realpath(os.path.dirname(os.path.abspath(path)))
        real = os.path.join(parent, os.path.basename(path))
        _check_chain(parent, euid)
        try:
            os.mkdir(real, 0o700)
        except FileExistsError:
            pass  # checked below like any existing folder
    else:
        _make_folders(path)
        real = os.path.realpath(path)
        _check_chain(os.path.dirname(real), euid)
    _check_root(real, euid, private)
    return real


def _trusted_root(path: str, private: bool = False) -> str | None:
    """The real path of the cache root ``path``, created if missing, or None if unusable.

    Args:
        path: the folder in which numba's per-source cache folders go.
        private: True for a folder in a shared place (the temporary directory): it must
            then not be a symbolic link and must have mode 700.

    Returns:
        The folder's real path, or None if it cannot be created, or if another user could
        write to it or to a folder above it (then with one :class:`CompileCacheWarning`).
        Memoized per process.
    """
    key = (path, private)
    if key not in _ROOTS:
        try:
            _ROOTS[key] = _make_root(path, private) if hasattr(os, "geteuid") else path
        except _UntrustedError as exc:
            _ROOTS[key] = None
            _warn_once(
                "root:" + path,
                f"snake_pin: not using the compiled-kernel cache folder {path}: {exc}. "
                "Remove that folder, or set NUMBA_CACHE_DIR to a folder of yours; with no "
                "cache the kernels compile in memory (slower start, same results).",
            )
        except OSError:
            _ROOTS[key] = None
    return _ROOTS[key]


def _user_cache_root() -> str:
    return str(AppDirs(appname="numba", appauthor=False).user_cache_dir)


def _temp_cache_root() -> str | None:
    if not hasattr(os, "geteuid"):  # no owners to check: no shared fallback
        return None
    return os.path.join(tempfile.gettempdir(), f"snake_pin-numba-{os.geteuid()}")


def _rooted(locator: Any, root: str, py_file: str) -> Any:
    """Point ``locator`` at its folder under the checked ``root``, made writable, or None."""
    locator._cache_path = os.path.join(root, locator.get_suitable_cache_subpath(py_file))
    try:
        locator.ensure_cache_path()
    except OSError:
        return None
    return locator


class _UserWideLocator(UserWideCacheLocator):
    """numba's user cache folder, used only if :func:`_trusted_root` accepts it."""

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if not (os.path.exists(py_file) or getattr(sys, "frozen", False)):
            return None
        root = _trusted_root(_user_cache_root())
        return None if root is None else _rooted(cls(py_func, py_file), root, py_file)


class _ZipLocator(ZipCacheLocator):
    """numba's locator for sources in a zip archive, under the checked user cache folder."""

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if ".zip" not in py_file:
            return None
        root = _trusted_root(_user_cache_root())
        return None if root is None else _rooted(cls(py_func, py_file), root, py_file)


class _TempLocator(UserWideCacheLocator):
    """The private ``snake_pin-numba-<uid>`` folder (mode 700) in the temporary directory."""

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        path = _temp_cache_root()
        if path is None or not os.path.exists(py_file):
            return None
        root = _trusted_root(path, private=True)
        return None if root is None else _rooted(cls(py_func, py_file), root, py_file)


class _CacheImpl(CompileResultCacheImpl):
    _locator_classes = [
        UserProvidedCacheLocator,
        InTreeCacheLocator,
        _UserWideLocator,
        _ZipLocator,
        _TempLocator,
    ]


#: The source files of every :func:`compiled` kernel imported so far.
_KERNEL_FILES: set[str] = set()


def _kernel_sources_stamp() -> str:
    """A digest of the modification times and sizes of the kernels' source files.

    numba invalidates a cached kernel when ITS file changes, not when a kernel it calls
    (and compiles into itself) changes in another file: snake_pin.kernels.dynamics_terms
    inlines environments/forces.py, the closed loop inlines a controller's law. With this
    digest in every cache key, a change to any kernel file recompiles the kernels."""
    parts = []
    for path in sorted(_KERNEL_FILES):
        try:
            st = os.stat(path)
        except OSError:
            continue
        parts.append(f"{path}:{st.st_mtime_ns}:{st.st_size}")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


class _Cache(FunctionCache):
    """numba's per-function cache with the checked locators, dropping corrupt entries, keyed
    also on the other kernel files (:func:`_kernel_sources_stamp`)."""

    _impl_class = _CacheImpl

    def _index_key(self, sig: Any, codegen: Any) -> Any:
        return (*super()._index_key(sig, codegen), _kernel_sources_stamp())

    def _load_overload(self, sig: Any, target_context: Any) -> Any:
        try:
            return super()._load_overload(sig, target_context)
        except Exception as exc:  # truncated or garbage pickles raise about anything
            self._drop_corrupt(exc)
            return None  # numba compiles, then saves a fresh entry

    def _drop_corrupt(self, exc: Exception) -> None:
        base = self._impl.filename_base
        index = os.path.join(self._cache_path, base + ".nbi")
        data = os.path.join(glob.escape(self._cache_path), glob.escape(base) + ".*.nbc")
        files = [index, *glob.glob(data)]
        try:
            for path in files:
                if os.path.lexists(path):
                    os.unlink(path)
            outcome = "deleted it and recompiled the kernel"
        except OSError as err:
            self.disable()  # cannot delete it: neither read nor write it again
            outcome = f"could not delete it ({err}), so the kernel compiles in memory"
        _warn_once(
            "corrupt",
            f"snake_pin: a compiled-kernel cache entry could not be loaded ({index}: "
            f"{type(exc).__name__}: {exc}); {outcome}. Further corrupt entries are "
            "handled the same way without a warning.",
        )


def compiled(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.njit`` with the checked on-disk cache (module docstring), else none."""
    _KERNEL_FILES.add(os.path.abspath(fn.__code__.co_filename))
    dispatcher = njit(cache=False)(fn)
    try:
        # numba's enable_caching() would install its own FunctionCache: the same hook
        dispatcher._cache = _Cache(dispatcher.py_func)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        pass  # compiled in memory at the first call
    return dispatcher


def entry_point(dispatcher: Any, *argument_types: Any) -> Callable[..., Any]:
    """The machine-code function of a :func:`compiled` kernel for exactly these numba types
    (compiled, or loaded from the cache, now).

    Calling it skips numba's per-call type dispatch, which costs microseconds when the
    arguments are records (a NamedTuple is typed field by field in Python at every call).
    It does not check the arguments: the caller passes exactly these types (an array of
    layout ``"A"`` accepts any strides). The functions are kept per (kernel, types):
    numba's own lookup of a compiled signature costs tens of microseconds, which a
    right-hand side built per short segment (the Gymnasium environment's steps) would pay.
    """
    key = (dispatcher, tuple(argument_types))
    function = _ENTRY_POINTS.get(key)
    if function is None:
        function = _ENTRY_POINTS[key] = dispatcher.compile(key[1])
    return function


#: entry_point's functions by (dispatcher, argument types): a few per kernel and record
#: type in a process.
_ENTRY_POINTS: dict[tuple[Any, tuple[Any, ...]], Callable[..., Any]] = {}


def record_type(record: Any) -> Any:
    """numba's type of a NamedTuple ``record`` (``numba.typeof``), kept per what determines
    it: the record's class and each field's kind (an array's dtype, dimensions, layout,
    alignment and writability; a scalar's Python type, an int's range). ``typeof`` itself
    types a record field by field in Python, 10-30 us for the controllers' records: a
    right-hand side switched to a new controller every control period would pay it each
    time. A record with a field of any other kind is typed by ``typeof`` every call."""
    key = [type(record)]
    for value in record:
        kind = _field_kind(value)
        if kind is None:
            return typeof(record)
        key.append(kind)
    frozen = tuple(key)
    found = _RECORD_TYPES.get(frozen)
    if found is None:
        found = _RECORD_TYPES[frozen] = typeof(record)
    return found


def _field_kind(value: Any) -> Any:
    """What numba's type of one record field depends on, or None for a kind not listed."""
    cls = type(value)
    if cls is np.ndarray:
        flags = value.flags
        return (value.dtype, value.ndim, flags.c_contiguous, flags.f_contiguous, flags.aligned,
                flags.writeable)  # fmt: skip
    if cls is int:
        return (int, -(2**63) <= value < 2**63)
    if cls in (float, bool, np.float64, np.int64, np.bool_):
        return cls
    return None


#: record_type's numba types by record kind: a few per controller class in a process.
_RECORD_TYPES: dict[tuple[Any, ...], Any] = {}


def is_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is a Ctrl-C that reached a compiled kernel: numba wraps the
    KeyboardInterrupt in a SystemError ("returned a result with an exception set"), once per
    compiled call it crossed, each the direct cause of the next."""
    seen = 0
    while isinstance(exc, SystemError) and exc.__cause__ is not None and seen < 100:
        exc, seen = exc.__cause__, seen + 1
    return isinstance(exc, KeyboardInterrupt)
