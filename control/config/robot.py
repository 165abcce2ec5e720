"""The robot of a run: :class:`RobotConfig`, and the per-process cache of its Snakes.

Each process builds each robot's Pinocchio model once (:func:`snake_of`): a Snake is kept
per (robot, environment), keyed by the canonical JSON of the design (or the URDF file's
path, size and modification time) and of the environment's ``describe()``; the same robot
in another environment reuses its Pinocchio model (``Snake.with_environment``).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from snake_pin import Snake, SnakeDesign, get_design
from snake_pin.designs import ERD_PREFIX
from snake_pin.environments import Environment
from snake_pin.errors import FrictionError, SnakePinError

from ..errors import ExperimentError
from ._check import choice, number, shown, vector

__all__ = ["RobotConfig", "design_json", "snake_of"]

#: Snakes built in this process, keyed by the JSON of their robot and environment;
#: _BASES: one per robot (the Pinocchio model its Snakes share).
_SNAKES: dict[str, Snake] = {}
_BASES: dict[str, Snake] = {}


def design_json(design: SnakeDesign) -> dict:
    """A design as the JSON-friendly ``{"snake_design": {...}}`` of rows, run_ids and keys."""
    return {"snake_design": dataclasses.asdict(design)}


def _cached(robot_key: str, make: Callable[[], Snake], environment: Environment | None) -> Snake:
    base = _BASES.get(robot_key)
    if base is None:
        base = _BASES[robot_key] = make()
    if environment is None:
        return base
    key = json.dumps([robot_key, environment.describe()], sort_keys=True)
    snake = _SNAKES.get(key)
    if snake is None:
        snake = _SNAKES[key] = base.with_environment(environment)
    return snake


def snake_of(design: SnakeDesign, environment: Environment | None = None) -> Snake:
    """The Snake of ``design`` in ``environment`` (None: the design's viscous ground),
    built once per process."""
    key = json.dumps(design_json(design), sort_keys=True)
    return _cached(key, lambda: Snake.from_design(design), environment)


def _coerce_design(value):
    """A shipped name, ``erd:NAME``, a SnakeDesign, or its JSON text / mapping."""
    if value is None or isinstance(value, SnakeDesign):
        return value
    if isinstance(value, str) and value.lstrip().startswith("{"):
        try:
            value = json.loads(value)
        except ValueError as exc:
            raise ExperimentError(f"robot.design: invalid JSON: {exc}", "robot.design") from None
    if isinstance(value, Mapping):
        data = value.get("snake_design", value)
        try:
            return SnakeDesign(**data)
        except (TypeError, SnakePinError) as exc:
            raise ExperimentError(f"invalid robot.design: {exc}", "robot.design") from None
    if isinstance(value, str):
        if not value.startswith(ERD_PREFIX):
            try:
                get_design(value)
            except SnakePinError as exc:
                raise ExperimentError(f"invalid robot.design: {exc}", "robot.design") from None
        return value
    raise ExperimentError(
        "robot.design must be a shipped design name, erd:NAME or a SnakeDesign, got "
        + shown(value),
        "robot.design",
    )


def _friction(key: str, value):
    if value is None:
        return None
    if isinstance(value, (list, tuple)):
        return vector(key, value, None, "N s/m", nonneg=True)
    return number(key, value, "N s/m", nonneg=True)


@dataclass(frozen=True)
class RobotConfig:
    """The robot: a shipped design, a :class:`snake_pin.SnakeDesign` or a URDF file.

    Attributes:
        design: A shipped design name (``"paper"``, ...), ``"erd:NAME"`` (a URDF of
            example-robot-data) or a SnakeDesign (also as its JSON text); None with ``urdf``.
        urdf: A URDF file's path (then ``design`` must be None).
        head: Which end of a URDF chain is the head, "tip" or "root" ("tip" for a design).
        c_t, c_n: The robot's own viscous friction [N s/m] (one number or one per link,
            tail first), overriding the design's or the URDF's; the default of
            ``environment.c_t``/``environment.c_n``.
    """

    design: str | SnakeDesign | None = "paper"
    urdf: str | None = None
    head: str = "tip"
    c_t: float | tuple[float, ...] | None = None  # [N s/m]
    c_n: float | tuple[float, ...] | None = None  # [N s/m]

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "design", _coerce_design(self.design))
        if self.urdf is not None:
            if not isinstance(self.urdf, (str, os.PathLike)):
                raise ExperimentError(
                    f"robot.urdf must be a file path, got {shown(self.urdf)}", "robot.urdf"
                )
            set_(self, "urdf", os.fspath(self.urdf))
            if self.design is not None:
                raise ExperimentError(
                    f"robot.urdf={shown(self.urdf)} and robot.design={shown(self.design)}: "
                    "give one (set robot.design to None for a URDF file)",
                    "robot.urdf",
                )
        elif self.design is None:
            raise ExperimentError("robot.design or robot.urdf must be given", "robot.design")
        set_(self, "head", choice("robot.head", self.head, ("tip", "root")))
        if self.head != "tip" and self.snake_design() is not None:
            raise ExperimentError(
                "robot.head='root' applies to a URDF only (a design's head is its last link)",
                "robot.head",
            )
        set_(self, "c_t", _friction("robot.c_t", self.c_t))
        set_(self, "c_n", _friction("robot.c_n", self.c_n))
        if self.snake_design() is not None:  # per-link friction of the right length etc.
            self.snake_design()

    def snake_design(self) -> SnakeDesign | None:
        """The SnakeDesign of the robot (friction overrides applied); None for a URDF."""
        d = self.design
        if d is None or (isinstance(d, str) and d.startswith(ERD_PREFIX)):
            return None
        design = d if isinstance(d, SnakeDesign) else get_design(d)
        friction = {k: v for k, v in (("c_t", self.c_t), ("c_n", self.c_n)) if v is not None}
        if not friction:
            return design
        try:
            return design.replace(**friction)
        except SnakePinError as exc:
            raise ExperimentError(f"invalid robot friction: {exc}", "robot.c_t") from None

    @property
    def n_links(self) -> int | None:
        """N of a design robot (None for a URDF, known once loaded)."""
        d = self.snake_design()
        return None if d is None else d.n_links

    def friction(self, need_friction: bool = True):
        """The robot's own friction, the default of an environment's c_t and c_n: its
        SnakeDesign (per-link c_t, c_n) or, for a URDF, the loaded robot's (c_t, c_n)."""
        design = self.snake_design()
        if design is not None:
            return design
        base = self.build(None, need_friction)
        return tuple(base.c_t), tuple(base.c_n)

    def _urdf_path(self) -> str:
        if self.urdf is not None:
            return self.urdf
        from snake_pin.designs import erd_urdf_path

        name = str(self.design)  # an erd: name (snake_design() is None)
        return str(erd_urdf_path(name[len(ERD_PREFIX) :]))

    def _urdf_key(self, path: str) -> str:
        try:
            st = os.stat(path)
            stamp = [os.path.realpath(path), st.st_size, st.st_mtime_ns]
        except OSError:
            stamp = [path]  # Snake.from_urdf reports the missing file
        return json.dumps(["urdf", stamp, self.head, self.c_t, self.c_n])

    def build(self, environment: Environment | None = None, need_friction: bool = True) -> Snake:
        """The robot's :class:`snake_pin.Snake` in ``environment`` (None: its own viscous
        ground), built once per process.

        Args:
            environment: The forces on its links.
            need_friction: False when ``environment`` does not use the robot's own friction
                (a URDF without ``<viscous_friction>`` then loads with zero friction).
        """
        design = self.snake_design()
        if design is not None:
            return snake_of(design, environment)
        path = self._urdf_path()

        def make() -> Snake:
            try:
                return Snake.from_urdf(path, c_t=self.c_t, c_n=self.c_n, head=self.head)
            except FrictionError:
                if need_friction or self.c_t is not None or self.c_n is not None:
                    raise
                return Snake.from_urdf(path, c_t=0.0, c_n=0.0, head=self.head)

        key = self._urdf_key(path) + ("" if need_friction else "+nofriction")
        return _cached(key, make, environment)
