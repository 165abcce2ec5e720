"""The controllers' exceptions (:mod:`snake_control`), under snake_pin's one base class.

Every error here derives from :class:`snake_pin.errors.SnakePinError` (directly, or through
the snake_pin error it refines: :class:`GuidanceError` is a
:class:`~snake_pin.errors.ControllerError`, :class:`ActionError` a
:class:`~snake_pin.errors.StateError`), so ``except snake_pin.SnakePinError`` still catches
all of them. These are the errors only the controllers, the experiments, the Gymnasium
environment and the command line raise; the errors of the model and the simulator stay in
:mod:`snake_pin.errors`. Each carries the offending name in its attributes as well as in
its message.

Until the next release, ``from snake_pin.errors import PathError`` (and
``snake_pin.PathError``) still works and warns (DeprecationWarning) naming this module.
"""

from __future__ import annotations

from snake_pin.errors import ControllerError, SnakePinError, StateError

__all__ = [
    "ExperimentError",
    "OptimizeError",
    "TableLockedError",
    "PathError",
    "GuidanceError",
    "GymEnvError",
    "ActionError",
    "AveragingError",
    "OldKeyError",
]


class ExperimentError(SnakePinError, ValueError):
    """An experiment description is invalid (unknown or bad parameter, bad sweep file).

    Attributes:
        parameter: Name of the offending parameter (or None).
        reason: What is wrong with its value, without the name (``"must be > 0"``);
            the whole message when not given. A front end that names the parameter its
            own way (an option) words its message from ``reason``.
    """

    def __init__(
        self, message: str, parameter: str | None = None, reason: str | None = None
    ) -> None:
        self.parameter = parameter
        self.reason = reason if reason is not None else message
        super().__init__(message)


class OptimizeError(ExperimentError):
    """A gait optimisation is ill-posed (bad bounds, an empty search space, an objective
    its path cannot measure, a budget too small), found before any run.

    Attributes:
        parameter: Name of the offending option (or None).
    """


class TableLockedError(ExperimentError):
    """Another process is writing the same sweep table (its OS lock is held)."""


class OldKeyError(ExperimentError):
    """An old flat parameter name (``alpha``, ``t_final``) where dotted keys are required.

    Attributes:
        parameter: The name as given.
        new_key: Its dotted key (``controller.gait.alpha``).
    """

    def __init__(self, message: str, parameter: str, new_key: str) -> None:
        super().__init__(message, parameter)
        self.new_key = new_key


class PathError(SnakePinError, ValueError):
    """A path is invalid (fewer than two way-points, repeated points, radius <= 0...)."""


class GuidanceError(ControllerError):
    """A guidance law parameter is invalid (look-ahead <= 0, sigma < 0...).

    Attributes:
        parameter: ``"look_ahead"``, ``"integral_gain"`` or ``"path"`` (or None).
    """


class GymEnvError(SnakePinError, ValueError):
    """A parameter of the Gymnasium environment (snake_control.gym_env) is invalid.

    Attributes:
        parameter: Name of the offending parameter.
    """

    def __init__(self, message: str, parameter: str | None = None):
        self.parameter = parameter
        super().__init__(message)


class ActionError(StateError):
    """An action of the wrong shape, not a number, or not finite (NaN, inf)."""


class AveragingError(SnakePinError, ValueError):
    """The averaged model (:mod:`snake_control.averaging`) does not apply: bad design,
    environment or gait for it."""
