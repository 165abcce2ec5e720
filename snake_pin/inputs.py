"""Reading an input text file safely: a regular file of bounded size, UTF-8.

:func:`read_bounded_text` is the one reader of the text files the framework is given
(URDFs, sweep descriptions): it refuses a directory, a FIFO, ``/dev/zero`` or another
device before reading anything, checks the size before reading and again while reading
(on the opened descriptor, so a file swapped after the check cannot get past it), reads
at most ``max_bytes + 1`` bytes and decodes UTF-8. Every failure is the caller's own
exception (made by its ``error`` callable), never an OSError or a UnicodeDecodeError.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Callable

__all__ = ["ErrorFactory", "decode_utf8", "describe_file_type", "read_bounded_text"]

#: Builds the caller's exception from a message and the file's name (``str(path)``).
ErrorFactory = Callable[[str, str], Exception]


def describe_file_type(mode: int) -> str:
    """What a file that is not a regular file is, from its ``st_mode`` ("a FIFO (named pipe)")."""
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def decode_utf8(data: bytes, source: str, what: str, error: ErrorFactory) -> str:
    """``data`` decoded as UTF-8 (a leading byte-order mark dropped).

    Raises:
        Exception: ``error(message, source)`` if ``data`` is not UTF-8; the message names
            ``source`` and the first bad byte and its offset.
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{source}: not UTF-8 text: byte 0x{data[exc.start]:02x} at offset {exc.start} "
            f"(a {what} must be UTF-8 or ASCII)",
            source,
        ) from None
    return text[1:] if text.startswith("\ufeff") else text


def _not_regular(source: str, what: str, mode: int, error: ErrorFactory) -> Exception:
    return error(f"cannot read {what} {source!r}: it is {describe_file_type(mode)}", source)


def _read_fd(fd: int, max_bytes: int) -> bytes:
    """At most ``max_bytes + 1`` bytes of ``fd`` (one more than allowed shows it is too big)."""
    chunks, size = [], 0
    while size <= max_bytes:
        chunk = os.read(fd, min(1 << 20, max_bytes + 1 - size))
        if not chunk:
            break
        chunks.append(chunk)
        size += len(chunk)
    return b"".join(chunks)


def read_bounded_text(
    path: str | os.PathLike[str], max_bytes: int, what: str, error: ErrorFactory
) -> str:
    """Read a text file, refusing anything that is not a regular file of at most ``max_bytes``.

    The path is checked with ``os.stat`` before it is opened (symbolic links are
    followed): it must be a regular file (not a directory, a FIFO, ``/dev/zero`` or
    another device, a socket) of at most ``max_bytes``. It is opened non-blocking (a
    FIFO swapped in after the check does not hang the open), checked again with
    ``os.fstat`` on the opened descriptor, read with at most ``max_bytes + 1`` bytes and
    decoded as UTF-8 (a leading byte-order mark is dropped).

    Args:
        path: The file.
        max_bytes: The largest size accepted [bytes].
        what: What the file is, for the messages ("URDF", "sweep file").
        error: Builds the exception raised, from a message (which names the file) and
            the file's name.

    Returns:
        The file's text.

    Raises:
        Exception: ``error(message, str(path))``: the file is missing or unreadable, not
            a regular file, larger than ``max_bytes``, or not UTF-8.
    """
    source = str(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        st = os.stat(path)
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        reason = getattr(exc, "strerror", None) or str(exc)
        raise error(f"cannot read {what} {source!r}: {reason}", source) from None
    if not stat.S_ISREG(st.st_mode):
        raise _not_regular(source, what, st.st_mode, error)
    if st.st_size > max_bytes:
        raise error(
            f"{what} {source!r} is {st.st_size} bytes, above the limit of {max_bytes} bytes",
            source,
        )
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise error(f"cannot read {what} {source!r}: {exc.strerror}", source) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise _not_regular(source, what, st.st_mode, error)
        data = _read_fd(fd, max_bytes)
    except OSError as exc:
        raise error(f"cannot read {what} {source!r}: {exc.strerror}", source) from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:  # it grew after the check
        raise error(f"{what} {source!r} is larger than the limit of {max_bytes} bytes", source)
    return decode_utf8(data, source, what, error)
