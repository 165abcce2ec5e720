"""The ``snake-pin`` command line: write URDFs, inspect snakes, simulate, replay and sweep.

Subcommands, one module each::

    snake-pin urdf      write the URDF of a shipped design or of a design given on the line
    snake-pin info      what a URDF, a shipped design or erd:NAME loads as
    snake-pin simulate  run the paper's path-following controller; trajectory, figures, summary
    snake-pin show      replay a trajectory in meshcat, or export it as one HTML file
    snake-pin sweep     run a parameter sweep described by a TOML file
    snake-pin optimize  search the gait with CMA-ES (fastest, cheapest at a speed, front)

This package is the composition root of the project, a room above both packages: it
imports ``snake_pin`` and the controllers, and neither library imports it (``snake_pin``
never imports ``snake_control``). A subcommand's module is imported only when that
subcommand runs, so ``snake-pin urdf --list`` loads no controller and no pandas.
Errors are one line ``snake-pin: error: <message>`` on stderr; exit status 2 for a bad
command line, 1 for anything else, 130 on Ctrl-C (see :mod:`.common`).
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from .common import COMMANDS, PROG, Formatter, Parser, run_command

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


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argparse parser of ``snake-pin``; each subcommand sets ``func`` and ``parser``.

    Args:
        command: Build only this subcommand's parser in full (the others are listed by
            name and help only), so that ``snake-pin urdf`` imports no controller, sweep
            or plotting module; None: every subcommand.
    """
    from snake_pin import __version__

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
    for name, summary in COMMANDS.items():
        if command is None or name == command:
            importlib.import_module(f"{__name__}.{name}").add_parser(sub)
        else:
            sub.add_parser(name, help=summary)
    return parser


def _command_of(argv: list[str]) -> str | None:
    """The subcommand named in ``argv`` (its first word that is not an option), or None."""
    for token in argv:
        if not token.startswith("-"):
            return token if token in COMMANDS else None
    return None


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
    argv = join_negative_values(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser(_command_of(argv))
    try:
        args, unknown = parser.parse_known_args(argv)
        if unknown:
            owner = getattr(args, "parser", None)
            (owner if isinstance(owner, argparse.ArgumentParser) else parser).error(
                f"unrecognized arguments: {' '.join(unknown)}"
            )
    except SystemExit as exc:  # --help, --version or a usage error (already printed)
        return exc.code if isinstance(exc.code, int) else 2
    return run_command(args.func, args)
