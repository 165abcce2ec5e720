"""Reports of a sweep: :func:`format_table` and the TOML sweep driver :func:`run_sweep_file`."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pandas as pd

from ..errors import ExperimentError
from .columns import PARAMETER_COLUMNS
from .grid import read_sweep, sweep_name
from .study import run_experiments
from .table import rows_of

__all__ = ["SHOWN_OUTCOMES", "format_cell", "format_table", "run_sweep_file"]

#: Outcome columns shown by :func:`format_table` (column, label).
SHOWN_OUTCOMES = (
    ("max_head_error_after_settle_rad", "head err [rad]"),
    ("final_cross_track_error_m", "final e [m]"),
    ("mean_forward_speed_after_settle_m_per_s", "speed [m/s]"),
)


def format_cell(value) -> str:
    """A table cell: "-" for None, a float to 4 significant digits, anything else as str."""
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def format_table(table: pd.DataFrame, outcomes=SHOWN_OUTCOMES) -> str:
    """A plain-text table: run_id, the parameters that vary, the status and a few outcomes."""
    rows = rows_of(table)
    varying = [c for c in PARAMETER_COLUMNS if len({repr(r[c]) for r in rows}) > 1]
    header = ["run_id", *varying, "status", *(label for _, label in outcomes)]
    lines = [header]
    for row in rows:
        lines.append(
            [row["run_id"], *(format_cell(row[c]) for c in varying), row["status"]]
            + [format_cell(row[c]) for c, _ in outcomes]
        )
    widths = [max(len(r[i]) for r in lines) for i in range(len(header))]
    out = ["  ".join(cell.rjust(w) for cell, w in zip(r, widths, strict=True)) for r in lines]
    out.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(out)


def run_sweep_file(
    path: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    workers: int | None = None,
    executor: str | None = None,
    scheduler: str | None = None,
    resume: bool = True,
    quiet: bool = False,
) -> int:
    """Run the sweep of a TOML file into ``out_dir/<name>.csv`` and print a report.

    What ``snake-pin sweep`` and ``examples/sweep.py`` do. Prints the table
    (unless ``quiet``) and a one-line summary to stdout, failed runs to stderr.

    Args:
        path: The sweep TOML file (see :func:`read_sweep`).
        out_dir: Output directory (created); every output stays in it.
        workers: Number of local worker processes (>= 1; default 1).
        executor: "sequential", "processes" or "dask"; default sequential for
            one worker, processes otherwise; "dask" with ``scheduler``.
        scheduler: Address of a running Dask scheduler (``tcp://HOST:PORT``): run on
            that cluster's workers (then ``workers`` must not be given, and ``executor``
            can only be "dask").
        resume: Skip the runs already in the CSV.
        quiet: No progress bar and no table.

    Returns:
        0 if every run is "ok", else 1.

    Raises:
        ExperimentError: Invalid sweep file or name, or the executor failed.
        TableLockedError: Another process is running the same sweep into ``out_dir``.
    """
    name, specs = read_sweep(path)
    out_dir = Path(out_dir)
    out = out_dir / f"{sweep_name(name)}.csv"
    if out.resolve().parent != out_dir.resolve():  # defence in depth: sweep_name checked
        raise ExperimentError(f"sweep table {out} would leave {out_dir}", "name")
    if scheduler is not None:
        executor = executor or "dask"  # run_experiments refuses workers or another executor
    else:
        workers = 1 if workers is None else workers
    executor = executor or ("sequential" if workers == 1 else "processes")
    start = time.perf_counter()
    table = run_experiments(
        specs,
        executor=executor,
        n_workers=workers,
        scheduler=scheduler,
        out=out,
        resume=resume,
        progress=not quiet,
    )
    wall = time.perf_counter() - start
    where = f"dask at {scheduler}" if scheduler is not None else f"{executor} x {workers}"
    n_ok = int((table["status"] == "ok").sum())
    if not quiet:
        print(format_table(table))
    runs = f"{len(table)} run" + ("" if len(table) == 1 else "s")
    print(
        f"{name}: {runs} ({table.attrs['n_run']} new, {table.attrs['n_resumed']} resumed), "
        f"{n_ok} ok; {where}; wall time {wall:.2f} s; table: {out}"
    )
    for row in rows_of(table[table["status"] != "ok"]):
        print(f"  {row['run_id']} {row['status']}: {row['error']}", file=sys.stderr)
    return 0 if n_ok == len(table) else 1
