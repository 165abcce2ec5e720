"""Experiments and parameter sweeps of the path-following controller.

A :class:`RunSpec` describes one closed-loop run completely (design, gains,
gait, guidance, initial state, duration, solver); :func:`run_one` executes it
and returns one row (the parameters, the outcomes of
:func:`snake_control.metrics.path_following_summary` and a few more, and a
status). :func:`run_experiments` runs many of them sequentially, in local
processes or on a Dask cluster, appends the rows to a CSV file as they finish,
resumes an interrupted sweep from that file and returns a
:class:`pandas.DataFrame`. Rows are deterministic: the same spec gives
bit-identical rows wherever it runs (except the column ``wall_time_s``, see
:data:`NONDETERMINISTIC_COLUMNS`).

A run_id hashes the parameters only, not the code: after changing the model
or the controller, write to a new CSV file (or pass ``resume=False``) so that
resuming does not reuse rows computed by the old code.

Modules: :mod:`.spec` (RunSpec), :mod:`.keys` (dotted keys and columns),
:mod:`.grid` (grids, TOML sweeps), :mod:`.runner` (one run), :mod:`.columns` (the
table's columns), :mod:`.table` (DataFrames, CSV, Parquet), :mod:`.files` (atomic
writes, the table lock), :mod:`.executors` (sequential, processes, Dask),
:mod:`.study` (run_experiments), :mod:`.report` (format_table, run_sweep_file).

Sweeps (:func:`grid`, :func:`from_list`, TOML files) name the parameters by the
configuration's dotted keys (:mod:`.keys`: ``controller.heading.k_theta_p``,
``solver.t_final``), and so do the parameter columns of the table.

Example:
    >>> from snake_control.experiments import grid, run_experiments
    >>> specs = grid({"solver.t_final": 2.0}, {"controller.heading.k_theta_p": [50.0, 500.0]})
    >>> table = run_experiments(specs, progress=False)  # doctest: +SKIP
    >>> list(table["status"])  # doctest: +SKIP
    ['ok', 'ok']
"""

from snake_pin.errors import RunBudgetError

from ..errors import ExperimentError, TableLockedError
from .columns import (
    COLUMNS,
    NONDETERMINISTIC_COLUMNS,
    OUTCOME_COLUMNS,
    PARAMETER_COLUMNS,
    STATUS_COLUMNS,
)
from .executors import EXECUTORS
from .grid import from_list, grid, read_sweep, sweep_specs
from .report import format_table, run_sweep_file
from .runner import run_one, trajectory_for
from .spec import ANGLE_ALIASES, RunSpec
from .study import run_experiments
from .table import deterministic, read_csv, read_parquet, rows_of, write_csv, write_parquet

__all__ = [
    "ANGLE_ALIASES",
    "COLUMNS",
    "EXECUTORS",
    "NONDETERMINISTIC_COLUMNS",
    "OUTCOME_COLUMNS",
    "PARAMETER_COLUMNS",
    "STATUS_COLUMNS",
    "ExperimentError",
    "RunBudgetError",
    "RunSpec",
    "TableLockedError",
    "deterministic",
    "format_table",
    "from_list",
    "grid",
    "read_csv",
    "read_parquet",
    "read_sweep",
    "run_experiments",
    "run_one",
    "rows_of",
    "run_sweep_file",
    "sweep_specs",
    "trajectory_for",
    "write_csv",
    "write_parquet",
]
