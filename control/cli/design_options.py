"""A snake design on the command line: the one definition of the design options that
``snake-pin urdf`` and ``snake-pin simulate`` take (imports only snake_pin, so that
``snake-pin urdf`` loads no controller)."""

from __future__ import annotations

from snake_pin.design import SnakeDesign
from snake_pin.errors import DesignError

from .common import MAX_LINKS, n_links, per_link, usage_error

__all__ = ["DESIGN_FIELDS", "add_design_options", "command_line_design", "design_flag"]


# ----------------------------------------------------------------------------
# a design on the command line: 'snake-pin urdf' and 'snake-pin simulate'
# ----------------------------------------------------------------------------
#: The per-design options both commands take (simulate's --c-t/--c-n are its snake source's).
DESIGN_FIELDS = ("n_links", "link_length", "link_mass", "link_inertia", "c_t", "c_n")
_REQUIRED = ("link_length", "link_mass", "link_inertia")


def design_flag(field: str) -> str:
    """The option of a SnakeDesign field: ``link_mass`` -> ``--link-mass``."""
    return "--" + field.replace("_", "-")


def add_design_options(group, friction: bool = True) -> None:
    """--n-links, --link-length, --link-mass, --link-inertia and (``friction``) --c-t, --c-n:
    the one definition of a design's options (per-link: one number or one per link)."""
    group.add_argument("--n-links", type=n_links, metavar="N",
                       help=f"number of links, 2 <= N <= {MAX_LINKS:,} (default: from the "
                       "lists, or the --design's)")  # fmt: skip
    group.add_argument("--link-length", type=per_link, metavar="L",
                       help="link length(s) 2l [m] > 0")  # fmt: skip
    group.add_argument("--link-mass", type=per_link, metavar="M", help="link mass(es) [kg] > 0")
    group.add_argument("--link-inertia", type=per_link, metavar="J",
                       help="link moment(s) of inertia about the CM, normal to the plane "
                       "[kg m^2] > 0")  # fmt: skip
    if friction:
        group.add_argument("--c-t", type=per_link, metavar="C",
                           help="tangential friction [N s/m] >= 0 (default 1)")  # fmt: skip
        group.add_argument("--c-n", type=per_link, metavar="C",
                           help="normal friction [N s/m] >= 0 (default 10)")  # fmt: skip


def _list_length(args, fields) -> int | None:
    """The one length of the per-link lists given, None if none is a list (usage error if
    they differ)."""
    lengths = {len(v) for v in (getattr(args, f, None) for f in fields) if isinstance(v, tuple)}
    if len(lengths) > 1:
        usage_error(args, "give --n-links N (the per-link lists have different lengths: "
                    f"{', '.join(str(k) for k in sorted(lengths))})")  # fmt: skip
    return lengths.pop() if lengths else None


def command_line_design(args, fields, base: SnakeDesign | None = None) -> SnakeDesign:
    """The design of the options ``fields`` (SnakeDesign field names), on ``base`` if given.

    Without a base, --link-length, --link-mass and --link-inertia are required and N is
    --n-links or the per-link lists' length. With a base (``--design NAME``), the options
    given replace its values (:meth:`SnakeDesign.replace`: a new --n-links needs the
    design's non-uniform values anew). Every refusal is a usage error (exit 2).
    """
    given = {f: getattr(args, f) for f in fields if getattr(args, f, None) is not None}
    if base is None:
        missing = [design_flag(f) for f in _REQUIRED if f not in given]
        if missing:
            usage_error(args, f"a design on the command line needs {', '.join(missing)} "
                        "(or --design NAME)")  # fmt: skip
    n = given.get("n_links") or _list_length(args, [f for f in fields if f != "n_links"])
    if n is None and base is None:
        usage_error(args, "give --n-links N (every per-link option is one number)")
    if n is not None:
        given["n_links"] = n
    try:
        return base.replace(**given) if base is not None else SnakeDesign(**given)
    except DesignError as exc:
        value = exc.value
        if isinstance(value, tuple):
            value = ",".join(f"{v:g}" for v in value)
        usage_error(args, f"{design_flag(exc.field)}: {exc.reason}, got {value}")
