"""``snake-pin sweep``: run a parameter sweep described by a TOML file; one CSV table."""

from __future__ import annotations

import argparse

from .common import PROG, add_command, count, usage_error

__all__ = ["add_parser", "check_scheduler_options", "run", "scheduler_address"]

_EPILOG = f"""\
The TOML file has [sweep] (name, description), [base] (parameters shared by all
runs, by the configuration's dotted keys: solver.t_final = 60.0,
controller.gait.alpha_deg = 30.0, metrics.settle_time = 20.0; the keys of
snake_control.config.RunConfig.keys(); an old flat name such as t_final is refused
with its dotted key), [grid] (axes: lists of values;
"controller.heading.k_theta_p,controller.heading.k_theta_d" sets both together)
and [[runs]] (explicit runs). The table's parameter columns are the same dotted
keys. Finished runs are appended to OUT/<name>.csv as they end; running again
skips them unless --no-resume.
Exit status 1 if a run failed (its row records why).

examples:
  {PROG} sweep examples/sweeps/small.toml --out sweeps/
  {PROG} sweep examples/sweeps/head_gain.toml --out sweeps/ --workers 2
  {PROG} sweep examples/sweeps/head_gain.toml --out sweeps/ --scheduler tcp://127.0.0.1:8786

--scheduler runs on a Dask cluster that is already up (`dask scheduler`, then
`dask worker tcp://HOST:PORT` on each machine, with snake-pin installed there
too); a worker that dies mid-sweep is survived (its runs are rerun elsewhere).
The address is checked first: within 30 s it must connect, exchange Dask's
handshake and answer as a scheduler (anything else exits 1 with one line), and
distributed's own log lines in this process are summarised in one line.
"""


def _workers(text: str) -> int:
    value = count(text)
    if not (value >= 1):
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text!r}")
    return value


def scheduler_address(text: str) -> str:
    """A ``--scheduler`` value: an address with its scheme, ``tcp://HOST:PORT``."""
    if "://" not in text or not text.split("://", 1)[1]:
        raise argparse.ArgumentTypeError(
            f"expected a scheduler address such as tcp://127.0.0.1:8786, got {text!r}"
        )
    return text


def check_scheduler_options(args) -> None:
    """Refuse (usage error, exit 2) --scheduler with --executor other than dask or --workers."""
    if args.scheduler is not None:
        if args.executor not in (None, "dask"):
            usage_error(args, f"--scheduler runs on Dask; it cannot be --executor {args.executor}")
        if args.workers is not None:
            usage_error(
                args, "--workers sizes a local pool; with --scheduler the cluster's workers run"
            )


def run(args) -> int:
    """Run the sweep (snake_control.experiments.run_sweep_file); its exit status."""
    from snake_control.experiments import run_sweep_file

    check_scheduler_options(args)
    return run_sweep_file(
        args.sweep,
        args.out,
        workers=args.workers,
        executor=args.executor,
        scheduler=args.scheduler,
        resume=not args.no_resume,
        quiet=args.quiet,
    )


def add_parser(sub) -> None:
    """Add ``sweep`` to the subparsers ``sub``."""
    p = add_command(
        sub,
        "sweep",
        "Run many closed loops (a grid or a list over gains, gait, design, initial state, "
        "duration) sequentially, on local worker processes or on a Dask cluster, and "
        "write one row per run to a CSV table.",
        _EPILOG,
        run,
    )
    p.add_argument("sweep", metavar="FILE.toml", help="the sweep description")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--workers", type=_workers, default=None, metavar="N", help="worker processes (default 1)"
    )
    p.add_argument(
        "--scheduler",
        type=scheduler_address,
        metavar="tcp://HOST:PORT",
        help="run on the Dask cluster of this running scheduler (implies --executor dask)",
    )
    p.add_argument(
        "--executor",
        choices=("sequential", "processes", "dask"),
        help="default: sequential for 1 worker, processes otherwise",
    )
    p.add_argument("--no-resume", action="store_true", help="rerun finished runs too")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary table")
