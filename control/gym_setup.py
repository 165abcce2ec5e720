"""The run of a Gymnasium environment, built through the one configuration.

:class:`snake_control.gym_env.PathFollowingEnv` takes a
:class:`snake_control.config.RunConfig` (default :data:`~snake_control.config.PAPER`)
for everything a run of the project has: the robot, the plant's environment, the
controller's model, the gait's delta and the tracking gains, the guidance and its path,
the initial state and the solver. Its keyword shortcuts (``design``, ``environment``,
``path``, ``delta``, ``tracking``, ``method``, ``rtol``, ``atol``) are dotted-key changes
of that configuration, so the environment's plant, model and path are those of
``snake-pin simulate``, a sweep row and :func:`snake_control.config.run` for the same
configuration. Two escape hatches stay outside the tree: an
:class:`snake_pin.environments.Environment` instance (replaces the plant's environment)
and a duck-typed guidance object (any object with ``cross_track_error(p)``,
``along_track(p)`` and ``terms(p, p_dot)``).

This module also holds the argument checks of the environment (:func:`number`,
:func:`positive`, :func:`nonnegative`, :func:`check_initial_state`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

import snake_pin
from snake_pin import Snake, SnakeDesign
from snake_pin.checks import nonnegative_number, positive_number, real_number
from snake_pin.environments import Environment
from snake_pin.errors import StateError

from .config import PAPER, Run, RunConfig, build_run
from .errors import ExperimentError, GymEnvError, PathError
from .joint_tracking import JointTracking
from .paths import Line, Path

__all__ = ["GymRun", "check_initial_state", "gym_run", "nonnegative", "number", "positive"]

#: The guidance methods a duck-typed path object needs.
GUIDANCE_METHODS = ("cross_track_error", "along_track", "terms")


def _error(name: str):
    """The error factory of the checks: GymEnvError naming the parameter ``name``."""
    return lambda message: GymEnvError(message, name)


def number(name: str, value, unit: str) -> float:
    """``value`` as a real float, or GymEnvError naming ``name`` (bools and strings refused)."""
    return real_number(name, value, unit, _error(name))


def positive(name: str, value, unit: str, upper: float = math.inf) -> float:
    """A finite number in (0, upper], or GymEnvError naming ``name``."""
    return positive_number(name, value, unit, upper, error=_error(name))


def nonnegative(name: str, value, unit: str) -> float:
    """A finite number >= 0, or GymEnvError naming ``name``."""
    return nonnegative_number(name, value, unit, error=_error(name))


def check_initial_state(value, size: int) -> tuple[np.ndarray, np.ndarray]:
    """``(x0, xdot0)`` as two checked vectors of ``size``, or GymEnvError("initial_state")."""
    try:
        x0, xdot0 = value
    except (TypeError, ValueError):
        raise GymEnvError(
            f"initial_state must be (x0, xdot0), two vectors of {size} numbers, got {value!r}",
            "initial_state",
        ) from None
    try:
        return (
            snake_pin.state.check_vector(x0, size, "initial_state x0").copy(),
            snake_pin.state.check_vector(xdot0, size, "initial_state xdot0").copy(),
        )
    except StateError as exc:
        raise GymEnvError(str(exc), "initial_state") from None


class GymRun(NamedTuple):
    """What an environment steps: the configuration's run, with the escape hatches applied.

    Attributes:
        run: The configuration built (:func:`snake_control.config.build_run`): its plant,
            the controller's model, the path-following controller and x0.
        plant: The simulated robot (``run.plant``, or with the Environment instance given).
        guidance: The guidance the observation and reward measure against (the
            configuration's, or the duck-typed object given).
    """

    run: Run
    plant: Snake
    guidance: Any


def _path_change(path) -> dict:
    """The dotted-key change of the ``path`` shortcut (empty for None or a duck object)."""
    if path is None or _is_guidance(path):
        return {}
    if isinstance(path, (Path, str)):
        return {"controller.guidance.path": path}
    if isinstance(path, Mapping):
        changes: dict = {}
        for key, value in path.items():
            if key == "look_ahead":
                changes["controller.guidance.look_ahead"] = value
            elif key == "path":
                changes["controller.guidance.path"] = value
            elif key in ("point", "direction"):
                continue
            else:
                raise PathError(f"bad straight path {dict(path)!r}: unknown key {key!r}")
        if "point" in path or "direction" in path:
            line = _line(path.get("point", (0.0, 0.0)), path.get("direction", (1.0, 0.0)))
            changes["controller.guidance.path"] = line
        return changes
    if isinstance(path, (tuple, list)) and len(path) == 2:
        return {"controller.guidance.path": _line(path[0], path[1])}
    raise PathError(
        f"path must be None (the configuration's), a Path or its text, (point, direction), a "
        f"dict of LOSGuidance arguments or an object with {', '.join(GUIDANCE_METHODS)}; got "
        f"{path!r}"
    )


def _line(point, direction) -> Line:
    try:
        return Line(point=tuple(point), direction=tuple(direction))
    except (TypeError, ValueError) as exc:
        raise PathError(
            f"bad straight path (point, direction) = {(point, direction)!r}: {exc}"
        ) from None


def _is_guidance(path) -> bool:
    return not isinstance(path, (Path, str, Mapping, tuple, list)) and all(
        callable(getattr(path, name, None)) for name in GUIDANCE_METHODS
    )


def _shortcut_changes(design, environment, delta, tracking, solver: Mapping) -> dict:
    changes: dict = {}
    if design is not None:
        changes["robot.design"] = design
    if isinstance(environment, str):
        changes["environment.kind"] = environment
    elif environment is not None and not isinstance(environment, Environment):
        raise GymEnvError(
            f"environment must be 'viscous', 'coulomb', 'water' or a "
            f"snake_pin.environments.Environment, got {environment!r}",
            "environment",
        )
    if delta is not None:
        value = number("delta", delta, "rad")
        if not math.isfinite(value):
            raise GymEnvError(f"delta must be finite [rad], got {delta}", "delta")
        changes["controller.gait.delta"] = value
    if tracking is not None:
        if not isinstance(tracking, JointTracking):
            raise GymEnvError("tracking must be a snake_control.JointTracking", "tracking")
        changes["controller.tracking.k_p"] = tracking.k_p
        changes["controller.tracking.k_d"] = tracking.k_d
    for name, value in solver.items():
        if value is not None:
            changes[f"solver.{name}"] = value
    return changes


#: The shortcut each dotted key of a change came from (for the error's parameter).
_SHORTCUT = {"robot": "design", "environment": "environment", "controller.guidance": "path",
             "controller.gait": "delta", "controller.tracking": "tracking"}  # fmt: skip


def _shortcut_of(key: str) -> str:
    for prefix, name in _SHORTCUT.items():
        if key.startswith(prefix):
            return name
    return key.rsplit(".", 1)[-1]  # solver.method -> method


def _check_supported(config: RunConfig) -> None:
    """Refuse what the environment would otherwise drop: obstacles (its steps are separate
    runs, and a run's contact state does not carry over from one to the next) and another
    controller than path following (the actions drive the joints)."""
    if config.obstacles.build() is not None:
        raise GymEnvError(
            "config: the Gymnasium environment has no obstacles (obstacles.field / "
            "obstacles.pegs are set); run a peg field with 'snake-pin simulate' or "
            "snake_control.config.run",
            "config",
        )
    if config.controller.kind != "path_following":
        raise GymEnvError(
            f"config: controller.kind must be 'path_following' in the Gymnasium environment "
            f"(its actions drive the joints), got {config.controller.kind!r}",
            "config",
        )


def gym_run(
    config: RunConfig | None,
    *,
    design: str | SnakeDesign | None = None,
    environment: str | Environment | None = None,
    path=None,
    delta: float | None = None,
    tracking: JointTracking | None = None,
    method: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
) -> GymRun:
    """Build an environment's run: ``config`` (default PAPER) with the shortcuts applied.

    Raises:
        GymEnvError: ``config`` is not a RunConfig, or a shortcut's value is refused by
            the configuration (the error names the shortcut, ``.parameter``).
        PathError: A ``path`` in none of the accepted forms.
    """
    base = PAPER if config is None else config
    if not isinstance(base, RunConfig):
        raise GymEnvError(
            f"config must be a snake_control.config.RunConfig, got {type(config).__name__}",
            "config",
        )
    solver = {"method": method, "rtol": rtol, "atol": atol}
    changes = {**_shortcut_changes(design, environment, delta, tracking, solver),
               **_path_change(path)}  # fmt: skip
    try:
        built = build_run(base.replace(changes))
    except ExperimentError as exc:
        key = getattr(exc, "parameter", None) or ""
        name = _shortcut_of(key) if key else "config"
        raise GymEnvError(f"{name}: {exc}", name) from None
    _check_supported(built.config)
    plant = built.plant
    if isinstance(environment, Environment):
        plant = plant.with_environment(environment)
    guidance = path if _is_guidance(path) else built.config.controller.guidance.build()
    return GymRun(built, plant, guidance)
