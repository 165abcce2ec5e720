"""snake_pin: planar snake robots on Pinocchio.

Model a wheel-less planar snake from a :class:`SnakeDesign` or a URDF, get its
exact dynamics (Pinocchio CRBA / ABA plus anisotropic viscous link friction)
and the partially feedback linearised form of Rezapour et al. (2014).

Example:
    >>> import snake_pin
    >>> snake = snake_pin.Snake.from_design(snake_pin.PAPER_DESIGN)
    >>> x = snake.straight_state(theta_n=0.0)
    >>> snake.forward_dynamics(x, 0 * x, [0.0, 0.0, 0.0]).shape
    (6,)
"""

from .controller import Controller, ControlOutput, Measurements
from .design import PAPER_DESIGN, SnakeDesign
from .designs import SHIPPED_DESIGNS, get_design, load
from .dynamics import Snake
from .environments import IsotropicCoulombGround
from .errors import (
    ChainError,
    CLIError,
    ContactError,
    ContactModelError,
    ControllerError,
    DesignError,
    DesignNotFoundError,
    ForceModelError,
    FrictionError,
    InertiaError,
    JointAxisError,
    JointTypeError,
    MeshError,
    ModelSizeError,
    NarrowGapError,
    ObstacleError,
    ObstacleOverlapError,
    OptionalDependencyError,
    OutputError,
    RunBudgetError,
    RunFolderError,
    SimulationError,
    SnakePinError,
    StateError,
    TwoSidedContactError,
    URDFError,
    ViewerError,
    _moved_error,
)
from .linearization import PartialLinearization
from .simulation import Trajectory, TrajectoryMeta, simulate
from .state import StateLayout
from .urdf import read_friction, urdf_string, write_urdf

__version__ = "0.1.0"

__all__ = [
    "CLIError",
    "ForceModelError",
    "RunBudgetError",
    "ViewerError",
    "PAPER_DESIGN",
    "SHIPPED_DESIGNS",
    "ChainError",
    "ContactError",
    "ContactModelError",
    "ControlOutput",
    "Controller",
    "ControllerError",
    "DesignError",
    "DesignNotFoundError",
    "FrictionError",
    "InertiaError",
    "IsotropicCoulombGround",
    "JointAxisError",
    "JointTypeError",
    "Measurements",
    "MeshError",
    "Measurements",
    "ModelSizeError",
    "NarrowGapError",
    "ObstacleError",
    "ObstacleOverlapError",
    "OptionalDependencyError",
    "OutputError",
    "RunFolderError",
    "PartialLinearization",
    "SimulationError",
    "Snake",
    "SnakeDesign",
    "SnakePinError",
    "StateError",
    "StateLayout",
    "Trajectory",
    "TrajectoryMeta",
    "TwoSidedContactError",
    "URDFError",
    "get_design",
    "load",
    "read_friction",
    "simulate",
    "urdf_string",
    "write_urdf",
]


def __getattr__(name: str) -> type[SnakePinError]:
    # The controllers' errors moved to snake_control.errors: snake_pin.PathError still
    # works, with a DeprecationWarning, for one release.
    return _moved_error(__name__, name)
