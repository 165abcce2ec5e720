"""One configuration: a run is a tree of frozen, validated dataclasses with one ``build()``.

::

    RunConfig
      robot        RobotConfig: design name | SnakeDesign | URDF path (+ friction, head)
      environment  EnvironmentConfig: viscous | coulomb | water, and its parameters
      model        ModelConfig: the controller's model (its environment kind, error scales)
      controller   ControllerConfig: gait · tracking · heading · guidance (GuidanceConfig)
      start        StartConfig: theta_n0, p0, q0
      solver       SolverConfig: t_final, dt_sample, method, rtol, atol, max_rhs

:data:`PAPER` (= ``RunConfig()``) is the paper's Section VI run; :func:`build_run` is the
one function that turns a configuration into (plant, controller model, controller, x0);
:func:`run` simulates it. Leaves have dotted keys (``controller.gait.alpha``):
:meth:`RunConfig.to_flat`, :meth:`RunConfig.from_flat`, :meth:`RunConfig.replace`;
:data:`OLD_KEYS` maps the flat RunSpec names to them.

Example:
    >>> from snake_control.config import PAPER
    >>> PAPER.replace({"controller.gait.alpha": 0.3}).controller.gait.alpha
    0.3
"""

from .controller import GUIDANCE_KINDS, ControllerConfig, GuidanceConfig
from .flat import OLD_KEYS
from .robot import RobotConfig, snake_of
from .tree import PAPER, Run, RunConfig, SolverConfig, StartConfig, build_run, run
from .world import EnvironmentConfig, ModelConfig

__all__ = [
    "GUIDANCE_KINDS",
    "OLD_KEYS",
    "PAPER",
    "ControllerConfig",
    "EnvironmentConfig",
    "GuidanceConfig",
    "ModelConfig",
    "RobotConfig",
    "Run",
    "RunConfig",
    "SolverConfig",
    "StartConfig",
    "build_run",
    "run",
    "snake_of",
]
