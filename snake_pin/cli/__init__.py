"""The ``snake-pin`` command line: write URDFs, inspect snakes, simulate, replay and sweep.

Subcommands, one module each::

    snake-pin urdf      write the URDF of a shipped design or of a design given on the line
    snake-pin info      what a URDF, a shipped design or erd:NAME loads as
    snake-pin simulate  run the paper's path-following controller; trajectory, figures, summary
    snake-pin show      replay a trajectory in meshcat, or export it as one HTML file
    snake-pin sweep     run a parameter sweep described by a TOML file

This package is the composition root of the project: the only place in ``snake_pin``
allowed to import ``snake_control`` (which imports ``snake_pin``; the library never
imports it). Errors are one line ``snake-pin: error: <message>`` on stderr; exit status
2 for a bad command line, 1 for anything else, 130 on Ctrl-C (see :mod:`.common`).
"""

from __future__ import annotations

import argparse

from .common import PROG, Formatter, Parser, run_command

__all__ = ["main", "build_parser"]

_EPILOG = f"""\
examples:
  {PROG} urdf --list
  {PROG} urdf --design tapered6 -o tapered6.urdf
  {PROG} info tapered6.urdf
  {PROG} info erd:double_pendulum --c-t 1 --c-n 1
  {PROG} simulate --design tapered6 --t-final 60 --out runs/tapered6
  {PROG} show runs/tapered6/trajectory.npz --html runs/tapered6/replay.html
  {PROG} sweep examples/sweeps/small.toml --out sweeps/

'{PROG} COMMAND --help' describes each command. Errors are one line on stderr; exit
status 2 for usage errors, 1 for any other error, 130 when interrupted (Ctrl-C).
"""


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``snake-pin``; each subcommand sets ``func`` and ``parser``."""
    from .. import __version__
    from . import info, show, simulate, sweep, urdf

    parser = Parser(
        prog=PROG,
        description="Planar snake robots on Pinocchio and the path-following controller of "
        "Rezapour et al. (2014).",
        epilog=_EPILOG,
        formatter_class=Formatter,
        allow_abbrev=False,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in (urdf, info, simulate, sweep, show):
        module.add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Run ``snake-pin`` with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version or a usage error (already printed)
        return exc.code if isinstance(exc.code, int) else 2
    return run_command(args.func, args)
