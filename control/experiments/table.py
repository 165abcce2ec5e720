"""Results tables: pandas DataFrames, their CSV and Parquet files, and the resume journal.

A table is a :class:`pandas.DataFrame` with the columns of
:mod:`~snake_control.experiments.columns` (text as ``string``, counts as
``Int64``, ``diverged`` as bool, everything else float64; missing values are
NA / NaN). The CSV form keeps every value exactly: floats as their shortest
round-trip text, missing values as empty cells, one line per row.

:class:`CsvJournal` appends each finished run to the CSV and fsyncs it, so a
killed sweep loses at most the run being written; :func:`read_rows` reads such
a file back, dropping torn, corrupt and duplicate rows so that they are rerun.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from snake_pin.errors import OptionalDependencyError, SnakePinError

from ..errors import ExperimentError
from .columns import (
    BOOL_COLUMNS,
    COLUMNS,
    INT_COLUMNS,
    NONDETERMINISTIC_COLUMNS,
    PARAMETER_COLUMNS,
    STATUSES,
    STR_COLUMNS,
    dtype_of,
)
from .files import atomic_write, open_regular
from .spec import RunSpec

__all__ = [
    "CsvJournal",
    "deterministic",
    "frame_of",
    "read_csv",
    "read_parquet",
    "read_rows",
    "require_pyarrow",
    "rows_of",
    "write_csv",
    "write_parquet",
]

_KNOWN = frozenset(COLUMNS)
_INT_RE = re.compile(r"[+-]?\d+")
_RUN_ID_RE = re.compile(r"[0-9a-f]{16}")


# --------------------------------------------------------------------------- DataFrames


def frame_of(rows: Sequence[dict], columns: Sequence[str] = COLUMNS) -> pd.DataFrame:
    """A DataFrame of row dicts (None as missing), with the dtypes of the known columns."""
    columns = list(columns)
    df = pd.DataFrame.from_records(list(rows), columns=columns)
    return df.astype({c: dtype_of(c) for c in columns if c in _KNOWN})


def _py(value):
    """A DataFrame cell as a Python scalar, missing values (NA, NaN) as None."""
    if value is None or value is pd.NA:
        return None
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def rows_of(table: pd.DataFrame) -> list[dict]:
    """The rows of a table as dicts of Python scalars (missing values as None)."""
    return [{k: _py(v) for k, v in r.items()} for r in table.to_dict("records")]


def deterministic(table: pd.DataFrame) -> pd.DataFrame:
    """The table without :data:`NONDETERMINISTIC_COLUMNS` (for comparisons of runs)."""
    return table.drop(columns=[c for c in NONDETERMINISTIC_COLUMNS if c in table.columns])


# --------------------------------------------------------------------------- CSV cells


def _encode(value) -> str:
    value = _py(value)
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _decode(column: str, text: str):
    """The value of a CSV cell; ValueError if it does not parse as the column's type."""
    if text == "":
        return None
    if column in STR_COLUMNS:
        return text
    if column in BOOL_COLUMNS:
        if text not in ("True", "False"):
            raise ValueError(f"{column}: {text!r} is not True/False")
        return text == "True"
    if column in INT_COLUMNS:
        return int(text)
    if column in _KNOWN:
        return float(text)
    # a column of another table: best guess
    if text in ("True", "False"):
        return text == "True"
    if _INT_RE.fullmatch(text):
        return int(text)
    try:
        return float(text)
    except ValueError:
        return text


def _check(row: dict) -> None:
    """Raise ValueError unless ``row`` is a consistent row of a run (run_id = its parameters)."""
    rid = row.get("run_id")
    if not isinstance(rid, str) or not _RUN_ID_RE.fullmatch(rid):
        raise ValueError(f"bad run_id {rid!r}")
    if row["status"] not in STATUSES or row["diverged"] is not (row["status"] == "diverged"):
        raise ValueError(f"bad status {row['status']!r} / diverged {row['diverged']!r}")
    try:
        spec = RunSpec.from_dict({c: row[c] for c in PARAMETER_COLUMNS})
    except SnakePinError as exc:
        raise ValueError(str(exc)) from None
    if spec.run_id != rid:
        raise ValueError(f"run_id {rid} does not match the parameters ({spec.run_id})")


def _parse_line(line: bytes, header: list[str], check: bool) -> dict:
    if b"\x00" in line:
        raise ValueError("NUL byte")
    cells = next(csv.reader([line.decode("utf-8")]), [])
    if len(cells) != len(header):
        raise ValueError(f"{len(cells)} cells, expected {len(header)}")
    row = {c: _decode(c, v) for c, v in zip(header, cells, strict=True)}
    if check:
        _check(row)
    return row


def read_rows(path: str | os.PathLike) -> tuple[list[str], list[dict], int]:
    """(header, good rows, number of dropped lines) of a table's CSV file.

    Dropped: a torn last line (the file does not end with a newline), lines
    with NUL bytes, bad UTF-8, the wrong number of cells or a value that does
    not parse; for a table of this version's columns also rows whose status is
    invalid or whose run_id does not match their parameters; and every row of a
    run_id that appears more than once (which copy is right cannot be told).

    Raises:
        ExperimentError: The file cannot be read or has no ``run_id`` column.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ExperimentError(f"cannot read {path}: {exc}") from None
    lines = data.split(b"\n")
    torn = lines.pop()  # b"" if the file ends with a newline
    dropped = 1 if torn.strip() else 0
    lines = [ln for ln in lines if ln.strip()]
    if not lines:
        return [], [], dropped
    try:
        header = next(csv.reader([lines[0].decode("utf-8")]))
    except (UnicodeDecodeError, csv.Error):
        header = []
    if "run_id" not in header or b"\x00" in lines[0]:
        raise ExperimentError(f"{path} is not a sweep table (no run_id column)")
    check = header == list(COLUMNS)
    rows = []
    for line in lines[1:]:
        try:
            rows.append(_parse_line(line, header, check))
        except (ValueError, csv.Error):  # UnicodeDecodeError is a ValueError
            dropped += 1
    counts: dict = {}
    for r in rows:
        counts[r["run_id"]] = counts.get(r["run_id"], 0) + 1
    good = [r for r in rows if counts[r["run_id"]] == 1]
    return header, good, dropped + len(rows) - len(good)


def read_csv(path: str | os.PathLike) -> pd.DataFrame:
    """Read a table written by :func:`run_experiments` or :func:`write_csv`.

    Values get back their types exactly (the dtypes of :func:`frame_of`).
    Corrupt and duplicate rows are dropped (see :func:`read_rows`) with a warning.

    Raises:
        ExperimentError: The file cannot be read or is not such a table.
    """
    header, rows, dropped = read_rows(path)
    if dropped:
        warnings.warn(f"{path}: dropped {dropped} torn, corrupt or duplicate row(s)", stacklevel=2)
    return frame_of(rows, header or COLUMNS)


def _write_rows(fh, header: Sequence[str], rows: Sequence[dict]) -> None:
    w = csv.writer(fh)
    w.writerow(header)
    for r in rows:
        w.writerow([_encode(r.get(c)) for c in header])


def write_csv(table: pd.DataFrame, path: str | os.PathLike) -> Path:
    """Write a table to ``path`` atomically (floats as shortest round-trip text, NA as empty)."""
    rows = rows_of(table)
    return atomic_write(path, lambda fh: _write_rows(fh, list(table.columns), rows))


# --------------------------------------------------------------------------- Parquet


def require_pyarrow() -> None:
    """Raise OptionalDependencyError unless pyarrow (Parquet) is installed."""
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise OptionalDependencyError("pyarrow", "parquet") from None


def write_parquet(table: pd.DataFrame, path: str | os.PathLike) -> Path:
    """Write a table to a Parquet file atomically (dtypes kept).

    Raises:
        OptionalDependencyError: pyarrow is not installed.
    """
    require_pyarrow()

    def write(fh):
        buf = io.BytesIO()
        table.to_parquet(buf, engine="pyarrow", index=False)
        fh.write(buf.getvalue())

    return atomic_write(path, write, binary=True)


def read_parquet(path: str | os.PathLike) -> pd.DataFrame:
    """Read a table written by :func:`write_parquet`, with the dtypes of :func:`frame_of`.

    Raises:
        OptionalDependencyError: pyarrow is not installed.
    """
    require_pyarrow()
    df = pd.read_parquet(path, engine="pyarrow")
    return df.astype({c: dtype_of(c) for c in df.columns if c in _KNOWN})


# --------------------------------------------------------------------------- journal


class CsvJournal:
    """The CSV file of a running sweep: each row is appended, flushed and fsynced.

    Args:
        path: The CSV file.
        rewrite: Rows to start the file with (written atomically with the header,
            replacing any file), or None to append to the existing, intact file.
    """

    def __init__(self, path: str | os.PathLike, rewrite: Sequence[dict] | None):
        self.path = Path(path)
        self.header = list(COLUMNS)
        if rewrite is not None:
            atomic_write(self.path, lambda fh: _write_rows(fh, self.header, rewrite))
        fd = open_regular(self.path, os.O_WRONLY | os.O_APPEND | os.O_CLOEXEC)
        self.fh = open(fd, "a", newline="", encoding="utf-8")  # noqa: SIM115
        self.writer = csv.writer(self.fh)

    def write(self, row: dict) -> None:
        """Append one row and make it durable (flush + fsync) before returning."""
        self.writer.writerow([_encode(row.get(c)) for c in self.header])
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        """Close the file."""
        self.fh.close()
