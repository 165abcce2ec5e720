"""Many runs at once: parameter grids, lists of runs and TOML sweep files.

:func:`grid` builds the cartesian product of parameter axes, :func:`from_list`
one spec per mapping, :func:`sweep_specs` both from a parsed sweep description
and :func:`read_sweep` reads that description from a TOML file.
"""

from __future__ import annotations

import itertools
import math
import os
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from snake_pin.errors import DesignNotFoundError, SnakePinError
from snake_pin.inputs import read_bounded_text

from ..errors import ExperimentError, OldKeyError
from . import keys
from .spec import ANGLE_ALIASES, RunSpec, as_base
from .values import shorten, shown

__all__ = [
    "MAX_AXIS_VALUES",
    "MAX_GRID_RUNS",
    "MAX_SWEEP_BYTES",
    "MAX_SWEEP_DEPTH",
    "from_list",
    "grid",
    "read_sweep",
    "sweep_name",
    "sweep_specs",
]

#: Most runs of a grid, and of a sweep description (grid and [[runs]] together). Building
#: a spec takes about 0.4 ms and 1.8 KB, so 100,000 runs are 40 s and 180 MB before the
#: first run starts (and, at a second per run, a day of a 2-core machine).
MAX_GRID_RUNS = 100_000
#: Most values of one grid axis.
MAX_AXIS_VALUES = 10_000
#: Largest sweep file read [bytes] (1 MB; the grid describes many runs in a few lines).
MAX_SWEEP_BYTES = 1_000_000
#: Deepest nesting of tables and arrays in a sweep description (a design's per-link list
#: in a [[runs]] entry is 5 deep).
MAX_SWEEP_DEPTH = 16


#: The RunSpec field names and their aliases (a value's error names one of them).
_FIELD_NAMES = frozenset({*RunSpec.parameter_names(), *ANGLE_ALIASES, "p0_x", "p0_y"})


def _known(name: str) -> str:
    """The RunSpec field an axis name (a dotted key) sets; ExperimentError for an old flat
    name (naming its dotted key) or an unknown one (naming the nearest)."""
    (spec_name,) = keys.spec_names({name: None}, strict=True, where="the grid")
    return ANGLE_ALIASES.get(spec_name, spec_name)


def _check_grid_size(names_per_axis, values_per_axis) -> None:
    """Refuse a grid of more than MAX_GRID_RUNS runs, from the axis lengths alone."""
    n = math.prod(len(v) for v in values_per_axis)
    if n > MAX_GRID_RUNS:
        sizes = " x ".join(
            f"{len(v)} {','.join(k)}" for k, v in zip(names_per_axis, values_per_axis, strict=True)
        )
        raise ExperimentError(
            f"the grid has {n:,} runs ({shorten(sizes)}), more than "
            f"MAX_GRID_RUNS = {MAX_GRID_RUNS:,}",
            "grid",
        )


def grid(
    base: RunSpec | Mapping | None = None, axes: Mapping | None = None, /, **more_axes
) -> list[RunSpec]:
    """The cartesian product of parameter axes, the other parameters from ``base``.

    Axes are named by the configuration's dotted keys (:mod:`snake_control.experiments.keys`)
    and are lists of values; the first axis varies slowest (like ``itertools.product``).
    Several parameters swept together share one axis whose name joins them with commas;
    each value is then one number for all of them or one value per name, e.g.
    ``grid(base, {"controller.heading.k_theta_p,controller.heading.k_theta_d": [50, 500]})``
    sets both gains equal.

    Args:
        base: A :class:`RunSpec` or a mapping of parameters (default: the defaults).
        axes: Dotted key (or comma-joined keys, or a ``_deg`` alias such as
            ``controller.gait.alpha_deg``) -> list of values.
        **more_axes: More axes, as keyword arguments (``**{"solver.rtol": [...]}``).

    Returns:
        One :class:`RunSpec` per combination; ``[base]`` if no axes are given.

    Raises:
        ExperimentError: An unknown parameter or an old flat name (named, with its
            dotted key), a parameter in two axes,
            an axis that is not a non-empty list or has more than MAX_AXIS_VALUES values,
            more than MAX_GRID_RUNS combinations (counted from the axis lengths, before
            any is built), or an invalid value.

    Example:
        >>> specs = grid(None, {"controller.gait.alpha_deg": [20, 30],
        ...                     "controller.gait.omega": [1.0, 2.0, 3.0]})
        >>> len(specs)
        6
    """
    base = as_base(base)
    if axes is not None and not isinstance(axes, Mapping):
        raise ExperimentError(f"grid axes must be a mapping of dotted keys, got {shown(axes)}")
    names_per_axis, values_per_axis = _checked_axes({**(axes or {}), **more_axes})
    _check_grid_size(names_per_axis, values_per_axis)
    axis_values = [list(v) for v in values_per_axis]
    return [RunSpec.from_dict(_changes(names_per_axis, combo), base=base)
            for combo in itertools.product(*axis_values)]  # fmt: skip


def _checked_axes(axes: dict) -> tuple[list[tuple[str, ...]], list[Sequence]]:
    """(the names of each axis, its values): every name known and in one axis only, every
    axis a non-empty list of at most MAX_AXIS_VALUES values (ExperimentError)."""
    names_per_axis: list[tuple[str, ...]] = []
    values_per_axis: list[Sequence] = []
    seen: dict[str, str] = {}
    for key, values in axes.items():
        names = tuple(n.strip() for n in key.split(","))
        for n in names:
            target = _known(n)
            if target in seen:
                raise ExperimentError(
                    f"parameter {n!r} appears in two axes ({shown(seen[target])} and {shown(key)})",
                    n,
                )
            seen[target] = key
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise ExperimentError(
                f"grid axis {shown(key)} must be a non-empty list of values, got {shown(values)}",
                names[0],
            )
        if len(values) > MAX_AXIS_VALUES:
            raise ExperimentError(
                f"grid axis {shown(key)} has {len(values):,} values, more than "
                f"MAX_AXIS_VALUES = {MAX_AXIS_VALUES:,}",
                names[0],
            )
        names_per_axis.append(names)
        values_per_axis.append(values)
    return names_per_axis, values_per_axis


def _changes(names_per_axis: list[tuple[str, ...]], combo: tuple) -> dict:
    """One combination's parameters: an axis of several names takes one value for all of
    them or one per name (ExperimentError for another count)."""
    changes = {}
    for names, value in zip(names_per_axis, combo, strict=True):
        if len(names) == 1:
            changes[names[0]] = value
        elif isinstance(value, Sequence) and not isinstance(value, str):
            if len(value) != len(names):
                raise ExperimentError(
                    f"axis {','.join(names)!r}: value {shown(value)} needs {len(names)} entries",
                    names[0],
                )
            changes.update(zip(names, value, strict=True))
        else:
            changes.update(dict.fromkeys(names, value))
    return changes


def from_list(
    items: Iterable[Mapping | RunSpec], base: RunSpec | Mapping | None = None
) -> list[RunSpec]:
    """One :class:`RunSpec` per mapping of parameters (dotted keys), the others from ``base``.

    Raises:
        ExperimentError: An unknown parameter or an old flat name (named, with its dotted
            key) or an invalid value.
    """
    base = as_base(base)
    out = []
    for item in items:
        if not isinstance(item, (RunSpec, Mapping)):
            raise ExperimentError(f"a run must be a table of parameters, got {shown(item)}")
        if isinstance(item, Mapping):
            item = RunSpec.from_dict(keys.spec_names(item, strict=True, where="[[runs]]"), base)
        out.append(item)
    return out


_SWEEP_TABLES = ("sweep", "base", "grid", "runs")
_SWEEP_KEYS = ("name", "description")


def _check_depth(config: Mapping) -> None:
    """Refuse tables and arrays nested deeper than MAX_SWEEP_DEPTH (walked without
    recursion, so any depth is safe)."""
    stack: list[tuple[object, int]] = [(config, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, Mapping):
            children = list(node.values())
        elif isinstance(node, (list, tuple)):
            children = list(node)
        else:
            continue
        if depth > MAX_SWEEP_DEPTH:
            raise ExperimentError(
                f"tables and arrays nested more than MAX_SWEEP_DEPTH = {MAX_SWEEP_DEPTH} deep"
            )
        stack.extend((c, depth + 1) for c in children)


def sweep_specs(config: Mapping) -> list[RunSpec]:
    """Specs of a sweep description (the parsed TOML of :func:`read_sweep`).

    ``config`` may have: ``base`` (parameters shared by all runs), ``grid``
    (axes, see :func:`grid`), ``runs`` (a list of parameter tables, each over
    ``base``) and ``sweep`` (``name``, ``description``). The runs of ``grid``
    come first, then those of ``runs``; with neither, the single ``base`` run.

    Raises:
        ExperimentError: Unknown table or key, unknown parameter (named), bad value,
            nesting deeper than MAX_SWEEP_DEPTH, more than MAX_GRID_RUNS runs. A bad
            value's error names its dotted key (``.parameter``, and the message starts
            with it): the name the description uses, not the RunSpec field's.
    """
    _check_tables(config)
    try:
        return _specs_of(config)
    except OldKeyError:
        raise  # an old flat name refused: .parameter is the name as given
    except ExperimentError as exc:
        flat = exc.parameter
        if not (isinstance(flat, str) and flat in _FIELD_NAMES):
            raise
        dotted = keys.dotted_name(flat)
        raise ExperimentError(f"{dotted}: {exc}", dotted) from None


def _check_tables(config: Mapping) -> None:
    """ExperimentError unless ``config`` is a table of the known tables and [sweep] keys."""
    if not isinstance(config, Mapping):
        raise ExperimentError(f"a sweep description must be a table, got {shown(config)}")
    _check_depth(config)
    for key in config:
        if key not in _SWEEP_TABLES:
            raise ExperimentError(
                f"unknown sweep table {shown(key)}; valid: {', '.join(_SWEEP_TABLES)}", key
            )
    if not isinstance(config.get("sweep", {}), Mapping):
        raise ExperimentError("[sweep] must be a table (name, description)", "sweep")
    for key in config.get("sweep", {}):
        if key not in _SWEEP_KEYS:
            raise ExperimentError(
                f"unknown key {shown(key)} in [sweep]; valid: {', '.join(_SWEEP_KEYS)}", key
            )


def _specs_of(config: Mapping) -> list[RunSpec]:
    """The runs of a checked sweep description: [grid], then [[runs]], over [base]."""
    base_table = config.get("base", {})
    if not isinstance(base_table, Mapping):
        raise ExperimentError("[base] must be a table of parameters", "base")
    base_table = keys.flatten_tables(base_table)
    base = RunSpec.from_dict(keys.spec_names(base_table, strict=True, where="[base]"))
    specs: list[RunSpec] = []
    axes = config.get("grid")
    if axes is not None:
        if not isinstance(axes, Mapping) or not all(isinstance(k, str) for k in axes):
            raise ExperimentError("[grid] must be a table of axes", "grid")
        specs += grid(base, keys.flatten_tables(axes))
    runs = config.get("runs")
    if runs is not None:
        if not isinstance(runs, Sequence) or isinstance(runs, str):
            raise ExperimentError("runs must be an array of tables ([[runs]])", "runs")
        if len(specs) + len(runs) > MAX_GRID_RUNS:
            raise ExperimentError(
                f"the sweep has {len(specs):,} grid runs and {len(runs):,} [[runs]], more "
                f"than MAX_GRID_RUNS = {MAX_GRID_RUNS:,} in all",
                "runs",
            )
        specs += from_list([keys.flatten_tables(r) if isinstance(r, Mapping) else r
                            for r in runs], base)  # fmt: skip
    if axes is None and runs is None:
        specs = [base]
    return specs


def _toml_loads(text: str) -> dict:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise ExperimentError(
                "reading TOML sweep files needs Python >= 3.11 or the tomli package "
                "(pip install tomli)"
            ) from None
    try:
        return tomllib.loads(text)
    except RecursionError:  # tomllib recurses per level: about 200 levels exhaust the stack
        raise ExperimentError(
            f"invalid TOML: tables and arrays nested too deep (at most {MAX_SWEEP_DEPTH})"
        ) from None
    except ValueError as exc:  # TOMLDecodeError, or an integer of more than 4300 digits
        raise ExperimentError(f"invalid TOML: {shorten(str(exc))}") from None


def _sweep_file_error(message: str, source: str) -> ExperimentError:
    return ExperimentError(message)


def read_sweep(path: str | os.PathLike) -> tuple[str, list[RunSpec]]:
    """Read a sweep TOML file: ``[sweep]`` (name, description), ``[base]``, ``[grid]``,
    ``[[runs]]``; see :func:`sweep_specs`.

    The file is read by :func:`snake_pin.inputs.read_bounded_text`: a regular file
    (not a FIFO, a device such as ``/dev/zero``, a directory; symbolic links are
    followed) of at most MAX_SWEEP_BYTES, UTF-8, checked before it is read.

    Returns:
        (name, specs): the ``[sweep]`` name (default: the file's stem) and the runs.

    Raises:
        ExperimentError: Unreadable, oversized or invalid file (not UTF-8, bad TOML,
            nested too deep), unknown parameter (named), invalid value (named), too many
            runs, a ``[sweep] name`` that is not a plain file name (see
            :func:`sweep_name`), or Python 3.10 without ``tomli``. The message starts
            with the file's path; any other SnakePinError of a value (e.g. an unknown
            design) becomes an ExperimentError too; its ``.parameter`` is the dotted key
            of the file (``solver.rtol``, ``robot.design``).
    """
    path = Path(path)
    text = read_bounded_text(path, MAX_SWEEP_BYTES, "sweep file", _sweep_file_error)
    try:
        config = _toml_loads(text)
        specs = sweep_specs(config)
        sweep = config.get("sweep", {})
        name = sweep_name(sweep["name"]) if "name" in sweep else path.stem
    except SnakePinError as exc:
        parameter = getattr(exc, "parameter", None)
        if isinstance(exc, DesignNotFoundError):
            parameter = "robot.design"
        raise ExperimentError(f"{path}: {shorten(str(exc))}", parameter) from None
    return name, specs


def sweep_name(name) -> str:
    """``name`` if it is a plain file name, the stem of the sweep's outputs.

    Every output of a sweep (``<out>/<name>.csv`` and its lock) must stay in the
    output directory, so the name may not be empty, absolute, contain a path
    separator or ``..``, or a NUL byte.

    Raises:
        ExperimentError: ``name`` is not such a name (the value is in the message).
    """
    if not isinstance(name, str):
        raise ExperimentError(f"[sweep] name must be a string, got {shown(name)}", "name")
    bad = (
        not name.strip()
        or name in (".", "..")
        or ".." in name
        or "/" in name
        or "\\" in name
        or (os.sep in name)
        or (os.altsep is not None and os.altsep in name)
        or "\0" in name
        or os.path.isabs(name)
        or Path(name).name != name
    )
    if bad:
        raise ExperimentError(
            f"invalid [sweep] name {shown(name)}: must be a plain file name (not empty, no path "
            "separator, no '..', not absolute); the table is written as <out>/<name>.csv",
            "name",
        )
    return name
