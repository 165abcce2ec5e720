"""The names of a sweep: the configuration's dotted keys, and the table's columns from them.

Sweep files (``[base]``, ``[grid]``, ``[[runs]]``) and grid axes name a run's parameters by
their dotted keys in the configuration tree (``controller.gait.alpha``,
``environment.current_y``; :meth:`snake_control.config.RunConfig.keys`), plus the two
measurement parameters of a row, ``metrics.settle_time`` and ``metrics.path_tolerance``,
which are not part of the run. Angles may be given in degrees with ``_deg``
(``controller.gait.alpha_deg``). An old flat name (``alpha``, ``k_theta_p``) is refused
with its dotted key (:func:`spec_names` with ``strict=True``).

Every leaf of the tree is a sweep's parameter except those of :data:`REFUSED_KEYS` (refused
with the reason). The leaves a :class:`~snake_control.experiments.RunSpec` has a flat field
for are :data:`SPEC_KEYS`; every other one (:data:`LEAF_KEYS`: the obstacles, the
controller's kind, the obstacle-aided and serpenoid controllers, ``robot.head``,
``robot.c_t``, ...) it holds by its dotted key (``RunSpec.leaves``), so a leaf added to the
tree is sweepable with no edit here.

The parameter columns of a results table are the configuration's sweepable leaves, in tree
order (:data:`PARAMETER_COLUMNS`): a leaf added to the tree is a column with no edit to a
column list. A
2-vector leaf (``start.p0``) is two columns ``start.p0_x``, ``start.p0_y``; a longer or
variable one (``start.q0``) is JSON text; text leaves are string columns, whole-number
leaves ``Int64`` (:data:`LEAF_KINDS`); a leaf of :data:`LEAF_KEYS` that may be a tuple
(``obstacles.pegs``, ``robot.c_t``) is JSON text (:data:`JSON_KEYS`).
"""

from __future__ import annotations

from collections.abc import Mapping

from ..config import OLD_KEYS, PAPER
from ..config.flat import nearest_keys
from ..errors import ExperimentError, OldKeyError
from .values import shown

__all__ = [
    "DEGREE_KEYS",
    "JSON_KEYS",
    "LEAF_KEYS",
    "LEAF_KINDS",
    "MEASURED_KEYS",
    "PARAMETER_COLUMNS",
    "REFUSED_KEYS",
    "SPEC_KEYS",
    "SPLIT_COLUMNS",
    "dotted_name",
    "flatten_tables",
    "leaf_value",
    "spec_names",
]

#: The measurement parameters of a row (not part of the run): dotted key -> RunSpec field.
MEASURED_KEYS = {"metrics.settle_time": "settle_time", "metrics.path_tolerance": "path_tolerance"}

_ALIASES = ("p0_x", "p0_y", "alpha_deg", "delta_deg", "theta_n0_deg")

#: Dotted key -> the RunSpec field it sets: every configuration leaf a sweep can change,
#: then the measurement parameters.
SPEC_KEYS: dict[str, str] = {
    **{key: name for name, key in OLD_KEYS.items() if name not in _ALIASES},
    **MEASURED_KEYS,
}

#: The leaves a sweep refuses, and why (an ExperimentError naming the key and the reason).
REFUSED_KEYS: dict[str, str] = {
    "robot.urdf": "a sweep's robot is robot.design (a shipped name, erd:NAME or a "
    "SnakeDesign); run a URDF with snake_control.config.run",
}

#: The configuration's leaves a RunSpec holds by dotted key (``RunSpec.leaves``), in tree
#: order: every leaf neither in SPEC_KEYS nor refused.
LEAF_KEYS: tuple[str, ...] = tuple(
    k for k in PAPER.keys() if k not in SPEC_KEYS and k not in REFUSED_KEYS
)

#: Angles in degrees: ``<key>_deg`` -> the dotted key in radians.
DEGREE_KEYS = {
    f"{OLD_KEYS[name[:-4]]}_deg": OLD_KEYS[name[:-4]]
    for name in ("alpha_deg", "delta_deg", "theta_n0_deg")
}

#: A 2-vector leaf and its two columns (a row's form; also accepted as input).
SPLIT_COLUMNS = {"start.p0": ("start.p0_x", "start.p0_y")}

_FLAT_OF = {v: k for k, v in SPEC_KEYS.items()}


def _annotation(key: str) -> str:
    """The dataclass field type of a leaf, as text."""
    from dataclasses import fields

    node = PAPER
    *path, leaf = key.split(".")
    for name in path:
        node = getattr(node, name)
    return str(next(f.type for f in fields(node) if f.name == leaf))


#: The leaves of LEAF_KEYS that may be a tuple: JSON text in a row (and accepted as such).
JSON_KEYS = frozenset(k for k in LEAF_KEYS if "tuple" in _annotation(k))


#: The flags of LEAF_KEYS: 0/1 float columns in a row, like ``controller.guidance.loop``.
_BOOL_KEYS = frozenset(k for k in LEAF_KEYS if "bool" in _annotation(k))


def _kind_of(key: str) -> str:
    """The column kind of a leaf ("str", "int" or "float"), from its dataclass field type."""
    annotation = _annotation(key)
    if key in JSON_KEYS or "str" in annotation or annotation.startswith("tuple[float, ...]"):
        return "str"  # text, or a variable-length vector as JSON text
    if "int" in annotation and "float" not in annotation:
        return "int"
    return "float"


def _columns() -> tuple[str, ...]:
    out: list[str] = []
    for key in PAPER.keys():
        if key in REFUSED_KEYS:
            continue
        out.extend(SPLIT_COLUMNS.get(key, (key,)))
    return (*out, *MEASURED_KEYS)


#: The parameter columns of a row: the sweepable leaves in tree order, then the measured.
PARAMETER_COLUMNS: tuple[str, ...] = _columns()

#: Column kind of each parameter column: "str", "int" or "float".
LEAF_KINDS: dict[str, str] = {
    c: (
        "float"
        if c not in SPEC_KEYS and c not in LEAF_KEYS
        else "float"
        if c in MEASURED_KEYS
        else _kind_of(c)
    )
    for c in PARAMETER_COLUMNS
}


def leaf_value(key: str, value):
    """A value of a leaf of :data:`LEAF_KEYS` as the tree takes it: JSON text of a
    :data:`JSON_KEYS` leaf (a row's form) parsed, a flag's 0.0/1.0 as False/True, a pandas
    NaN as None (the default)."""
    import json
    import math

    if isinstance(value, float) and math.isnan(value):
        return None
    if key in _BOOL_KEYS and isinstance(value, float) and value in (0.0, 1.0):
        return bool(value)  # a row's 0/1 column
    if key in JSON_KEYS and isinstance(value, str):
        try:
            return json.loads(value)
        except ValueError:
            raise ExperimentError(
                f"{key} must be JSON text or a value, got {shown(value)}", key
            ) from None
    return value


def _refuse(key, where: str) -> None:
    if not isinstance(key, str):
        raise ExperimentError(f"parameter names must be strings, got {shown(key)}")
    if key in OLD_KEYS or key in _FLAT_OF:
        dotted = dotted_name(key)
        raise OldKeyError(
            f"{shown(key)} in {where} is an old flat name: its dotted key is {dotted!r}",
            key,
            dotted,
        )
    valid = [*SPEC_KEYS, *LEAF_KEYS, *DEGREE_KEYS, *SPLIT_COLUMNS["start.p0"]]
    if key in REFUSED_KEYS:
        raise ExperimentError(
            f"{shown(key)} in {where} is a configuration key a sweep cannot change: "
            f"{REFUSED_KEYS[key]}",
            key,
        )
    near = nearest_keys(key, valid)
    hint = f"; nearest: {', '.join(near)}" if near else ""
    raise ExperimentError(f"unknown parameter {shown(key)} in {where}{hint}", key)


def spec_names(values: Mapping, *, strict: bool, where: str = "the sweep") -> dict:
    """``values`` with dotted keys turned into the names :meth:`RunSpec.from_dict` takes.

    ``start.p0_x``/``start.p0_y`` become ``p0_x``/``p0_y``, ``<key>_deg`` the field's
    ``_deg`` alias; a key of :data:`LEAF_KEYS` stays as it is (``RunSpec.leaves``).
    With ``strict`` (sweep files and grid axes), any other name is refused:
    an old flat name with its dotted key, an unknown one with the nearest valid keys.
    Without it (Python mappings, table rows), flat names pass through unchanged; an
    unknown dotted key is refused either way (naming the nearest dotted keys).

    Raises:
        ExperimentError: A refused name (``.parameter`` is the name as given).
    """
    out: dict = {}
    for key, value in values.items():
        if key in SPEC_KEYS:
            name = SPEC_KEYS[key]
        elif key in DEGREE_KEYS:
            name = f"{SPEC_KEYS[DEGREE_KEYS[key]]}_deg"
        elif key in SPLIT_COLUMNS["start.p0"]:
            name = key.rsplit(".", 1)[1]
        elif key in LEAF_KEYS:
            name = key  # held by RunSpec.leaves under its dotted key
        elif strict or (isinstance(key, str) and "." in key):
            _refuse(key, where)  # a dotted key mistyped: the nearest dotted keys
        else:
            name = key
        if name in out:
            raise ExperimentError(f"parameter {key!r} given twice", key)
        out[name] = value
    return out


def dotted_name(name: str) -> str:
    """The dotted key (or row column) of a RunSpec field or alias name (itself if none)."""
    if name in ("p0_x", "p0_y"):
        return f"start.{name}"
    if name.endswith("_deg") and name[:-4] in _FLAT_OF:
        return f"{_FLAT_OF[name[:-4]]}_deg"
    return _FLAT_OF.get(name, name)


def flatten_tables(values: Mapping, prefix: str = "") -> dict:
    """TOML's nested tables as dotted keys: ``controller.gait.alpha = 0.5`` (unquoted, a
    table ``{"controller": {"gait": {"alpha": 0.5}}}``) is ``{"controller.gait.alpha":
    0.5}``, as the quoted ``"controller.gait.alpha" = 0.5``. A table at a leaf's key (a
    design given as a table) is kept as that leaf's value."""
    out: dict = {}
    for key, value in values.items():
        if not isinstance(key, str):
            raise ExperimentError(f"parameter names must be strings, got {shown(key)}")
        full = prefix + key
        leaf = full in SPEC_KEYS or full in LEAF_KEYS
        if isinstance(value, Mapping) and not leaf and "," not in key:
            out.update(flatten_tables(value, full + "."))
        else:
            out[full] = value
    return out
