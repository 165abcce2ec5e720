"""Dotted keys of the configuration tree: flatten, rebuild, and the table of old flat keys.

A leaf is named by the path of field names from the root, joined by dots
(``controller.gait.alpha``). :func:`from_flat` rebuilds only the nodes whose leaves change,
each through its own constructor (so through its own validation); an error of a node the
tree reuses from the controllers (gait, tracking, heading) is re-raised naming the dotted
key. :data:`OLD_KEYS` maps the flat names of a :class:`~snake_control.experiments.RunSpec`
to the dotted keys: the one table the old names are translated with.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Mapping

from snake_pin import SnakeDesign
from snake_pin.errors import SnakePinError

from ..errors import ExperimentError
from ..gaits import LateralUndulation
from ..heading import HeadingController
from ..joint_pd import JointPD, SerpenoidPD
from ..joint_tracking import JointTracking
from ..obstacle_aided import JamDetection, JamResolution, LeaderFollower
from ..paths import Path
from ._check import renamed, shown
from .controller import ControllerConfig, GuidanceConfig
from .environment import ENVIRONMENT_FIELDS
from .obstacle_controller import ObstacleAidedConfig
from .obstacles import ObstaclesConfig
from .robot import RobotConfig, design_json
from .world import EnvironmentConfig, ModelConfig

__all__ = ["OLD_KEYS", "from_flat", "from_old", "jsonable", "nearest_keys", "to_flat"]

#: The flat RunSpec names (and row columns) and the dotted key of each.
OLD_KEYS: dict[str, str] = {
    "design": "robot.design",
    "k_p": "controller.tracking.k_p",
    "k_d": "controller.tracking.k_d",
    "k_theta_p": "controller.heading.k_theta_p",
    "k_theta_d": "controller.heading.k_theta_d",
    "alpha": "controller.gait.alpha",
    "omega": "controller.gait.omega",
    "delta": "controller.gait.delta",
    "look_ahead": "controller.guidance.look_ahead",
    "path": "controller.guidance.path",
    "guidance": "controller.guidance.kind",
    "sigma": "controller.guidance.sigma",
    "accept_radius": "controller.guidance.accept_radius",
    "loop": "controller.guidance.loop",
    "theta_n0": "start.theta_n0",
    "p0": "start.p0",
    "p0_x": "start.p0",
    "p0_y": "start.p0",
    "q0": "start.q0",
    "t_final": "solver.t_final",
    "dt_sample": "solver.dt_sample",
    "method": "solver.method",
    "rtol": "solver.rtol",
    "atol": "solver.atol",
    "max_rhs": "solver.max_rhs",
    "environment": "environment.kind",
    **{f.name: f"environment.{f.name}" for f in ENVIRONMENT_FIELDS},
    "model_environment": "model.environment",
    "model_c_t_scale": "model.c_t_scale",
    "model_c_n_scale": "model.c_n_scale",
    "model_mass_scale": "model.mass_scale",
    "alpha_deg": "controller.gait.alpha",
    "delta_deg": "controller.gait.delta",
    "theta_n0_deg": "start.theta_n0",
}

#: The classes whose instances are inner nodes of the tree (every other value is a leaf:
#: numbers, text, tuples, a SnakeDesign, a Path).
_NODES = (
    RobotConfig,
    EnvironmentConfig,
    ModelConfig,
    ControllerConfig,
    LateralUndulation,
    JointTracking,
    HeadingController,
    GuidanceConfig,
    ObstacleAidedConfig,
    LeaderFollower,
    JamDetection,
    JamResolution,
    JointPD,
    SerpenoidPD,
    ObstaclesConfig,
)
#: Nodes reused from the controllers, whose errors name the bare field.
_FOREIGN = (LateralUndulation, JointTracking, HeadingController, LeaderFollower, JamDetection,
            JamResolution, JointPD, SerpenoidPD)  # fmt: skip


def _is_node(value) -> bool:
    from .tree import RunConfig, SolverConfig, StartConfig

    return isinstance(value, (*_NODES, StartConfig, SolverConfig, RunConfig))


def _leaves(node):
    return [f.name for f in dataclasses.fields(node) if f.init]


def to_flat(node, prefix: str = "") -> dict:
    """The leaves of ``node`` by dotted key, in tree order."""
    out: dict = {}
    for name in _leaves(node):
        value = getattr(node, name)
        if _is_node(value):
            out.update(to_flat(value, f"{prefix}{name}."))
        else:
            out[prefix + name] = value
    return out


def jsonable(values: Mapping) -> dict:
    """Flat values made JSON-friendly: a SnakeDesign as ``{"snake_design": ...}``, a Path
    as its ``describe()``, tuples as lists."""

    def one(v):
        if isinstance(v, SnakeDesign):
            return design_json(v)
        if isinstance(v, Path):
            return v.describe()
        if isinstance(v, tuple):
            return [one(x) for x in v]
        return v

    return {k: one(v) for k, v in values.items()}


def nearest_keys(key: str, valid) -> list[str]:
    """The valid dotted keys nearest to ``key`` (difflib, on the whole key and its leaf)."""
    valid = list(valid)
    near = difflib.get_close_matches(key, valid, n=4, cutoff=0.6)
    leaf = key.rsplit(".", 1)[-1]
    leaves = {k.rsplit(".", 1)[-1] for k in valid}
    for name in difflib.get_close_matches(leaf, leaves, n=3, cutoff=0.7):
        near += [k for k in valid if k.rsplit(".", 1)[-1] == name and k not in near]
    return near[:6]


def _check_key(key, valid) -> None:
    if not isinstance(key, str):
        raise ExperimentError(f"configuration keys must be strings, got {shown(key)}")
    if key in valid:
        return
    if key in OLD_KEYS:
        raise ExperimentError(
            f"{shown(key)} is an old flat RunSpec key: its dotted key is {OLD_KEYS[key]!r}", key
        )
    near = nearest_keys(key, valid)
    hint = f"; nearest: {', '.join(near)}" if near else ""
    raise ExperimentError(
        f"unknown configuration key {shown(key)}{hint} (RunConfig.keys() lists them all)", key
    )


def _construct(cls, prefix: str, kwargs: dict, changed: set[str]):
    try:
        return cls(**kwargs)
    except SnakePinError as exc:
        if not issubclass(cls, _FOREIGN):
            raise  # the tree's own nodes name their dotted keys
        for name in sorted(changed):  # the changed leaf its class refuses
            try:
                cls(**{name: kwargs[name]})
            except SnakePinError as one:
                raise renamed(one, prefix + name, kwargs[name]) from None
        raise renamed(exc, prefix.rstrip("."), None) from None


def _rebuild(node, prefix: str, changes: dict):
    kwargs, changed = {}, set()
    for name in _leaves(node):
        key, value = prefix + name, getattr(node, name)
        if _is_node(value):
            new = _rebuild(value, key + ".", changes)
        else:
            new = changes.get(key, value)
        if new is not value:
            changed.add(name)
        kwargs[name] = new
    if not changed:
        return node
    return _construct(type(node), prefix, kwargs, changed)


def from_flat(values: Mapping, base):
    """``base`` (a RunConfig) with the leaves of the dotted keys of ``values`` changed.

    Raises:
        ExperimentError: Not a mapping, an unknown or old key, or a bad value.
    """
    if not isinstance(values, Mapping):
        raise ExperimentError(f"expected a mapping of dotted keys, got {shown(values)}")
    valid = to_flat(base)
    for key in values:
        _check_key(key, valid)
    return _rebuild(base, "", dict(values))


def from_old(values: Mapping, base):
    """``base`` with the flat RunSpec parameters of ``values`` (their :meth:`to_dict`
    names, radians) changed, through :data:`OLD_KEYS`."""
    changes = {}
    for name, value in values.items():
        key = OLD_KEYS.get(name)
        if key is None or name.endswith("_deg") or name in ("p0_x", "p0_y"):
            raise ExperimentError(f"{shown(name)} is not a RunSpec field of the run", name)
        changes[key] = value
    return from_flat(changes, base)
