"""What every ``snake-pin`` subcommand shares: the parser, value types, limits, snake loading.

Errors are one line ``snake-pin: error: <message>`` on stderr. Exit status 2: a bad
command line (argparse, or :func:`usage_error` after parsing); 1: anything else
(:class:`~snake_pin.errors.CLIError`, a URDF that is not a planar snake, a missing
file, a diverged run); 130: Ctrl-C; 128 + N: signal N (SIGTERM, SIGHUP).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import stat
import sys
import textwrap
from pathlib import Path
from typing import NoReturn

from snake_pin.designs import ERD_PREFIX, SHIPPED_DESIGNS, erd_urdf_path, get_design
from snake_pin.dynamics import Snake
from snake_pin.errors import CLIError, FrictionError, SnakePinError
from snake_pin.viz.timing import MAX_FRAMES as _VIZ_MAX_FRAMES

__all__ = [
    "PROG",
    "friction_error_for_cli",
    "MAX_LINKS",
    "MAX_SAMPLES",
    "MAX_FRAMES",
    "MAX_URDF_BYTES",
    "MAX_WAIT",
    "printable",
    "Parser",
    "Formatter",
    "add_command",
    "add_friction_options",
    "add_snake_source",
    "one_line",
    "number",
    "positive",
    "nonnegative",
    "count",
    "n_links",
    "design_name",
    "per_link",
    "pair",
    "shipped_list",
    "usage_error",
    "check_urdf_file",
    "load_snake",
    "from_urdf",
    "check_urdf_only",
    "table",
    "exit_on_signals",
    "run_command",
]

PROG = "snake-pin"

#: Largest --n-links (and longest per-link list) accepted.
MAX_LINKS = 1_000
#: Largest number of saved samples of a simulation, t_final / dt_sample.
MAX_SAMPLES = 10_000_000
#: Largest number of frames of a replay, ceil(duration / speed * fps) + 1 (the viewers' own
#: limit, :data:`snake_pin.viz.MAX_FRAMES`).
MAX_FRAMES = _VIZ_MAX_FRAMES
#: Largest URDF file read [bytes] (10 MB).
MAX_URDF_BYTES = 10_000_000
#: Longest ``show --wait`` [s] (one day).
MAX_WAIT = 86_400.0


# ----------------------------------------------------------------------------
# argparse plumbing
# ----------------------------------------------------------------------------
class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are ONE line ``snake-pin: error: ...`` (exit 2)."""

    def error(self, message) -> NoReturn:  # argparse API
        hint = f" (see '{self.prog} --help')"
        self.exit(2, f"{PROG}: error: {one_line(message)}{hint}\n")


class Formatter(argparse.RawDescriptionHelpFormatter):
    """Help with the option column at 30 characters, 100 wide, epilogs kept as written."""

    def __init__(self, prog):
        super().__init__(prog, max_help_position=30, width=100)


#: The subcommands, in the order of the help, with their one line of help; each is the
#: module of the same name in this package, imported only when it runs (or for --help).
COMMANDS = {
    "urdf": "write the URDF of a shipped design or of a design given on the command line",
    "info": "show what a URDF (or a shipped design) loads as",
    "simulate": "run the path-following controller; write trajectory, figures and summary",
    "sweep": "run a parameter sweep described by a TOML file; write one CSV table",
    "optimize": "search the gait with CMA-ES (fastest, cheapest at a speed, or the front)",
    "show": "replay a trajectory in meshcat, or export it as a self-contained HTML file",
}


def add_command(sub, name: str, description: str, epilog: str, run) -> Parser:
    """A subcommand parser of ``sub`` that runs ``run(args)``; ``args.parser`` is itself."""
    p = sub.add_parser(
        name,
        help=COMMANDS[name],
        description=textwrap.fill(description, width=88),
        epilog=epilog,
        formatter_class=Formatter,
        allow_abbrev=False,
    )
    p.set_defaults(func=run, parser=p)
    return p


def printable(text, limit: int | None = None) -> str:
    """``text`` safe to print on a terminal: every non-printable character (control
    characters such as ESC, bidirectional overrides...) escaped as in ``repr``
    (``\\x1b``, ``\\u202e``); at most ``limit`` characters, then ``...``.

    The one place where strings from files (a trajectory's meta, a URDF's names) are
    made safe before they reach the terminal.
    """
    text = str(text)
    if limit is not None and len(text) > limit:
        text = text[:limit] + "..."
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def one_line(message) -> str:
    """``message`` on one line (whitespace runs, newlines included, become one space),
    :func:`printable`."""
    return printable(" ".join(str(message).split())) or "unknown error"


def usage_error(args, message: str) -> NoReturn:
    """Report a bad command line found after parsing: one line, exit status 2."""
    parser = getattr(args, "parser", None)
    if not isinstance(parser, argparse.ArgumentParser):  # None: not from add_command
        raise SystemExit(2)
    parser.error(message)


# ----------------------------------------------------------------------------
# value types (argparse ``type=``): they reject NaN with ``not (x > 0)`` style checks
# ----------------------------------------------------------------------------
def number(text: str) -> float:
    """A finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive(text: str) -> float:
    """A finite number > 0."""
    value = number(text)
    if not (value > 0):
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def nonnegative(text: str) -> float:
    """A finite number >= 0."""
    value = number(text)
    if not (value >= 0):
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def count(text: str) -> int:
    """An integer."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def n_links(text: str) -> int:
    """A number of links, 2 <= N <= MAX_LINKS."""
    value = count(text)
    if not (2 <= value <= MAX_LINKS):
        raise argparse.ArgumentTypeError(
            f"must be an integer >= 2 (a snake needs a joint) and <= {MAX_LINKS:,}, got {text!r}"
        )
    return value


def design_name(text: str) -> str:
    """The name of a shipped design."""
    if text not in SHIPPED_DESIGNS:
        raise argparse.ArgumentTypeError(
            f"no shipped design named {text!r}; available: {shipped_list()}"
        )
    return text


def per_link(text: str):
    """One number, or a comma-separated list (one per link, tail first, <= MAX_LINKS)."""
    items = [s.strip() for s in text.split(",")]
    if len(items) > MAX_LINKS:
        raise argparse.ArgumentTypeError(f"at most {MAX_LINKS:,} values, got {len(items):,}")
    try:
        values = [float(s) for s in items]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number or a comma-separated list of numbers (one per link, tail "
            f"first), got {text!r}"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"values must be finite, got {text!r}")
    return values[0] if len(values) == 1 else tuple(values)


def pair(text: str) -> tuple[float, float]:
    """Two comma-separated numbers X,Y."""
    items = text.split(",")
    if len(items) != 2:
        raise argparse.ArgumentTypeError(f"expected two numbers X,Y, got {text!r}")
    try:
        x, y = (number(s.strip()) for s in items)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected two numbers X,Y, got {text!r}") from None
    return (x, y)


def shipped_list() -> str:
    """The shipped design names, comma-separated."""
    return ", ".join(sorted(SHIPPED_DESIGNS))


def add_friction_options(
    group, prefix: str, c_t_help: str | None = None, c_n_help: str | None = None
) -> None:
    """--c-t, --c-n and --head (URDF options), each help starting with ``prefix``
    (``c_t_help``, ``c_n_help`` replace the help of --c-t, --c-n)."""
    group.add_argument(
        "--c-t",
        type=per_link,
        metavar="C",
        help=c_t_help
        or f"{prefix}tangential friction [N s/m], one or one per link (tail first); "
        "overrides the URDF's <viscous_friction>",
    )
    group.add_argument(
        "--c-n",
        type=per_link,
        metavar="C",
        help=c_n_help or f"{prefix}normal friction [N s/m], likewise",
    )
    group.add_argument(
        "--head",
        choices=("tip", "root"),
        help=f"{prefix}which end of the URDF chain is the head: the tip (default) or the root",
    )


def add_snake_source(parser, required: bool, environment: bool = False) -> None:
    """--design NAME | --urdf PATH|erd:NAME, with the URDF friction and head options.

    With ``environment`` (simulate), --c-t/--c-n are the plant environment's viscous
    friction or linear drag, for a design too (see ``snake_control.cli.simulate``)."""
    group = parser.add_argument_group("snake")
    src = group.add_mutually_exclusive_group(required=required)
    src.add_argument(
        "--design", type=design_name, metavar="NAME", help=f"a shipped design ({shipped_list()})"
    )
    src.add_argument(
        "--urdf",
        metavar="PATH",
        help="a URDF file of a planar snake, or erd:NAME (example-robot-data)",
    )
    if environment:
        add_friction_options(
            group,
            "",
            "tangential viscous friction (viscous ground) or linear drag (water) [N s/m], "
            "one or one per link (tail first); default the design's or the URDF's "
            "<viscous_friction>",
            "normal viscous friction or linear drag [N s/m], likewise",
        )
    else:
        add_friction_options(group, "with --urdf: ")


# ----------------------------------------------------------------------------
# loading snakes
# ----------------------------------------------------------------------------
def check_urdf_file(path) -> Path:
    """``path`` (or the file of ``erd:NAME``), refused unless a regular file <= MAX_URDF_BYTES.

    Raises:
        CLIError: Not a regular file (a device, a FIFO, a folder) or too large.
        DesignNotFoundError: An unknown ``erd:`` name.
        OSError: The file does not exist.
    """
    text = os.fspath(path)
    p = erd_urdf_path(text[len(ERD_PREFIX) :]) if text.startswith(ERD_PREFIX) else Path(text)
    st = os.stat(p)  # FileNotFoundError names the file
    if not stat.S_ISREG(st.st_mode):
        raise CLIError(f"{text}: not a regular file (a URDF file is expected)")
    if st.st_size > MAX_URDF_BYTES:
        raise CLIError(
            f"{text}: {st.st_size:,} bytes, more than the {MAX_URDF_BYTES:,} bytes a URDF "
            "may have here"
        )
    return p.resolve()  # absolute, so 'show' finds the file from any working directory


def from_urdf(path, c_t=None, c_n=None, head: str = "tip") -> Snake:
    """:meth:`Snake.from_urdf` of a checked file, friction hints in option names."""
    path = check_urdf_file(path)
    try:
        return Snake.from_urdf(path, c_t=c_t, c_n=c_n, head=head)
    except FrictionError as exc:
        raise friction_error_for_cli(exc) from None


def friction_error_for_cli(exc: FrictionError) -> FrictionError:
    """The FrictionError with its remedy in the command line's words (from its fields)."""
    if not exc.needs:
        return exc
    flags = " and ".join(f"--{name.replace('_', '-')}" for name in exc.needs)
    message = f"{exc.problem}; pass {flags} [N s/m] (0 for frictionless)"
    return FrictionError(message, problem=exc.problem, needs=exc.needs)


def check_urdf_only(args, what: str) -> None:
    """Usage error if URDF-only options (--c-t, --c-n, --head) come with a shipped design."""
    given = [
        opt
        for opt, value in (("--c-t", args.c_t), ("--c-n", args.c_n), ("--head", args.head))
        if value is not None
    ]
    if given:
        verb = "applies" if len(given) == 1 else "apply"
        usage_error(
            args,
            f"{'/'.join(given)} {verb} to a URDF file only, not to the shipped design {what!r} "
            f"(write its URDF with '{PROG} urdf --design {what} -o FILE' and edit it, or use "
            f"'{PROG} urdf --n-links ...')",
        )


def load_snake(args, need_friction: bool = True) -> Snake:
    """The snake of ``--design NAME`` or ``--urdf PATH|erd:NAME [--c-t --c-n --head]``.

    With ``need_friction=False`` (a replay) a URDF without friction loads with zero friction.
    """
    if args.design is not None:
        check_urdf_only(args, args.design)
        return Snake.from_design(get_design(args.design))
    head = args.head or "tip"
    try:
        return from_urdf(args.urdf, c_t=args.c_t, c_n=args.c_n, head=head)
    except FrictionError:
        if need_friction or args.c_t is not None or args.c_n is not None:
            raise
        return from_urdf(args.urdf, c_t=0.0, c_n=0.0, head=head)


def table(rows) -> str:
    """Rows of strings as aligned columns (numbers right-aligned, the first column left)."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join(
        "  ".join(
            c.ljust(w) if i == 0 or not _numeric(c) else c.rjust(w)
            for i, (c, w) in enumerate(zip(row, widths, strict=True))
        ).rstrip()
        for row in rows
    )


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# ----------------------------------------------------------------------------
# signals and exit status
# ----------------------------------------------------------------------------
_received: list[int] = []


@contextlib.contextmanager
def exit_on_signals(signals=("SIGTERM", "SIGHUP")):
    """Within the block, SIGTERM/SIGHUP raise KeyboardInterrupt (``with``/``finally`` clean up:
    a viewer kills its meshcat server); :func:`run_command` then exits with 128 + N."""

    def handler(signum, frame):
        _received.append(signum)
        raise KeyboardInterrupt

    previous = {}
    for name in signals:
        sig = getattr(signal, name, None)
        if sig is not None:
            previous[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _os_message(exc: OSError) -> str:
    if exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    return str(exc)


_interrupted: list[bool] = []


def _on_sigint(signum, frame):
    _interrupted.append(True)
    raise KeyboardInterrupt


@contextlib.contextmanager
def _noting_sigint():
    """Within the block, Ctrl-C raises KeyboardInterrupt as usual and is also noted.

    A KeyboardInterrupt can be swallowed where Python cannot propagate it: numba compiles
    through ctypes callbacks, which report it as "Exception ignored on calling ctypes
    callback" (through ``sys.unraisablehook``) and go on; the half-done compilation may
    then fail later with an unrelated error, or the command may even finish. Noting the
    signal lets :func:`run_command` exit 130 in every case; the hook keeps such reports
    (and any that follow the interruption) off the terminal.
    """
    del _interrupted[:]
    previous_hook = sys.unraisablehook

    def hook(unraisable):
        if _interrupted or issubclass(unraisable.exc_type, KeyboardInterrupt):
            _interrupted.append(True)
            return
        previous_hook(unraisable)

    try:
        previous = signal.signal(signal.SIGINT, _on_sigint)
    except ValueError:  # not the main thread: signals are not ours to handle
        yield
        return
    sys.unraisablehook = hook
    try:
        yield
    finally:
        sys.unraisablehook = previous_hook
        signal.signal(signal.SIGINT, previous)


def _report_interrupt() -> int:
    print(f"{PROG}: interrupted", file=sys.stderr)
    return 130


def run_command(func, args) -> int:
    """Run ``func(args)``; turn every failure into one stderr line and an exit status.

    After a Ctrl-C the exit status is 130, even if the interrupted code swallowed the
    KeyboardInterrupt and then failed with another error, or finished.
    """
    del _received[:]
    try:
        with _noting_sigint():
            status = func(args)
        return _report_interrupt() if _interrupted else status
    except SystemExit as exc:  # usage_error() after parsing (already printed)
        return exc.code if isinstance(exc.code, int) else 2
    except KeyboardInterrupt:
        if _received:
            name = signal.Signals(_received[-1]).name
            print(f"{PROG}: terminated by {name}", file=sys.stderr)
            return 128 + _received[-1]
        return _report_interrupt()
    except Exception as exc:
        if _interrupted:
            return _report_interrupt()
        if isinstance(exc, BrokenPipeError):  # e.g. 'snake-pin urdf --design paper | head'
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return 1
        if isinstance(exc, OSError):
            message = _os_message(exc)
        elif isinstance(exc, SnakePinError | ValueError):
            message = str(exc)
        elif isinstance(exc, MemoryError):
            message = "out of memory"
        else:
            raise  # a bug: its traceback
        print(f"{PROG}: error: {one_line(message)}", file=sys.stderr)
        return 1
