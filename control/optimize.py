"""Gait optimisation: CMA-ES over the lateral undulation's alpha, omega, delta, amplitude profile.

:func:`optimize` searches the gait variables of a :class:`SearchSpace` (within the
user's bounds) for the fastest gait, the cheapest gait at a given speed, or the
front between the two (:mod:`snake_control.optimize_space` defines the objectives,
the constraints and how they are ranked). The method is CMA-ES from the ``cma``
package (``pip install 'snake-pin[optimize]'``), in the unit cube of the bounds
(cma's own bound handling keeps every candidate inside them).

Every evaluation is a run of the experiment engine: one generation is one
:func:`snake_control.experiments.run_experiments` batch (sequential, local
processes or Dask; the pool or cluster is started once for the whole search), on
the plant and controller model of the base spec (any environment, any model error).
Every evaluated gait is one row of the optimiser's table: the engine's row plus
:data:`OPTIMIZER_COLUMNS`. The first stage starts from the averaged model's optimum where
it applies (the speed on viscous ground), else from the centre of the bounds
(:mod:`snake_control.optimize_start`; ``OptimizeResult.start`` records where and why).

Resuming: with ``out``, the engine journals each finished run to ``<out>.runs.csv``
and the optimiser rewrites its table ``out`` after each generation. Running again
with the same ``out`` and seed replays the search from the start: CMA-ES is
deterministic given its seed and the scores it is told (its random numbers come
from its own generator state, kept apart from numpy's global one), each replayed
generation asks for the same gaits, and the engine returns the rows it already has
from its journal without running them; so an interrupted search continues where it
stopped and ends with the table and result of an uninterrupted one.

Objective "pareto" is the epsilon-constraint method: stage 0 maximises the speed
(v_max, the fastest feasible gait); stage k = 1..n_front minimises the cost of
transport at the target speed v_k = v_max k / (n_front + 1) (the band
|v - v_k| <= tolerance), starting from the cheapest gait evaluated so far near v_k.
The front is the non-dominated set (speed up, cost of transport down) of all
evaluated feasible gaits (:func:`pareto_front`), which also picks up the good
gaits evaluated on the way.

Testing hook: ``evaluate`` replaces the engine. It receives a generation's specs
(:class:`RunSpec`) and returns one row per spec (a DataFrame or mappings with the
columns of :data:`snake_control.optimize_space.MEASURES`), so the CMA-ES logic can
be tested on an analytic objective without simulating.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from snake_pin.errors import OptionalDependencyError

from .errors import OptimizeError
from .experiments import RunSpec
from .experiments.spec import as_base
from .experiments.table import rows_of, write_csv
from .optimize_engine import Evaluate, engine_evaluator
from .optimize_space import (
    FAILED,
    MEASURES,
    VARIABLES,
    Limits,
    Objective,
    Score,
    SearchSpace,
    score,
)
from .optimize_start import StartPoint, start_point

__all__ = [
    "OPTIMIZER_COLUMNS",
    "OptimizeResult",
    "Settings",
    "check_path",
    "optimize",
    "pareto_front",
    "require_cma",
]

#: The optimiser's columns of its table, after the engine's: the stage (0: speed or the
#: only stage; k >= 1: the front's k-th target), the generation within the stage, the
#: candidate within the generation, the stage's target speed [m/s] (missing: maximise
#: speed), the score minimised, whether the gait met every constraint of its stage, and
#: whether its run was ok within the joint and torque limits (the front's candidates).
OPTIMIZER_COLUMNS = (
    "stage",
    "generation",
    "candidate",
    "target_speed_m_per_s",
    "objective",
    "feasible",
    "limits_met",
)


def require_cma():
    """The ``cma`` module; :class:`OptionalDependencyError` naming the extra without it."""
    try:
        import cma
    except ImportError:
        raise OptionalDependencyError("cma", "optimize") from None
    return cma


@dataclass(frozen=True)
class Settings:
    """CMA-ES settings.

    Attributes:
        budget: Total number of evaluations (runs), >= 2 per stage; whole generations only
            (the last that does not fit is not run).
        seed: CMA-ES's random seed (>= 1; the stages use seed, seed + 1, ...).
        popsize: Candidates per generation (None: cma's default 4 + 3 ln n, at most the
            stage's budget).
        sigma0: Initial step size in the unit cube of the bounds (0 < sigma0 <= 1).
    """

    budget: int = 60
    seed: int = 1
    popsize: int | None = None
    sigma0: float = 0.25

    def __post_init__(self) -> None:
        for name, low in (("budget", 2), ("seed", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise OptimizeError(f"{name} must be an integer, got {value!r}", name)
            if value < low:
                what = " (CMA-ES needs >= 2 runs)" if name == "budget" else ""
                raise OptimizeError(f"{name} must be >= {low}{what}, got {value!r}", name)
        if self.popsize is not None and (
            isinstance(self.popsize, bool) or not isinstance(self.popsize, int) or self.popsize < 2
        ):
            raise OptimizeError(f"popsize must be an integer >= 2, got {self.popsize!r}", "popsize")
        if not (0 < self.sigma0 <= 1):
            raise OptimizeError(f"sigma0 must be in (0, 1], got {self.sigma0!r}", "sigma0")


@dataclass(frozen=True)
class OptimizeResult:
    """What :func:`optimize` found.

    Attributes:
        best_gait: The best gait: variable -> value (:data:`VARIABLES`, [rad], [rad/s]);
            for "speed" and "pareto" the fastest feasible gait, for "cot" the cheapest in
            the speed band (the best-scored one if none is feasible).
        best_value: Its objective: the speed [m/s] ("speed", "pareto") or the cost of
            transport [-] ("cot"); NaN if its run failed.
        feasible: The best gait meets every constraint.
        best_row: Its row of ``table``.
        table: One row per evaluation, in evaluation order: the engine's columns and
            :data:`OPTIMIZER_COLUMNS`.
        history: One row per generation: stage, generation, evaluations so far, the
            generation's best score, the stage's best score so far, CMA-ES's sigma.
        front: The Pareto front of "pareto" (rows of ``table``, by increasing speed);
            None for the other objectives.
        objective: The objective.
        start: Where the first stage started and why (:class:`StartPoint`: the averaged
            model's optimum on viscous ground for the speed, else the centre of the
            bounds; a given start overrides both).
    """

    best_gait: dict
    best_value: float
    feasible: bool
    best_row: dict
    table: pd.DataFrame
    history: pd.DataFrame
    front: pd.DataFrame | None
    objective: Objective
    start: StartPoint

    @property
    def n_evaluations(self) -> int:
        """Number of evaluations (rows of the table)."""
        return len(self.table)


# ---------------------------------------------------------------------------- checks


def check_path(base: RunSpec) -> None:
    """Refuse a base run whose path the objectives cannot measure.

    "Forward" speed is the CM's mean speed along a straight path after the settle time:
    the gait's steady speed. On a curved path the heading controller bends the body
    (phi_o) and the speed depends on the curvature, and way-points end; neither measures
    the gait alone.

    Raises:
        OptimizeError: The path of ``base`` is not a line.
    """
    from .paths import Line, parse_path

    if not isinstance(parse_path(base.path), Line):
        raise OptimizeError(
            f"the gait objectives measure the forward speed along a straight path; the base "
            f"run's path {base.path!r} is not a line (use line:X,Y,DX,DY)",
            "path",
        )


# ---------------------------------------------------------------------------- CMA-ES


@contextlib.contextmanager
def _private_rng(state: list) -> Iterator[None]:
    """Run the block on the numpy global RNG state ``state[0]`` (cma draws from it) and keep
    the state it leaves, restoring the caller's: CMA-ES's draws depend on its seed only."""
    # cma draws from numpy's legacy global generator: hence the legacy calls
    outer = np.random.get_state()  # noqa: NPY002
    np.random.set_state(state[0])  # noqa: NPY002
    try:
        yield
    finally:
        state[0] = np.random.get_state()  # noqa: NPY002
        np.random.set_state(outer)  # noqa: NPY002


def _rows(result) -> list[dict]:
    if isinstance(result, pd.DataFrame):
        return rows_of(result)
    return [dict(r) for r in result]


@dataclass
class _Stage:
    """One CMA-ES search: its index, target speed (None: maximise speed), budget, start."""

    index: int
    target: float | None
    tolerance: float
    budget: int
    x0: np.ndarray


class _Search:
    """The state of one optimisation: the evaluated rows, the history, the engine."""

    def __init__(self, space, base, limits, settings, evaluate, out):
        self.space, self.base, self.limits = space, base, limits
        self.settings, self.evaluate, self.out = settings, evaluate, out
        self.rows: list[dict] = []
        self.history: list[dict] = []

    def specs_of(self, units) -> list[RunSpec]:
        return [
            self.base.replace(**{VARIABLES[k]: v for k, v in self.space.from_unit(u).items()})
            for u in units
        ]

    def run_stage(self, stage: _Stage) -> None:
        cma = require_cma()
        n = len(self.space.names)
        popsize = self.settings.popsize or 4 + int(3 * math.log(n))
        popsize = min(popsize, stage.budget)
        seed = self.settings.seed + stage.index
        rng = [np.random.RandomState(seed).get_state()]
        opts = {
            "seed": seed,
            "bounds": [0.0, 1.0],
            "popsize": popsize,
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "tolx": 1e-6,
        }
        x0 = stage.x0 if n > 1 else np.append(stage.x0, 0.5)  # cma needs >= 2 dimensions
        with _private_rng(rng):
            es = cma.CMAEvolutionStrategy(list(x0), self.settings.sigma0, opts)
        best = math.inf
        generation = 0
        while (generation + 1) * popsize <= stage.budget and not es.stop():
            with _private_rng(rng):
                units = es.ask()
            specs = self.specs_of([u[:n] for u in units])
            scores = self._evaluate(specs, stage, generation)
            es.tell(units, [s.value for s in scores])
            best = min(best, *(s.value for s in scores))
            self.history.append(
                {
                    "stage": stage.index,
                    "generation": generation,
                    "n_evaluations": len(self.rows),
                    "target_speed_m_per_s": stage.target,
                    "generation_best": min(s.value for s in scores),
                    "best_so_far": best,
                    "sigma": float(es.sigma),
                }
            )
            generation += 1

    def _evaluate(self, specs, stage: _Stage, generation: int) -> list[Score]:
        rows = _rows(self.evaluate(specs))
        if len(rows) != len(specs):
            raise OptimizeError(f"the evaluation returned {len(rows)} rows for {len(specs)} runs")
        scores = [score(r, self.limits, stage.target, stage.tolerance) for r in rows]
        for i, (row, s) in enumerate(zip(rows, scores, strict=True)):
            self.rows.append(
                {
                    **row,
                    "stage": stage.index,
                    "generation": generation,
                    "candidate": i,
                    "target_speed_m_per_s": stage.target,
                    "objective": s.value,
                    "feasible": s.feasible,
                    "limits_met": score(row, self.limits).feasible,
                }
            )
        if self.out is not None:
            write_csv(self.table(), self.out)
        return scores

    def table(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows)

    def gait_of(self, row: Mapping) -> dict[str, float]:
        return {name: float(row[VARIABLES[name]]) for name in self.space.names}


def pareto_front(table: pd.DataFrame) -> pd.DataFrame:
    """The non-dominated rows of ``table``: no other row is at least as fast and at least as
    cheap (cost of transport after settle) and better in one; only rows that met the
    joint and torque limits, ran "ok" and moved forward (speed > 0). By increasing speed."""
    if table.empty:
        return table
    speed = pd.to_numeric(table[MEASURES["speed"]], errors="coerce").to_numpy(float)
    cot = pd.to_numeric(table[MEASURES["cot"]], errors="coerce").to_numpy(float)
    ok = (table[MEASURES["status"]] == "ok").to_numpy(bool) & (speed > 0) & np.isfinite(cot)
    if "limits_met" in table:
        ok &= table["limits_met"].to_numpy(bool)
    idx = np.flatnonzero(ok)
    keep = []
    for i in idx:
        dominated = (speed[idx] >= speed[i]) & (cot[idx] <= cot[i])
        dominated &= (speed[idx] > speed[i]) | (cot[idx] < cot[i])
        if not dominated.any():
            keep.append(i)
    front = table.iloc[keep]
    return front.iloc[np.argsort(speed[keep], kind="stable")]


# ---------------------------------------------------------------------------- the API


def _plan(objective: Objective, budget: int, x0: np.ndarray) -> list[_Stage]:
    """The first stage (the others of "pareto" are planned after it, see :func:`optimize`)."""
    if objective.kind == "pareto":
        share = budget // (objective.n_front + 1)
        if share < 2:
            raise OptimizeError(
                f"budget {budget} is too small for a front of {objective.n_front} targets "
                f"(>= 2 runs per stage: >= {2 * (objective.n_front + 1)})",
                "budget",
            )
        return [_Stage(0, None, 0.0, share, x0)]
    target = objective.target_speed if objective.kind == "cot" else None
    tol = objective.tolerance(target) if target is not None else 0.0
    return [_Stage(0, target, tol, budget, x0)]


def _start_near(search: _Search, target: float, tolerance: float, x0: np.ndarray) -> np.ndarray:
    """The cheapest feasible gait evaluated so far within the band around ``target``, else
    the one of speed nearest to it, else ``x0``: a front stage's start (unit cube)."""
    best, best_key = None, None
    for row in search.rows:
        s = score(row, search.limits, target, tolerance)
        speed = row.get(MEASURES["speed"])
        if s.value >= FAILED or speed is None:  # the run failed
            continue
        key = (0, s.value) if s.feasible else (1, abs(float(speed) - target))
        if best_key is None or key < best_key:
            best, best_key = row, key
    return x0 if best is None else search.space.to_unit(search.gait_of(best))


def _best(search: _Search, objective: Objective) -> tuple[dict, float, bool]:
    stage0 = [r for r in search.rows if r["stage"] == 0]
    row = min(stage0, key=lambda r: r["objective"])  # the first of equal scores
    measure = "cot" if objective.kind == "cot" else "speed"
    value = row.get(MEASURES[measure])
    return row, (math.nan if value is None else float(value)), bool(row["feasible"])


def optimize(
    base: RunSpec | Mapping | None = None,
    space: SearchSpace | Mapping | None = None,
    objective: Objective | str = "speed",
    *,
    limits: Limits | None = None,
    budget: int = 60,
    seed: int = 1,
    popsize: int | None = None,
    sigma0: float = 0.25,
    start: Mapping | None = None,
    executor: str = "sequential",
    n_workers: int | None = None,
    client=None,
    scheduler: str | None = None,
    out: str | os.PathLike | None = None,
    progress: bool = False,
    evaluate: Evaluate | None = None,
) -> OptimizeResult:
    """Search the gait for the objective with CMA-ES (see the module docstring).

    Args:
        base: The run every candidate is a variant of (:class:`RunSpec` or a mapping; None:
            the defaults): design, environment, model error, gains, duration, settle time.
            Its path must be a straight line.
        space: The variables and their bounds (:class:`SearchSpace` or its mapping; None:
            alpha, omega, delta within :data:`~snake_control.optimize_space.DEFAULT_BOUNDS`).
        objective: "speed", "cot", "pareto" or an :class:`Objective` (target speed...).
        limits: Joint-angle and torque limits (:class:`Limits`; None: none).
        budget: Evaluations (runs) in all (>= 2; "pareto": >= 2 per stage).
        seed: CMA-ES's seed (>= 1): the same seed gives the same search.
        popsize: Candidates per generation (None: cma's default).
        sigma0: Initial step in the unit cube of the bounds (0 < sigma0 <= 1).
        start: Start values (variable -> value within its bounds) overriding the default
            start: the averaged model's optimum for "speed" and "pareto" on viscous
            ground, the centre of the bounds elsewhere (:mod:`snake_control.optimize_start`;
            ``OptimizeResult.start`` records it).
        executor, n_workers, client, scheduler: Where the runs execute (as for
            :func:`snake_control.experiments.run_experiments`); a pool or a local cluster
            is started once for the whole search.
        out: The optimiser's table (``.csv``), rewritten after each generation; the
            engine's journal is ``<out stem>.runs.csv`` beside it. Running again with the
            same ``out`` resumes (see the module docstring).
        progress: The engine's progress bar, per generation.
        evaluate: Testing hook replacing the engine (see the module docstring).

    Returns:
        The :class:`OptimizeResult`.

    Raises:
        OptimizeError: Bad bounds, an empty search space, a start outside the bounds, a
            path that is not a line, a budget below 2 (or too small for the front), an
            ``out`` that is not a .csv file: all before any run.
        OptionalDependencyError: cma (the extra ``optimize``) or dask is not installed.
        ExperimentError: An invalid base spec, or the executor failed.
    """
    if not isinstance(space, SearchSpace):
        space = SearchSpace(_default_bounds() if space is None else space)
    objective = objective if isinstance(objective, Objective) else Objective(objective)
    limits = limits or Limits()
    settings = Settings(budget=budget, seed=seed, popsize=popsize, sigma0=sigma0)
    base = as_base(base)
    check_path(base)
    first = start_point(base, space, objective, limits, start)
    x0 = first.unit(space)
    stages = _plan(objective, settings.budget, x0)
    if out is not None and Path(out).suffix.lower() != ".csv":
        raise OptimizeError(f"out must be a .csv file, got {str(out)!r}", "out")
    require_cma()
    with contextlib.ExitStack() as stack:
        if evaluate is None:
            engine = engine_evaluator(executor, n_workers, client, scheduler, out, progress)
            evaluate = stack.enter_context(engine)
        search = _Search(space, base, limits, settings, evaluate, out)
        search.run_stage(stages[0])
        if objective.kind == "pareto":
            _front_stages(search, objective, stages[0], x0)
    return _result(search, objective, first)


def _default_bounds():
    from .optimize_space import DEFAULT_BOUNDS

    return DEFAULT_BOUNDS


def _front_stages(search: _Search, objective: Objective, first: _Stage, x0) -> None:
    row, v_max, feasible = _best(search, objective)
    if not (feasible and v_max > 0):
        return  # no forward gait: no front to trace
    for k in range(1, objective.n_front + 1):
        target = v_max * k / (objective.n_front + 1)
        tol = objective.tolerance(target)
        start = _start_near(search, target, tol, x0)
        search.run_stage(_Stage(k, target, tol, first.budget, start))


def _result(search: _Search, objective: Objective, start: StartPoint) -> OptimizeResult:
    table = search.table()
    row, value, feasible = _best(search, objective)
    return OptimizeResult(
        best_gait=search.gait_of(row),
        best_value=value,
        feasible=feasible,
        best_row=row,
        table=table,
        history=pd.DataFrame(search.history),
        front=pareto_front(table) if objective.kind == "pareto" else None,
        objective=objective,
        start=start,
    )
