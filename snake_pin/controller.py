"""The controller extension point: the :class:`Controller` base class and its output.

:func:`snake_pin.simulate` knows a controller only through this base class. A controller
sees time, the measured state and its own states; it never receives the plant. Its
optional parts (:meth:`~Controller.jump`, :meth:`~Controller.signals_batch`,
:meth:`~Controller.describe`) have working defaults here, so a subclass or a wrapper
inherits them instead of dropping them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar, NamedTuple

import numpy as np

__all__ = ["CompiledLaw", "ControlOutput", "Controller", "Measurements"]


class ControlOutput(NamedTuple):
    """What a controller returns at one instant.

    Attributes:
        tau: Joint torques (N-1,) [N m], ordered as q (tau_i on q_i).
        z_dot: Time derivative of the controller state (n_states,).
    """

    tau: np.ndarray
    z_dot: np.ndarray


class Measurements(NamedTuple):
    """What the plant measures for a controller that reads it (``reads_measurements``).

    Sample-and-hold: :func:`snake_pin.simulate` computes it from the PLANT (never the
    controller's model) at the last accepted step (and after each plant jump) and holds it
    until the next, so the torques never depend on the force they cause within one step
    (no algebraic loop: lambda depends on tau).

    Attributes:
        contact_force: Signed contact force f_c (N,) [N] on each link along its local +y
            axis (alpha_i lambda_j(i) of the flow LCP, ambiguity 6 of OBSTACLES.md); zeros
            without obstacles or contact.
    """

    contact_force: np.ndarray


class CompiledLaw(NamedTuple):
    """A controller's law as compiled code (see :meth:`Controller.compiled_law`).

    Attributes:
        record: The typed record (a NamedTuple) of the law's parameters; its type has a
            compiled law registered for :func:`snake_pin.closed_loop.controller_law`.
        model: The :class:`snake_pin.Snake` whose dynamics terms the law reads, or None if
            it reads none (it is then given the plant's).
    """

    record: Any
    model: Any


class Controller(ABC):
    """Base class of every controller :func:`snake_pin.simulate` runs.

    The state vectors it receives are the paper's: x = [q_1..q_{N-1}, theta_N, p_x, p_y]
    [rad, rad, m] (``Snake.layout``), xdot its time derivative, and z its own states
    (``len(state_names)``), all integrated by ``simulate``. A model-based controller holds
    its own model of the robot (which may differ from the plant).

    Attributes:
        n_links: The number of links the controller is built for, or None if any.
        state_names: Names of the controller states z (may be empty).
        reads_measurements: Whether ``simulate`` passes the plant's :class:`Measurements`
            to :meth:`control` and :meth:`jump` (keyword ``measurements``).
    """

    n_links: int | None = None
    state_names: tuple[str, ...] = ()
    #: Set True in a subclass to be called as ``control(t, x, xdot, z, measurements=m)``
    #: and ``jump(t, x, xdot, z, measurements=m)`` with the plant's :class:`Measurements`.
    reads_measurements: ClassVar[bool] = False

    def initial_state(self) -> np.ndarray:
        """z at t = 0 (len(state_names),): zeros unless overridden."""
        return np.zeros(len(self.state_names))

    @abstractmethod
    def control(self, t: float, x: np.ndarray, xdot: np.ndarray, z: np.ndarray) -> ControlOutput:
        """Torques [N m] and the controller-state derivative at time t [s]."""

    def jump(self, t: float, x: np.ndarray, xdot: np.ndarray, z: np.ndarray) -> np.ndarray | None:
        """A discrete switch of z after an accepted step: the new z, or None (no switch).

        ``simulate`` calls it after every accepted step when a subclass overrides it (e.g.
        the way-point switch of path following) and restarts the solver from the new z.
        """
        return None

    def signals_batch(
        self, t: np.ndarray, x: np.ndarray, xdot: np.ndarray, z: np.ndarray
    ) -> dict[str, np.ndarray]:
        """Named signals to record at the sample times t (T,) [s], x and xdot (T, N+2), z
        (T, n_z): arrays (T, ...). None by default."""
        return {}

    def describe(self) -> dict:
        """A JSON-friendly description recorded in the trajectory's meta."""
        return {"type": type(self).__name__}

    def compiled_law(self) -> CompiledLaw | None:
        """The same law as :meth:`control`, as compiled code on a typed record, or None (the
        default). When the law's model is the plant itself or None, ``simulate`` evaluates
        the closed loop (and the hybrid plant's flow) in two compiled calls
        (:mod:`snake_pin.closed_loop`); it falls back on :meth:`control` to raise errors,
        so both must compute the same torques. The compiled law reads no measurement: a
        controller whose :meth:`control` reads them offers none."""
        return None

    @property
    def has_jump(self) -> bool:
        """Whether ``simulate`` must call :meth:`jump` after each accepted step (default:
        whether the class overrides it; a subclass whose jumps depend on its setup, e.g. a
        path with way-points, says so here). Without jumps, ``simulate`` may step LSODA in
        compiled code between samples (:mod:`snake_pin.sampled_lsoda`)."""
        return type(self).jump is not Controller.jump
