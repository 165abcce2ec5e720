"""Where runs execute: this process, local worker processes, or a Dask cluster.

Each backend calls ``finish(row)`` once per finished run, in completion order.
A run that fails numerically is an ordinary row (``run_one`` never raises); a
failure of the executor itself (a worker of the process pool that dies, a spec
that cannot be pickled, a script without a main guard) raises
:class:`ExperimentError` at once, with what to do about it. Worker processes of
the process pool exit when their parent process dies. On Dask (a temporary
LocalCluster, a given client, or a running scheduler by its address) a worker
that dies is survived: the scheduler reruns its tasks elsewhere.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import multiprocessing
import os
import pickle
import signal
import threading
import time
from collections.abc import Callable, Sequence

from snake_pin.errors import OptionalDependencyError

from ..errors import ExperimentError
from . import dask_connect, runner
from .spec import RunSpec

__all__ = [
    "DASK_CONNECT_TIMEOUT_S",
    "EXECUTORS",
    "PARENT_POLL_S",
    "check_main_guard",
    "executor_failure",
    "run_dask",
    "run_pool",
    "run_sequential",
    "summarised_logs",
    "worker_init",
]

#: Executors accepted by :func:`run_experiments` (or pass a concurrent.futures.Executor).
EXECUTORS = ("sequential", "processes", "dask")

#: How often a pool worker checks that its parent process is alive [s].
PARENT_POLL_S = 0.5

_GUARD_HINT = (
    "worker processes import the script that started them, so the script must start the "
    'sweep only under `if __name__ == "__main__":` (e.g. put it in main() and call main() '
    "from that guard)"
)

Finish = Callable[[dict], None]


def check_main_guard() -> None:
    """Refuse to start workers from a worker process that is importing the main script.

    Raises:
        ExperimentError: Called while this process is a spawned worker importing
            ``__main__`` (the script has no ``if __name__ == "__main__":`` guard).
    """
    if getattr(multiprocessing.current_process(), "_inheriting", False):
        raise ExperimentError(
            "run_experiments was called while a worker process imported the main script; "
            + _GUARD_HINT,
            "executor",
        )


def _watch_parent(parent_pid: int, interval: float) -> None:
    while True:
        if os.getppid() != parent_pid:  # re-parented: the parent is gone
            os._exit(1)
        time.sleep(interval)


def worker_init(parent_pid: int, interval: float = PARENT_POLL_S) -> None:
    """Pool worker initializer: a daemon thread exits the worker when its parent dies, and
    the worker ignores Ctrl-C (SIGINT, which a terminal sends to the whole process group):
    the parent handles it and stops the workers (see :func:`run_pool`).

    Args:
        parent_pid: Process id of the process that started the pool.
        interval: Polling period of ``os.getppid()`` [s].
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(
        target=_watch_parent, args=(parent_pid, interval), name="parent-watch", daemon=True
    ).start()


def executor_failure(spec: RunSpec, exc: BaseException) -> ExperimentError:
    """The error that reports a failure of the executor (not of the run) on ``spec``."""
    what = f"{type(exc).__name__}: {exc}"
    if isinstance(exc, cf.BrokenExecutor) or type(exc).__name__ == "KilledWorker":
        msg = (
            f"a worker process died with runs unfinished, e.g. run {spec.run_id} ({what}); "
            "it was killed (signal, out of memory), crashed, or could not start: if a script "
            f"started the sweep, {_GUARD_HINT}; see the worker's error above"
        )
    elif isinstance(exc, pickle.PicklingError) or "pickl" in str(exc).lower():
        msg = (
            f"cannot send run {spec.run_id} to a worker process ({what}); specs must be "
            "picklable: define RunSpec subclasses and designs at module level, or use "
            "executor='sequential'"
        )
    else:
        msg = f"the executor failed on run {spec.run_id} ({what})"
    return ExperimentError(
        msg + "; the runs finished so far are saved in the table (run again to resume)",
        "executor",
    )


def run_sequential(todo: Sequence[RunSpec], finish: Finish) -> None:
    """Run the specs one after the other in this process."""
    for s in todo:
        finish(runner.run_one(s))


def run_pool(
    todo: Sequence[RunSpec], executor: str | cf.Executor, n_workers: int | None, finish: Finish
) -> None:
    """Run the specs on a process pool ("spawn"; ``n_workers``, default the CPUs) or ``executor``.

    A given ``concurrent.futures.Executor`` is not shut down.

    Raises:
        ExperimentError: The executor failed (see :func:`executor_failure`).
    """
    own = not isinstance(executor, cf.Executor)
    pool: cf.Executor
    if not isinstance(executor, cf.Executor):
        check_main_guard()
        pool = cf.ProcessPoolExecutor(
            max_workers=min(n_workers or os.cpu_count() or 1, len(todo)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=worker_init,
            initargs=(os.getpid(),),
        )
    else:
        pool = executor
    futures: dict[cf.Future, RunSpec] = {}
    ok = False
    try:
        with _sigint_blocked():  # the workers start here: they inherit the mask
            for s in todo:
                try:
                    futures[pool.submit(runner.run_one, s)] = s
                except Exception as exc:  # e.g. BrokenProcessPool, or pickling at submit
                    raise executor_failure(s, exc) from exc
        for fut in cf.as_completed(futures):
            failure = fut.exception()
            if failure is not None:
                raise executor_failure(futures[fut], failure) from failure
            finish(fut.result())
        ok = True
    finally:
        if not ok:
            for fut in futures:
                fut.cancel()
        if own:
            if not ok:  # interrupted or failed: the runs in flight are lost anyway
                _stop_workers(pool)
            pool.shutdown(wait=ok, cancel_futures=not ok)


@contextlib.contextmanager
def _sigint_blocked():
    """Within the block, SIGINT waits (POSIX): the pool's workers, started here, inherit
    the blocked mask, so a Ctrl-C during their start-up (before :func:`worker_init` runs)
    does not interrupt their imports; in this process it is delivered at the block's end."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _stop_workers(pool: cf.Executor, timeout: float = 10.0) -> None:
    """Terminate the pool's worker processes and wait for them (at most ``timeout`` [s]
    each), so that neither they nor the interpreter's exit (which joins the pool) hang
    on a run in progress."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout)
        if process.is_alive():
            process.kill()
            process.join(timeout)


#: How long to wait for a Dask scheduler given by its address to answer [s]: connecting,
#: Dask's handshake and its identity together, then (again) the start of the Client.
DASK_CONNECT_TIMEOUT_S = 30.0


def _dask_client(client, scheduler: str | None, n_workers: int | None):
    """(client, closers): the given client, one connected to ``scheduler``, or a LocalCluster's.

    ``closers`` are what this call created (closed after the sweep); a given client is not.
    """
    from distributed import Client

    if client is not None:
        return client, []
    if scheduler is not None:
        own = dask_connect.connect_client(scheduler, DASK_CONNECT_TIMEOUT_S)
        return own, [own]
    from distributed import LocalCluster

    check_main_guard()
    with _sigint_blocked():  # a Ctrl-C is this process's to handle, not the workers'
        cluster = LocalCluster(
            n_workers=n_workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",  # the scheduler and its workers: this machine only
            dashboard_address=None,
        )
    own = Client(cluster, set_as_default=False)
    return own, [own, cluster]


def run_dask(
    todo: Sequence[RunSpec],
    client,
    n_workers: int | None,
    finish: Finish,
    scheduler: str | None = None,
) -> None:
    """Run the specs on a Dask cluster: ``client``, the scheduler at ``scheduler``, or a
    temporary LocalCluster of ``n_workers`` single-threaded worker processes.

    One task per spec (key ``snake-pin-run-<run_id>``). A worker that dies (killed, out of
    memory, its machine lost) is survived: the scheduler reruns the tasks it held on
    the other workers (up to ``distributed.scheduler.allowed-failures`` deaths per task,
    default 3, then the task fails with KilledWorker). A run is deterministic, so its
    rerun gives the same row; each run_id is passed to ``finish`` at most once, so the
    table never gets a duplicate row. A client or scheduler given by its address is
    used as is (not closed); one connected here, or a LocalCluster, is closed at the end.
    With a client made here, what distributed logs in this process meanwhile (e.g. the
    tracebacks of a lost scheduler) is not shown but summarised in one warning of the
    logger ``snake_control.experiments`` at the end (see :func:`summarised_logs`).

    Raises:
        ExperimentError: A task failed for good (e.g. KilledWorker), the scheduler was
            lost, or ``scheduler`` does not answer or is not a Dask scheduler.
        OptionalDependencyError: dask.distributed is not installed.
    """
    try:
        import distributed  # noqa: F401  (first: its import sets up the loggers quietened)
    except ImportError:
        raise OptionalDependencyError("dask", "dask") from None
    with contextlib.nullcontext() if client is not None else summarised_logs():
        client, closers = _dask_client(client, scheduler, n_workers)
        try:
            _run_on(client, todo, finish)
        finally:
            for obj in closers:
                obj.close()


def _run_on(client, todo: Sequence[RunSpec], finish: Finish) -> None:
    """Submit one task per spec to ``client`` and ``finish`` each row once, as they end."""
    from distributed import as_completed

    futures = []
    try:
        spec_of = {}
        for s in todo:
            try:
                fut = client.submit(runner.run_one, s, key=f"snake-pin-run-{s.run_id}", pure=False)
            except Exception as exc:  # e.g. pickling
                raise executor_failure(s, exc) from exc
            futures.append(fut)
            spec_of[fut.key] = s
        finished: set[str] = set()
        for fut in as_completed(futures, loop=client.loop):  # not the default client's
            spec = spec_of[fut.key]
            try:
                row = fut.result()
            except Exception as exc:  # e.g. KilledWorker, a lost scheduler
                raise executor_failure(spec, exc) from exc
            fut.release()
            if spec.run_id in finished:  # defence in depth: never journal a run twice
                continue
            finished.add(spec.run_id)
            finish(row)
    finally:
        for fut in futures:
            if not fut.done():
                fut.cancel()


class _Collector(logging.Handler):
    """Keeps the records of level WARNING and above; shows none."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


def _first_line(record: logging.LogRecord) -> str:
    try:
        text = record.getMessage().strip().splitlines()
    except Exception:  # a bad format in someone's log call
        text = []
    if text:
        return text[0][:160]
    return record.exc_info[0].__name__ if record.exc_info and record.exc_info[0] else "(empty)"


@contextlib.contextmanager
def summarised_logs(prefixes: tuple[str, ...] = ("distributed", "tornado")):
    """Within the block, the records of the loggers under ``prefixes`` (distributed's own
    stderr handlers, and those of the application: pytest, a notebook) go to a collector
    only; at the end, if it kept any warning or error, one warning of the logger
    ``snake_control.experiments`` counts them and quotes the first (no traceback)."""
    collector = _Collector()
    manager = logging.Logger.manager
    names = set(prefixes) | {n for n in list(manager.loggerDict) if n.split(".")[0] in prefixes}
    saved = []
    for name in sorted(names):
        logger = logging.getLogger(name)
        saved.append((logger, logger.handlers[:], logger.propagate))
        top = name in prefixes
        logger.handlers[:] = [collector] if top else []
        logger.propagate = not top  # the others' records go up to the top one
    try:
        yield collector
    finally:
        for logger, handlers, propagate in saved:
            logger.handlers[:] = handlers
            logger.propagate = propagate
        if collector.records:
            first = collector.records[0]
            logging.getLogger("snake_control.experiments").warning(
                "distributed logged %d warning(s) or error(s) in this process, not shown "
                "(the first, %s %s: %s)",
                len(collector.records),
                first.name,
                first.levelname,
                _first_line(first),
            )
