"""Run a parameter sweep of the path-following controller described by a TOML file.

The file has up to four parts (see examples/sweeps/*.toml):

* ``[sweep]``: ``name`` (the CSV is ``OUT/<name>.csv``; default: the file's stem)
  and ``description``;
* ``[base]``: parameters shared by all runs, by the configuration's dotted keys
  (``solver.t_final = 60.0``, ``controller.gait.alpha_deg = 30.0``; angles in degrees
  with ``_deg``; ``snake_control.config.RunConfig.keys()`` lists them, and the
  measurement parameters ``metrics.settle_time``, ``metrics.path_tolerance``);
  an old flat name (``t_final``) is refused with its dotted key;
* ``[grid]``: axes, each a list of values; their cartesian product is run. An
  axis named ``"controller.heading.k_theta_p,controller.heading.k_theta_d"``
  sets both parameters together;
* ``[[runs]]``: explicit runs, each a table of parameters over ``[base]``.

Finished runs are appended to the CSV as they end; running the command again
skips them (unless --no-resume). ``snake-pin sweep`` does the same. Example:

    python examples/sweep.py examples/sweeps/head_gain.toml --out out/ --workers 2

On a Dask cluster that is already up (``dask scheduler``, then ``dask worker ADDRESS`` on
each machine), give its scheduler's address:

    python examples/sweep.py examples/sweeps/head_gain.toml --out out/ \
        --scheduler tcp://127.0.0.1:8786
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from snake_control.experiments import run_sweep_file
from snake_pin import SnakePinError


def main(argv=None) -> int:
    """Command-line entry point; returns the exit status (1 if a run failed)."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("sweep", type=Path, help="the sweep TOML file")
    parser.add_argument("--out", type=Path, default=Path("sweep_out"), help="output directory")
    parser.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default 1)"
    )
    parser.add_argument(
        "--executor",
        choices=("sequential", "processes", "dask"),
        default=None,
        help="default: sequential for 1 worker, processes otherwise",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster of this running scheduler, e.g. tcp://127.0.0.1:8786",
    )
    parser.add_argument("--no-resume", action="store_true", help="rerun finished runs too")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary table")
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        parser.error("--workers must be >= 1")
    try:
        return run_sweep_file(
            args.sweep,
            args.out,
            workers=args.workers,
            executor=args.executor,
            scheduler=args.scheduler,
            resume=not args.no_resume,
            quiet=args.quiet,
        )
    except SnakePinError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
