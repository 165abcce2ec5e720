"""The environment parameters of a run (the one table of their defaults) and their builders.

A run names the plant's environment ("viscous", "coulomb" or "water") and its parameters
(:data:`ENVIRONMENT_FIELDS`: ``environment.<name>`` in a
:class:`~snake_control.config.RunConfig`, the flat fields of a
:class:`~snake_control.experiments.RunSpec`), and the controller's model error as scales
(:data:`MODEL_SCALES`) and an optional model environment kind. This module is the one
place that turns those fields into :mod:`snake_pin.environments` objects and into the
design of the controller's model (``snake_control.experiments.plant`` re-exports it):

* plant: ``Snake.from_design(design, environment=plant_environment(...))``;
* model: ``Snake.from_design(model_design(...), environment=model_environment(...))``
  with

  - ``model_mass_scale`` multiplying every link mass AND link inertia (a density
    error with the geometry right, so the radius of gyration stays);
  - ``model_c_t_scale``, ``model_c_n_scale`` multiplying the model's tangential and
    normal friction: c_t, c_n on viscous ground; mu_t, mu_n on Coulomb ground
    (whose force m g mu also follows the model's masses); c_t, c_n AND the quadratic
    drag c_t2, c_n2 in water (added mass, fluid torques and the current are not scaled);
  - ``model_environment`` (None: the plant's kind) the kind of environment the model
    assumes, built from the same parameter fields (e.g. a plant in water and a model
    on viscous ground with the water's linear drag: no quadratic drag, added mass,
    fluid torque or current in the model).

Every parameter is validated by the environment class itself (a bad value raises
:class:`~snake_control.errors.ExperimentError` naming the field).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from snake_pin import SnakeDesign
from snake_pin.environments import (
    CoulombGround,
    Environment,
    IsotropicCoulombGround,
    ViscousGround,
    Water,
)
from snake_pin.errors import DesignError, ForceModelError

from ..errors import ExperimentError
from ._check import shown

__all__ = [
    "ENVIRONMENT_FIELDS",
    "ENVIRONMENT_KINDS",
    "MODEL_SCALES",
    "EnvField",
    "check_field",
    "check_kind",
    "fields_of",
    "make_environment",
    "model_design",
]

#: The kinds of environment a spec names, and the class of each.
ENVIRONMENT_KINDS = {
    "viscous": ViscousGround,
    "coulomb": CoulombGround,
    "water": Water,
    "isotropic": IsotropicCoulombGround,
}


@dataclass(frozen=True)
class EnvField:
    """One environment parameter of a spec.

    Attributes:
        name: The spec field (and row column).
        unit: Its unit.
        kinds: The environments that use it.
        default: Its value when not given (None for c_t, c_n: the design's values).
        cls_arg: The keyword of the environment class that validates it.
        help: One line for documentation and the command line.
    """

    name: str
    unit: str
    kinds: tuple[str, ...]
    default: float | None
    cls_arg: str
    help: str


#: The environment parameters of a spec, in row order.
ENVIRONMENT_FIELDS: tuple[EnvField, ...] = (
    EnvField("c_t", "N s/m", ("viscous", "water"), None, "c_t",
             "tangential viscous friction (ground) or linear drag (water); default the design's"),
    EnvField("c_n", "N s/m", ("viscous", "water"), None, "c_n",
             "normal viscous friction (ground) or linear drag (water); default the design's"),
    EnvField("mu_t", "-", ("coulomb",), 0.1, "mu_t", "tangential Coulomb friction coefficient"),
    EnvField("mu_n", "-", ("coulomb",), 0.5, "mu_n", "normal Coulomb friction coefficient"),
    EnvField("eps", "m/s", ("coulomb", "isotropic"), 1e-3, "eps",
             "smoothing velocity of the Coulomb sign: tanh(v / eps), isotropic v / hypot(v, eps)"),
    EnvField("c_t2", "N s^2/m^2", ("water",), 0.0, "c_t2", "tangential quadratic drag"),
    EnvField("c_n2", "N s^2/m^2", ("water",), 0.0, "c_n2", "normal quadratic drag"),
    EnvField("mu_n_added", "kg", ("water",), 0.0, "mu_n", "added mass along the link normal"),
    EnvField("lambda_1", "kg m^2", ("water",), 0.0, "lambda_1", "added moment of inertia"),
    EnvField("lambda_2", "N m s", ("water",), 0.0, "lambda_2", "linear fluid torque damping"),
    EnvField("lambda_3", "N m s^2", ("water",), 0.0, "lambda_3",
             "quadratic fluid torque damping"),
    EnvField("current_x", "m/s", ("water",), 0.0, "current", "current velocity, world x"),
    EnvField("current_y", "m/s", ("water",), 0.0, "current", "current velocity, world y"),
    EnvField("mu", "-", ("isotropic",), 0.3, "mu",
             "isotropic Coulomb friction coefficient of the ground (Liljeback 2010 (10)-(15))"),
)  # fmt: skip

#: The model-error scales (1.0 = the exact model) and what each multiplies.
MODEL_SCALES = {
    "model_c_t_scale": "the model's tangential friction (c_t; mu_t; c_t and c_t2 in water)",
    "model_c_n_scale": "the model's normal friction (c_n; mu_n; c_n and c_n2 in water)",
    "model_mass_scale": "the model's link masses and link inertias",
}


_DEFAULTS = {f.name: f.default for f in ENVIRONMENT_FIELDS}


def fields_of(kind: str) -> tuple[EnvField, ...]:
    """The parameter fields an environment kind uses."""
    return tuple(f for f in ENVIRONMENT_FIELDS if kind in f.kinds)


def check_kind(name: str, value, *, optional: bool = False) -> str | None:
    """``value`` if it names an environment kind (or is None and ``optional``)."""
    if value is None and optional:
        return None
    if not isinstance(value, str) or value not in ENVIRONMENT_KINDS:
        none = " or None" if optional else ""
        kinds = ", ".join(map(repr, ENVIRONMENT_KINDS))
        raise ExperimentError(f"invalid {name}={shown(value)}: one of {kinds}{none}", name)
    return value


def check_field(f: EnvField, value: float, name: str | None = None) -> float:
    """``value`` validated by its environment class; ExperimentError naming the field
    (``name``, default ``f.name``, e.g. the dotted ``environment.c_t``)."""
    name = f.name if name is None else name
    kind = f.kinds[-1]
    arg = (value, 0.0) if f.cls_arg == "current" else value
    try:
        ENVIRONMENT_KINDS[kind](**{f.cls_arg: arg})
    except ForceModelError as exc:
        message = f"invalid {name}={value!r} [{f.unit}]: {exc}"
        raise ExperimentError(message, name, str(exc)) from None
    return value


def make_environment(
    kind: str,
    params: dict,
    friction,
    c_t_scale: float = 1.0,
    c_n_scale: float = 1.0,
) -> Environment:
    """The environment ``kind`` from a spec's parameter values, friction scaled.

    Args:
        kind: "viscous", "coulomb", "water" or "isotropic" (Liljeback 2010's ground; its
            mu is scaled by ``c_t_scale``).
        params: Environment fields by name (missing or None: the default; for c_t and
            c_n the ``friction`` values). c_t and c_n may be per link (tail first).
        friction: The default (c_t, c_n) [N s/m], e.g. a design's per-link values, or a
            :class:`snake_pin.SnakeDesign` (its c_t, c_n).
        c_t_scale, c_n_scale: Multiply the tangential / normal friction (see the module).
    """
    if isinstance(friction, SnakeDesign):
        friction = (friction.c_t, friction.c_n)
    defaults = {"c_t": friction[0], "c_n": friction[1]}

    def value(name) -> Any:
        v: Any = params.get(name)
        if v is None:
            v = defaults[name] if name in defaults else _DEFAULTS[name]
        return tuple(float(x) for x in v) if np.ndim(v) == 1 else v

    def scaled(name, scale):
        v = value(name)
        return tuple(scale * x for x in v) if isinstance(v, tuple) else scale * v

    try:
        if kind == "viscous":
            return ViscousGround(c_t=scaled("c_t", c_t_scale), c_n=scaled("c_n", c_n_scale))
        if kind == "coulomb":
            return CoulombGround(
                mu_t=scaled("mu_t", c_t_scale), mu_n=scaled("mu_n", c_n_scale), eps=value("eps")
            )
        if kind == "isotropic":
            return IsotropicCoulombGround(mu=scaled("mu", c_t_scale), eps=value("eps"))
        if kind == "water":
            return Water(
                c_t=scaled("c_t", c_t_scale),
                c_n=scaled("c_n", c_n_scale),
                c_t2=scaled("c_t2", c_t_scale),
                c_n2=scaled("c_n2", c_n_scale),
                mu_n=value("mu_n_added"),
                lambda_1=value("lambda_1"),
                lambda_2=value("lambda_2"),
                lambda_3=value("lambda_3"),
                current=(value("current_x"), value("current_y")),
            )
    except ForceModelError as exc:  # e.g. a per-link c_t of the wrong length
        message = f"invalid {kind} environment: {exc}"
        raise ExperimentError(message, "environment", str(exc)) from None
    raise ExperimentError(f"unknown environment {shown(kind)}", "environment")


def model_design(
    design: SnakeDesign, mass_scale: float, name: str = "model_mass_scale"
) -> SnakeDesign:
    """The controller model's design: link masses and inertias times ``mass_scale``
    (an invalid result raises ExperimentError naming ``name``)."""
    if mass_scale == 1.0:
        return design
    try:
        return design.replace(
            link_mass=tuple(mass_scale * m for m in design.link_mass),
            link_inertia=tuple(mass_scale * j for j in design.link_inertia),
            name=f"{design.name}_mass_x{mass_scale:g}",
        )
    except DesignError as exc:
        raise ExperimentError(
            f"invalid {name}={mass_scale!r}: the model's design: {exc}",
            name,
        ) from None
