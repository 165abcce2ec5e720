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
import re
import sys

from .common import PROG, Formatter, Parser, run_command

__all__ = ["main", "build_parser", "join_negative_values"]

_EPILOG = f"""\
examples:
  {PROG} urdf --list
  {PROG} urdf --design tapered6 -o tapered6.urdf
  {PROG} info tapered6.urdf
  {PROG} info erd:double_pendulum --c-t 1 --c-n 1
  {PROG} simulate --design tapered6 --t-final 60 --out runs/tapered6
  {PROG} show runs/tapered6/trajectory.npz --html runs/tapered6/replay.html
  {PROG} show runs/tapered6/trajectory.npz --video runs/tapered6/run.mp4 --speed 4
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


#: A negative number list such as "-1,2" or "-0.5,-1e-3": argparse takes it for an option.
_NEGATIVE_LIST = re.compile(r"^-(\d|\.\d)[^\s]*,")


def join_negative_values(argv: list[str]) -> list[str]:
    """``--opt -1,2`` as ``--opt=-1,2``: argparse reads a value that starts with '-' as an
    option unless it is one number, so a negative pair (--p0, --current) or per-link list
    would be "expected one argument". Only a long option's next token is joined, and only
    when it looks like a list of numbers that starts with a minus sign."""
    out: list[str] = []
    for token in argv:
        previous = out[-1] if out else ""
        if (_NEGATIVE_LIST.match(token) and previous.startswith("--") and "=" not in previous
                and previous != "--"):  # fmt: skip
            out[-1] = f"{previous}={token}"
        else:
            out.append(token)
    return out


def main(argv=None) -> int:
    """Run ``snake-pin`` with ``argv`` (default ``sys.argv[1:]``); return the exit status.

    An unknown option is reported with the help of its subcommand (``see 'snake-pin
    simulate --help'``)."""
    parser = build_parser()
    argv = join_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        args, unknown = parser.parse_known_args(argv)
        if unknown:
            owner = getattr(args, "parser", None)
            (owner if isinstance(owner, argparse.ArgumentParser) else parser).error(
                f"unrecognized arguments: {' '.join(unknown)}"
            )
    except SystemExit as exc:  # --help, --version or a usage error (already printed)
        return exc.code if isinstance(exc.code, int) else 2
    status = run_command(args.func, args)
    if status == 0:
        _record_replays(args)
    return status


#: The options of 'snake-pin show' that name a file it writes (a replay, a video).
_SHOW_OUTPUTS = ("html", "video")


def _record_replays(args) -> None:
    """A replay or video that 'show' wrote into a run's folder joins the run's manifest, so
    that 'simulate --overwrite' deletes it with the run (see snake_pin.run_folder)."""
    from pathlib import Path

    from ..run_folder import MANIFEST, record_outputs

    if args.command != "show":
        return
    for dest in _SHOW_OUTPUTS:
        value = getattr(args, dest, None)
        if not isinstance(value, str):
            continue
        path = Path(value)
        if path.is_file() and (path.parent / MANIFEST).is_file():
            try:
                record_outputs(path.parent, [path])
            except OSError as exc:  # the replay is written; only its listing failed
                print(f"{PROG}: warning: {path.parent / MANIFEST} not updated: {exc}",
                      file=sys.stderr)  # fmt: skip
