"""Controllers for snake_pin: the gait, joint tracking, heading compensator and LOS
guidance of Rezapour et al. (2014), and their stability analysis.

Import name ``snake_control`` (the folder ``control/`` of the repository, mapped by
``pyproject.toml``), so that python-control's ``control`` can share the environment.
``snake_control`` imports ``snake_pin``; ``snake_pin`` never imports ``snake_control``.
The command line (:mod:`snake_control.cli`) is the room above both.

Its errors are in :mod:`snake_control.errors` (re-exported here), under
:class:`snake_pin.SnakePinError`. The names below are imported on first use (PEP 562), so
that importing a submodule (``snake_control.cli`` for ``snake-pin urdf``) does not load
every controller.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Each public name and the submodule that defines it.
_EXPORTS = {
    "PAPER": "config",
    "RunConfig": "config",
    "build_run": "config",
    "run": "config",
    "Circle": "paths",
    "HeadingController": "heading",
    "IntegralLOS": "guidance",
    "JointTracking": "joint_tracking",
    "LOSGuidance": "guidance",
    "LateralUndulation": "gaits",
    "Line": "paths",
    "ObstacleAidedController": "obstacle_aided",
    "PathFollowingController": "path_following",
    "SerpenoidPD": "obstacle_aided",
    "Spline": "paths",
    "Waypoints": "paths",
    "compensator_acceleration": "heading",
    "head_error_perturbation": "heading",
    "parse_path": "paths",
    "ExperimentError": "errors",
    "OptimizeError": "errors",
    "TableLockedError": "errors",
    "PathError": "errors",
    "GuidanceError": "errors",
    "GymEnvError": "errors",
    "ActionError": "errors",
    "AveragingError": "errors",
    "OldKeyError": "errors",
}

__all__ = [
    "ActionError",
    "AveragingError",
    "Circle",
    "ExperimentError",
    "GuidanceError",
    "GymEnvError",
    "HeadingController",
    "IntegralLOS",
    "JointTracking",
    "LOSGuidance",
    "LateralUndulation",
    "Line",
    "ObstacleAidedController",
    "OldKeyError",
    "OptimizeError",
    "PAPER",
    "PathError",
    "PathFollowingController",
    "RunConfig",
    "SerpenoidPD",
    "Spline",
    "TableLockedError",
    "Waypoints",
    "build_run",
    "compensator_acceleration",
    "head_error_perturbation",
    "parse_path",
    "run",
]

if TYPE_CHECKING:
    from .config import PAPER, RunConfig, build_run, run
    from .errors import (
        ActionError,
        AveragingError,
        ExperimentError,
        GuidanceError,
        GymEnvError,
        OldKeyError,
        OptimizeError,
        PathError,
        TableLockedError,
    )
    from .gaits import LateralUndulation
    from .guidance import IntegralLOS, LOSGuidance
    from .heading import HeadingController, compensator_acceleration, head_error_perturbation
    from .joint_tracking import JointTracking
    from .obstacle_aided import ObstacleAidedController, SerpenoidPD
    from .path_following import PathFollowingController
    from .paths import Circle, Line, Spline, Waypoints, parse_path


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # the next look-up is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
