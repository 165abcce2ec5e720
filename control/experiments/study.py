"""Run many specs: :func:`run_experiments` returns their results table (a DataFrame).

It runs each distinct spec once on the chosen executor, appends each finished
row to the table's CSV file (fsynced), resumes from that file, holds the
table's OS lock meanwhile (one writer per table), shows progress with tqdm and
optionally writes the finished table as Parquet.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
from collections.abc import Iterable, Mapping
from numbers import Integral
from pathlib import Path

import pandas as pd
from tqdm.auto import tqdm

from snake_pin.io import check_output

from ..errors import ExperimentError
from . import executors
from .columns import COLUMNS
from .files import TableLock
from .spec import RunSpec, as_spec
from .table import CsvJournal, frame_of, read_rows, require_pyarrow, write_parquet

__all__ = ["run_experiments", "table_paths"]


def table_paths(out: str | os.PathLike | None) -> tuple[Path | None, Path | None]:
    """(CSV journal, Parquet file) of an ``out`` argument: ``x.parquet`` journals to ``x.csv``."""
    if out is None:
        return None, None
    out = Path(out)
    if out.suffix.lower() == ".parquet":
        return out.with_suffix(".csv"), out
    return out, None


def _validate(executor, n_workers, client, scheduler) -> None:
    if isinstance(executor, str) and executor not in executors.EXECUTORS:
        raise ExperimentError(
            f"unknown executor {executor!r}; one of {', '.join(executors.EXECUTORS)} "
            "or a concurrent.futures.Executor",
            "executor",
        )
    if not isinstance(executor, (str, cf.Executor)):
        raise ExperimentError(f"unknown executor {executor!r}", "executor")
    if n_workers is not None and (
        isinstance(n_workers, bool) or not isinstance(n_workers, Integral) or n_workers < 1
    ):
        raise ExperimentError(f"n_workers must be an integer >= 1, got {n_workers!r}", "n_workers")
    if client is not None and executor != "dask":
        raise ExperimentError("client is only used with executor='dask'", "client")
    if scheduler is not None:
        if executor != "dask":
            raise ExperimentError("scheduler is only used with executor='dask'", "scheduler")
        if client is not None:
            raise ExperimentError("give client or scheduler, not both", "scheduler")
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise ExperimentError(
                f"scheduler must be an address such as 'tcp://HOST:PORT', got {scheduler!r}",
                "scheduler",
            )
    if n_workers is not None and (client is not None or scheduler is not None):
        raise ExperimentError(
            "n_workers sizes a temporary LocalCluster; a cluster given by client or "
            "scheduler runs on its own workers (start more with `dask worker`)",
            "n_workers",
        )
    if executor in ("processes", "dask"):  # before the table lock: a worker importing an
        executors.check_main_guard()  # unguarded script must fail with the right message


def _resume(path: Path, resume: bool) -> tuple[dict[str, dict], list[dict] | None]:
    """(rows already done by run_id, rows to rewrite the file with or None to append)."""
    if not (resume and path.exists()):
        return {}, []
    header, rows, dropped = read_rows(path)
    if header and header != list(COLUMNS):
        raise ExperimentError(
            f"{path} has other columns than this version writes; use another file or resume=False",
            "out",
        )
    done = {r["run_id"]: r for r in rows}
    return done, (rows if dropped or not header else None)


def run_experiments(
    specs: Iterable[RunSpec | Mapping],
    *,
    executor: str | cf.Executor = "sequential",
    n_workers: int | None = None,
    client=None,
    scheduler: str | None = None,
    out: str | os.PathLike | None = None,
    resume: bool = True,
    progress: bool = True,
) -> pd.DataFrame:
    """Run many experiments and collect their rows in a DataFrame.

    Args:
        specs: The runs (:class:`RunSpec` or mappings of parameters). Specs with
            the same run_id are run once.
        executor: ``"sequential"`` (this process), ``"processes"`` (a
            ProcessPoolExecutor with the "spawn" start method; each worker
            builds each design's model once and exits if this process dies),
            ``"dask"`` (``client``, the scheduler at ``scheduler``, or a temporary
            LocalCluster of ``n_workers`` single-threaded worker processes), or any
            ``concurrent.futures.Executor`` (not shut down).
        n_workers: Worker processes for "processes" / a temporary Dask cluster
            (default: the number of CPUs).
        client: A ``dask.distributed.Client`` (for ``executor="dask"``; not closed).
        scheduler: Or the address of a running Dask scheduler (``"tcp://HOST:PORT"``,
            for ``executor="dask"``): connected to for this call and disconnected
            after. A worker of that cluster that dies mid-sweep loses nothing: the
            scheduler reruns its tasks on the others, and each run is one row.
        out: The table's file. A CSV file gets one row appended, flushed and
            fsynced per finished run (written afresh if it does not exist or
            ``resume`` is False); ``x.parquet`` keeps that CSV as ``x.csv`` and
            writes the finished table to ``x.parquet`` (needs pyarrow). While
            running, ``<csv>.lock`` holds an OS lock: one writer per table (the
            lock file is removed at the end).
        resume: Skip the runs whose run_id is already in the CSV and return
            those rows as they were saved. Torn, corrupt and duplicate rows are
            dropped from the file and rerun.
        progress: Show a tqdm progress bar (runs done / total, failures) on stderr.

    Returns:
        One row per spec, in the order of ``specs``, with the columns of
        :data:`COLUMNS` (see :func:`run_one`); ``attrs["n_run"]`` runs were
        executed by this call and ``attrs["n_resumed"]`` taken from the CSV.
        A run that diverged or failed numerically is a row with status
        "diverged" or "error".

    Raises:
        ExperimentError: Unknown executor, bad n_workers, an invalid spec,
            ``out`` is a CSV with other columns (use another file or
            resume=False), the scheduler does not answer, or the executor itself
            failed (a worker died, a spec could not be pickled, a script lacks
            its main guard): the message says what to do; the rows finished so
            far are in the CSV.
        TableLockedError: Another process is writing the same table.
        OutputError: ``out`` (or its CSV or lock file) is a symbolic link, a device, a
            FIFO, a socket or a folder (refused before any run), or cannot be written.
        OptionalDependencyError: executor="dask" without dask.distributed, or a
            Parquet ``out`` without pyarrow.
    """
    checked: list[RunSpec] = [as_spec(s) for s in specs]
    _validate(executor, n_workers, client, scheduler)
    csv_path, parquet_path = table_paths(out)
    _check_outputs(csv_path, parquet_path)
    unique: dict[str, RunSpec] = {}
    for s in checked:
        unique.setdefault(s.run_id, s)

    with contextlib.ExitStack() as stack:
        done, journal = _open_journal(stack, csv_path, resume)
        todo = [s for rid, s in unique.items() if rid not in done]
        results = {rid: done[rid] for rid in unique if rid in done}
        n_resumed = len(results)
        bar = stack.enter_context(
            tqdm(
                total=len(unique),
                initial=n_resumed,
                disable=not progress,
                unit="run",
                desc="runs",
                dynamic_ncols=True,
            )
        )
        finish = _Finisher(results, journal, bar)
        if todo:
            _dispatch(todo, executor, n_workers, client, scheduler, finish)
        table = frame_of([results[s.run_id] for s in checked])
        table.attrs.update(n_run=len(todo), n_resumed=n_resumed)
        if parquet_path is not None:
            write_parquet(table, parquet_path)
    return table


def _check_outputs(csv_path: Path | None, parquet_path: Path | None) -> None:
    """Refuse (OutputError) an output that is not a regular file's path, before any run (a
    FIFO would block the resume's read); a Parquet output needs pyarrow."""
    for target in (csv_path, parquet_path):
        if target is not None:
            check_output(target)
    if parquet_path is not None:
        require_pyarrow()


def _open_journal(stack: contextlib.ExitStack, csv_path: Path | None,
                  resume: bool) -> tuple[dict[str, dict], CsvJournal | None]:  # fmt: skip
    """(rows already done by run_id, the open CSV journal) with the table's lock held until
    ``stack`` closes; ({}, None) without a CSV."""
    if csv_path is None:
        return {}, None
    stack.enter_context(TableLock(csv_path))
    done, rewrite = _resume(csv_path, resume)
    journal = CsvJournal(csv_path, rewrite)
    stack.callback(journal.close)
    return done, journal


class _Finisher:
    """Takes each finished row: keeps it by run_id, journals it, counts the failures on the
    progress bar."""

    def __init__(self, results: dict[str, dict], journal: CsvJournal | None, bar) -> None:
        self.results = results
        self.journal = journal
        self.bar = bar
        self.failed = 0

    def __call__(self, row: dict) -> None:
        self.results[row["run_id"]] = row
        if self.journal is not None:
            self.journal.write(row)
        if row["status"] != "ok":
            self.failed += 1
            self.bar.set_postfix_str(f"{self.failed} failed", refresh=False)
        self.bar.update(1)


def _dispatch(todo: list[RunSpec], executor, n_workers, client, scheduler, finish) -> None:
    """Run ``todo`` on the executor, ``finish(row)`` on each row as it arrives."""
    if executor == "sequential":
        executors.run_sequential(todo, finish)
    elif executor == "dask":
        executors.run_dask(todo, client, n_workers, finish, scheduler=scheduler)
    else:
        executors.run_pool(todo, executor, n_workers, finish)
