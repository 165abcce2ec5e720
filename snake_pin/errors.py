"""The exceptions of snake_pin, under the project's one base class.

Every error the framework raises on bad input derives from :class:`SnakePinError`,
so ``except snake_pin.SnakePinError`` catches all of them, the controllers' errors
(:mod:`snake_control.errors`) included. Each subclass carries the offending name or value
in its attributes as well as in its message.

The controllers' errors lived here until this release: ``from snake_pin.errors import
PathError`` (and ``snake_pin.PathError``) still gives the class of
:mod:`snake_control.errors`, with a DeprecationWarning naming it, until the next release.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Iterable

__all__ = [
    "SnakePinError",
    "DesignError",
    "URDFError",
    "ChainError",
    "JointTypeError",
    "JointAxisError",
    "InertiaError",
    "MeshError",
    "FrictionError",
    "StateError",
    "ControllerError",
    "SimulationError",
    "DesignNotFoundError",
    "OptionalDependencyError",
    "CLIError",
    "RunBudgetError",
    "ViewerError",
    "ForceModelError",
    "ModelSizeError",
    "OutputError",
    "RunFolderError",
    "ContactError",
    "ObstacleError",
    "ObstacleOverlapError",
    "NarrowGapError",
    "TwoSidedContactError",
    "ContactModelError",
]


class SnakePinError(Exception):
    """Base class of every error raised by snake_pin and snake_control."""


#: The controllers' errors that moved to :mod:`snake_control.errors` (kept importable from
#: here, with a DeprecationWarning, for one release).
_MOVED = (
    "ExperimentError",
    "OptimizeError",
    "TableLockedError",
    "PathError",
    "GuidanceError",
    "GymEnvError",
    "ActionError",
)


def _moved_error(module: str, name: str) -> type[SnakePinError]:
    """The class ``name`` of :mod:`snake_control.errors`, with a DeprecationWarning that
    names its new home; AttributeError for any other name. ``module`` is the module the old
    name was asked of (``snake_pin.errors`` or ``snake_pin``).

    The one place snake_pin reaches into snake_control, by name and on this deprecated
    access only: ``import snake_pin`` loads no controller module.
    """
    if name not in _MOVED:
        raise AttributeError(f"module {module!r} has no attribute {name!r}")
    warnings.warn(
        f"{module}.{name} has moved to snake_control.errors.{name} (also importable from "
        f"snake_control); the old name is removed in the next release",
        DeprecationWarning,
        stacklevel=3,
    )
    return getattr(importlib.import_module("snake_control.errors"), name)


def __getattr__(name: str) -> type[SnakePinError]:
    return _moved_error(__name__, name)


class DesignError(SnakePinError, ValueError):
    """A snake design parameter is invalid.

    Attributes:
        field: Name of the offending parameter.
        value: The offending value.
        reason: Why it is refused.
    """

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"invalid {field}={value!r}: {reason}")


class URDFError(SnakePinError, ValueError):
    """A URDF file cannot be read or is not a planar snake.

    Attributes:
        name: Name of the offending link or joint (or the file path).
    """

    def __init__(self, message: str, name: str | None = None) -> None:
        self.name = name
        super().__init__(message)


class ChainError(URDFError):
    """The URDF's movable joints do not form one serial chain (branch, loop, too short)."""


class JointTypeError(URDFError):
    """A movable joint is not revolute or continuous (prismatic, floating, planar...)."""


class JointAxisError(URDFError):
    """A joint axis is not parallel to the others (normal to the plane of motion)."""


class InertiaError(URDFError):
    """A link has zero or negative mass or planar moment of inertia."""


class MeshError(URDFError):
    """A visual mesh of the URDF cannot be found or loaded for display.

    Attributes:
        name: The mesh (or the loader's message).
        problem: What is wrong, without the remedy (the message is ``problem`` and, when
            ``needs`` is set, the remedy in Python's words).
        needs: The argument that supplies what is missing ("package_dirs") or None; a
            front end words its own remedy from it (the command line: --package-dir).
    """

    def __init__(
        self, message: str, name: str | None = None, *, problem: str | None = None,
        needs: str | None = None,
    ) -> None:  # fmt: skip
        self.problem = problem if problem is not None else message
        self.needs = needs
        super().__init__(message, name=name)


class FrictionError(SnakePinError, ValueError):
    """Friction coefficients are missing, negative or of the wrong length.

    Attributes:
        problem: What is wrong, without the remedy.
        needs: The arguments that supply what is missing (("c_t", "c_n")) or ().
    """

    def __init__(self, message: str, *, problem: str | None = None,
                 needs: tuple[str, ...] = ()) -> None:  # fmt: skip
        self.problem = problem if problem is not None else message
        self.needs = tuple(needs)
        super().__init__(message)


class StateError(SnakePinError, ValueError):
    """A state, velocity or input vector has the wrong shape or non-finite entries."""


class ControllerError(SnakePinError, ValueError):
    """A controller parameter is invalid or the controller does not fit the snake.

    Attributes:
        parameter: The offending parameter's name (``"k_p"``, ``"alpha"``) or None.
    """

    def __init__(self, message: str, parameter: str | None = None) -> None:
        self.parameter = parameter
        super().__init__(message)


class SimulationError(SnakePinError, RuntimeError):
    """A simulation diverged or its solver failed.

    Attributes:
        t: Simulated time at which the run stopped [s], or None.
        n_rhs: Right-hand-side evaluations spent before it stopped (set by ``simulate``),
            or None.
    """

    def __init__(self, message: str, t: float | None = None) -> None:
        self.t = t
        self.n_rhs: int | None = None
        super().__init__(message)


class DesignNotFoundError(SnakePinError, KeyError):
    """No shipped design has the requested name.

    Attributes:
        name: The requested name.
        available: The valid names.
    """

    def __init__(self, name: str, available: Iterable[str]) -> None:
        self.name = name
        self.available = tuple(available)
        super().__init__(
            f"no shipped design named {name!r}; available: {', '.join(self.available)}"
        )

    def __str__(self) -> str:  # KeyError would quote the message
        return self.args[0]


class OptionalDependencyError(SnakePinError, ImportError):
    """An optional extra (meshcat, plotting, dask) is not installed."""

    def __init__(self, package: str, extra: str) -> None:
        self.package = package
        self.extra = extra
        super().__init__(
            f"{package} is required for this feature; "
            f"install it with: pip install 'snake-pin[{extra}]'"
        )


class CLIError(SnakePinError):
    """A problem with what was asked on the command line, found after parsing (exit 1)."""


class RunBudgetError(SimulationError):
    """A run used more right-hand-side evaluations (or wall time) than its budget."""


class ViewerError(SnakePinError, ValueError):
    """A replay, export or video parameter is invalid (fps, speed, camera, frame count).

    Attributes:
        parameter: The offending parameter's name (``"force_scale"``, ``"host"``) or None.
        reason: What is wrong with its value, without the name (``"must be > 0 ..."``); the
            whole message when not given. A front end that names the parameter its own way
            (an option) words its message from ``reason``.
    """

    def __init__(self, message: str, parameter: str | None = None,
                 reason: str | None = None) -> None:  # fmt: skip
        self.parameter = parameter
        self.reason = reason if reason is not None else message
        super().__init__(message)


class ForceModelError(SnakePinError, ValueError):
    """An environment (ground or water force model) has invalid parameters or does not fit
    the snake (wrong number of links, negative or NaN coefficients, eps <= 0).

    Attributes:
        parameter: The offending parameter's name (``"c_t"``, ``"mu_n"``) or None.
    """

    def __init__(self, message: str, parameter: str | None = None) -> None:
        self.parameter = parameter
        super().__init__(message)


class ModelSizeError(SnakePinError, MemoryError):
    """A model needs more memory than this machine has free.

    Attributes:
        n_links: Number of links N of the model.
        needed_bytes: Estimated memory the model needs [bytes].
        available_bytes: Memory available when it was asked for [bytes], or None.
    """

    def __init__(
        self, message: str, n_links: int, needed_bytes: int, available_bytes: int | None
    ) -> None:
        self.n_links = n_links
        self.needed_bytes = needed_bytes
        self.available_bytes = available_bytes
        super().__init__(message)


class OutputError(SnakePinError, OSError):
    """An output file cannot be written: its path is a device, FIFO, socket, folder or
    symbolic link (refused before anything is written), or the writing failed (full
    disk, unwritable folder). The message names the user's path, never a temporary file.

    Attributes:
        path: The output path asked for.
        reason: Why it was refused or failed (the OS reason for an OS error).
        errno: The OS error number, or None for a refusal.
    """

    def __init__(self, path: object, reason: str, errno: int | None = None) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")
        self.errno = errno


class RunFolderError(CLIError):
    """A run's output folder already holds files and may not be overwritten, or holds files
    that no run of this project wrote (see :mod:`snake_pin.run_folder`).

    Attributes:
        folder: The folder.
    """

    def __init__(self, message: str, folder: str) -> None:
        self.folder = folder
        super().__init__(message)


class ContactError(SnakePinError, RuntimeError):
    """The contact model of the hybrid plant cannot go on (e.g. the flow LCP's A is not a
    P-matrix, so its solution may not be unique).

    Attributes:
        t: Simulated time [s] where known, else None.
        links: The links (0-based, tail first) involved, where known.
    """

    def __init__(self, message: str, t: float | None = None, links=()) -> None:
        self.t = t
        self.links = tuple(int(i) for i in links)
        super().__init__(message if t is None else f"{message} (at t = {t:.6g} s)")


class ObstacleError(SnakePinError, ValueError):
    """A peg or a peg field is invalid.

    Attributes:
        field: Name of the offending parameter.
        value: The offending value.
    """

    def __init__(self, message: str, field: str | None = None, value: object = None) -> None:
        self.field = field
        self.value = value
        super().__init__(message)


class ObstacleOverlapError(ObstacleError):
    """A peg overlaps the initial snake.

    Attributes:
        peg: Index of the peg in the field.
        link: Index of the link it overlaps (0-based, tail first).
    """

    def __init__(self, message: str, peg: int, link: int) -> None:
        self.peg = peg
        self.link = link
        super().__init__(message, field="pegs", value=peg)


class NarrowGapError(ObstacleError):
    """Two pegs are closer than a link length (assumption A4) and narrow gaps are not allowed.

    Attributes:
        pegs: The two peg indices.
        gap: The edge-to-edge gap [m].
    """

    def __init__(self, message: str, pegs: tuple[int, int], gap: float) -> None:
        self.pegs = pegs
        self.gap = gap
        super().__init__(message, field="pegs", value=pegs)


class TwoSidedContactError(ContactError):
    """A link touches pegs on both of its sides (one on its contact side, another inside it on
    the other side), in a field that allows gaps narrower than a link (A4 broken). A link deep
    in its one peg, whose centre has crossed the link's axis (Remark 12), is not two-sided: it
    is measured as penetration; in a field that keeps A4 nothing is checked."""


class ContactModelError(ObstacleError):
    """A parameter of a contact model is invalid (e.g. a :class:`snake_pin.contact.
    PhysicalContact` with a link half-width <= 0), raised before any run.

    Attributes:
        field: Name of the offending parameter.
        value: The offending value.
    """
