"""The tree of a whole run: :class:`StartConfig`, :class:`SolverConfig`, the root
:class:`RunConfig`, the preset :data:`PAPER`, and the one builder :func:`build_run` (and
:func:`run`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from snake_pin import Controller, Snake, simulate
from snake_pin.simulation import DEFAULT_ATOL, DEFAULT_METHOD, DEFAULT_RTOL, MAX_SAMPLES, SOLVERS

from ..errors import ExperimentError
from . import flat
from ._check import integer, number, ranged, sample_count, shown, vector
from .controller import ControllerConfig
from .obstacles import ObstaclesConfig
from .robot import RobotConfig
from .world import EnvironmentConfig, EnvironmentNode, ModelConfig

__all__ = ["PAPER", "Run", "RunConfig", "SolverConfig", "StartConfig", "build_run", "run"]


@dataclass(frozen=True)
class StartConfig:
    """The initial state: the snake at rest (velocities and the compensator state zero).

    Attributes:
        theta_n0: Head angle theta_N [rad] (the paper's run: pi/2, away from the path).
        p0: Centre of mass (2,) [m].
        q0: Joint angles (N-1,) [rad]; None: straight.
    """

    theta_n0: float = math.pi / 2  # [rad]
    p0: tuple[float, float] = (0.0, 1.0)  # [m]
    q0: tuple[float, ...] | None = None  # [rad]

    def __post_init__(self) -> None:
        object.__setattr__(self, "theta_n0", number("start.theta_n0", self.theta_n0, "rad"))
        object.__setattr__(self, "p0", vector("start.p0", self.p0, 2, "m"))
        if self.q0 is not None:
            object.__setattr__(self, "q0", vector("start.q0", self.q0, None, "rad"))

    def check(self, n_links: int) -> None:
        """ExperimentError unless ``q0`` (if given) has N-1 angles."""
        if self.q0 is not None and len(self.q0) != n_links - 1:
            raise ExperimentError(
                f"start.q0 must have N-1 = {n_links - 1} angles [rad], got {len(self.q0)}",
                "start.q0",
            )

    def build(self, plant: Snake) -> tuple[np.ndarray, np.ndarray]:
        """(x0, xdot0) of ``plant``: q0 (or zeros), theta_n0, p0; zero velocities."""
        self.check(plant.n_links)
        q0 = np.zeros(plant.n_joints) if self.q0 is None else np.array(self.q0)
        x0 = plant.layout.join(q0, self.theta_n0, np.array(self.p0))
        return x0, np.zeros(plant.layout.size)


@dataclass(frozen=True)
class SolverConfig:
    """Duration, sampling and solver of the run (``snake_pin.simulate``'s arguments).

    Attributes:
        t_final: Duration [s] (0 < t_final <= 1e6; the paper's run: 400 s).
        dt_sample: Sampling period of the trajectory [s] (0 < dt_sample <= t_final; at most
            MAX_SAMPLES = 1e7 samples).
        method: A solve_ivp method of :data:`snake_pin.simulation.SOLVERS`.
        rtol, atol: Solver tolerances (1e-13 <= rtol <= 1, 1e-20 <= atol <= 1).
        max_rhs: Budget of right-hand-side evaluations, 1 to 2**53 (None: ``simulate``'s
            default).

    The ranges are those of :data:`snake_control.config.bounds.RUN_RANGES` (one table for
    the tree, RunSpec and the command line).
    """

    t_final: float = 400.0  # [s]
    dt_sample: float = 0.05  # [s]
    method: str = DEFAULT_METHOD
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    max_rhs: int | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        t = ranged("solver.t_final", self.t_final, "t_final")
        dt = ranged("solver.dt_sample", self.dt_sample, "dt_sample")
        if dt > t:
            raise ExperimentError(
                f"solver.dt_sample must be <= solver.t_final = {t!r} [s], got {dt!r}",
                "solver.dt_sample",
            )
        n = sample_count(t, dt)  # as snake_pin.simulate counts them
        if n > MAX_SAMPLES:
            raise ExperimentError(
                f"solver.t_final / solver.dt_sample = {t:g} / {dt:g} asks for {n:.3g} samples, "
                f"more than MAX_SAMPLES = {MAX_SAMPLES:,}: raise solver.dt_sample",
                "solver.dt_sample",
            )
        set_(self, "t_final", t)
        set_(self, "dt_sample", dt)
        if self.method not in SOLVERS:
            raise ExperimentError(
                f"solver.method must be one of {', '.join(SOLVERS)}, got {shown(self.method)}",
                "solver.method",
            )
        set_(self, "rtol", ranged("solver.rtol", self.rtol, "rtol"))
        set_(self, "atol", ranged("solver.atol", self.atol, "atol"))
        if self.max_rhs is not None:
            set_(self, "max_rhs", integer("solver.max_rhs", self.max_rhs, 1))

    def kwargs(self) -> dict:
        """The keyword arguments of ``snake_pin.simulate`` (t_final included)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class RunConfig:
    """One closed-loop run, completely: a tree of frozen, validated nodes.

    The defaults are the paper's Section VI (:data:`PAPER`). Dotted keys name the
    leaves (:meth:`to_flat`, :meth:`from_flat`, :meth:`replace`), e.g.
    ``controller.gait.alpha``; :data:`~snake_control.config.OLD_KEYS` maps the flat
    RunSpec names to them.

    Attributes:
        robot: The robot (design or URDF).
        environment: The plant's environment.
        obstacles: The plant's obstacles (pegs; none by default).
        model: The controller's model (error scales; default the plant).
        controller: Gait, tracking, heading and guidance.
        start: The initial state.
        solver: Duration, sampling and solver.
    """

    robot: RobotConfig = field(default_factory=RobotConfig)
    environment: EnvironmentNode = field(default_factory=EnvironmentConfig)
    obstacles: ObstaclesConfig = field(default_factory=ObstaclesConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    start: StartConfig = field(default_factory=StartConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value, cls = getattr(self, f.name), _NODE_CLASSES[f.name]
            if not isinstance(value, cls):
                raise ExperimentError(
                    f"{f.name} must be a {cls.__name__}, got {shown(value)}", f.name
                )
        n_links = self.robot.n_links
        if n_links is not None:
            self.start.check(n_links)
            for name in ("c_t", "c_n"):
                value = getattr(self.environment, name)
                if isinstance(value, tuple) and len(value) != n_links:
                    raise ExperimentError(
                        f"environment.{name} must be one number or N = {n_links} (one per "
                        f"link, tail first) [N s/m], got {len(value)}",
                        f"environment.{name}",
                    )
        if self.model.mass_scale != 1.0 and self.robot.snake_design() is None:
            raise ExperimentError(
                "model.mass_scale applies to a design robot only (a URDF's masses are kept)",
                "model.mass_scale",
            )

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The dotted keys of the leaves, in tree order."""
        return tuple(flat.to_flat(PAPER))

    def to_flat(self) -> dict:
        """The leaves by dotted key (``{"controller.gait.alpha": 0.5235..., ...}``)."""
        return flat.to_flat(self)

    def to_json(self) -> dict:
        """:meth:`to_flat` with JSON-friendly values (a design as its dict, a Path as its
        ``describe()``, tuples as lists): what a trajectory records."""
        return flat.jsonable(self.to_flat())

    @classmethod
    def from_flat(cls, values: Mapping, base: RunConfig | None = None) -> RunConfig:
        """The configuration of ``base`` (default :data:`PAPER`) with the dotted keys of
        ``values`` changed.

        Raises:
            ExperimentError: An unknown key (the message lists the nearest valid ones),
                an old flat RunSpec key (the message names its new key), or a bad value
                (the message names its dotted key).
        """
        return flat.from_flat(values, PAPER if base is None else base)

    def replace(self, changes: Mapping) -> RunConfig:
        """A copy with the leaves of the dotted keys of ``changes`` changed."""
        return flat.from_flat(changes, self)


_NODE_CLASSES = {
    "robot": RobotConfig,
    "environment": EnvironmentConfig,
    "obstacles": ObstaclesConfig,
    "model": ModelConfig,
    "controller": ControllerConfig,
    "start": StartConfig,
    "solver": SolverConfig,
}

#: The paper's Section VI run (Rezapour et al. 2014, with the project's reference initial
#: state): the defaults of the tree.
PAPER = RunConfig()


class Run(NamedTuple):
    """A configuration built: what ``snake_pin.simulate`` needs, and where it came from.

    Attributes:
        plant: The simulated robot in its environment.
        model: The controller's model of the robot (``plant`` itself when exact).
        controller: The controller, built on ``model``.
        x0, xdot0: The initial state and velocity (N+2,).
        config: The configuration.
    """

    plant: Snake
    model: Snake
    controller: Controller
    x0: np.ndarray
    xdot0: np.ndarray
    config: RunConfig

    def model_error(self) -> dict:
        """The record of the controller's model against the plant (exact or not, its
        environment and scales, both total masses [kg]), kept in the trajectory's meta."""
        model = self.config.model
        return {
            "exact": self.model is self.plant,
            "model_environment": model.environment or self.config.environment.kind,
            "model_c_t_scale": model.c_t_scale,
            "model_c_n_scale": model.c_n_scale,
            "model_mass_scale": model.mass_scale,
            "model_total_mass_kg": self.model.total_mass,
            "plant_total_mass_kg": self.plant.total_mass,
            "model_environment_record": self.model.environment.describe(),
        }

    def simulate(self, **simulate_overrides):
        """Simulate this run: ``snake_pin.simulate`` with the solver's arguments, the
        configuration recorded in ``traj.meta.extra["config"]`` (:meth:`RunConfig.to_json`)
        and the model's record in ``traj.meta.extra["model_error"]`` (:meth:`model_error`).

        Args:
            simulate_overrides: More keyword arguments of ``snake_pin.simulate``
                (``progress``, ``max_step``, ...); one naming a solver leaf (``t_final``,
                ``rtol``, ...) changes that leaf of the configuration, so that the record is
                the run. Other numbers, text and flags are recorded in
                ``traj.meta.extra["simulate_options"]``.

        Raises:
            SimulationError: The run diverged, the solver failed or exceeded its budget.
            ExperimentError: A solver override out of its range.
        """
        solver = {f.name for f in dataclasses.fields(SolverConfig)}
        leaves = {f"solver.{k}": v for k, v in simulate_overrides.items() if k in solver}
        config = self.config.replace(leaves)
        others = {k: v for k, v in simulate_overrides.items() if k not in solver}
        traj = simulate(
            self.plant, self.controller, self.x0, self.xdot0, **config.solver.kwargs(),
            obstacles=config.obstacles.build(), contact=config.obstacles.contact(), **others,
        )  # fmt: skip
        extra = {**traj.meta.extra, "config": config.to_json(), "model_error": self.model_error()}
        options = {k: v for k, v in others.items() if isinstance(v, (bool, int, float, str))}
        if options:
            extra["simulate_options"] = options
        traj.meta = dataclasses.replace(traj.meta, extra=extra)
        return traj


def build_run(config: RunConfig) -> Run:
    """The one function that turns a configuration into (plant, model, controller, x0).

    Snakes are built once per process (:func:`snake_control.config.robot.snake_of`).

    Raises:
        ExperimentError: ``config`` is not a RunConfig, or does not fit its robot.
        SnakePinError: The robot cannot be loaded (URDFError, FrictionError, ...).
    """
    if not isinstance(config, RunConfig):
        raise ExperimentError(f"expected a RunConfig, got {type(config).__name__}")
    env, model_cfg = config.environment, config.model
    need = env.uses_robot_friction() or env.uses_robot_friction(model_cfg.environment)
    plant = config.robot.build(env.build(config.robot.friction(need)), need)
    model = model_cfg.build(config.robot, env, plant, need)
    controller = config.controller.build(model)
    x0, xdot0 = config.start.build(plant)
    return Run(plant, model, controller, x0, xdot0, config)


def run(config: RunConfig, **simulate_overrides):
    """Simulate ``config``: ``build_run(config).simulate(**simulate_overrides)``
    (:meth:`Run.simulate`: the configuration is recorded in ``traj.meta.extra["config"]``).

    Raises:
        SimulationError: The run diverged, the solver failed or exceeded its budget.
    """
    return build_run(config).simulate(**simulate_overrides)
