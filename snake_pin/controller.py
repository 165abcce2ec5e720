"""The controller extension point: the :class:`Controller` base class and its output.

:func:`snake_pin.simulate` knows a controller only through this base class. A controller
sees time, the measured state and its own states; it never receives the plant. Its
optional parts (:meth:`~Controller.jump`, :meth:`~Controller.signals_batch`,
:meth:`~Controller.describe`) have working defaults here, so a subclass or a wrapper
inherits them instead of dropping them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, NamedTuple

import numpy as np

__all__ = ["ControlOutput", "Controller", "Measurements"]


class ControlOutput(NamedTuple):
    """What a controller returns at one instant.

    Attributes:
        tau: Joint torques (N-1,) [N m], ordered as q (tau_i on q_i).
        z_dot: Time derivative of the controller state (n_states,).
    """

    tau: np.ndarray
    z_dot: np.ndarray


class Measurements(NamedTuple):
    """What the plant's sensors give a controller that declares
    :attr:`Controller.reads_measurements` (sample-and-hold: the plant's value at the last
    accepted step, never the controller model's).

    Attributes:
        contact_force: Signed obstacle contact force on each link (N,) [N], tail first:
            alpha_i lambda_j(i) along link i's local +y axis (the flow-LCP force of the
            hybrid plant), 0 for a link without contact (all zeros without obstacles).
    """

    contact_force: np.ndarray


class Controller(ABC):
    """Base class of every controller :func:`snake_pin.simulate` runs.

    The state vectors it receives are the paper's: x = [q_1..q_{N-1}, theta_N, p_x, p_y]
    [rad, rad, m] (``Snake.layout``), xdot its time derivative, and z its own states
    (``len(state_names)``), all integrated by ``simulate``. A model-based controller holds
    its own model of the robot (which may differ from the plant).

    Attributes:
        n_links: The number of links the controller is built for, or None if any.
        state_names: Names of the controller states z (may be empty).
        reads_measurements: Whether the controller reads the plant's
            :class:`Measurements`: if True, ``simulate`` calls ``control(t, x, xdot, z,
            measurements=m)`` and ``jump(t, x, xdot, z, measurements=m)``; if False (the
            default) exactly ``control(t, x, xdot, z)`` and ``jump(t, x, xdot, z)``.
    """

    n_links: int | None = None
    state_names: tuple[str, ...] = ()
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

    @property
    def has_jump(self) -> bool:
        """Whether this controller overrides :meth:`jump` (``simulate`` skips the call if not)."""
        return type(self).jump is not Controller.jump
