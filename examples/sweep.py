"""Run a parameter sweep of the path-following controller described by a TOML file.

The file has up to four parts (see examples/sweeps/*.toml):

* ``[sweep]``: ``name`` (the CSV is ``OUT/<name>.csv``; default: the file's stem)
  and ``description``;
* ``[base]``: parameters shared by all runs (any field of
  control.experiments.RunSpec, or ``alpha_deg``, ``delta_deg``, ``theta_n0_deg``);
* ``[grid]``: axes, each a list of values; their cartesian product is run. An
  axis named ``"k_theta_p,k_theta_d"`` sets both parameters together;
* ``[[runs]]``: explicit runs, each a table of parameters over ``[base]``.

Finished runs are appended to the CSV as they end; running the command again
skips them (unless --no-resume). ``snake-pin sweep`` does the same. Example:

    python examples/sweep.py examples/sweeps/head_gain.toml --out out/ --workers 2
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from control.experiments import format_table, read_sweep, run_experiments
from snake_pin import SnakePinError


def main(argv=None) -> int:
    """Command-line entry point; returns the exit status (1 if a run failed)."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("sweep", type=Path, help="the sweep TOML file")
    parser.add_argument("--out", type=Path, default=Path("sweep_out"), help="output directory")
    parser.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument(
        "--executor",
        choices=("sequential", "processes", "dask"),
        default=None,
        help="default: sequential for 1 worker, processes otherwise",
    )
    parser.add_argument("--no-resume", action="store_true", help="rerun finished runs too")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary table")
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    try:
        name, specs = read_sweep(args.sweep)
    except SnakePinError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    executor = args.executor or ("sequential" if args.workers == 1 else "processes")
    out = args.out / f"{name}.csv"
    start = time.perf_counter()
    table = run_experiments(
        specs,
        executor=executor,
        n_workers=args.workers,
        out=out,
        resume=not args.no_resume,
        progress=not args.quiet,
    )
    wall = time.perf_counter() - start
    n_ok = table.column("status").count("ok")
    if not args.quiet:
        print(format_table(table))
    print(
        f"{name}: {len(table)} runs ({table.n_run} run now, {table.n_resumed} resumed), "
        f"{n_ok} ok; executor {executor} x {args.workers}; wall time {wall:.2f} s; "
        f"table: {out}"
    )
    for row in table:
        if row["status"] != "ok":
            print(f"  {row['run_id']} {row['status']}: {row['error']}", file=sys.stderr)
    return 0 if n_ok == len(table) else 1


if __name__ == "__main__":
    sys.exit(main())
