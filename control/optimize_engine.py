"""The gait optimiser's evaluations on the experiment engine, its pool or cluster started once.

:func:`engine_evaluator` yields the function :func:`snake_control.optimize.optimize` calls
once per generation: ``run_experiments`` on the generation's specs, journalled to
``<out stem>.runs.csv``, on this process, a process pool or a Dask cluster that lives as
long as the search (a generation's batch does not pay for starting workers again). A
generation's runs are submitted longest first (:func:`cost_order`), so that the
generation's barrier (CMA-ES needs every score before it asks again) waits less for its
last run.

:class:`GaitSpec` carries the gait's amplitude profile (``controller.gait.amplitude_slope``)
to the engine while the sweep's :class:`RunSpec` has no field for it (:func:`engine_base`):
its run is the RunSpec's configuration with that leaf set. Once ``RunSpec`` knows the key
(``keys.SPEC_KEYS``), the optimiser uses RunSpec itself and GaitSpec is not used.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

import pandas as pd

from snake_pin.errors import OptionalDependencyError

from .errors import ExperimentError
from .experiments import RunSpec, run_experiments
from .experiments.keys import SPEC_KEYS
from .experiments.spec import as_base

__all__ = [
    "BRIDGED",
    "Evaluate",
    "GaitSpec",
    "cost_order",
    "engine_base",
    "engine_evaluator",
    "spec_name",
]

#: Gait leaves the sweep's RunSpec cannot set yet -> the :class:`GaitSpec` field that does.
BRIDGED = {
    key: name
    for key, name in {"controller.gait.amplitude_slope": "amplitude_slope"}.items()
    if key not in SPEC_KEYS
}


@dataclasses.dataclass(frozen=True, eq=False)  # RunSpec's equality and hash (the run_id)
class GaitSpec(RunSpec):
    """A :class:`RunSpec` with the gait's amplitude profile.

    Attributes:
        amplitude_slope: s of the joint amplitudes alpha (1 + s (2 i / (N - 2) - 1)),
            i = 0..N-2 tail first (-1 < s < 1; :class:`snake_control.gaits.LateralUndulation`).
            At 0 the spec is the RunSpec's run with the RunSpec's run_id.
    """

    amplitude_slope: float = 0.0  # [-]

    def __post_init__(self) -> None:
        s = self.amplitude_slope
        try:
            s = float(s)
        except (TypeError, ValueError):
            raise ExperimentError(
                f"invalid amplitude_slope={s!r}: a number", "amplitude_slope"
            ) from None
        if not (-1.0 < s < 1.0):
            raise ExperimentError(
                f"invalid amplitude_slope={s!r}: must be in (-1, 1)", "amplitude_slope"
            )
        object.__setattr__(self, "amplitude_slope", s + 0.0)  # -0.0 is 0.0
        super().__post_init__()

    def to_dict(self) -> dict:
        """RunSpec's parameters, with ``amplitude_slope`` when it is not 0."""
        out = super().to_dict()
        if out.get("amplitude_slope") == 0.0:
            del out["amplitude_slope"]
        return out

    def to_config(self):
        """The RunSpec's configuration with ``controller.gait.amplitude_slope`` set."""
        plain = dataclasses.replace(self, amplitude_slope=0.0)
        config = RunSpec.to_config(plain)
        return config.replace({"controller.gait.amplitude_slope": self.amplitude_slope})


def spec_name(key: str) -> str:
    """The name ``RunSpec.replace`` takes for a gait variable's dotted key."""
    return BRIDGED.get(key, key)


def engine_base(base, bridged: bool = False) -> RunSpec:
    """The base run as the engine's spec: a :class:`GaitSpec` when ``bridged`` (a bridged
    leaf is searched) or when ``base`` sets one (by its dotted key or field name), else
    :func:`snake_control.experiments.spec.as_base` of it.

    Raises:
        ExperimentError: An invalid base (an amplitude_slope outside (-1, 1) included).
    """
    extra: dict = {}
    if isinstance(base, Mapping):
        base = dict(base)
        for key, name in BRIDGED.items():
            for given in (key, name):
                if given in base:
                    if name in extra:
                        raise ExperimentError(f"parameter {key!r} given twice", key)
                    extra[name] = base.pop(given)
    spec = as_base(base)
    if isinstance(spec, GaitSpec) or not (bridged and BRIDGED or extra):
        return spec if not extra else dataclasses.replace(spec, **extra)
    fields = {f.name: getattr(spec, f.name) for f in dataclasses.fields(RunSpec) if f.init}
    return GaitSpec(**fields, **extra)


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
