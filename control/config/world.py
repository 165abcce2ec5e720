"""The plant's environment and the controller's model: :class:`EnvironmentConfig`,
:class:`ModelConfig`.

The parameters, their units and their defaults are those of the one table
:data:`~snake_control.config.environment.ENVIRONMENT_FIELDS` (a test checks that the
fields of :class:`EnvironmentConfig` are its names); a parameter left None takes its
default there (c_t, c_n: the robot's own friction) when the environment is built.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from snake_pin import Snake
from snake_pin.environments import Environment

from ..errors import ExperimentError
from ._check import number, vector
from .environment import (
    ENVIRONMENT_FIELDS,
    check_field,
    check_kind,
    make_environment,
    model_design,
)
from .robot import RobotConfig, snake_of

__all__ = ["EnvironmentConfig", "EnvironmentNode", "ModelConfig"]

Scalar = float | tuple[float, ...] | None


class EnvironmentNode:
    """The behaviour of :class:`EnvironmentConfig` (its fields come from the table).

    Attributes:
        kind: "viscous" (the paper's (10)-(11)), "coulomb" or "water".
    """

    kind: str

    def __post_init__(self) -> None:
        check_kind("environment.kind", self.kind)
        for f in ENVIRONMENT_FIELDS:
            value, key = getattr(self, f.name), f"environment.{f.name}"
            if value is None:
                continue
            if isinstance(value, (list, tuple)) and f.name in ("c_t", "c_n"):
                value = vector(key, value, None, f.unit, nonneg=True)
            else:
                value = check_field(f, number(key, value, f.unit), key)
            object.__setattr__(self, f.name, value)

    def params(self) -> dict:
        """The parameters by name (None: the table's default)."""
        return {f.name: getattr(self, f.name) for f in ENVIRONMENT_FIELDS}

    def uses_robot_friction(self, kind: str | None = None) -> bool:
        """True when the environment ``kind`` (default its own) needs the robot's friction:
        viscous ground (the paper's) with c_t or c_n left None. (Water takes the robot's,
        zero for a URDF without ``<viscous_friction>``, as the command line always has.)"""
        kind = self.kind if kind is None else kind
        params = self.params()
        return kind == "viscous" and (params["c_t"] is None or params["c_n"] is None)

    def build(
        self,
        friction,
        kind: str | None = None,
        c_t_scale: float = 1.0,
        c_n_scale: float = 1.0,
    ) -> Environment:
        """The :class:`snake_pin.environments.Environment` (``make_environment``).

        Args:
            friction: The default (c_t, c_n) [N s/m]: the robot's (a Snake's c_t, c_n).
            kind: Another kind built from the same parameters (the model's); default own.
            c_t_scale, c_n_scale: The model's friction over the plant's.
        """
        kind = self.kind if kind is None else kind
        return make_environment(kind, self.params(), friction, c_t_scale, c_n_scale)


_ENVIRONMENT_DOC = """The plant's environment: its kind and the rows of :data:`ENVIRONMENT_FIELDS`.

Its fields are made from that table (one field per row, default None: the table's
default, c_t and c_n the robot's), so a new parameter is one row there.

Attributes:
    kind: "viscous" (the paper's (10)-(11)), "coulomb" or "water".
    c_t, c_n: Viscous friction or the water's linear drag [N s/m] (one number or one per
        link; None: the robot's).
    mu_t, mu_n: Coulomb coefficients [-]; eps: smoothing velocity [m/s].
    c_t2, c_n2: Quadratic drag [N s^2/m^2]; mu_n_added: added mass [kg];
        lambda_1 [kg m^2], lambda_2 [N m s], lambda_3 [N m s^2]: fluid torques;
        current_x, current_y: the water's current [m/s] (and any other row of the table).

A parameter the kind does not use is kept as given and ignored (a sweep may change the
kind later); each given value is validated by its environment class.

Example:
    >>> EnvironmentConfig(kind="coulomb", mu_t=0.08).mu_t
    0.08
"""

#: The environment node: a frozen dataclass whose fields are ``kind`` and the rows of
#: :data:`ENVIRONMENT_FIELDS` (see :class:`EnvironmentNode` for its methods).
EnvironmentConfig = dataclasses.make_dataclass(
    "EnvironmentConfig",
    [("kind", str, dataclasses.field(default="viscous"))]
    + [(f.name, Scalar, dataclasses.field(default=None)) for f in ENVIRONMENT_FIELDS],
    bases=(EnvironmentNode,),
    frozen=True,
    namespace={"__doc__": _ENVIRONMENT_DOC, "__module__": __name__},
)


@dataclass(frozen=True)
class ModelConfig:
    """The controller's model of the robot: the plant unless it differs.

    Attributes:
        environment: The kind of environment the model assumes, built from the plant's
            parameters (None: the plant's kind).
        mass_scale: The model's link masses and link inertias over the plant's (> 0).
        c_t_scale, c_n_scale: The model's tangential / normal friction over the plant's
            (> 0): c_t, c_n on viscous ground; mu_t, mu_n on Coulomb ground; c_t, c_n,
            c_t2, c_n2 in water.
    """

    environment: str | None = None
    mass_scale: float = 1.0
    c_t_scale: float = 1.0
    c_n_scale: float = 1.0

    def __post_init__(self) -> None:
        check_kind("model.environment", self.environment, optional=True)
        for name in ("mass_scale", "c_t_scale", "c_n_scale"):
            object.__setattr__(
                self, name, number(f"model.{name}", getattr(self, name), positive=True)
            )

    def exact(self, plant_kind: str) -> bool:
        """True when the model is the plant (no error) for a plant of ``plant_kind``."""
        return (
            self.environment in (None, plant_kind)
            and self.mass_scale == 1.0
            and self.c_t_scale == 1.0
            and self.c_n_scale == 1.0
        )

    def build(
        self,
        robot: RobotConfig,
        environment: EnvironmentNode,
        plant: Snake,
        need_friction: bool = True,
    ) -> Snake:
        """The controller's model: ``plant`` itself when exact, else the robot (masses and
        inertias scaled) in the model's environment (friction scaled), built once per
        process.

        Raises:
            ExperimentError: ``mass_scale`` != 1 for a URDF robot, or a scaled design
                that is not valid.
        """
        if self.exact(environment.kind):
            return plant
        kind = self.environment or environment.kind
        friction = robot.friction(need_friction)
        env = environment.build(friction, kind, self.c_t_scale, self.c_n_scale)
        if self.mass_scale == 1.0:
            return robot.build(env, need_friction)
        design = robot.snake_design()
        if design is None:
            raise ExperimentError(
                "model.mass_scale applies to a design robot only (a URDF's masses are kept)",
                "model.mass_scale",
            )
        return snake_of(model_design(design, self.mass_scale, "model.mass_scale"), env)
