"""Many runs at once: parameter grids, lists of runs and TOML sweep files.

:func:`grid` builds the cartesian product of parameter axes, :func:`from_list`
one spec per mapping, :func:`sweep_specs` both from a parsed sweep description
and :func:`read_sweep` reads that description from a TOML file.
"""

from __future__ import annotations

import itertools
import os
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from snake_pin.errors import ExperimentError

from .spec import ANGLE_ALIASES, RunSpec, as_base

__all__ = ["from_list", "grid", "read_sweep", "sweep_name", "sweep_specs"]


def _known(name: str) -> str:
    valid = set(RunSpec.parameter_names()) | set(ANGLE_ALIASES) | {"p0_x", "p0_y"}
    if name not in valid:
        raise ExperimentError(
            f"unknown parameter {name!r} in grid; valid: {', '.join(sorted(valid))}", name
        )
    return ANGLE_ALIASES.get(name, name)


def grid(base: RunSpec | Mapping | None = None, /, **axes) -> list[RunSpec]:
    """The cartesian product of parameter axes, the other parameters from ``base``.

    Axes are lists of values; the first axis varies slowest (like
    ``itertools.product``). Several parameters swept together share one axis
    whose name joins them with commas; each value is then one number for all
    of them or one value per name, e.g.
    ``grid(**{"k_theta_p,k_theta_d": [50, 500]})`` sets both gains equal.

    Args:
        base: A :class:`RunSpec` or a mapping of parameters (default: the defaults).
        **axes: Parameter name (or comma-joined names, or a ``_deg`` alias) ->
            list of values.

    Returns:
        One :class:`RunSpec` per combination; ``[base]`` if no axes are given.

    Raises:
        ExperimentError: An unknown parameter (named), a parameter in two axes,
            an axis that is not a non-empty list, or an invalid value.

    Example:
        >>> specs = grid(alpha_deg=[20, 30], omega=[1.0, 2.0, 3.0])
        >>> len(specs)
        6
    """
    base = as_base(base)
    names_per_axis: list[tuple[str, ...]] = []
    values_per_axis: list[list] = []
    seen: dict[str, str] = {}
    for key, values in axes.items():
        names = tuple(n.strip() for n in key.split(","))
        for n in names:
            target = _known(n)
            if target in seen:
                raise ExperimentError(
                    f"parameter {n!r} appears in two axes ({seen[target]!r} and {key!r})", n
                )
            seen[target] = key
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise ExperimentError(
                f"grid axis {key!r} must be a non-empty list of values, got {values!r}", names[0]
            )
        names_per_axis.append(names)
        values_per_axis.append(list(values))
    specs = []
    for combo in itertools.product(*values_per_axis):
        changes = {}
        for names, value in zip(names_per_axis, combo, strict=True):
            if len(names) == 1:
                changes[names[0]] = value
            elif isinstance(value, Sequence) and not isinstance(value, str):
                if len(value) != len(names):
                    raise ExperimentError(
                        f"axis {','.join(names)!r}: value {value!r} needs {len(names)} entries",
                        names[0],
                    )
                changes.update(zip(names, value, strict=True))
            else:
                changes.update(dict.fromkeys(names, value))
        specs.append(RunSpec.from_dict(changes, base=base))
    return specs


def from_list(
    items: Iterable[Mapping | RunSpec], base: RunSpec | Mapping | None = None
) -> list[RunSpec]:
    """One :class:`RunSpec` per mapping of parameters, the others from ``base``.

    Raises:
        ExperimentError: An unknown parameter (named) or an invalid value.
    """
    base = as_base(base)
    out = []
    for item in items:
        out.append(item if isinstance(item, RunSpec) else RunSpec.from_dict(item, base=base))
    return out


_SWEEP_TABLES = ("sweep", "base", "grid", "runs")
_SWEEP_KEYS = ("name", "description")


def sweep_specs(config: Mapping) -> list[RunSpec]:
    """Specs of a sweep description (the parsed TOML of :func:`read_sweep`).

    ``config`` may have: ``base`` (parameters shared by all runs), ``grid``
    (axes, see :func:`grid`), ``runs`` (a list of parameter tables, each over
    ``base``) and ``sweep`` (``name``, ``description``). The runs of ``grid``
    come first, then those of ``runs``; with neither, the single ``base`` run.

    Raises:
        ExperimentError: Unknown table or key, unknown parameter (named), bad value.
    """
    if not isinstance(config, Mapping):
        raise ExperimentError(f"a sweep description must be a table, got {config!r}")
    for key in config:
        if key not in _SWEEP_TABLES:
            raise ExperimentError(
                f"unknown sweep table {key!r}; valid: {', '.join(_SWEEP_TABLES)}", key
            )
    if not isinstance(config.get("sweep", {}), Mapping):
        raise ExperimentError("[sweep] must be a table (name, description)", "sweep")
    for key in config.get("sweep", {}):
        if key not in _SWEEP_KEYS:
            raise ExperimentError(
                f"unknown key {key!r} in [sweep]; valid: {', '.join(_SWEEP_KEYS)}", key
            )
    base = RunSpec.from_dict(config.get("base", {}))
    specs: list[RunSpec] = []
    axes = config.get("grid")
    if axes is not None:
        if not isinstance(axes, Mapping):
            raise ExperimentError("[grid] must be a table of axes", "grid")
        specs += grid(base, **dict(axes))
    runs = config.get("runs")
    if runs is not None:
        if not isinstance(runs, Sequence) or isinstance(runs, str):
            raise ExperimentError("runs must be an array of tables ([[runs]])", "runs")
        specs += from_list(runs, base)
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
    except tomllib.TOMLDecodeError as exc:
        raise ExperimentError(f"invalid TOML: {exc}") from None


def read_sweep(path: str | os.PathLike) -> tuple[str, list[RunSpec]]:
    """Read a sweep TOML file: ``[sweep]`` (name, description), ``[base]``, ``[grid]``,
    ``[[runs]]``; see :func:`sweep_specs`.

    Returns:
        (name, specs): the ``[sweep]`` name (default: the file's stem) and the runs.

    Raises:
        ExperimentError: Unreadable or invalid file, unknown parameter (named), a
            ``[sweep] name`` that is not a plain file name (see :func:`sweep_name`),
            or Python 3.10 without ``tomli``.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ExperimentError(f"cannot read sweep file {path}: {exc}") from None
    try:
        config = _toml_loads(text)
        specs = sweep_specs(config)
    except ExperimentError as exc:
        raise ExperimentError(f"{path}: {exc}", exc.parameter) from None
    sweep = config.get("sweep", {})
    name = sweep_name(sweep["name"]) if "name" in sweep else path.stem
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
        raise ExperimentError(f"[sweep] name must be a string, got {name!r}", "name")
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
            f"invalid [sweep] name {name!r}: must be a plain file name (not empty, no path "
            "separator, no '..', not absolute); the table is written as <out>/<name>.csv",
            "name",
        )
    return name
