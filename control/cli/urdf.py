"""``snake-pin urdf``: write the URDF of a shipped design or of a design given on the line.

Every problem with the options (a missing or contradictory option, a value the
design refuses) is a usage error: exit status 2.
"""

from __future__ import annotations

import errno
import os
import sys
from pathlib import Path

from snake_pin.design import SnakeDesign
from snake_pin.designs import SHIPPED_DESIGNS, get_design
from snake_pin.errors import OutputError
from snake_pin.io import atomic_write_text
from snake_pin.urdf import urdf_string

from .common import (
    MAX_LINKS,
    PROG,
    add_command,
    design_name,
    positive,
    shipped_list,
    table,
    usage_error,
)
from .design_options import add_design_options, command_line_design, design_flag

__all__ = ["add_parser", "run"]

_DESIGN_OPTIONS = (
    "n_links",
    "link_length",
    "link_mass",
    "link_inertia",
    "c_t",
    "c_n",
    "name",
    "visual",
    "link_width",
)

_EPILOG = f"""\
Per-link options take one number (every link) or a comma-separated list with one
number per link, tail (link 1) first. Write negative values as --opt=-X. At most
{MAX_LINKS:,} links.

examples:
  {PROG} urdf --list
  {PROG} urdf --design paper -o paper.urdf
  {PROG} urdf --n-links 6 --link-length 0.14 --link-mass 0.3 --link-inertia 0.0016 \\
      --c-t 1 --c-n 10 --name mysnake -o mysnake.urdf
  {PROG} urdf --link-length 0.1,0.12,0.14 --link-mass 0.2,0.3,0.4 --link-inertia 0.001 \\
      --name three > three.urdf      # --n-links inferred from the lists
"""


def _command_line_design(args) -> SnakeDesign:
    return command_line_design(args, _DESIGN_OPTIONS)


def _list_designs() -> str:
    rows = [("name", "links", "length [m]", "mass [kg]", "uniform", "robot name")]
    for key in sorted(SHIPPED_DESIGNS):
        d = SHIPPED_DESIGNS[key]
        rows.append(
            (
                key,
                str(d.n_links),
                f"{d.total_length:.4g}",
                f"{d.total_mass:.4g}",
                "yes" if d.is_uniform else "no",
                d.name,
            )
        )
    return table(rows)


def run(args) -> int:
    """Write the URDF (or list the designs); 0 on success."""
    if args.list:
        print(_list_designs())
        return 0
    custom = [design_flag(f) for f in _DESIGN_OPTIONS if getattr(args, f) is not None]
    if args.design is not None:
        if custom:
            usage_error(args, f"--design cannot be combined with {', '.join(custom)}")
        design = get_design(args.design)
    elif custom:
        design = _command_line_design(args)
    else:
        usage_error(
            args,
            f"give --design NAME (shipped: {shipped_list()}) or a design with --n-links, "
            "--link-length, --link-mass and --link-inertia (or --list)",
        )
    text = urdf_string(design)
    if args.output is None:
        sys.stdout.write(text)
        return 0
    folder = Path(args.output).parent
    if not folder.is_dir():  # -o names a file in an existing folder (none is created)
        raise OutputError(args.output, f"cannot write: {os.strerror(errno.ENOENT)} ({folder})")
    atomic_write_text(args.output, text)  # a full disk leaves the old file as it was
    print(
        f"wrote {args.output} ({design.name}: {design.n_links} links, "
        f"{design.total_mass:.4g} kg, {design.total_length:.4g} m)"
    )
    return 0


def add_parser(sub) -> None:
    """Add ``urdf`` to the subparsers ``sub``."""
    p = add_command(
        sub,
        "urdf",
        "Write the URDF (with its <viscous_friction> elements) of a shipped design or of a "
        "design given on the command line, to FILE or to standard output.",
        _EPILOG,
        run,
    )
    p.add_argument("--list", action="store_true", help="list the shipped designs and exit")
    p.add_argument(
        "--design", type=design_name, metavar="NAME", help=f"a shipped design ({shipped_list()})"
    )
    p.add_argument("-o", "--output", metavar="FILE", help="output file (default: standard output)")
    g = p.add_argument_group("a design on the command line (instead of --design)")
    add_design_options(g)
    g.add_argument("--name", help="robot name in the URDF (default: snake)")
    g.add_argument(
        "--visual", choices=("box", "capsule"), help="visual shape of the links (default: box)"
    )
    g.add_argument(
        "--link-width",
        type=positive,
        metavar="W",
        help="width of the visual shapes [m] (default: 0.3 x the shortest link)",
    )
