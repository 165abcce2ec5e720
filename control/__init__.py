"""Controllers for snake_pin: the gait, joint tracking, heading compensator and LOS
guidance of Rezapour et al. (2014), and their stability analysis.

Import name ``snake_control`` (the folder ``control/`` of the repository, mapped by
``pyproject.toml``), so that python-control's ``control`` can share the environment.
``snake_control`` imports ``snake_pin``; ``snake_pin`` never imports ``snake_control``
(except its command line, the one composition root).
"""

from .config import PAPER, RunConfig, build_run, run
from .gaits import LateralUndulation
from .guidance import IntegralLOS, LOSGuidance
from .heading import HeadingController, compensator_acceleration, head_error_perturbation
from .joint_tracking import JointTracking
from .path_following import PathFollowingController
from .paths import Circle, Line, Spline, Waypoints, parse_path

__all__ = [
    "PAPER",
    "Circle",
    "HeadingController",
    "IntegralLOS",
    "Line",
    "JointTracking",
    "LOSGuidance",
    "LateralUndulation",
    "PathFollowingController",
    "RunConfig",
    "Spline",
    "Waypoints",
    "build_run",
    "compensator_acceleration",
    "head_error_perturbation",
    "parse_path",
    "run",
]
