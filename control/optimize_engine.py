"""The gait optimiser's evaluations on the experiment engine, its pool or cluster started once.

:func:`engine_evaluator` yields the function :func:`snake_control.optimize.optimize` calls
once per generation: ``run_experiments`` on the generation's specs, journalled to
``<out stem>.runs.csv``, on this process, a process pool or a Dask cluster that lives as
long as the search (a generation's batch does not pay for starting workers again). A
generation's runs are submitted longest first (:func:`cost_order`), so that the
generation's barrier (CMA-ES needs every score before it asks again) waits less for its
last run.

Every gait variable, the amplitude profile ``controller.gait.amplitude_slope`` included, is
a dotted key :meth:`RunSpec.replace` takes (a flat field or one of ``RunSpec.leaves``), so a
candidate is a plain :class:`RunSpec` and its row has a column for each variable.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

import pandas as pd

from snake_pin.errors import OptionalDependencyError

from .errors import ExperimentError
from .experiments import RunSpec, run_experiments

__all__ = [
    "Evaluate",
    "cost_order",
    "engine_evaluator",
]


def cost_order(specs: Sequence[RunSpec]) -> list[int]:
    """The indices of ``specs``, the most expensive run first (a run's right-hand sides grow
    with the gait's rate omega alpha, measured: 60 s paper runs need 5,800 at omega alpha
    = 0.6 and 15,300 at 4.0 rad/s), so that the pool's last runs are the short ones."""
    return sorted(range(len(specs)), key=lambda i: -abs(specs[i].omega * specs[i].alpha))


#: A generation's evaluation: its specs -> one row per spec (a DataFrame or mappings).
Evaluate = Callable[[Sequence[RunSpec]], "pd.DataFrame | Sequence[Mapping]"]


@contextlib.contextmanager
def engine_evaluator(executor, n_workers, client, scheduler, out, progress) -> Iterator[Evaluate]:
    """The engine's evaluation (run_experiments), with the pool or cluster started once.

    Args:
        executor, n_workers, client, scheduler: As for ``run_experiments`` (checked there,
            n_workers here).
        out: The optimiser's table (its journal is ``<out stem>.runs.csv``) or None.
        progress: The engine's progress bar.
    """
    from .experiments import executors

    if n_workers is not None and (
        isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1
    ):
        raise ExperimentError(f"n_workers must be an integer >= 1, got {n_workers!r}", "n_workers")
    journal = None if out is None else Path(out).with_suffix(".runs.csv")
    with contextlib.ExitStack() as stack:
        if executor == "processes":
            import concurrent.futures as cf
            import multiprocessing

            executors.check_main_guard()
            pool = cf.ProcessPoolExecutor(
                max_workers=n_workers or os.cpu_count() or 1,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=executors.worker_init,
                initargs=(os.getpid(),),
            )
            stack.callback(pool.shutdown, cancel_futures=True)
            executor, n_workers = pool, None
        elif executor == "dask" and client is None:
            try:
                import distributed  # noqa: F401
            except ImportError:
                raise OptionalDependencyError("dask", "dask") from None
            stack.enter_context(executors.summarised_logs())  # the cluster's closing words
            client, closers = executors._dask_client(None, scheduler, n_workers)
            for obj in reversed(closers):
                stack.callback(obj.close)
            n_workers = scheduler = None

        def evaluate(specs):
            order = cost_order(specs)
            table = run_experiments(
                [specs[i] for i in order],
                executor=executor,
                n_workers=n_workers,
                client=client,
                scheduler=scheduler,
                out=journal,
                progress=progress,
            )
            position = {i: k for k, i in enumerate(order)}
            return table.iloc[[position[i] for i in range(len(specs))]].reset_index(drop=True)

        yield evaluate
