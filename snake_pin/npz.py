"""Bounded reading of ``.npz`` archives: each array checked before its data is decompressed.

:func:`read_npz` reads the zip's directory (its size checked first), refuses encrypted
members and compressions other than stored and deflate, sums the members' declared
sizes against a byte cap, reads each ``.npy`` header alone (``numpy.lib.format``) and
hands every (name, shape, dtype) to the caller's check; only when all of them pass does
it read the data, exactly the bytes each header declares, without pickles. Memory and
time are bounded by the cap whatever the file holds.
"""

from __future__ import annotations

import math
import os
import struct
import zipfile
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.lib import format as npy_format

__all__ = ["ArrayHeader", "read_npz"]

_EOCD = struct.Struct("<4s4H2LH")  # the zip's end-of-central-directory record
_MAX_EOCD_SEARCH = _EOCD.size + 0xFFFF  # the record, after at most a 64 kB comment
_MAX_DIRECTORY_BYTES = 4 << 20  # central directory (about 40,000 entries of short names)
_MAX_HEADER_BYTES = 10_000  # numpy's own default for one .npy header
_CHUNK = 1 << 20  # bytes decompressed per read


@dataclass(frozen=True)
class ArrayHeader:
    """What one ``.npy`` member declares, read before its data.

    Attributes:
        name: The array's name (the member's name without ``.npy``).
        shape: Its shape.
        dtype: Its dtype.
        fortran: Stored in Fortran order.
        info: The zip member.
        data_offset: Where its data starts in the member's uncompressed bytes.
    """

    name: str
    shape: tuple[int, ...]
    dtype: np.dtype
    fortran: bool
    info: zipfile.ZipInfo
    data_offset: int

    @property
    def size(self) -> int:
        """Number of elements."""
        return math.prod(self.shape)


def read_npz(
    path: str | os.PathLike,
    check: Callable[[dict[str, ArrayHeader]], None],
    max_bytes: int,
    max_arrays: int,
) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file, read only after ``check`` accepted their headers.

    Args:
        path: The file.
        check: Called with every array's header (by name) before any data is read; it
            raises ValueError (with the reason) to refuse the file.
        max_bytes: Most uncompressed bytes of all members together [bytes].
        max_arrays: Most members.

    Raises:
        OSError: The file cannot be read.
        ValueError: Not an ``.npz`` archive, or over a limit (the message says which).
        zipfile.BadZipFile: A corrupt archive (a CRC mismatch, a bad member header).
    """
    with open(path, "rb") as f:
        _check_directory(f, max_arrays)
        with zipfile.ZipFile(f) as zf:
            infos = _checked_members(zf, max_bytes, max_arrays)
            headers: dict[str, ArrayHeader] = {}
            for info in infos:
                header = _read_header(zf, info)
                if header.name in headers:
                    raise ValueError(f"array {header.name!r} is in the archive twice")
                headers[header.name] = header
            check(headers)
            return {name: _read_data(zf, h) for name, h in headers.items()}


def _check_directory(f, max_arrays: int) -> None:
    """Refuse a zip whose central directory is too large, before zipfile parses it."""
    size = f.seek(0, os.SEEK_END)
    if size == 0:
        raise ValueError("No data left in file: it is empty")
    tail = min(size, _MAX_EOCD_SEARCH)
    f.seek(size - tail)
    data = f.read(tail)
    at = data.rfind(b"PK\x05\x06")
    if at < 0 or len(data) - at < _EOCD.size:
        raise ValueError("not an .npz archive")
    entries, directory_bytes = _EOCD.unpack_from(data, at)[4:6]
    if entries > max_arrays:
        raise ValueError(f"more than {max_arrays} arrays")
    if directory_bytes > _MAX_DIRECTORY_BYTES:
        raise ValueError(f"its zip directory is over {_MAX_DIRECTORY_BYTES:,} bytes")
    f.seek(0)


def _checked_members(zf: zipfile.ZipFile, max_bytes: int, max_arrays: int) -> list:
    infos = zf.infolist()
    if len(infos) > max_arrays:
        raise ValueError(f"more than {max_arrays} arrays")
    total = 0
    for info in infos:
        name = info.filename
        if not name.endswith(".npy"):
            raise ValueError(f"member {name!r} is not an array (.npy)")
        if info.flag_bits & 0x1:
            raise ValueError(f"member {name!r} is encrypted")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise ValueError(
                f"member {name!r} uses zip compression method {info.compress_type} "
                "(only stored and deflate are read)"
            )
        total += info.file_size
    if total > max_bytes:
        raise ValueError(
            f"its arrays declare {total:,} bytes uncompressed, more than {max_bytes:,}"
        )
    return infos


def _read_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> ArrayHeader:
    name = info.filename[: -len(".npy")]
    with zf.open(info) as f:
        version = npy_format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = npy_format.read_array_header_1_0(f, _MAX_HEADER_BYTES)
        elif version == (2, 0):
            shape, fortran, dtype = npy_format.read_array_header_2_0(f, _MAX_HEADER_BYTES)
        else:
            raise ValueError(f"array {name!r} has .npy format version {version}, not 1.0 or 2.0")
        offset = f.tell()
    if any(n < 0 for n in shape):
        raise ValueError(f"array {name!r} has a negative dimension in its shape {shape}")
    header = ArrayHeader(name, tuple(shape), dtype, bool(fortran), info, offset)
    if dtype.hasobject:
        raise ValueError(f"array {name!r} holds Python objects (dtype {dtype})")
    declared = header.size * dtype.itemsize
    if offset + declared != info.file_size:
        raise ValueError(
            f"array {name!r}: its header declares {declared:,} bytes of data, the archive "
            f"{info.file_size - offset:,}"
        )
    return header


def _read_data(zf: zipfile.ZipFile, header: ArrayHeader) -> np.ndarray:
    """Exactly the bytes the checked header declares, into an array of that header."""
    out = np.empty(header.size, dtype=header.dtype)
    buf = out.view(np.uint8)
    with zf.open(header.info) as f:
        f.seek(header.data_offset)  # past the header (read again, a few bytes)
        got = 0
        while got < len(buf):
            chunk = f.read(min(_CHUNK, len(buf) - got))
            if not chunk:
                raise ValueError(f"array {header.name!r} is truncated")
            buf[got : got + len(chunk)] = np.frombuffer(chunk, dtype=np.uint8)
            got += len(chunk)
        f.read(1)  # at the end: zipfile checks the member's CRC
    return out.reshape(header.shape, order="F" if header.fortran else "C")
